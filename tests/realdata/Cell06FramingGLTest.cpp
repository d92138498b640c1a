// The cell06 framing on the real cell (../shared/data; skipped without it):
// the default view centres the manifest's "cell", where the bright plate's
// stray lines pulled the view off it.
#include "GlTest.h"
#include "TestSupport.h"

#include <marion/gl/ResourceManager.h>
#include <marion/processing/CellProcessing.h>
#include <marion/scenes/CellScene.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <iostream>
#include <memory>
#include <string>

namespace marion {
namespace {

// Where `p` lands in the frame of `camera`, as a fraction of the half
// width and height from the centre (0: the centre, 1: the edge).
glm::vec2 frameOffset(const Camera& camera, float aspect, glm::vec3 p) {
    const glm::vec4 clip =
        camera.projection(aspect, 0.1f, 1000.0f) * camera.view() * glm::vec4(p, 1.0f);
    return glm::vec2(clip) / clip.w;
}

class Cell06FramingGLTest : public test::GLTest {
protected:
    ResourceManager resources{projectShaders()};
};

TEST_F(Cell06FramingGLTest, TheCellIsFramedAtTheCentreOfTheView) {
    MARION_REQUIRE_SHARED_DATA(folder, "allen-hipsc-cell06");
    const std::string stack = (folder / "cell06.ome.tif").string();
    // The mitochondria without the tubeness filter: the plate's straight
    // lines reach the corners of the stack, as they did.
    const auto processed = processCell(parseManifest(
        R"({"name": "cell06", "voxel_size_um": [0.0541, 0.0541, 0.29], "layers": [
            {"name": "membrane", "kind": "surface", "source": {"volume": ")" +
            stack + R"(", "channel": 0}},
            {"name": "mitochondria", "kind": "fibres", "source": {"volume": ")" +
            stack + R"(", "channel": 2}, "process": {"tubeness_um": 0}}]})",
        folder, "cell06.json"));
    const glm::vec3 centre = solidCentroid(*processed->find("membrane")->mesh);
    const float aspect = 16.0f / 9.0f;
    const auto offset = [&](const std::string& cellLayer) {
        auto cell = std::make_shared<CellData>(*processed);
        cell->cell = cellLayer;
        CellScene scene(resources, cell);
        return glm::length(frameOffset(scene.framingCamera(40.0f, aspect), aspect, centre));
    };
    const float unnamed = offset("");
    const float named = offset("membrane");
    std::cout << "[cell06] the cell's centre from the frame's: " << 100.0f * unnamed
              << " % of the half frame without \"cell\", " << 100.0f * named << " % with it\n";
    EXPECT_GT(unnamed, 0.05f) << "the premise: the plate's lines pull the view off the cell";
    EXPECT_LT(named, 0.05f);
}

} // namespace
} // namespace marion
