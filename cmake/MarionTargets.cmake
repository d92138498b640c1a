# Per-target build settings. Warnings and sanitizers are attached to Marion's
# own targets only, never to CMAKE_CXX_FLAGS, so system headers and other
# projects embedding us are left alone.

function(marion_target_settings target)
    if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
        target_compile_options(${target} PRIVATE
            -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wsign-conversion
            -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Woverloaded-virtual
            -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough
            # Aggregates with default member initialisers are meant to be
            # initialised partially ({size, camera}); -Wextra objects.
            -Wno-missing-field-initializers)
        if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
            target_compile_options(${target} PRIVATE
                -Wduplicated-cond -Wduplicated-branches -Wlogical-op)
        endif()
        if(MARION_STRICT)
            target_compile_options(${target} PRIVATE -Werror)
        endif()
    endif()

    if(MARION_SANITIZE STREQUAL "address")
        target_compile_options(${target} PRIVATE
            -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
        target_link_options(${target} PRIVATE -fsanitize=address,undefined)
    elseif(MARION_SANITIZE STREQUAL "thread")
        target_compile_options(${target} PRIVATE -fsanitize=thread -fno-omit-frame-pointer)
        target_link_options(${target} PRIVATE -fsanitize=thread)
    elseif(NOT MARION_SANITIZE STREQUAL "")
        message(FATAL_ERROR "MARION_SANITIZE must be '', 'address' or 'thread', not '${MARION_SANITIZE}'")
    endif()
endfunction()

# marion_unity_build(TARGET): batches TARGET's sources into unity files when
# MARION_UNITY_BUILD is on. A file whose file-local names clash with another's
# in the same batch opts out with SKIP_UNITY_BUILD_INCLUSION.
function(marion_unity_build target)
    if(MARION_UNITY_BUILD)
        set_target_properties(${target} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 8)
    endif()
endfunction()
