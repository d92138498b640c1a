// Our centre-lines against MitoGraph's for its own example stack
// (../shared/data/mitograph-samples/020714_1_61.tif, voxel 0.056 x 0.056 x
// 0.2 µm): the comparison bench/README.md reports. MitoGraph uses a Hessian
// tubeness filter before thresholding; Marion blurs, thresholds (Otsu) and
// thins, so the two skeletons differ in detail but must agree on how much
// mitochondrion there is.
#include "TestSupport.h"

#include <marion/data/FibreFile.h>
#include <marion/processing/CellProcessing.h>

#include <gtest/gtest.h>

#include <iostream>

namespace marion {
namespace {

TEST(MitoGraphComparisonTest, TotalLengthAgreesWithMitoGraph) {
    MARION_REQUIRE_SHARED_DATA(stack, "mitograph-samples/020714_1_61.tif");
    MARION_REQUIRE_SHARED_DATA(reference, "mitograph-samples/020714_1_61_skeleton.vtk");
    const Manifest manifest = parseManifest(
        R"({"name": "mitograph-020714_1_61", "voxel_size_um": [0.056, 0.056, 0.2],
            "layers": [{"name": "mitochondria", "kind": "fibres", "source": {"volume": ")" +
            stack.string() + R"("}, "process": {"upsample_um": 0, "fibre_smoothing_um": 0}}]})",
        stack.parent_path(), "mitograph.json");
    const auto cell = processCell(manifest);
    const FibreSet& ours = *cell->layers[0].fibres;
    const FibreSet theirs = readFibres(reference);
    std::cout << "[mitograph] MitoGraph: " << theirs.fibreCount() << " polylines, "
              << theirs.vertexCount() << " points, " << theirs.totalLength() << " µm\n"
              << "[mitograph] Marion:    " << ours.fibreCount() << " polylines, "
              << ours.vertexCount() << " points, " << ours.totalLength() << " µm\n";
    EXPECT_GT(ours.totalLength(), 0.6 * theirs.totalLength());
    EXPECT_LT(ours.totalLength(), 1.6 * theirs.totalLength());
}

} // namespace
} // namespace marion
