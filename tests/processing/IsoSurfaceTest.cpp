#include "SurfaceTestSupport.h"

#include <marion/core/Error.h>
#include <marion/processing/IsoSurface.h>
#include <marion/processing/MeshMeasures.h>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <string>

namespace marion {
namespace {

using test::finiteWithUnitNormals;
using test::topologyOf;

// Checks every property a closed, consistently wound surface has, for a
// surface made of `components` spheres (χ = 2 each) unless told otherwise.
void expectClosedSurface(const Mesh& mesh, std::size_t components, long long euler) {
    ASSERT_GT(mesh.triangleCount(), 0u);
    EXPECT_NO_THROW(mesh.validate());
    const MeshMeasures measures = measureMesh(mesh);
    EXPECT_TRUE(measures.watertight);
    EXPECT_EQ(measures.boundaryEdges, 0u);
    EXPECT_EQ(measures.nonManifoldEdges, 0u);
    const test::Topology topology = topologyOf(mesh);
    EXPECT_TRUE(topology.closedAndConsistent);
    EXPECT_EQ(topology.components, components);
    EXPECT_EQ(topology.euler, euler);
    EXPECT_EQ(topology.vertices, mesh.vertexCount()) << "every vertex is used";
    EXPECT_TRUE(finiteWithUnitNormals(mesh));
}

Volume maskOf(glm::ivec3 dims, VoxelType type, glm::vec3 voxelSize) {
    return {dims, type, voxelSize};
}

void setVoxel(Volume& volume, int x, int y, int z, double value) {
    volume.visit([&](auto& voxels) {
        using T = typename std::decay_t<decltype(voxels)>::value_type;
        voxels[volume.index(x, y, z)] = static_cast<T>(value);
    });
}

TEST(IsoSurfaceTest, ConstantVolumeGivesAnEmptyMeshWhateverTheIsoValue) {
    for (const VoxelType type : {VoxelType::UInt8, VoxelType::UInt16, VoxelType::Float32}) {
        Volume volume({6, 5, 4}, type);
        volume.visit([](auto& voxels) {
            for (auto& v : voxels) {
                v = 7;
            }
        });
        for (const float iso : {5.0f, 7.0f, 9.0f}) {
            const Mesh mesh = extractIsoSurface(volume, iso);
            EXPECT_EQ(mesh.vertexCount(), 0u) << voxelTypeName(type) << " iso " << iso;
            EXPECT_EQ(mesh.triangleCount(), 0u) << voxelTypeName(type) << " iso " << iso;
        }
    }
}

TEST(IsoSurfaceTest, EmptyMaskAndMaskBelowTheIsoValueGiveEmptyMeshes) {
    const Volume empty({8, 8, 8}, VoxelType::UInt8);
    EXPECT_EQ(extractIsoSurface(empty, 0.5f).triangleCount(), 0u);
    Volume low({8, 8, 8}, VoxelType::UInt8);
    setVoxel(low, 3, 3, 3, 1);
    EXPECT_EQ(extractIsoSurface(low, 1.5f).triangleCount(), 0u);
    EXPECT_EQ(extractIsoSurface(low, 1.5f).vertexCount(), 0u);
}

TEST(IsoSurfaceTest, OneVoxelMaskIsASmallClosedSurfaceAroundIt) {
    const glm::vec3 voxel(0.0541f, 0.0541f, 0.29f);
    Volume volume = maskOf({5, 5, 5}, VoxelType::UInt8, voxel);
    volume.setOriginUm({10.0f, -3.0f, 2.0f});
    setVoxel(volume, 2, 1, 3, 1);
    const Mesh mesh = extractIsoSurface(volume, 0.5f);
    expectClosedSurface(mesh, 1, 2);
    // The 14 Kuhn edges from the voxel each carry a vertex at their middle;
    // the cut keeps 1/8 of each of its 24 tetrahedra of 1/6 voxel: 1/2 voxel.
    EXPECT_EQ(mesh.vertexCount(), 14u);
    EXPECT_EQ(mesh.triangleCount(), 24u);
    const MeshMeasures measures = measureMesh(mesh);
    const double voxelVolume =
        static_cast<double>(voxel.x) * static_cast<double>(voxel.y) * static_cast<double>(voxel.z);
    EXPECT_NEAR(measures.volumeUm3, 0.5 * voxelVolume, 1e-6 * voxelVolume);
    EXPECT_EQ(measures.degenerateTriangles, 0u);
    const glm::vec3 centre = volume.originUm() + glm::vec3(2, 1, 3) * voxel;
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        const glm::vec3 offset = (mesh.positions[v] - centre) / voxel;
        EXPECT_LE(std::abs(offset.x), 0.5f + 1e-4f);
        EXPECT_LE(std::abs(offset.y), 0.5f + 1e-4f);
        EXPECT_LE(std::abs(offset.z), 0.5f + 1e-4f);
        EXPECT_GT(glm::dot(mesh.normals[v], mesh.positions[v] - centre), 0.0f) << "outwards";
    }
}

TEST(IsoSurfaceTest, IsoValueEqualToVoxelValuesPutsVerticesOnVoxelCentres) {
    // A blob of 1s with some voxels at 0.5, cut exactly at 1: vertices land
    // on the centres of the voxels that equal the iso-value, many coincide.
    // The shell of 0.5s is thicker than the longest lattice step, so no 1
    // touches a 0.
    const glm::vec3 voxel(0.25f, 0.25f, 0.5f);
    const Volume volume =
        test::sampledVolume({20, 20, 14}, voxel, glm::vec3(0.0f), [](glm::vec3 p) {
            const auto r = static_cast<double>(
                glm::length((p - glm::vec3(2.4f, 2.3f, 3.2f)) / glm::vec3(1, 1, 2)));
            return r < 1.0 ? 1.0 : (r < 1.6 ? 0.5 : 0.0);
        });
    for (const float iso : {1.0f, 0.5f}) {
        const Mesh mesh = extractIsoSurface(volume, iso);
        expectClosedSurface(mesh, 1, 2);
        const MeshMeasures measures = measureMesh(mesh);
        EXPECT_GT(measures.degenerateTriangles, 0u) << "coincident vertices at iso " << iso;
        EXPECT_GT(measures.volumeUm3, 0.0);
        for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
            const glm::vec3 lattice = mesh.positions[v] / voxel;
            const glm::ivec3 nearest(glm::round(lattice));
            ASSERT_LT(glm::length(lattice - glm::vec3(nearest)), 1e-4f) << "vertex " << v;
            ASSERT_TRUE(volume.contains(nearest.x, nearest.y, nearest.z));
            EXPECT_EQ(volume.valueAt(nearest.x, nearest.y, nearest.z), iso);
        }
    }
}

TEST(IsoSurfaceTest, OneVoxelAtTheIsoValueCollapsesToAPointButStaysClosedAndFinite) {
    Volume volume({3, 3, 3}, VoxelType::Float32);
    setVoxel(volume, 1, 1, 1, 2.0);
    const Mesh mesh = extractIsoSurface(volume, 2.0f);
    expectClosedSurface(mesh, 1, 2);
    const MeshMeasures measures = measureMesh(mesh);
    EXPECT_EQ(measures.degenerateTriangles, mesh.triangleCount());
    EXPECT_EQ(measures.volumeUm3, 0.0);
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        EXPECT_EQ(mesh.positions[v], glm::vec3(1.0f));
    }
}

TEST(IsoSurfaceTest, MaskTouchingTheBorderIsClosedAtTheVolumesOwnFaces) {
    // Voxels x < 3 of a 6 x 5 x 4 mask: the mask fills the volume on five
    // sides, where the surface lies on the voxels' outer faces, and is cut
    // half-way between x = 2 and x = 3. The Kuhn split has diagonals along
    // +x+y (not +x-y), so half of the box's edges are bevelled by half a
    // voxel: the volume lies between the box's and the box's less its bevels.
    const glm::vec3 voxel(0.2f, 0.3f, 0.7f);
    Volume volume = maskOf({6, 5, 4}, VoxelType::UInt8, voxel);
    for (int z = 0; z < 4; ++z) {
        for (int y = 0; y < 5; ++y) {
            for (int x = 0; x < 3; ++x) {
                setVoxel(volume, x, y, z, 1);
            }
        }
    }
    const Mesh mesh = extractIsoSurface(volume, 0.5f);
    expectClosedSurface(mesh, 1, 2);
    const glm::dvec3 v(voxel);
    const glm::dvec3 box = glm::dvec3(3, 5, 4) * v;
    const double bevels = 2.0 * 0.125 * (v.y * v.z * box.x + v.x * v.z * box.y + v.x * v.y * box.z);
    const MeshMeasures measures = measureMesh(mesh);
    EXPECT_LE(measures.volumeUm3, box.x * box.y * box.z + 1e-6);
    EXPECT_GE(measures.volumeUm3, box.x * box.y * box.z - bevels - 1e-6);
    const Bounds bounds = mesh.bounds();
    EXPECT_NEAR(bounds.min.x, -0.5f * voxel.x, 1e-6f);
    EXPECT_NEAR(bounds.min.y, -0.5f * voxel.y, 1e-6f);
    EXPECT_NEAR(bounds.min.z, -0.5f * voxel.z, 1e-6f);
    EXPECT_NEAR(bounds.max.x, 2.5f * voxel.x, 1e-6f);
    EXPECT_NEAR(bounds.max.y, 4.5f * voxel.y, 1e-6f);
    EXPECT_NEAR(bounds.max.z, 3.5f * voxel.z, 1e-6f);
    // The faces themselves are flat: every vertex on the box's surface.
    for (std::size_t i = 0; i < mesh.vertexCount(); ++i) {
        const glm::vec3 p = mesh.positions[i];
        const bool onFace =
            std::abs(p.x - bounds.min.x) < 1e-6f || std::abs(p.x - bounds.max.x) < 1e-6f ||
            std::abs(p.y - bounds.min.y) < 1e-6f || std::abs(p.y - bounds.max.y) < 1e-6f ||
            std::abs(p.z - bounds.min.z) < 1e-6f || std::abs(p.z - bounds.max.z) < 1e-6f;
        EXPECT_TRUE(onFace) << "vertex " << i;
    }
}

TEST(IsoSurfaceTest, CavityInAFullMaskIsASecondSurfaceFacingIntoIt) {
    // Everything inside but one voxel: a surface along the volume's border
    // and a cavity of half a voxel (the one-voxel case turned inside out),
    // wound so that its own signed volume is negative.
    Volume volume = maskOf({5, 5, 5}, VoxelType::UInt8, glm::vec3(1.0f));
    volume.visit([](auto& voxels) {
        for (auto& v : voxels) {
            v = 1;
        }
    });
    setVoxel(volume, 2, 2, 2, 0);
    const Mesh mesh = extractIsoSurface(volume, 0.5f);
    expectClosedSurface(mesh, 2, 4);
    Mesh cavity;
    cavity.positions = mesh.positions;
    for (std::size_t f = 0; f < mesh.triangleCount(); ++f) {
        if (glm::length(test::faceCentre(mesh, f) - glm::dvec3(2.0)) < 1.0) {
            for (std::size_t c = 0; c < 3; ++c) {
                cavity.indices.push_back(mesh.indices[3 * f + c]);
            }
        }
    }
    EXPECT_EQ(cavity.triangleCount(), 24u);
    EXPECT_NEAR(measureMesh(cavity).volumeUm3, -0.5, 1e-6);
    EXPECT_TRUE(measureMesh(cavity).watertight);
}

TEST(IsoSurfaceTest, SixteenBitFullRangeMatchesTheEightBitMask) {
    const glm::vec3 voxel(0.0541f, 0.0541f, 0.29f);
    Volume bytes = maskOf({12, 11, 6}, VoxelType::UInt8, voxel);
    Volume words = maskOf({12, 11, 6}, VoxelType::UInt16, voxel);
    for (int z = 1; z < 5; ++z) {
        for (int y = 2; y < 9; ++y) {
            for (int x = 1; x < 12; ++x) {
                if ((x * 7 + y * 3 + z * 5) % 4 != 0) {
                    setVoxel(bytes, x, y, z, 1);
                    setVoxel(words, x, y, z, 65535);
                }
            }
        }
    }
    const Mesh fromBytes = extractIsoSurface(bytes, 0.5f);
    const Mesh fromWords = extractIsoSurface(words, 32767.5f);
    const test::Topology topology = topologyOf(fromWords);
    expectClosedSurface(fromWords, topology.components, topology.euler);
    EXPECT_GT(measureMesh(fromWords).volumeUm3, 0.0);
    ASSERT_EQ(fromWords.vertexCount(), fromBytes.vertexCount());
    ASSERT_EQ(fromWords.indices, fromBytes.indices);
    for (std::size_t v = 0; v < fromWords.vertexCount(); ++v) {
        EXPECT_LT(glm::length(fromWords.positions[v] - fromBytes.positions[v]), 1e-6f);
    }
}

TEST(IsoSurfaceTest, AnisotropicBlurredBallHasTheAreaAndVolumeOfTheBall) {
    // The cell data's voxels (0.0541 x 0.0541 x 0.29 µm), a ball of 2 µm
    // radius, its mask blurred with σ = 0.13 µm and cut at 0.5. The blur
    // itself pulls the level in by about σ²/R (0.6 % of the radius), so 2 %
    // bounds what sampling and interpolation add. Two placements against
    // the grid, so a lucky alignment cannot pass.
    const double radius = 2.0;
    const glm::vec3 voxel(0.0541f, 0.0541f, 0.29f);
    const glm::ivec3 dims(114, 114, 21);
    for (const glm::vec3 shift : {glm::vec3(0.0f), glm::vec3(0.37f, 0.21f, 0.37f)}) {
        const glm::vec3 centre = glm::vec3(dims) * voxel * 0.5f + shift * voxel;
        const Volume volume =
            test::blurredBall(dims, voxel, centre, static_cast<float>(radius), 0.13f);
        const Mesh mesh = extractIsoSurface(volume, 0.5f);
        expectClosedSurface(mesh, 1, 2);
        const MeshMeasures measures = measureMesh(mesh);
        const double area = 4.0 * std::numbers::pi * radius * radius;
        const double ballVolume = 4.0 / 3.0 * std::numbers::pi * radius * radius * radius;
        EXPECT_NEAR(measures.areaUm2 / area, 1.0, 0.02);
        EXPECT_NEAR(measures.volumeUm3 / ballVolume, 1.0, 0.02);
        // Round in µm, not in voxels: the extent is the same along z as along x.
        const Bounds bounds = mesh.bounds();
        const glm::vec3 extent = bounds.max - bounds.min;
        EXPECT_NEAR(extent.z / extent.x, 1.0f, 0.05f);
        // σ is under half a z-slice, so the surface keeps shallow terraces
        // and the normals follow them; none points inwards.
        double meanCosine = 0.0;
        for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
            const float cosine =
                glm::dot(mesh.normals[v], glm::normalize(mesh.positions[v] - centre));
            EXPECT_GT(cosine, 0.5f) << "vertex " << v;
            meanCosine += static_cast<double>(cosine);
        }
        EXPECT_GT(meanCosine / static_cast<double>(mesh.vertexCount()), 0.98);
    }
}

TEST(IsoSurfaceTest, AnisotropicDistanceFieldGivesVerticesOnTheSphere) {
    // A field linear along every radius: each vertex must lie on the sphere
    // to within the interpolation error across a 0.29 µm voxel (h²/8R).
    const float radius = 2.0f;
    const glm::vec3 voxel(0.0541f, 0.0541f, 0.29f);
    const glm::vec3 origin(-3.0f, -3.0f, -3.0f);
    const glm::vec3 centre(0.013f, -0.02f, 0.05f);
    const Volume volume = test::sampledVolume({111, 111, 21}, voxel, origin, [&](glm::vec3 p) {
        return static_cast<double>(radius - glm::length(p - centre));
    });
    const Mesh mesh = extractIsoSurface(volume, 0.0f);
    expectClosedSurface(mesh, 1, 2);
    double worst = 0.0;
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        const glm::vec3 offset = mesh.positions[v] - centre;
        worst = std::max(worst, std::abs(static_cast<double>(glm::length(offset) - radius)));
        EXPECT_GT(glm::dot(mesh.normals[v], glm::normalize(offset)), 0.95f) << "vertex " << v;
    }
    EXPECT_LT(worst, 0.29 * 0.29 / (8.0 * 2.0) + 1e-3);
}

TEST(IsoSurfaceTest, TorusHasEulerCharacteristicZero) {
    // Float voxels, more than one 4 MiB page: the surface crosses pages.
    const glm::vec3 voxel(0.05f, 0.05f, 0.1f);
    const Volume volume =
        test::sampledVolume({120, 120, 80}, voxel, glm::vec3(-3.0f, -3.0f, -4.0f), [](glm::vec3 p) {
            const double ring =
                std::hypot(static_cast<double>(p.x), static_cast<double>(p.y)) - 2.0;
            return 0.6 - std::hypot(ring, static_cast<double>(p.z));
        });
    ASSERT_GT(volume.voxels<float>().blockCount(), 1u);
    const Mesh mesh = extractIsoSurface(volume, 0.0f);
    expectClosedSurface(mesh, 1, 0);
    // Torus volume 2π² R r² and area 4π² R r.
    const MeshMeasures measures = measureMesh(mesh);
    const double pi2 = std::numbers::pi * std::numbers::pi;
    EXPECT_NEAR(measures.volumeUm3 / (2.0 * pi2 * 2.0 * 0.36), 1.0, 0.01);
    EXPECT_NEAR(measures.areaUm2 / (4.0 * pi2 * 2.0 * 0.6), 1.0, 0.01);
}

TEST(IsoSurfaceTest, TwoSeparateBallsAreTwoComponents) {
    const Volume volume =
        test::sampledVolume({40, 20, 20}, glm::vec3(0.1f), glm::vec3(0.0f), [](glm::vec3 p) {
            const auto a = static_cast<double>(glm::length(p - glm::vec3(1.0f, 1.0f, 1.0f)));
            const auto b = static_cast<double>(glm::length(p - glm::vec3(2.9f, 1.0f, 1.0f)));
            return 0.8 - std::min(a, b);
        });
    const Mesh mesh = extractIsoSurface(volume, 0.0f);
    expectClosedSurface(mesh, 2, 4);
}

TEST(IsoSurfaceTest, FloatVolumeAboveTheIsoValueEverywhereButOneCornerIsClosed) {
    // Values from 0.25 up, iso 0.25: no voxel is below the iso-value except
    // the volume's outside, so the surface hugs the border.
    const Volume volume =
        test::sampledVolume({4, 4, 4}, glm::vec3(1.0f), glm::vec3(0.0f),
                            [](glm::vec3 p) { return 0.25 + 0.1 * static_cast<double>(p.x); });
    const Mesh mesh = extractIsoSurface(volume, 0.25f);
    expectClosedSurface(mesh, 1, 2);
    EXPECT_GT(measureMesh(mesh).volumeUm3, 0.0);
}

TEST(IsoSurfaceTest, NonFiniteInputIsRejectedNamingTheVolume) {
    Volume volume({4, 4, 4}, VoxelType::Float32);
    volume.setName("nucleus");
    setVoxel(volume, 1, 2, 3, 1.0);
    EXPECT_THROW((void)extractIsoSurface(volume, std::numeric_limits<float>::quiet_NaN()),
                 ConfigError);
    EXPECT_THROW((void)extractIsoSurface(volume, std::numeric_limits<float>::infinity()),
                 ConfigError);
    volume.voxels<float>()[volume.index(3, 2, 1)] = std::numeric_limits<float>::quiet_NaN();
    try {
        (void)extractIsoSurface(volume, 0.5f);
        FAIL() << "a NaN voxel was accepted";
    } catch (const DataError& error) {
        const std::string message = error.what();
        EXPECT_NE(message.find("nucleus"), std::string::npos) << message;
        EXPECT_NE(message.find("(3, 2, 1)"), std::string::npos) << message;
    }
    Volume far({4, 4, 4}, VoxelType::UInt8);
    setVoxel(far, 1, 1, 1, 1);
    far.setOriginUm({std::numeric_limits<float>::infinity(), 0.0f, 0.0f});
    EXPECT_THROW((void)extractIsoSurface(far, 0.5f), DataError);
}

} // namespace
} // namespace marion
