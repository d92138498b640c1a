# marion-server — the remote-rendering server (paper §5.4.2): HTTP and
# WebSocket (Boost.Beast) on one port, render workers with one EGL context
# each, JPEG delivery. docs/protocol.md is its contract.

find_package(Boost 1.74 REQUIRED COMPONENTS program_options)

add_library(marion_server STATIC
    src/CostTableBuilder.cpp
    src/CostTableStore.cpp
    src/FrameCache.cpp
    src/FrameEncoder.cpp
    src/HotReload.cpp
    src/HttpRoutes.cpp
    src/HttpSession.cpp
    src/Listener.cpp
    src/Metrics.cpp
    src/OutgoingQueue.cpp
    src/Protocol.cpp
    src/RenderMailbox.cpp
    src/RenderServer.cpp
    src/RenderService.cpp
    src/RenderWorker.cpp
    src/RenderWorkerSwaps.cpp
    src/SceneVersion.cpp
    src/ServerConfig.cpp
    src/ServerState.cpp
    src/ShutdownSequence.cpp
    src/SingleFlight.cpp
    src/StaticFiles.cpp
    src/Tours.cpp
    src/ViewLibrary.cpp
    src/WebSocketSession.cpp
    src/WorkerCommands.cpp)
add_library(marion::server ALIAS marion_server)
# src/ is the server's own: the unit tests that check its modules add it
# for themselves (tests/CMakeLists.txt).
target_include_directories(marion_server PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(marion_server
    PUBLIC marion::pipeline marion::balancer Boost::headers Threads::Threads
    PRIVATE nlohmann_json::nlohmann_json spdlog::spdlog)
marion_target_settings(marion_server)
marion_unity_build(marion_server)

add_executable(marion-server src/main.cpp)
target_link_libraries(marion-server PRIVATE
    marion::server Boost::program_options spdlog::spdlog)
target_compile_definitions(marion-server PRIVATE
    MARION_DEFAULT_WEB_ROOT="${PROJECT_SOURCE_DIR}/web-client")
marion_target_settings(marion-server)
# It loads the scenes at run time; building it builds them.
add_dependencies(marion-server marion-scenes)

include(GNUInstallDirs)
install(TARGETS marion-server RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# Found beside the executable when installed (--web-root, MARION_WEB_ROOT
# override it).
install(DIRECTORY ${PROJECT_SOURCE_DIR}/web-client/ DESTINATION ${CMAKE_INSTALL_DATADIR}/marion/web-client
    FILES_MATCHING PATTERN "*.js" PATTERN "*.html" PATTERN "*.css" PATTERN "*.svg")
