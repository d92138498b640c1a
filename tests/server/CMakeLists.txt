# Server tests: Debian's python3 (python3-websockets, -pil, -jsonschema,
# -numpy) drives marion-server over loopback, as a real client would (see
# marion_server.py). Each module starts its own server(s) on a free port.
find_program(MARION_SYSTEM_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT MARION_SYSTEM_PYTHON)
    message(WARNING "no /usr/bin/python3: the server tests are not registered")
    return()
endif()

# The schemas of docs/protocol/ against the examples in docs/protocol.md;
# needs no server.
add_test(NAME schema.protocol
    COMMAND ${MARION_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_protocol_schemas.py)
set_tests_properties(schema.protocol PROPERTIES LABELS unit)

# The sanitizer builds run the server several times slower (the harness
# scales its own timeouts alike: marion_server.py SANITIZER_TIME_SCALE).
if(MARION_SANITIZE)
    set(marion_server_test_timeout 900)
else()
    set(marion_server_test_timeout 300)
endif()
# Under ThreadSanitizer the server tests run without its lock-order
# (deadlock) detector: it funnels every mutex lock through one spin lock, and
# with Boost.Asio's pool of strand mutexes a render worker spends most of its
# time there (server.balancer: over 300 s with it, 110 s without). Data races
# are still reported; the unit tests keep the detector.
set(marion_server_test_sanitizer_env "")
if(MARION_SANITIZE STREQUAL "thread")
    set(marion_server_test_sanitizer_env
        ";TSAN_OPTIONS=suppressions=${PROJECT_SOURCE_DIR}/tests/sanitizers/tsan.supp:detect_deadlocks=0")
endif()
# Each sanitizer tier runs the modules where what it finds lives (labels
# `races` and `memory`, taken by the tsan and asan test presets).
# ThreadSanitizer: where threads meet, as sessions, render workers, encoders,
# the cost sampler, reloads, watchers and shutdown do; not the
# single-connection checks of HTTP, limits and framing. AddressSanitizer:
# where outside bytes are parsed and buffers change hands; not the cost
# sampler (its table's files are CostTableStoreTest's, in the asan unit
# tests) or the reload watchers (scene_reload unloads the code). Every module
# runs twice: the release tier runs those that one sanitizer tier leaves out
# (a module both run is labelled `sanitized`, which the release test preset
# leaves out); the release server itself is what the browser and deploy
# tests drive through every feature. The test run is CPU-bound from end to
# end (README.md, "Building by hand"), so a third run of a module is time
# every other test waits for.
set(marion_server_modules_races protocol shutdown balancer shader_reload scene_reload watch_data
    views authoring render_jobs frame_cache reprojection h264 tours faults load)
set(marion_server_modules_memory protocol http limits shutdown scene_reload views authoring
    render_jobs frame_cache reprojection h264 tours conformance faults load)
foreach(module protocol http limits shutdown balancer shader_reload scene_reload watch_data views
        authoring render_jobs frame_cache reprojection h264 tours conformance faults load)
    set(labels server)
    if(module IN_LIST marion_server_modules_races)
        list(APPEND labels races)
    endif()
    if(module IN_LIST marion_server_modules_memory)
        list(APPEND labels memory)
    endif()
    if(module IN_LIST marion_server_modules_races AND module IN_LIST marion_server_modules_memory)
        list(APPEND labels sanitized)
    endif()
    add_test(NAME server.${module}
        COMMAND ${MARION_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_${module}.py
                --server $<TARGET_FILE:marion-server>)
    # One server test at a time: each renders on the CPU, and the timing
    # checks (idle timeout, replacement) assume the cores are theirs. That
    # chain (with the browser tests) is the longest path of a test run, so a
    # high COST starts it first even on a fresh build tree, which has no
    # Testing/Temporary/CTestCostData.txt yet; ctest -j fills the other slots
    # with everything else meanwhile.
    set_tests_properties(server.${module} PROPERTIES
        LABELS "${labels}"
        COST 1000
        TIMEOUT ${marion_server_test_timeout}
        RESOURCE_LOCK marion_server_tests
        ENVIRONMENT "MARION_LOG_LEVEL=warn;PYTHONDONTWRITEBYTECODE=1;MARION_SCENE_DIR=${MARION_SCENE_DIR};MARION_TEST_PLUGIN_DIR=${MARION_TEST_PLUGIN_DIR};MARION_RENDER_EXE=$<TARGET_FILE:marion-render>${marion_server_test_sanitizer_env}")
endforeach()

# nginx in front of several instances, with the shipped deploy/nginx/marion.conf
# (test_nginx.py: balancing, failover, guided tours across three instances,
# TLS). It checks the proxy's configuration, not the server's C++, so it is
# label deploy, which only the release tier runs (CMakePresets.json: tsan
# takes the unit and server labels, asan leaves deploy out); it renders on
# the CPU like the server tests, so it takes their lock.
add_test(NAME deploy.nginx
    COMMAND ${MARION_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_nginx.py
            --server $<TARGET_FILE:marion-server>)
set_tests_properties(deploy.nginx PROPERTIES
    LABELS deploy
    COST 1000
    TIMEOUT ${marion_server_test_timeout}
    RESOURCE_LOCK marion_server_tests
    ENVIRONMENT "MARION_LOG_LEVEL=warn;PYTHONDONTWRITEBYTECODE=1;MARION_SCENE_DIR=${MARION_SCENE_DIR};MARION_TEST_PLUGIN_DIR=${MARION_TEST_PLUGIN_DIR}")
