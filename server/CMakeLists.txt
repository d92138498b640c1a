# marion-server — the remote-rendering server (paper §5.4.2): HTTP and
# WebSocket (Boost.Beast) on one port, render workers with one EGL context
# each, JPEG delivery. docs/protocol.md is its contract.

find_package(Boost 1.74 REQUIRED COMPONENTS program_options)

# The server in two parts with one direction between them (docs/ARCHITECTURE.md):
# src/service/, the GL side (render workers, single flight and the frame
# cache, the cost table; no network), and src/network/, the Beast side
# (listener, sessions, routes, reloads, shutdown), which drives the service.
# Each part's src/ is its own; the network part sees the service's headers.
add_library(marion_render_service STATIC
    src/service/CostTableBuilder.cpp
    src/service/CostTableStore.cpp
    src/service/FrameCache.cpp
    src/service/FrameEncoder.cpp
    src/service/Metrics.cpp
    src/service/Protocol.cpp
    src/service/RenderMailbox.cpp
    src/service/RenderService.cpp
    src/service/RenderWorker.cpp
    src/service/RenderWorkerSwaps.cpp
    src/service/SceneVersion.cpp
    src/service/SingleFlight.cpp
    src/service/VideoStream.cpp
    src/service/WorkerCommands.cpp)
target_link_libraries(marion_render_service
    PUBLIC marion::pipeline marion::balancer Threads::Threads
    PRIVATE nlohmann_json::nlohmann_json spdlog::spdlog)
marion_target_settings(marion_render_service)
target_compile_options(marion_render_service PRIVATE ${MARION_SERVICE_OPTIMIZATION})
marion_unity_build(marion_render_service)

add_library(marion_server STATIC
    src/network/HotReload.cpp
    src/network/HttpRoutes.cpp
    src/network/HttpSession.cpp
    src/network/Listener.cpp
    src/network/OriginPolicy.cpp
    src/network/OutgoingQueue.cpp
    src/network/PresetAuthoring.cpp
    src/network/RenderJobs.cpp
    src/network/RenderServer.cpp
    src/network/ServerConfig.cpp
    src/network/ServerState.cpp
    src/network/ShutdownSequence.cpp
    src/network/StaticFiles.cpp
    src/network/Tours.cpp
    src/network/ViewLibrary.cpp
    src/network/WebSocketSession.cpp)
add_library(marion::server ALIAS marion_server)
# The unit tests that check the server's modules add src/service and
# src/network for themselves (tests/CMakeLists.txt).
target_include_directories(marion_server
    PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/service)
target_link_libraries(marion_server
    PUBLIC marion_render_service Boost::headers Threads::Threads
    PRIVATE nlohmann_json::nlohmann_json spdlog::spdlog OpenSSL::Crypto)
marion_target_settings(marion_server)
target_compile_options(marion_server PRIVATE ${MARION_SERVICE_OPTIMIZATION})
marion_unity_build(marion_server)

add_executable(marion-server src/main.cpp)
target_link_libraries(marion-server PRIVATE
    marion::server Boost::program_options spdlog::spdlog)
target_compile_definitions(marion-server PRIVATE
    MARION_DEFAULT_WEB_ROOT="${PROJECT_SOURCE_DIR}/web-client")
marion_target_settings(marion-server)
target_compile_options(marion-server PRIVATE ${MARION_SERVICE_OPTIMIZATION})
# It loads the scenes at run time; building it builds them.
add_dependencies(marion-server marion-scenes)

include(GNUInstallDirs)
install(TARGETS marion-server RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# Found beside the executable when installed (--web-root, MARION_WEB_ROOT
# override it).
install(DIRECTORY ${PROJECT_SOURCE_DIR}/web-client/ DESTINATION ${CMAKE_INSTALL_DATADIR}/marion/web-client
    FILES_MATCHING PATTERN "*.js" PATTERN "*.html" PATTERN "*.css" PATTERN "*.svg")
