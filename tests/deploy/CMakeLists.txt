# Offline checks of deploy/ (no Docker engine or cluster needed), label unit:
# deploy/Dockerfile through npm's dockerfilelint, deploy/k8s/*.yaml against the
# Kubernetes API schemas of npm's kubernetes-models, both with the properties
# docs/operations.md relies on (tests/deploy/*.test.mjs), the YAML through
# yamllint, the shell scripts through shellcheck and deploy/prometheus through
# promtool. deploy.prometheus runs Debian's prometheus against marion-server
# on loopback (label deploy). deploy/install-deps.sh installs node, npm,
# yamllint, shellcheck and prometheus; a test whose tool is missing is not
# registered, with a message saying so. With -DMARION_IMAGE_CHECK=ON,
# deploy.image (label image, below) also builds and runs the image.

find_program(MARION_YAMLLINT NAMES yamllint)
if(MARION_YAMLLINT)
    add_test(NAME deploy.yamllint
        COMMAND ${MARION_YAMLLINT} --strict -c ${PROJECT_SOURCE_DIR}/deploy/.yamllint
                ${PROJECT_SOURCE_DIR}/deploy/k8s ${PROJECT_SOURCE_DIR}/deploy/prometheus
                ${PROJECT_SOURCE_DIR}/deploy/docker-compose.yml)
    set_tests_properties(deploy.yamllint PROPERTIES LABELS unit)
else()
    message(WARNING "yamllint missing (deploy/install-deps.sh installs it): deploy.yamllint is not registered")
endif()

find_program(MARION_SHELLCHECK NAMES shellcheck)
if(MARION_SHELLCHECK)
    # Every shell script of deploy/ (and its sub-folders), of this folder
    # (image_check.sh) and the CI entry point.
    file(GLOB deploy_scripts CONFIGURE_DEPENDS
        ${PROJECT_SOURCE_DIR}/deploy/*.sh ${PROJECT_SOURCE_DIR}/deploy/*/*.sh
        ${CMAKE_CURRENT_SOURCE_DIR}/*.sh)
    add_test(NAME deploy.shellcheck
        COMMAND ${MARION_SHELLCHECK} ${deploy_scripts} ${PROJECT_SOURCE_DIR}/.ci/run)
    set_tests_properties(deploy.shellcheck PROPERTIES LABELS unit)
else()
    message(WARNING "shellcheck missing (deploy/install-deps.sh installs it): deploy.shellcheck is not registered")
endif()

find_program(MARION_PROMTOOL NAMES promtool)
find_program(MARION_PROMETHEUS NAMES prometheus)
find_program(MARION_DEPLOY_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(MARION_PROMTOOL AND MARION_PROMETHEUS AND MARION_DEPLOY_PYTHON)
    # promtool check config / check rules / test rules over deploy/prometheus.
    add_test(NAME deploy.promtool
        COMMAND ${MARION_DEPLOY_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_prometheus.py
                --promtool ${MARION_PROMTOOL})
    set_tests_properties(deploy.promtool PROPERTIES
        LABELS unit
        TIMEOUT 60
        ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1")
    # Prometheus scraping two servers and recording the shipped rules, and the
    # adapter rule run against the result (test_prometheus.py). Label
    # deploy: the release tier only (the asan preset leaves the label out,
    # tsan every deploy. test); it checks configuration files, not the C++.
    # One at a time with the server tests, whose timings assume the cores.
    add_test(NAME deploy.prometheus
        COMMAND ${MARION_DEPLOY_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_prometheus.py
                --server $<TARGET_FILE:marion-server> --prometheus ${MARION_PROMETHEUS})
    set_tests_properties(deploy.prometheus PROPERTIES
        LABELS deploy
        TIMEOUT 120
        RESOURCE_LOCK marion_server_tests
        ENVIRONMENT "MARION_LOG_LEVEL=warn;PYTHONDONTWRITEBYTECODE=1;MARION_SCENE_DIR=${MARION_SCENE_DIR}")
else()
    message(WARNING "promtool, prometheus or /usr/bin/python3 missing (deploy/install-deps.sh "
                    "installs them): deploy.promtool and deploy.prometheus are not registered")
endif()

# The image built from this build tree's install (image_check.sh --prebuilt:
# the Dockerfile's runtime stage, no compiling), run with podman, rendered
# from and stopped: 20 s to a minute with the base images present, about one
# more to make them. Needs root and podman (and the Debian mirror), so it is
# registered only on request, with a label of its own:
#   cmake --preset release -DMARION_IMAGE_CHECK=ON && ctest --preset release -L image
option(MARION_IMAGE_CHECK "register deploy.image (the container image run with podman; label image)" OFF)
if(MARION_IMAGE_CHECK)
    add_test(NAME deploy.image
        COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/image_check.sh --prebuilt ${PROJECT_BINARY_DIR})
    # It renders on the CPU like the server tests, so not beside them.
    set_tests_properties(deploy.image PROPERTIES
        LABELS image
        TIMEOUT 900
        RESOURCE_LOCK marion_server_tests)
endif()

find_program(MARION_NODE NAMES node nodejs)
find_program(MARION_NPM NAMES npm)
if(NOT MARION_NODE OR NOT MARION_NPM)
    message(WARNING "node or npm missing (deploy/install-deps.sh installs them): "
                    "deploy.setup and deploy.manifests are not registered")
    return()
endif()

# dockerfilelint, kubernetes-models and yaml from tests/deploy/package-lock.json
# into tests/deploy/node_modules.
add_test(NAME deploy.setup
    COMMAND ${MARION_NPM} ci --no-audit --no-fund --loglevel=error
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(deploy.setup PROPERTIES
    LABELS unit
    FIXTURES_SETUP marion_deploy_deps
    # One npm ci at a time: the release and asan runs share the folder.
    RESOURCE_LOCK marion_deploy_node_modules
    TIMEOUT 600)

# The built programs and plugins, whose linked libraries the image's runtime
# stage must provide (dockerfile.test.mjs).
set(deploy_binaries
    $<TARGET_FILE:marion-server> $<TARGET_FILE:marion-render> $<TARGET_FILE:marion-data>
    $<TARGET_FILE:marion_core> $<TARGET_FILE:marion_pipeline> $<TARGET_FILE:marion-cell-render> $<TARGET_FILE:marion-cell-data>)
string(JOIN ":" deploy_binaries ${deploy_binaries})
add_test(NAME deploy.manifests
    COMMAND ${MARION_NODE} --test
            ${CMAKE_CURRENT_SOURCE_DIR}/dockerfile.test.mjs
            ${CMAKE_CURRENT_SOURCE_DIR}/k8s.test.mjs
            ${CMAKE_CURRENT_SOURCE_DIR}/compose.test.mjs
            ${CMAKE_CURRENT_SOURCE_DIR}/prometheus.test.mjs
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(deploy.manifests PROPERTIES
    LABELS unit
    FIXTURES_REQUIRED marion_deploy_deps
    RESOURCE_LOCK marion_deploy_node_modules
    TIMEOUT 120
    ENVIRONMENT "MARION_DEPLOY_BINARIES=${deploy_binaries}")
