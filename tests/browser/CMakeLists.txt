# Browser tests: Debian's Chromium, headless, driven by npm's playwright-core
# (tests/browser/package-lock.json), against a real marion-server serving
# web-client/. deploy/install-deps.sh installs chromium and node; the setup
# test installs playwright-core from the lock file (npm ci) into
# tests/browser/node_modules.
find_program(MARION_NODE NAMES node nodejs)
find_program(MARION_NPM NAMES npm)
find_program(MARION_CHROMIUM NAMES chromium PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT MARION_NODE OR NOT MARION_NPM OR NOT MARION_CHROMIUM)
    message(WARNING "node, npm or /usr/bin/chromium missing (deploy/install-deps.sh installs "
                    "them): the browser tests are not registered")
    return()
endif()

add_test(NAME browser.setup
    COMMAND ${MARION_NPM} ci --no-audit --no-fund --loglevel=error
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(browser.setup PROPERTIES
    LABELS browser
    FIXTURES_SETUP marion_browser_deps
    # One npm ci at a time: the release and asan runs share the folder.
    RESOURCE_LOCK marion_browser_node_modules
    TIMEOUT 600)

# The camera's arithmetic in node alone (web-client/arcball.js has no DOM).
add_test(NAME browser.camera
    COMMAND ${MARION_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/arcball.test.mjs)
set_tests_properties(browser.camera PROPERTIES LABELS browser)
# The connection's answers (reprojected frames, stale exact ones) against a
# fake WebSocket.
add_test(NAME browser.connection
    COMMAND ${MARION_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/connection.test.mjs)
set_tests_properties(browser.connection PROPERTIES LABELS browser)
# The frame budget and input-to-picture latency likewise (budget.js, latency.js).
add_test(NAME browser.budget
    COMMAND ${MARION_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/budget.test.mjs)
set_tests_properties(browser.budget PROPERTIES LABELS browser)
# The studio's story draft and authoring client likewise (storydraft.js, authoring.js).
add_test(NAME browser.studio_model
    COMMAND ${MARION_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/studio.test.mjs)
set_tests_properties(browser.studio_model PROPERTIES LABELS browser)

if(MARION_SANITIZE STREQUAL "")
    set(time_scale 1)
else()
    set(time_scale 4)
endif()
# A page test: Chromium against a marion-server of its own (the file's
# server), one file at a time, in the chain of the server tests (their lock)
# and started first alike. Extra arguments are more NAME=VALUE variables.
function(marion_browser_test name file)
    set(environment
        "MARION_SERVER=$<TARGET_FILE:marion-server>" "MARION_CHROMIUM=${MARION_CHROMIUM}"
        "MARION_BROWSER_ARTIFACTS=${CMAKE_CURRENT_BINARY_DIR}/artifacts"
        "MARION_TEST_TIME_SCALE=${time_scale}" "MARION_LOG_LEVEL=warn"
        "MARION_SCENE_DIR=${MARION_SCENE_DIR}" ${ARGN})
    add_test(NAME ${name}
        COMMAND ${MARION_NODE} --test --test-concurrency=1 ${CMAKE_CURRENT_SOURCE_DIR}/${file})
    set_tests_properties(${name} PROPERTIES
        LABELS browser
        COST 1000
        FIXTURES_REQUIRED marion_browser_deps
        RESOURCE_LOCK "marion_server_tests;marion_browser_node_modules"
        TIMEOUT 900
        ENVIRONMENT "${environment}")
endfunction()

marion_browser_test(browser.web_client web_client.test.mjs
    "MARION_TEST_PLUGIN_DIR=${MARION_TEST_PLUGIN_DIR}")
# Views, stories and guided tours: a server with a presets folder.
marion_browser_test(browser.tours tours.test.mjs)
# The studio: authoring presets and stories, a server with an author token.
marion_browser_test(browser.studio studio_ui.test.mjs)
# H.264 through WebCodecs against JPEG, keyframes, the fallback.
marion_browser_test(browser.video video.test.mjs)
