// Marion's own mesh code against the libraries Debian packages for the same
// jobs (bench/README.md, "Mesh libraries"): readObj against tinyobjloader,
// simplifyMesh against meshopt_simplify, and meshoptimizer's vertex-cache,
// overdraw and vertex-fetch order (which surface processing now ends with,
// optimizeVertexOrder), all on cell06's real meshes. Reads
// ../shared/data (skips, saying so, without it); prints Markdown tables.
//
//   marion-mesh-study [obj|simplify|order|all]
#include <marion/data/Manifest.h>
#include <marion/data/MeshFile.h>
#include <marion/data/VolumeFile.h>
#include <marion/processing/CellProcessing.h>
#include <marion/processing/ConnectedComponents.h>
#include <marion/processing/Gaussian.h>
#include <marion/processing/IsoSurface.h>
#include <marion/processing/MeshMeasures.h>
#include <marion/processing/MeshOrder.h>
#include <marion/processing/MeshSimplification.h>
#include <marion/processing/MeshSmoothing.h>
#include <marion/processing/Resample.h>
#include <marion/processing/Threshold.h>

#include <glm/geometric.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cfloat>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <meshoptimizer.h>
#include <random>
#include <stdexcept>
#include <string>
#include <tiny_obj_loader.h>
#include <unordered_map>
#include <utility>
#include <vector>

namespace {

using namespace marion;
using Clock = std::chrono::steady_clock;
const std::filesystem::path DATA = MARION_SHARED_DATA_DIR;
const std::filesystem::path CELL06 = DATA / "allen-hipsc-cell06";

// The fastest of `runs` calls of f, in seconds: the least disturbed by the
// other core's work.
double fastest(int runs, const std::function<void()>& f) {
    double best = std::numeric_limits<double>::infinity();
    for (int r = 0; r < runs; ++r) {
        const auto start = Clock::now();
        f();
        best = std::min(best, std::chrono::duration<double>(Clock::now() - start).count());
    }
    return best;
}

// ---------------------------------------------------------------- cell06's surfaces

struct Cell06Surfaces {
    Mesh membrane; // iso-surface, normals and Taubin smoothing: what simplifyMesh gets
    Mesh nucleus;
    Mesh finished;                // the membrane by the whole default recipe
    double finishedSeconds = 0.0; // and what that took
};

// cell06's membrane and nucleus as the default recipe makes them, but not
// simplified (target_triangles 0): the input of the pipeline's simplifyMesh;
// and the membrane by the whole default recipe.
Cell06Surfaces cell06Surfaces() {
    const std::string stack = (CELL06 / "cell06.ome.tif").string();
    const Manifest manifest = parseManifest(
        R"({"name": "cell06", "voxel_size_um": [0.0541, 0.0541, 0.29], "layers": [
            {"name": "membrane", "kind": "surface", "process": {"target_triangles": 0},
             "source": {"volume": ")" +
            stack + R"(", "channel": 0}},
            {"name": "nucleus", "kind": "surface", "process": {"target_triangles": 0},
             "source": {"volume": ")" +
            stack + R"(", "channel": 1}},
            {"name": "finished", "kind": "surface", "source": {"volume": ")" +
            stack + R"(", "channel": 0}}]})",
        CELL06, "study.json");
    CellReport report;
    const auto cell = processCell(manifest, nullptr, &report);
    return {*cell->find("membrane")->mesh, *cell->find("nucleus")->mesh,
            *cell->find("finished")->mesh, report.layers[2].seconds};
}

// Channel `channel` of cell06 through the default surface recipe's steps
// one by one (threshold, largest piece, blur, resample, iso-surface, Taubin
// smoothing, simplification), without processCell's crop to the cell's box:
// the triangles and vertices in the order those steps leave them, before any
// reordering at the end of surface processing.
Mesh stepByStep(int channel) {
    const Recipe recipe = defaultRecipe(LayerKind::Surface, SourceKind::Volume);
    Volume volume = readVolumeChannel(CELL06 / "cell06.ome.tif", channel);
    volume.setVoxelSizeUm({0.0541f, 0.0541f, 0.29f});
    const Volume mask =
        keepLargestComponent(binarize(volume, otsuThreshold(volume)), Connectivity::Face6);
    const Volume field =
        resampleVolume(gaussianBlur(mask, recipe.smoothingUm), glm::vec3(recipe.resampleUm));
    Mesh mesh = extractIsoSurface(field, recipe.isoValue);
    computeVertexNormals(mesh);
    taubinSmooth(mesh, recipe.surfaceSmoothingIterations);
    return simplifyMesh(mesh, recipe.targetTriangles);
}

// ---------------------------------------------------------------- OBJ

void appendNumber(std::string& out, float value) {
    std::array<char, 32> buffer{};
    const auto end = std::to_chars(buffer.data(), buffer.data() + buffer.size(), value).ptr;
    out.append(buffer.data(), end);
}

void appendIndex(std::string& out, std::size_t index) {
    std::array<char, 24> buffer{};
    const auto end = std::to_chars(buffer.data(), buffer.data() + buffer.size(), index).ptr;
    out.append(buffer.data(), end);
}

// `mesh` as OBJ (Marion writes only PLY): v, vn with the same numbers, and
// f a//a b//b c//c, each coordinate the shortest decimal that reads back exactly.
void writeObj(const std::filesystem::path& file, const Mesh& mesh) {
    std::string out;
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        out += "v";
        for (int a = 0; a < 3; ++a) {
            out += ' ';
            appendNumber(out, mesh.positions[v][a]);
        }
        out += "\nvn";
        for (int a = 0; a < 3; ++a) {
            out += ' ';
            appendNumber(out, mesh.normals[v][a]);
        }
        out += '\n';
    }
    for (std::size_t f = 0; f < mesh.triangleCount(); ++f) {
        out += "f";
        for (std::size_t c = 0; c < 3; ++c) {
            out += ' ';
            appendIndex(out, std::size_t{mesh.indices[3 * f + c]} + 1);
            out += "//";
            appendIndex(out, std::size_t{mesh.indices[3 * f + c]} + 1);
        }
        out += '\n';
    }
    std::ofstream(file, std::ios::binary)
        .write(out.data(), static_cast<std::streamsize>(out.size()));
}

struct TinyObj {
    tinyobj::attrib_t attrib;
    std::vector<tinyobj::shape_t> shapes;
    std::vector<tinyobj::material_t> materials;
    std::string warnings;
    std::string errors;
    bool ok = false;
};

TinyObj tinyObjLoad(const std::filesystem::path& file) {
    TinyObj obj;
    const std::string folder = file.parent_path().string() + "/";
    obj.ok = tinyobj::LoadObj(&obj.attrib, &obj.shapes, &obj.materials, &obj.warnings, &obj.errors,
                              file.c_str(), folder.c_str(), true);
    return obj;
}

// What readObj returns, made from tinyobjloader's output: one vertex per
// (position, normal) pair when every corner has a normal, else the positions
// as in the file.
Mesh tinyObjMesh(const std::filesystem::path& file) {
    const TinyObj obj = tinyObjLoad(file);
    if (!obj.ok) {
        throw std::runtime_error(obj.errors);
    }
    Mesh mesh;
    bool allNormals = true;
    for (const auto& shape : obj.shapes) {
        for (const auto& corner : shape.mesh.indices) {
            allNormals = allNormals && corner.normal_index >= 0;
        }
    }
    const auto& v = obj.attrib.vertices;
    const auto& n = obj.attrib.normals;
    const auto at = [](const std::vector<float>& xyz, int i) {
        const auto k = 3 * static_cast<std::size_t>(i);
        return glm::vec3(xyz[k], xyz[k + 1], xyz[k + 2]);
    };
    if (allNormals) {
        std::unordered_map<std::uint64_t, std::uint32_t> vertexOf;
        for (const auto& shape : obj.shapes) {
            for (const auto& corner : shape.mesh.indices) {
                const std::uint64_t key =
                    std::uint64_t{static_cast<std::uint32_t>(corner.vertex_index)} << 32 |
                    static_cast<std::uint32_t>(corner.normal_index);
                const auto [it, inserted] =
                    vertexOf.try_emplace(key, static_cast<std::uint32_t>(mesh.positions.size()));
                if (inserted) {
                    mesh.positions.push_back(at(v, corner.vertex_index));
                    mesh.normals.push_back(at(n, corner.normal_index));
                }
                mesh.indices.push_back(it->second);
            }
        }
    } else {
        for (std::size_t i = 0; i < v.size() / 3; ++i) {
            mesh.positions.push_back(at(v, static_cast<int>(i)));
        }
        for (const auto& shape : obj.shapes) {
            for (const auto& corner : shape.mesh.indices) {
                mesh.indices.push_back(static_cast<std::uint32_t>(corner.vertex_index));
            }
        }
    }
    return mesh;
}

// The malformed files of MeshFileTest.ObjErrorsNameTheFileAndLine: which
// each reader refuses (tinyobjloader: LoadObj false or an error text).
void objErrorCases(const std::filesystem::path& scratch) {
    const std::string triangle = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    const std::vector<std::pair<const char*, std::string>> cases = {
        {"index 0", triangle + "f 0 1 2\n"},
        {"index past the end", triangle + "f 1 2 3\nf 1 2 4\n"},
        {"relative index before the first", triangle + "f -1 -2 -4\n"},
        {"normal index past the end", triangle + "vn 0 0 1\nf 1//1 2//1 3//2\n"},
        {"texcoord index, none defined", triangle + "f 1/1 2 3\n"},
        {"malformed number", "v 0 0 0\nv 1 0x 0\n"},
        {"nan", "v 0 0 0\nv nan 0 0\n"},
        {"-inf", "v 0 0 0\nv 1 -inf 0\n"},
        {"1e39 (beyond float)", "v 0 1e39 0\n"},
        {"two coordinates", "v 0 0\n"},
        {"two-vertex face", triangle + "f 1 2\n"},
        {"four-part corner", triangle + "f 1/1/1/1 2 3\n"},
        {"unknown statement", triangle + "\nfoo 1 2 3\n"},
        {"fractional index", triangle + "f 1 2 3.5\n"},
        {"binary file", std::string("\x7f"
                                    "ELF\x01\x02",
                                    6)},
    };
    std::printf("\n### Malformed OBJ files (MeshFileTest's cases)\n\n"
                "| file | readObj | tinyobjloader |\n|---|---|---|\n");
    int oursRefused = 0;
    int theirsRefused = 0;
    for (const auto& [what, text] : cases) {
        const auto file = scratch / "bad.obj";
        std::ofstream(file, std::ios::binary)
            .write(text.data(), static_cast<std::streamsize>(text.size()));
        std::string ours = "accepted";
        try {
            (void)readObj(file);
        } catch (const DataFileError& error) {
            ours = "refused (" + error.where() + ")";
            ++oursRefused;
        }
        const TinyObj obj = tinyObjLoad(file);
        std::string theirs = "accepted";
        if (!obj.ok || !obj.errors.empty()) {
            theirs = "refused";
            ++theirsRefused;
        } else if (!obj.warnings.empty()) {
            theirs = "accepted, warning";
        }
        std::printf("| %s | %s | %s |\n", what, ours.c_str(), theirs.c_str());
    }
    std::printf("\nRefused: readObj %d of %zu, tinyobjloader %d of %zu.\n", oursRefused,
                cases.size(), theirsRefused, cases.size());
}

void objStudy(const Cell06Surfaces& surfaces) {
    const auto scratch = std::filesystem::temp_directory_path() / "marion-mesh-study";
    std::filesystem::create_directories(scratch);
    writeObj(scratch / "membrane-iso.obj", surfaces.membrane);
    writeObj(scratch / "membrane-120k.obj", simplifyMesh(surfaces.membrane, 120'000));
    writeObj(scratch / "nucleus-iso.obj", surfaces.nucleus);
    const std::vector<std::pair<std::string, std::filesystem::path>> files = {
        {"Allen mesh/nucleus.obj", CELL06 / "mesh/nucleus.obj"},
        {"Allen mesh/cell.obj", CELL06 / "mesh/cell.obj"},
        {"Allen mesh_s/cell.obj", CELL06 / "mesh_s/cell.obj"},
        {"Allen mesh_sub1/cell.obj (quads)", CELL06 / "mesh_sub1/cell.obj"},
        {"Marion membrane, 120k", scratch / "membrane-120k.obj"},
        {"Marion nucleus, iso-surface", scratch / "nucleus-iso.obj"},
        {"Marion membrane, iso-surface", scratch / "membrane-iso.obj"},
    };
    std::printf("\n### OBJ loading (fastest of 5, file in the page cache)\n\n"
                "| file | MB | triangles | readObj ms | tinyobjloader parse ms | "
                "tinyobjloader to Mesh ms | same mesh |\n|---|---:|---:|---:|---:|---:|---|\n");
    for (const auto& entry : files) {
        const std::string& name = entry.first;
        const std::filesystem::path& file = entry.second; // a lambda below takes it
        const double mb = double(std::filesystem::file_size(file)) / 1.0e6;
        Mesh ours;
        Mesh theirs;
        const double oursSeconds = fastest(5, [&] { ours = readObj(file); });
        const double parseSeconds = fastest(5, [&] { (void)tinyObjLoad(file); });
        const double meshSeconds = fastest(5, [&] { theirs = tinyObjMesh(file); });
        const bool same = ours.positions == theirs.positions && ours.normals == theirs.normals &&
                          ours.indices == theirs.indices;
        const bool sameCount = ours.triangleCount() == theirs.triangleCount();
        std::printf("| %s | %.1f | %zu | %.1f | %.1f | %.1f | %s |\n", name.c_str(), mb,
                    ours.triangleCount(), 1e3 * oursSeconds, 1e3 * parseSeconds, 1e3 * meshSeconds,
                    same ? "yes" : (sameCount ? "other quad split" : "no"));
    }
    objErrorCases(scratch);
    std::filesystem::remove_all(scratch);
}

// ---------------------------------------------------------------- simplification

// Triangles of a mesh in a uniform grid of cubes: the distance from a point
// to the nearest point of the surface, searching shells of cells outwards
// until no unsearched cell can hold anything nearer.
class TriangleGrid {
public:
    // `box` must hold every point that will be asked about.
    TriangleGrid(const Mesh& mesh, const Bounds& box)
        : mOrigin(glm::dvec3(box.min)) {
        mPositions.reserve(mesh.vertexCount());
        for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
            mPositions.emplace_back(mesh.positions[v]);
        }
        mTriangles.reserve(mesh.triangleCount());
        double edges = 0.0;
        for (std::size_t f = 0; f < mesh.triangleCount(); ++f) {
            const std::array<std::uint32_t, 3> t = {mesh.indices[3 * f], mesh.indices[3 * f + 1],
                                                    mesh.indices[3 * f + 2]};
            mTriangles.push_back(t);
            edges += glm::distance(mPositions[t[0]], mPositions[t[1]]);
        }
        const glm::dvec3 extent = glm::dvec3(box.max) - mOrigin;
        // Cells of about two mean edges, at most 2^24 of them.
        mCell = std::max(2.0 * edges / double(std::max<std::size_t>(1, mTriangles.size())),
                         std::cbrt(extent.x * extent.y * extent.z / double(1 << 24)));
        for (int a = 0; a < 3; ++a) {
            mDims[a] = std::max(1, static_cast<int>(std::ceil(extent[a] / mCell)) + 1);
        }
        const std::size_t cells =
            std::size_t(mDims[0]) * std::size_t(mDims[1]) * std::size_t(mDims[2]);
        mOffsets.assign(cells + 1, 0);
        forEachCellOf([this](std::uint32_t, std::size_t cell) { ++mOffsets[cell + 1]; });
        for (std::size_t c = 0; c < cells; ++c) {
            mOffsets[c + 1] += mOffsets[c];
        }
        mEntries.resize(mOffsets.back());
        std::vector<std::uint32_t> fill(mOffsets.begin(), mOffsets.end() - 1);
        forEachCellOf([&](std::uint32_t f, std::size_t cell) { mEntries[fill[cell]++] = f; });
        mSeen.assign(mTriangles.size(), 0);
    }

    [[nodiscard]] double distance(const glm::dvec3& p) {
        ++mQuery;
        glm::ivec3 c(0);
        for (int a = 0; a < 3; ++a) {
            c[a] = std::clamp(static_cast<int>(std::floor((p[a] - mOrigin[a]) / mCell)), 0,
                              mDims[a] - 1);
        }
        double best = std::numeric_limits<double>::infinity();
        const int largest = std::max({mDims[0], mDims[1], mDims[2]});
        for (int r = 0; r <= largest; ++r) {
            for (int z = c[2] - r; z <= c[2] + r; ++z) {
                for (int y = c[1] - r; y <= c[1] + r; ++y) {
                    for (int x = c[0] - r; x <= c[0] + r; ++x) {
                        const bool shell = std::abs(x - c[0]) == r || std::abs(y - c[1]) == r ||
                                           std::abs(z - c[2]) == r;
                        if (!shell || x < 0 || y < 0 || z < 0 || x >= mDims[0] || y >= mDims[1] ||
                            z >= mDims[2]) {
                            continue;
                        }
                        const std::size_t cell = cellIndex(x, y, z);
                        for (std::uint32_t e = mOffsets[cell]; e < mOffsets[cell + 1]; ++e) {
                            const std::uint32_t f = mEntries[e];
                            if (mSeen[f] != mQuery) {
                                mSeen[f] = mQuery;
                                best = std::min(best, squaredDistance(p, f));
                            }
                        }
                    }
                }
            }
            // Anything unsearched lies in cells r + 1 or more away from p's
            // own cell, so at least r cells from p.
            if (best <= (double(r) * mCell) * (double(r) * mCell)) {
                break;
            }
        }
        return std::sqrt(best);
    }

private:
    [[nodiscard]] std::size_t cellIndex(int x, int y, int z) const noexcept {
        return (std::size_t(z) * std::size_t(mDims[1]) + std::size_t(y)) * std::size_t(mDims[0]) +
               std::size_t(x);
    }

    template <class F> void forEachCellOf(F&& f) const {
        for (std::uint32_t t = 0; t < mTriangles.size(); ++t) {
            glm::ivec3 lo(0);
            glm::ivec3 hi(0);
            for (int a = 0; a < 3; ++a) {
                double low = std::numeric_limits<double>::infinity();
                double high = -low;
                for (const std::uint32_t v : mTriangles[t]) {
                    low = std::min(low, mPositions[v][a]);
                    high = std::max(high, mPositions[v][a]);
                }
                lo[a] = std::clamp(static_cast<int>(std::floor((low - mOrigin[a]) / mCell)), 0,
                                   mDims[a] - 1);
                hi[a] = std::clamp(static_cast<int>(std::floor((high - mOrigin[a]) / mCell)), 0,
                                   mDims[a] - 1);
            }
            for (int z = lo[2]; z <= hi[2]; ++z) {
                for (int y = lo[1]; y <= hi[1]; ++y) {
                    for (int x = lo[0]; x <= hi[0]; ++x) {
                        f(t, cellIndex(x, y, z));
                    }
                }
            }
        }
    }

    // Squared distance from p to triangle f (C. Ericson, Real-Time Collision
    // Detection, 5.1.5: the closest point by Voronoi regions).
    [[nodiscard]] double squaredDistance(const glm::dvec3& p, std::uint32_t f) const {
        const glm::dvec3& a = mPositions[mTriangles[f][0]];
        const glm::dvec3& b = mPositions[mTriangles[f][1]];
        const glm::dvec3& c = mPositions[mTriangles[f][2]];
        const glm::dvec3 ab = b - a;
        const glm::dvec3 ac = c - a;
        const glm::dvec3 ap = p - a;
        const auto squared = [&p](const glm::dvec3& q) {
            return glm::dot(p - q, p - q);
        };
        const double d1 = glm::dot(ab, ap);
        const double d2 = glm::dot(ac, ap);
        if (d1 <= 0.0 && d2 <= 0.0) {
            return squared(a);
        }
        const glm::dvec3 bp = p - b;
        const double d3 = glm::dot(ab, bp);
        const double d4 = glm::dot(ac, bp);
        if (d3 >= 0.0 && d4 <= d3) {
            return squared(b);
        }
        const double vc = d1 * d4 - d3 * d2;
        if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
            return squared(a + ab * (d1 / (d1 - d3)));
        }
        const glm::dvec3 cp = p - c;
        const double d5 = glm::dot(ab, cp);
        const double d6 = glm::dot(ac, cp);
        if (d6 >= 0.0 && d5 <= d6) {
            return squared(c);
        }
        const double vb = d5 * d2 - d1 * d6;
        if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
            return squared(a + ac * (d2 / (d2 - d6)));
        }
        const double va = d3 * d6 - d5 * d4;
        if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
            return squared(b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))));
        }
        const double sum = va + vb + vc;
        if (!(sum > 0.0)) { // degenerate: the nearest of its three sides
            const auto segment = [&](const glm::dvec3& s, const glm::dvec3& e) {
                const glm::dvec3 d = e - s;
                const double l = glm::dot(d, d);
                const double t = l > 0.0 ? std::clamp(glm::dot(p - s, d) / l, 0.0, 1.0) : 0.0;
                return squared(s + t * d);
            };
            return std::min({segment(a, b), segment(b, c), segment(c, a)});
        }
        return squared(a + ab * (vb / sum) + ac * (vc / sum));
    }

    glm::dvec3 mOrigin;
    double mCell = 1.0;
    glm::ivec3 mDims{1};
    std::vector<glm::dvec3> mPositions;
    std::vector<std::array<std::uint32_t, 3>> mTriangles;
    std::vector<std::uint32_t> mOffsets;
    std::vector<std::uint32_t> mEntries;
    std::vector<std::uint32_t> mSeen;
    std::uint32_t mQuery = 0;
};

// Points on `mesh`: every vertex, every triangle's centroid, and `random`
// points spread by area (a fixed seed, so runs compare).
std::vector<glm::dvec3> surfaceSamples(const Mesh& mesh, std::size_t random) {
    std::vector<glm::dvec3> points;
    points.reserve(mesh.vertexCount() + mesh.triangleCount() + random);
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        points.emplace_back(mesh.positions[v]);
    }
    std::vector<double> cumulative(mesh.triangleCount());
    double area = 0.0;
    const auto corner = [&mesh](std::size_t f, std::size_t c) {
        return glm::dvec3(mesh.positions[mesh.indices[3 * f + c]]);
    };
    for (std::size_t f = 0; f < mesh.triangleCount(); ++f) {
        const glm::dvec3 a = corner(f, 0), b = corner(f, 1), c = corner(f, 2);
        points.push_back((a + b + c) / 3.0);
        area += 0.5 * glm::length(glm::cross(b - a, c - a));
        cumulative[f] = area;
    }
    std::mt19937_64 rng(25);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    for (std::size_t i = 0; i < random && area > 0.0; ++i) {
        const auto f = static_cast<std::size_t>(
            std::lower_bound(cumulative.begin(), cumulative.end(), uniform(rng) * area) -
            cumulative.begin());
        const std::size_t t = std::min(f, cumulative.size() - 1);
        double u = uniform(rng);
        double v = uniform(rng);
        if (u + v > 1.0) {
            u = 1.0 - u;
            v = 1.0 - v;
        }
        points.push_back(corner(t, 0) + u * (corner(t, 1) - corner(t, 0)) +
                         v * (corner(t, 2) - corner(t, 0)));
    }
    return points;
}

struct Distances {
    double hausdorff = 0.0; // largest distance either way
    double mean = 0.0;      // mean of the two one-sided means
};

Distances surfaceDistances(const Mesh& a, const Mesh& b) {
    Bounds box{glm::min(a.bounds().min, b.bounds().min), glm::max(a.bounds().max, b.bounds().max)};
    constexpr std::size_t RANDOM = 500'000;
    Distances out;
    for (const auto& [from, to] : {std::pair{&a, &b}, std::pair{&b, &a}}) {
        TriangleGrid grid(*to, box);
        double sum = 0.0;
        const std::vector<glm::dvec3> points = surfaceSamples(*from, RANDOM);
        for (const glm::dvec3& p : points) {
            const double d = grid.distance(p);
            out.hausdorff = std::max(out.hausdorff, d);
            sum += d;
        }
        out.mean += 0.5 * sum / double(points.size());
    }
    return out;
}

// V - E + F over the referenced vertices (2 per closed sphere-like piece).
long long eulerCharacteristic(const Mesh& mesh) {
    std::vector<std::uint64_t> edges;
    edges.reserve(mesh.indices.size());
    std::vector<std::uint8_t> used(mesh.vertexCount(), 0);
    for (std::size_t f = 0; f < mesh.triangleCount(); ++f) {
        for (std::size_t e = 0; e < 3; ++e) {
            const std::uint32_t u = mesh.indices[3 * f + e];
            const std::uint32_t w = mesh.indices[3 * f + (e + 1) % 3];
            edges.push_back(std::uint64_t{std::min(u, w)} << 32 | std::max(u, w));
            used[u] = 1;
        }
    }
    std::sort(edges.begin(), edges.end());
    const auto distinct = std::unique(edges.begin(), edges.end()) - edges.begin();
    const auto vertices = std::count(used.begin(), used.end(), std::uint8_t{1});
    return static_cast<long long>(vertices) - static_cast<long long>(distinct) +
           static_cast<long long>(mesh.triangleCount());
}

// What simplifyMesh would be on meshopt_simplify: the same output contract
// (at most `target` triangles, unreferenced vertices dropped, normals
// recomputed), no error bound, so it goes as far as its own checks allow.
Mesh meshoptSimplify(const Mesh& mesh, std::size_t target) {
    std::vector<float> xyz(3 * mesh.vertexCount());
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        for (std::size_t a = 0; a < 3; ++a) {
            xyz[3 * v + a] = mesh.positions[v][static_cast<int>(a)];
        }
    }
    std::vector<unsigned int> indices(mesh.indices.begin(), mesh.indices.end());
    std::vector<unsigned int> kept(indices.size());
    kept.resize(meshopt_simplify(kept.data(), indices.data(), indices.size(), xyz.data(),
                                 mesh.vertexCount(), 3 * sizeof(float), 3 * target, FLT_MAX, 0,
                                 nullptr));
    Mesh out;
    std::vector<std::uint32_t> remap(mesh.vertexCount(), UINT32_MAX);
    for (const unsigned int v : kept) {
        if (remap[v] == UINT32_MAX) {
            remap[v] = static_cast<std::uint32_t>(out.positions.size());
            out.positions.push_back(mesh.positions[v]);
        }
        out.indices.push_back(remap[v]);
    }
    computeVertexNormals(out);
    return out;
}

void simplifyStudy(const Cell06Surfaces& surfaces) {
    // The distance code on a known case: a level-3 icosphere lies within its
    // chord error of the sphere, which a level-8 one approximates to 1e-5.
    constexpr float RADIUS = 10.0f;
    const Distances check = surfaceDistances(makeIcosphere(3, RADIUS), makeIcosphere(8, RADIUS));
    std::printf("\nDistance check: icosphere level 3 against level 8, radius 10 µm: Hausdorff "
                "%.4f µm; level 3's chord error %.4f µm.\n",
                check.hausdorff, double(RADIUS) * icosphereChordError(3));
    std::printf("\n### Simplification of cell06's surfaces (the iso-surface as the pipeline's "
                "simplifyMesh gets it; fastest of 3)\n\n"
                "| surface | target | code | s | triangles | Hausdorff µm | mean µm | volume | "
                "boundary edges | non-manifold edges | degenerate | Euler | winding |\n"
                "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|\n");
    for (const auto& entry :
         {std::pair{"membrane", &surfaces.membrane}, std::pair{"nucleus", &surfaces.nucleus}}) {
        const char* name = entry.first;
        const Mesh* input = entry.second; // a lambda below takes it
        const MeshMeasures before = measureMesh(*input);
        std::printf("| %s | (input) | | | %zu | | | %.1f µm³ | %zu | %zu | %zu | %lld | %s |\n",
                    name, input->triangleCount(), before.volumeUm3, before.boundaryEdges,
                    before.nonManifoldEdges, before.degenerateTriangles,
                    eulerCharacteristic(*input),
                    closedWinding(*input) == MeshWinding::Outward ? "outward" : "not closed");
        const std::vector<std::size_t> targets =
            input == &surfaces.membrane ? std::vector<std::size_t>{120'000, 50'000, 20'000}
                                        : std::vector<std::size_t>{20'000, 5'000};
        for (const std::size_t target : targets) {
            for (const bool library : {false, true}) {
                Mesh simple;
                const double seconds = fastest(3, [&] {
                    simple =
                        library ? meshoptSimplify(*input, target) : simplifyMesh(*input, target);
                });
                const MeshMeasures after = measureMesh(simple);
                const Distances d = surfaceDistances(*input, simple);
                const MeshWinding winding = closedWinding(simple);
                std::printf(
                    "| %s | %zu | %s | %.2f | %zu | %.4f | %.4f | %+.3f %% | %zu | %zu | %zu "
                    "| %lld | %s |\n",
                    name, target, library ? "meshopt_simplify" : "simplifyMesh", seconds,
                    simple.triangleCount(), d.hausdorff, d.mean,
                    100.0 * (after.volumeUm3 / before.volumeUm3 - 1.0), after.boundaryEdges,
                    after.nonManifoldEdges, after.degenerateTriangles, eulerCharacteristic(simple),
                    winding == MeshWinding::Outward
                        ? "outward"
                        : (winding == MeshWinding::Inward ? "inward" : "unknown"));
                std::fflush(stdout);
            }
        }
    }
}

// ---------------------------------------------------------------- vertex order

struct OrderFigures {
    float acmr = 0.0f; // FIFO cache of 16
    float atvr = 0.0f; // NVIDIA-like: 32-entry cache, warps of 32, 32-triangle groups
    float overfetch = 0.0f;
    float overdraw = 0.0f;
};

OrderFigures orderFigures(const std::vector<unsigned int>& indices, const std::vector<float>& xyz,
                          std::size_t vertexCount, std::size_t vertexBytes) {
    OrderFigures out;
    out.acmr =
        meshopt_analyzeVertexCache(indices.data(), indices.size(), vertexCount, 16, 0, 0).acmr;
    out.atvr =
        meshopt_analyzeVertexCache(indices.data(), indices.size(), vertexCount, 32, 32, 32).atvr;
    out.overfetch =
        meshopt_analyzeVertexFetch(indices.data(), indices.size(), vertexCount, vertexBytes)
            .overfetch;
    out.overdraw = meshopt_analyzeOverdraw(indices.data(), indices.size(), xyz.data(), vertexCount,
                                           3 * sizeof(float))
                       .overdraw;
    return out;
}

struct GpuBuffers {
    std::vector<float> xyz;      // positions alone, for the overdraw analysis
    std::vector<float> vertices; // position and normal interleaved, as GpuMesh uploads them
    std::vector<unsigned int> indices;
};

GpuBuffers buffersOf(const Mesh& mesh) {
    GpuBuffers out;
    out.xyz.resize(3 * mesh.vertexCount());
    out.vertices.resize(6 * mesh.vertexCount());
    for (std::size_t v = 0; v < mesh.vertexCount(); ++v) {
        for (std::size_t a = 0; a < 3; ++a) {
            out.xyz[3 * v + a] = mesh.positions[v][static_cast<int>(a)];
            out.vertices[6 * v + a] = out.xyz[3 * v + a];
            out.vertices[6 * v + 3 + a] = mesh.normals[v][static_cast<int>(a)];
        }
    }
    out.indices.assign(mesh.indices.begin(), mesh.indices.end());
    return out;
}

void orderStudy(const Cell06Surfaces& surfaces) {
    const Mesh membrane = stepByStep(0);
    const Mesh nucleus = stepByStep(1);
    const Mesh allen = readObj(CELL06 / "mesh_s/cell.obj");
    std::printf("\n### Vertex-cache, overdraw and fetch order (meshoptimizer; fastest of 5)\n\n"
                "ACMR: vertices transformed per triangle, FIFO cache of 16 (0.5 best, 3 worst). "
                "ATVR: per vertex, NVIDIA-like cache (32 entries, warps of 32; 1 best). "
                "Overfetch: vertex bytes fetched per byte used (position + normal, 24 bytes). "
                "Overdraw: meshoptimizer's software rasteriser, from several directions.\n\n"
                "| mesh | triangles | order | ACMR | ATVR | overfetch | overdraw | ms |\n"
                "|---|---:|---|---:|---:|---:|---:|---:|\n");
    const std::vector<std::pair<const char*, const Mesh*>> meshes = {
        {"membrane, 120k", &membrane},
        {"nucleus", &nucleus},
        {"Allen mesh_s/cell.obj", &allen},
    };
    for (const auto& [name, mesh] : meshes) {
        const std::size_t n = mesh->vertexCount();
        const GpuBuffers buffers = buffersOf(*mesh);
        const std::vector<float>& xyz = buffers.xyz;
        const std::vector<float>& vertices = buffers.vertices;
        const std::vector<unsigned int>& indices = buffers.indices;
        const OrderFigures asIs = orderFigures(indices, xyz, n, 24);
        std::printf("| %s | %zu | as made | %.3f | %.3f | %.2f | %.3f | |\n", name,
                    mesh->triangleCount(), double(asIs.acmr), double(asIs.atvr),
                    double(asIs.overfetch), double(asIs.overdraw));
        for (const bool overdraw : {false, true}) {
            std::vector<unsigned int> reordered(indices.size());
            std::vector<float> fetched(vertices.size());
            std::vector<float> fetchedXyz(xyz.size());
            const double seconds = fastest(5, [&] {
                meshopt_optimizeVertexCache(reordered.data(), indices.data(), indices.size(), n);
                if (overdraw) {
                    std::vector<unsigned int> cached = reordered;
                    meshopt_optimizeOverdraw(reordered.data(), cached.data(), cached.size(),
                                             xyz.data(), n, 3 * sizeof(float), 1.05f);
                }
                meshopt_optimizeVertexFetch(fetched.data(), reordered.data(), reordered.size(),
                                            vertices.data(), n, 6 * sizeof(float));
            });
            for (std::size_t v = 0; v < n; ++v) {
                for (std::size_t a = 0; a < 3; ++a) {
                    fetchedXyz[3 * v + a] = fetched[6 * v + a];
                }
            }
            const OrderFigures after = orderFigures(reordered, fetchedXyz, n, 24);
            std::printf("| %s | %zu | %s | %.3f | %.3f | %.2f | %.3f | %.1f |\n", name,
                        mesh->triangleCount(),
                        overdraw ? "cache + overdraw (1.05) + fetch" : "cache + fetch",
                        double(after.acmr), double(after.atvr), double(after.overfetch),
                        double(after.overdraw), 1e3 * seconds);
        }
    }
    // What the pipeline leaves now, and what its last step costs there.
    const GpuBuffers finished = buffersOf(surfaces.finished);
    const OrderFigures now =
        orderFigures(finished.indices, finished.xyz, surfaces.finished.vertexCount(), 24);
    double reorderSeconds = 0.0;
    for (int run = 0; run < 5; ++run) {
        Mesh copy = membrane;
        const auto start = Clock::now();
        optimizeVertexOrder(copy);
        const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
        reorderSeconds = run == 0 ? seconds : std::min(reorderSeconds, seconds);
    }
    std::printf("| membrane, processCell | %zu | as the pipeline leaves it | %.3f | %.3f | %.2f | "
                "%.3f | %.1f |\n",
                surfaces.finished.triangleCount(), double(now.acmr), double(now.atvr),
                double(now.overfetch), double(now.overdraw), 1e3 * reorderSeconds);
    std::printf("\nms in the last row: optimizeVertexOrder, the pipeline's last surface step, "
                "on the membrane above. For scale: processCell's membrane layer by the default "
                "recipe takes %.2f s (no cache; its volume already read for the layers above).\n",
                surfaces.finishedSeconds);
}

} // namespace

int main(int argc, char** argv) {
    spdlog::set_level(spdlog::level::warn);
    const std::string what = argc > 1 ? argv[1] : "all";
    if (what != "obj" && what != "simplify" && what != "order" && what != "all") {
        std::fprintf(stderr, "usage: marion-mesh-study [obj|simplify|order|all]\n");
        return 2;
    }
    if (!std::filesystem::exists(CELL06 / "cell06.ome.tif") ||
        !std::filesystem::exists(CELL06 / "mesh_s/cell.obj")) {
        std::printf("mesh study: shared data absent (%s), skipped\n", CELL06.c_str());
        return 0;
    }
    const Cell06Surfaces surfaces = cell06Surfaces();
    if (what == "obj" || what == "all") {
        objStudy(surfaces);
    }
    if (what == "simplify" || what == "all") {
        simplifyStudy(surfaces);
    }
    if (what == "order" || what == "all") {
        orderStudy(surfaces);
    }
    return 0;
}
