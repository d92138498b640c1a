# Host programs that drive the pipeline directly: offline rendering
# (marion-render) and data inspection and processing (marion-data).

find_package(Boost 1.74 REQUIRED COMPONENTS program_options)

add_executable(marion-render marion-render.cpp)
target_link_libraries(marion-render PRIVATE marion::pipeline Boost::program_options spdlog::spdlog)
marion_target_settings(marion-render)
target_compile_options(marion-render PRIVATE ${MARION_SERVICE_OPTIMIZATION})
# It loads the scenes at run time; building it builds them.
add_dependencies(marion-render marion-scenes)

add_executable(marion-data marion-data.cpp)
target_link_libraries(marion-data PRIVATE marion::pipeline Boost::program_options spdlog::spdlog)
marion_target_settings(marion-data)
target_compile_options(marion-data PRIVATE ${MARION_SERVICE_OPTIMIZATION})

include(GNUInstallDirs)
install(TARGETS marion-render marion-data RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
