# marion-server — the remote-rendering server (paper §5.4.2). Today it lists
# the rendering devices; the WebSocket server lands with the server issue.

find_package(Boost 1.74 REQUIRED COMPONENTS program_options)

add_executable(marion-server src/main.cpp)
target_link_libraries(marion-server PRIVATE
    marion::pipeline marion::balancer Boost::program_options Boost::headers spdlog::spdlog)
marion_target_settings(marion-server)

include(GNUInstallDirs)
install(TARGETS marion-server RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
