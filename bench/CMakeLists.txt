# Google Benchmark programs: performance is measured here, never asserted in tests.
add_executable(marion-frame-bench FrameBench.cpp)
target_link_libraries(marion-frame-bench PRIVATE marion::pipeline benchmark::benchmark)
target_compile_definitions(marion-frame-bench PRIVATE MARION_BENCH_SHADER_DIR="${MARION_SOURCE_SHADER_DIR}")
marion_target_settings(marion-frame-bench)
