# Google Benchmark programs: performance is measured here, never asserted in tests.

# The first frame: tessellation, JPEG and read-back costs (needs an EGL context).
add_executable(marion-frame-bench FrameBench.cpp)
target_link_libraries(marion-frame-bench PRIVATE marion::pipeline benchmark::benchmark)
target_compile_definitions(marion-frame-bench PRIVATE MARION_BENCH_SHADER_DIR="${MARION_SOURCE_SHADER_DIR}")
marion_target_settings(marion-frame-bench)

# CPU processing of cell data (Gaussian, iso-surfaces, skeletons, ...): every
# bench/processing/*.cpp joins one program.
file(GLOB marion_processing_bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/processing/*.cpp)
if(marion_processing_bench_sources)
    add_executable(marion-processing-bench ${marion_processing_bench_sources})
    target_link_libraries(marion-processing-bench PRIVATE marion::pipeline benchmark::benchmark_main)
    target_compile_definitions(marion-processing-bench PRIVATE
        MARION_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
    marion_target_settings(marion-processing-bench)
endif()

# The illustrative cell frame at 1280x720: per layer, composite, effects, and
# the metaball fibre layer from 16k to 1M vertices.
add_executable(marion-cell-bench cell/CellBench.cpp)
target_link_libraries(marion-cell-bench PRIVATE marion::pipeline marion_cell_render benchmark::benchmark)
target_compile_definitions(marion-cell-bench PRIVATE
    MARION_BENCH_SHADER_DIR="${MARION_SOURCE_SHADER_DIR}"
    MARION_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
marion_target_settings(marion-cell-bench)

# The quality study: error (PSNR, SSIM) against frame time per quality knob.
add_executable(marion-quality-study quality/QualityStudy.cpp)
target_link_libraries(marion-quality-study PRIVATE marion::pipeline marion_cell_render)
target_compile_definitions(marion-quality-study PRIVATE
    MARION_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
marion_target_settings(marion-quality-study)

# The balancer's policies on a simulated cluster (paper §5.4.2), driven by a
# measured cost table through the server's own Dispatcher: no GL, no network.
add_executable(marion-balancer-sim balancer/BalancerSimulation.cpp)
target_link_libraries(marion-balancer-sim PRIVATE marion::balancer nlohmann_json::nlohmann_json)
marion_target_settings(marion-balancer-sim)

# What the field-of-view steps cost and buy: tubeness against MitoGraph and
# cell06's plate, the cell bound's margin, the seeded watershed's Dice.
add_executable(marion-field-study processing-study/FieldOfViewStudy.cpp)
target_link_libraries(marion-field-study PRIVATE marion::pipeline spdlog::spdlog)
target_compile_definitions(marion-field-study PRIVATE
    MARION_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
marion_target_settings(marion-field-study)

# Marion's OBJ reader and simplification against tinyobjloader and
# meshoptimizer, and meshoptimizer's vertex-cache order, on cell06's meshes.
add_executable(marion-mesh-study mesh-study/MeshLibraryStudy.cpp)
target_link_libraries(marion-mesh-study PRIVATE
    marion::pipeline spdlog::spdlog tinyobjloader::tinyobjloader meshoptimizer::meshoptimizer)
target_compile_definitions(marion-mesh-study PRIVATE
    MARION_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
marion_target_settings(marion-mesh-study)

# Image-space reprojection (the smart cache): PSNR and SSIM of warped frames
# against exact renders per orbit and dolly offset, warp against render time.
add_executable(marion-reprojection-study reprojection/ReprojectionStudy.cpp)
target_link_libraries(marion-reprojection-study PRIVATE marion::pipeline marion_cell_render)
target_compile_definitions(marion-reprojection-study PRIVATE
    MARION_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
marion_target_settings(marion-reprojection-study)

# H.264 against JPEG on the frames of a drag: bytes, encode time and PSNR per
# quality, rate factor and libx264 preset (bench/README.md, "H.264 beside JPEG").
add_executable(marion-codec-study codec/CodecStudy.cpp)
target_link_libraries(marion-codec-study PRIVATE marion::pipeline marion_cell_render)
target_compile_definitions(marion-codec-study PRIVATE
    MARION_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
marion_target_settings(marion-codec-study)
