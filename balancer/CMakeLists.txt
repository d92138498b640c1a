# marion::balancer — assigns render requests to workers (paper §5.4.2). It
# knows workers and request estimates only: no GL, no network. Its contract
# checks are marion::core's MARION_ASSERT.

add_library(marion_balancer STATIC
    src/CostSampling.cpp src/CostTable.cpp src/Dispatcher.cpp)
add_library(marion::balancer ALIAS marion_balancer)
target_include_directories(marion_balancer PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(marion_balancer
    PRIVATE marion::core nlohmann_json::nlohmann_json Threads::Threads)
set_target_properties(marion_balancer PROPERTIES POSITION_INDEPENDENT_CODE ON)
marion_target_settings(marion_balancer)
