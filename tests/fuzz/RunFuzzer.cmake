# Runs one libFuzzer target for a fuzz test (CMakeLists.txt here):
#   MODE=fuzz    fuzz for SECONDS over WORK/corpus (new inputs, emptied first)
#                and CORPUS (the committed seeds, only read)
#   MODE=corpus  run every file of CORPUS once (the regression test)
# Crash, leak and timeout reproducers go to WORK/artifacts/, never into the
# source tree; the test fails with libFuzzer's output when the target does.
foreach(var FUZZER CORPUS WORK MODE RSS_MB)
    if(NOT DEFINED ${var})
        message(FATAL_ERROR "RunFuzzer.cmake needs -D${var}=...")
    endif()
endforeach()

set(options -rss_limit_mb=${RSS_MB} -timeout=10 -artifact_prefix=${WORK}/artifacts/)
if(DICT)
    list(APPEND options -dict=${DICT})
endif()
file(MAKE_DIRECTORY ${WORK}/artifacts)

if(MODE STREQUAL "fuzz")
    file(REMOVE_RECURSE ${WORK}/corpus)
    file(MAKE_DIRECTORY ${WORK}/corpus)
    set(command ${FUZZER} ${options} -max_total_time=${SECONDS} -print_final_stats=1 -print_funcs=0
        ${WORK}/corpus ${CORPUS})
elseif(MODE STREQUAL "corpus")
    # Files as arguments: each is run once and nothing is written anywhere.
    file(GLOB inputs LIST_DIRECTORIES false ${CORPUS}/*)
    if(NOT inputs)
        message(FATAL_ERROR "no corpus files in ${CORPUS}")
    endif()
    list(SORT inputs)
    set(command ${FUZZER} ${options} ${inputs})
else()
    message(FATAL_ERROR "MODE must be fuzz or corpus, not '${MODE}'")
endif()

execute_process(COMMAND ${command} RESULT_VARIABLE result WORKING_DIRECTORY ${WORK})
if(NOT result EQUAL 0)
    message(FATAL_ERROR "${FUZZER} failed (${result}); reproducers are in ${WORK}/artifacts/")
endif()
