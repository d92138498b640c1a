# Run by ctest (a TEST_INCLUDE_FILES script of tests/, written by
# marion_test()): registers a test program's GoogleTest suites, one ctest
# test per suite, named as the suite, labelled LABELS (GL_LABELS for suites
# named *GLTest or *GL*Test). A test whose full name matches SLOW or
# REAL_DATA runs alone, named Suite.Test, with the label full-scale or
# realdata added (and a skip reported as one); its suite runs without it.
#
# One process a suite, not a test: every process pays for loading the
# pipeline, Mesa and LLVM, and under a sanitizer for its start-up and exit
# checks (marion-render-tests: 1.1 s of CPU as one process, 7.1 s as 63).
#
# In: marion_exe, marion_dir (working folder), marion_labels,
# marion_gl_labels, marion_slow, marion_real_data (regexes, may be empty).

execute_process(COMMAND "${marion_exe}" --gtest_list_tests
    OUTPUT_VARIABLE marion_listing ERROR_VARIABLE marion_errors RESULT_VARIABLE marion_result)
get_filename_component(marion_program "${marion_exe}" NAME)
if(NOT marion_result EQUAL 0)
    # Listed as a test that fails, saying why, rather than no tests at all.
    add_test("${marion_program}.list" "${marion_exe}" --gtest_list_tests)
    return()
endif()

# Suite lines end with "." (a typed suite's "  # TypeParam = ..." follows),
# test lines start with two spaces (a "  # GetParam() = ..." may follow).
string(REGEX REPLACE "  #[^\n]*" "" marion_listing "${marion_listing}")
string(REPLACE ";" "" marion_listing "${marion_listing}")
string(REPLACE "\n" ";" marion_lines "${marion_listing}")
set(marion_suite "")
set(marion_suites "")
foreach(marion_line IN LISTS marion_lines)
    if(marion_line MATCHES "^([^ ]+)\\.$")
        set(marion_suite "${CMAKE_MATCH_1}")
        list(APPEND marion_suites "${marion_suite}")
        set("marion_tests_${marion_suite}" "")
    elseif(marion_suite AND marion_line MATCHES "^  ([^ ]+)$")
        list(APPEND "marion_tests_${marion_suite}" "${CMAKE_MATCH_1}")
    endif()
endforeach()

foreach(marion_suite IN LISTS marion_suites)
    if("${marion_suite}." MATCHES [=[GL[A-Za-z]*Test\.]=])
        set(marion_suite_labels "${marion_gl_labels}")
    else()
        set(marion_suite_labels "${marion_labels}")
    endif()
    set(marion_alone "")
    set(marion_together 0)
    foreach(marion_test IN LISTS "marion_tests_${marion_suite}")
        set(marion_full "${marion_suite}.${marion_test}")
        set(marion_test_labels "${marion_suite_labels}")
        set(marion_full_scale OFF)
        if(NOT marion_slow STREQUAL "" AND marion_full MATCHES "${marion_slow}")
            list(APPEND marion_test_labels full-scale)
            set(marion_full_scale ON)
        endif()
        if(NOT marion_real_data STREQUAL "" AND marion_full MATCHES "${marion_real_data}")
            list(APPEND marion_test_labels realdata)
        endif()
        if(marion_test_labels STREQUAL marion_suite_labels)
            math(EXPR marion_together "${marion_together} + 1")
            continue()
        endif()
        list(APPEND marion_alone "${marion_full}")
        add_test("${marion_full}" "${marion_exe}" "--gtest_filter=${marion_full}")
        set_tests_properties("${marion_full}" PROPERTIES
            LABELS "${marion_test_labels}" WORKING_DIRECTORY "${marion_dir}"
            ENVIRONMENT "MARION_LOG_LEVEL=warn" SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
        if(marion_full_scale)
            # Started first on a fresh tree (no cost data yet): minutes
            # under a sanitizer.
            set_tests_properties("${marion_full}" PROPERTIES COST 500)
        endif()
    endforeach()
    if(marion_together EQUAL 0)
        continue()
    endif()
    set(marion_filter "${marion_suite}.*")
    if(marion_alone)
        string(REPLACE ";" ":" marion_minus "${marion_alone}")
        string(APPEND marion_filter "-${marion_minus}")
    endif()
    add_test("${marion_suite}" "${marion_exe}" "--gtest_filter=${marion_filter}")
    set_tests_properties("${marion_suite}" PROPERTIES
        LABELS "${marion_suite_labels}" WORKING_DIRECTORY "${marion_dir}"
        ENVIRONMENT "MARION_LOG_LEVEL=warn")
endforeach()
