#include <marion/core/Error.h>
#include <marion/core/Parallel.h>
#include <marion/data/BuiltinCell.h>
#include <marion/data/Volume.h>

#include <glm/geometric.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

namespace marion {
namespace {

// splitmix64 (Steele, Lea & Flood 2014) with Box-Muller normals: the
// standard library's distributions differ between implementations, and the
// built-in cell must be the same everywhere.
class Random {
public:
    explicit Random(std::uint64_t seed)
        : mState(seed) {}
    std::uint64_t next() {
        std::uint64_t z = (mState += 0x9E3779B97F4A7C15ull);
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    }
    double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
    double uniform(double low, double high) { return low + (high - low) * uniform(); }
    double normal() {
        const double u = std::max(uniform(), 1e-300);
        return std::sqrt(-2.0 * std::log(u)) * std::cos(2.0 * M_PI * uniform());
    }
    // A cheap approximately normal sample (Irwin-Hall sum of four uniforms,
    // unit variance): plenty for image noise, a quarter of Box-Muller's cost.
    double roughNormal() {
        return (uniform() + uniform() + uniform() + uniform() - 2.0) * 1.7320508075688772;
    }
    glm::dvec3 direction() {
        const double z = uniform(-1.0, 1.0);
        const double a = uniform(0.0, 2.0 * M_PI);
        const double r = std::sqrt(1.0 - z * z);
        return {r * std::cos(a), r * std::sin(a), z};
    }

private:
    std::uint64_t mState;
};

// A blob: an ellipsoid whose radius varies with direction by a sum of
// low-frequency waves, optionally cut flat at the bottom (cells sit on glass).
struct Blob {
    glm::dvec3 centre{0.0};
    glm::dvec3 radii{1.0};
    struct Wave {
        glm::dvec3 frequency;
        double amplitude;
        double phase;
    };
    std::vector<Wave> waves;
    double floorFraction = -2.0; // z below centre - floorFraction * radii.z is outside

    static Blob make(Random& random, glm::dvec3 centre, glm::dvec3 radii, int waveCount,
                     double roughness) {
        Blob blob{centre, radii, {}};
        for (int k = 0; k < waveCount; ++k) {
            blob.waves.push_back({random.direction() * random.uniform(1.5, 4.5),
                                  roughness * random.uniform(0.3, 1.0) / waveCount * 2.0,
                                  random.uniform(0.0, 2.0 * M_PI)});
        }
        return blob;
    }

    // Signed distance estimate in µm: negative inside. Points farther than
    // `band` µm from the surface only get a bound of that sign (the waves are
    // evaluated near the surface only, which is where the value matters).
    [[nodiscard]] double distance(glm::dvec3 p, double band = 1.0e30) const {
        const glm::dvec3 q = (p - centre) / radii;
        const double r = glm::length(q);
        const double scale = std::min({radii.x, radii.y, radii.z});
        double reach = 0.0;
        for (const Wave& wave : waves) {
            reach += std::abs(wave.amplitude);
        }
        double inside = 0.0;
        if ((r - 1.0 - reach) * scale > band) {
            inside = (r - 1.0 - reach) * scale;
        } else if ((r - 1.0 + reach) * scale < -band) {
            inside = (r - 1.0 + reach) * scale;
        } else {
            const glm::dvec3 d = r > 1e-9 ? q / r : glm::dvec3(0.0, 0.0, 1.0);
            double bound = 1.0;
            for (const Wave& wave : waves) {
                bound += wave.amplitude * std::cos(glm::dot(wave.frequency, d) + wave.phase);
            }
            inside = (r - bound) * scale;
        }
        if (floorFraction > -1.5) {
            inside = std::max(inside, (centre.z - floorFraction * radii.z) - p.z);
        }
        return inside;
    }
};

using Polyline = std::vector<glm::dvec3>;

// Points of placed organelles on a coarse grid, so new ones keep their distance.
class Occupancy {
public:
    explicit Occupancy(double cell)
        : mCell(cell) {}
    void add(glm::dvec3 p, int owner) { mCells[key(p)].push_back({p, owner}); }
    [[nodiscard]] bool near(glm::dvec3 p, double distance, int ignoreOwner) const {
        const glm::ivec3 c = cellOf(p);
        for (int dz = -1; dz <= 1; ++dz) {
            for (int dy = -1; dy <= 1; ++dy) {
                for (int dx = -1; dx <= 1; ++dx) {
                    const auto it = mCells.find(pack(c + glm::ivec3(dx, dy, dz)));
                    if (it == mCells.end()) {
                        continue;
                    }
                    for (const auto& [q, owner] : it->second) {
                        if (owner != ignoreOwner && glm::length(q - p) < distance) {
                            return true;
                        }
                    }
                }
            }
        }
        return false;
    }

private:
    [[nodiscard]] glm::ivec3 cellOf(glm::dvec3 p) const {
        return glm::ivec3(glm::floor(p / mCell));
    }
    static std::int64_t pack(glm::ivec3 c) {
        return (static_cast<std::int64_t>(c.x + 4096) << 26) ^
               (static_cast<std::int64_t>(c.y + 4096) << 13) ^
               static_cast<std::int64_t>(c.z + 4096);
    }
    [[nodiscard]] std::int64_t key(glm::dvec3 p) const { return pack(cellOf(p)); }
    double mCell;
    std::unordered_map<std::int64_t, std::vector<std::pair<glm::dvec3, int>>> mCells;
};

double length(const Polyline& line) {
    double total = 0.0;
    for (std::size_t i = 1; i < line.size(); ++i) {
        total += glm::length(line[i] - line[i - 1]);
    }
    return total;
}

// Everything the channels are drawn from; cheap to make, so it is made eagerly.
struct CellModel {
    Blob membrane;
    Blob nucleus;
    glm::dvec3 centrosome{0.0};
    std::vector<Polyline> mitochondria; // branches are separate polylines sharing a point
    std::vector<Polyline> microtubules;
    int mitochondrionCount = 0;
    std::vector<std::array<double, 5>> chromatin; // x, y, z, radius, weight
    glm::dvec3 boxMin{0.0};
    glm::dvec3 boxMax{0.0};

    // The cell's signed distance: the membrane blob smoothly united with the
    // nucleus grown by 1.2 µm, so the nucleus always lies inside the cell
    // (polynomial smooth minimum, Quilez 2013, blending over 1 µm).
    [[nodiscard]] double cellDistance(glm::dvec3 p, double band = 1.0e30) const {
        const double a = membrane.distance(p, band);
        const double b = nucleus.distance(p, band) - 1.2;
        constexpr double k = 1.0;
        const double h = std::clamp(0.5 + 0.5 * (b - a) / k, 0.0, 1.0);
        return b + (a - b) * h - k * h * (1.0 - h);
    }
};

constexpr double STEP = 0.1; // µm between centre-line points as drawn

Polyline walk(Random& random, glm::dvec3 start, glm::dvec3 direction, double wanted, double turn,
              const CellModel& cell, const Occupancy& taken, int owner) {
    Polyline line{start};
    glm::dvec3 p = start;
    glm::dvec3 d = glm::normalize(direction);
    while (length(line) < wanted) {
        d = glm::normalize(d +
                           turn * glm::dvec3(random.normal(), random.normal(), random.normal()));
        const glm::dvec3 next = p + STEP * d;
        if (cell.cellDistance(next) > -0.5 || cell.nucleus.distance(next) < 0.35 ||
            taken.near(next, 0.55, owner)) {
            break;
        }
        line.push_back(next);
        p = next;
    }
    return line;
}

CellModel buildModel(const BuiltinCellOptions& options) {
    Random random(options.seed);
    CellModel cell;
    const auto s = static_cast<double>(options.sizeScale);
    cell.membrane = Blob::make(random, {0.0, 0.0, 0.0}, glm::dvec3(10.5, 9.5, 5.5) * s, 10, 0.5);
    cell.membrane.floorFraction = 0.75;
    cell.nucleus =
        Blob::make(random, glm::dvec3(1.6, -0.9, 0.2) * s, glm::dvec3(5.2, 4.6, 3.2) * s, 6, 0.1);
    // Apical and to one side of the nucleus, as in epithelial-like hiPSCs.
    const glm::dvec3 side = glm::normalize(glm::dvec3(-0.6, 0.45, 0.8));
    cell.centrosome =
        cell.nucleus.centre + side * (glm::length(side * cell.nucleus.radii) + 0.9 * s);
    // Make sure the centrosome sits in the cytoplasm.
    while (cell.nucleus.distance(cell.centrosome) < 0.5) {
        cell.centrosome += side * 0.1;
    }
    const glm::dvec3 extent = cell.membrane.radii * 1.25 + 1.0;
    cell.boxMin = cell.membrane.centre - extent;
    cell.boxMax = cell.membrane.centre + extent;

    Occupancy taken(0.5);
    // Mitochondria: persistent random walks of 1.5-6 µm, a quarter of them
    // branching once, kept 0.55 µm apart (axis to axis; two profiles then stay below the threshold
    // between them) so they stay separate organelles.
    const int wantedMitochondria =
        std::max(1, static_cast<int>(std::lround(options.mitochondria * s * s * s)));
    for (int attempt = 0;
         attempt < wantedMitochondria * 150 && cell.mitochondrionCount < wantedMitochondria;
         ++attempt) {
        const glm::dvec3 start{random.uniform(cell.boxMin.x, cell.boxMax.x),
                               random.uniform(cell.boxMin.y, cell.boxMax.y),
                               random.uniform(cell.boxMin.z, cell.boxMax.z)};
        if (cell.cellDistance(start) > -0.7 || cell.nucleus.distance(start) < 0.5 ||
            taken.near(start, 0.6, -1)) {
            continue;
        }
        const int owner = cell.mitochondrionCount;
        const double wanted = std::exp(random.uniform(std::log(1.5), std::log(6.0)));
        Polyline trunk = walk(random, start, random.direction(), wanted, 0.22, cell, taken, owner);
        if (length(trunk) < 0.8) {
            continue;
        }
        std::vector<Polyline> parts{trunk};
        if (random.uniform() < 0.25 && trunk.size() > 8) {
            const std::size_t at =
                trunk.size() * static_cast<std::size_t>(random.uniform(30, 70)) / 100;
            const glm::dvec3 along = glm::normalize(trunk[at + 1] - trunk[at - 1]);
            glm::dvec3 across = glm::normalize(glm::cross(along, random.direction()));
            Polyline branch = walk(random, trunk[at], along * 0.5 + across,
                                   random.uniform(0.6, 2.0), 0.22, cell, taken, owner);
            if (branch.size() > 4) {
                parts.push_back(std::move(branch));
            }
        }
        for (const Polyline& part : parts) {
            for (const glm::dvec3& p : part) {
                taken.add(p, owner);
            }
            cell.mitochondria.push_back(part);
        }
        ++cell.mitochondrionCount;
    }

    // Microtubules: nearly straight from the centrosome to the membrane,
    // sliding around the nucleus rather than through it.
    const int wantedTubes =
        std::max(1, static_cast<int>(std::lround(options.microtubules * s * s)));
    const glm::dvec3 away = glm::normalize(cell.centrosome - cell.nucleus.centre);
    for (int t = 0; t < wantedTubes; ++t) {
        // Towards the nucleus only one time in three: the aster opens away
        // from it, and the tubes that meet it slide around it.
        glm::dvec3 d = random.direction();
        if (glm::dot(d, away) < -0.3 && random.uniform() < 0.67) {
            d = random.direction();
        }
        glm::dvec3 p =
            cell.centrosome + 0.15 * glm::dvec3(random.normal(), random.normal(), random.normal());
        Polyline tube{p};
        double alongCortex = 0.0;
        const double cortexLength = random.uniform(0.5, 4.0);
        for (int step = 0; step < 600; ++step) {
            d = glm::normalize(
                d + 0.04 * glm::dvec3(random.normal(), random.normal(), random.normal()));
            glm::dvec3 next = p + STEP * d;
            if (cell.nucleus.distance(next) < 0.35) {
                const glm::dvec3 out = glm::normalize(next - cell.nucleus.centre);
                d = glm::normalize(d - std::min(0.0, glm::dot(d, out)) * out + 0.3 * out);
                next = p + STEP * d;
            }
            // At the cortex a tube bends and runs along the membrane for a
            // while, as microtubules do, instead of ending at first touch.
            if (alongCortex > 0.0) {
                alongCortex += STEP; // every step after the first touch counts
            }
            if (alongCortex > cortexLength) {
                break;
            }
            if (cell.cellDistance(next) > -0.25) {
                alongCortex = std::max(alongCortex, STEP);
                const double h = 0.05;
                const glm::dvec3 normal =
                    glm::normalize(glm::dvec3(cell.cellDistance(p + glm::dvec3(h, 0, 0)) -
                                                  cell.cellDistance(p - glm::dvec3(h, 0, 0)),
                                              cell.cellDistance(p + glm::dvec3(0, h, 0)) -
                                                  cell.cellDistance(p - glm::dvec3(0, h, 0)),
                                              cell.cellDistance(p + glm::dvec3(0, 0, h)) -
                                                  cell.cellDistance(p - glm::dvec3(0, 0, h))));
                d = glm::normalize(d - std::max(0.0, glm::dot(d, normal)) * normal - 0.2 * normal);
                next = p + STEP * d;
                if (cell.cellDistance(next) > -0.2) {
                    break;
                }
            }
            tube.push_back(next);
            p = next;
        }
        if (tube.size() > 5) {
            cell.microtubules.push_back(std::move(tube));
        }
    }

    // Chromatin: soft blobs inside the nucleus for the raw DNA volume.
    for (int k = 0; k < 220; ++k) {
        const glm::dvec3 p =
            cell.nucleus.centre +
            cell.nucleus.radii * 0.9 *
                glm::dvec3(random.uniform(-1, 1), random.uniform(-1, 1), random.uniform(-1, 1));
        if (cell.nucleus.distance(p) < -0.2) {
            cell.chromatin.push_back(
                {p.x, p.y, p.z, random.uniform(0.3, 0.9) * s, random.uniform(0.3, 1.0)});
        }
    }
    return cell;
}

double segmentDistance(glm::dvec3 p, glm::dvec3 a, glm::dvec3 b) {
    const glm::dvec3 ab = b - a;
    const double t = std::clamp(glm::dot(p - a, ab) / std::max(glm::dot(ab, ab), 1e-12), 0.0, 1.0);
    return glm::length(p - (a + t * ab));
}

// The five channels as float intensities before noise: membrane (cytoplasm
// dye filling the cell), nucleus (filled), mitochondria, microtubules, DNA.
enum Channel { MEMBRANE, NUCLEUS, MITOCHONDRIA, MICROTUBULES, DNA, CHANNELS };

struct Rendered {
    std::array<std::shared_ptr<const Volume>, CHANNELS> volumes;
};

// Draws tubes of Gaussian cross-section (sigma = PSF and tube together) along
// polylines, keeping the brightest contribution where tubes cross.
void drawTubes(std::vector<float>& field, glm::ivec3 dims, glm::dvec3 origin, double voxel,
               const std::vector<Polyline>& lines, double sigma, double amplitude) {
    const double reach = 3.0 * sigma;
    for (const Polyline& line : lines) {
        for (std::size_t i = 1; i < line.size(); ++i) {
            const glm::dvec3 a = line[i - 1];
            const glm::dvec3 b = line[i];
            const glm::ivec3 lo = glm::max(
                glm::ivec3(glm::floor((glm::min(a, b) - reach - origin) / voxel)), glm::ivec3(0));
            const glm::ivec3 hi = glm::min(
                glm::ivec3(glm::ceil((glm::max(a, b) + reach - origin) / voxel)), dims - 1);
            for (int z = lo.z; z <= hi.z; ++z) {
                for (int y = lo.y; y <= hi.y; ++y) {
                    for (int x = lo.x; x <= hi.x; ++x) {
                        const glm::dvec3 p = origin + glm::dvec3(x, y, z) * voxel;
                        const double d = segmentDistance(p, a, b);
                        if (d > reach) {
                            continue;
                        }
                        const auto value = static_cast<float>(
                            amplitude * std::exp(-0.5 * d * d / (sigma * sigma)));
                        float& target = field[static_cast<std::size_t>(x) +
                                              static_cast<std::size_t>(dims.x) *
                                                  (static_cast<std::size_t>(y) +
                                                   static_cast<std::size_t>(dims.y) *
                                                       static_cast<std::size_t>(z))];
                        target = std::max(target, value);
                    }
                }
            }
        }
    }
}

Rendered render(const CellModel& cell, const BuiltinCellOptions& options) {
    const auto voxel = static_cast<double>(options.voxelSizeUm);
    const glm::ivec3 dims = glm::ivec3(glm::ceil((cell.boxMax - cell.boxMin) / voxel)) + 1;
    const glm::dvec3 origin = cell.boxMin;
    const std::size_t count = static_cast<std::size_t>(dims.x) * static_cast<std::size_t>(dims.y) *
                              static_cast<std::size_t>(dims.z);
    std::array<std::vector<float>, CHANNELS> field;
    for (auto& f : field) {
        f.assign(count, 0.0f);
    }
    const auto smoothStep = [](double signedDistance, double width) {
        return 1.0 / (1.0 + std::exp(signedDistance / width)); // 1 inside, 0 outside
    };
    detail::parallelFor(static_cast<std::size_t>(dims.z), [&](std::size_t z0, std::size_t z1) {
        for (std::size_t z = z0; z < z1; ++z) {
            for (int y = 0; y < dims.y; ++y) {
                for (int x = 0; x < dims.x; ++x) {
                    const glm::dvec3 p = origin + glm::dvec3(x, y, static_cast<double>(z)) * voxel;
                    const std::size_t i =
                        static_cast<std::size_t>(x) +
                        static_cast<std::size_t>(dims.x) *
                            (static_cast<std::size_t>(y) + static_cast<std::size_t>(dims.y) * z);
                    // 0.8 µm (10 edge widths) from the surface the profile is flat to
                    // 1e-4 of its height, so the waves need not be evaluated there.
                    const double inCell = smoothStep(cell.cellDistance(p, 0.8), 0.08);
                    const double inNucleus = smoothStep(cell.nucleus.distance(p, 0.8), 0.08);
                    field[MEMBRANE][i] =
                        static_cast<float>(130.0 * inCell * (1.0 - 0.35 * inNucleus));
                    field[NUCLEUS][i] = static_cast<float>(160.0 * inNucleus);
                    if (inNucleus > 0.01) {
                        double chromatin = 0.0;
                        for (const auto& blob : cell.chromatin) {
                            const double d2 = glm::dot(p - glm::dvec3(blob[0], blob[1], blob[2]),
                                                       p - glm::dvec3(blob[0], blob[1], blob[2]));
                            chromatin += blob[4] * std::exp(-0.5 * d2 / (blob[3] * blob[3]));
                        }
                        field[DNA][i] = static_cast<float>(
                            inNucleus * (50.0 + 150.0 * std::min(1.0, chromatin)));
                    }
                }
            }
        }
    });
    drawTubes(field[MITOCHONDRIA], dims, origin, voxel, cell.mitochondria, 0.11, 190.0);
    drawTubes(field[MICROTUBULES], dims, origin, voxel, cell.microtubules, 0.09, 150.0);

    // Confocal-like noise: an offset, read noise and shot noise that grows
    // with the signal, then 8-bit quantisation.
    Rendered out;
    const std::array<const char*, CHANNELS> names{"membrane", "nucleus", "mitochondria",
                                                  "microtubules", "dna"};
    for (int c = 0; c < CHANNELS; ++c) {
        auto volume = std::make_shared<Volume>(
            dims, VoxelType::UInt8, glm::vec3(static_cast<float>(voxel)), glm::vec3(origin));
        volume->setName(names[static_cast<std::size_t>(c)]);
        auto& voxels = volume->voxels<std::uint8_t>();
        detail::parallelFor(static_cast<std::size_t>(dims.z), [&](std::size_t z0, std::size_t z1) {
            const std::size_t slice =
                static_cast<std::size_t>(dims.x) * static_cast<std::size_t>(dims.y);
            for (std::size_t z = z0; z < z1; ++z) {
                // One generator per slice and channel: the same noise whatever the thread split.
                Random noise(options.seed ^ (0x5851F42D4C957F2Dull * (z + 1)) ^
                             (static_cast<std::uint64_t>(c) << 56));
                for (std::size_t i = z * slice; i < (z + 1) * slice; ++i) {
                    const auto signal = static_cast<double>(field[static_cast<std::size_t>(c)][i]);
                    const double sigma = std::sqrt(9.0 + 0.6 * signal);
                    voxels[i] = static_cast<std::uint8_t>(std::clamp(
                        std::lround(12.0 + signal + sigma * noise.roughNormal()), 0L, 255L));
                }
            }
        });
        out.volumes[static_cast<std::size_t>(c)] = std::move(volume);
    }
    return out;
}

} // namespace

BuiltinCell makeBuiltinCell(const BuiltinCellOptions& options) {
    if (!(options.voxelSizeUm > 0.0f) || !(options.sizeScale > 0.0f) ||
        !std::isfinite(options.voxelSizeUm) || !std::isfinite(options.sizeScale)) {
        throw ConfigError("built-in cell: voxel size and scale must be positive");
    }
    auto model = std::make_shared<const CellModel>(buildModel(options));
    const glm::dvec3 extent =
        (model->boxMax - model->boxMin) / static_cast<double>(options.voxelSizeUm);
    if (extent.x * extent.y * extent.z > 64.0 * 1024 * 1024) {
        throw ConfigError("built-in cell: " + std::to_string(options.voxelSizeUm) +
                          " µm voxels make a grid above 64 Mvoxel; use larger voxels");
    }

    // The channels are rendered once, by whichever layer asks first.
    struct Lazy {
        std::once_flag once;
        Rendered rendered;
    };
    auto lazy = std::make_shared<Lazy>();
    const BuiltinCellOptions copy = options;
    const std::string key = "builtin-cell/v1/seed=" + std::to_string(options.seed) +
                            "/voxel=" + std::to_string(options.voxelSizeUm) +
                            "/scale=" + std::to_string(options.sizeScale) +
                            "/mito=" + std::to_string(options.mitochondria) +
                            "/tubes=" + std::to_string(options.microtubules);

    BuiltinCell cell;
    cell.manifest.name = "builtin-cell";
    cell.manifest.voxelSizeUm = glm::vec3(options.voxelSizeUm);
    const auto source = [&](int channel) {
        LayerSource s;
        s.kind = SourceKind::Memory;
        s.channel = channel;
        s.memoryKey = key + "/channel=" + std::to_string(channel);
        s.generate = [lazy, model, copy, channel] {
            std::call_once(lazy->once, [&] { lazy->rendered = render(*model, copy); });
            return lazy->rendered.volumes[static_cast<std::size_t>(channel)];
        };
        return s;
    };
    const auto layer = [&](const char* name, LayerKind kind, int channel) {
        LayerSpec spec{name, kind, source(channel), defaultRecipe(kind, SourceKind::Memory)};
        cell.manifest.layers.push_back(std::move(spec));
        return &cell.manifest.layers.back();
    };
    layer("membrane", LayerKind::Surface, MEMBRANE);
    layer("nucleus", LayerKind::Surface, NUCLEUS);
    // The paper's density: about 65 000 centre-line vertices for the
    // mitochondria after up-sampling.
    layer("mitochondria", LayerKind::Fibres, MITOCHONDRIA)->recipe.upsampleUm = 0.011f;
    layer("microtubules", LayerKind::Fibres, MICROTUBULES);
    layer("dna", LayerKind::Volume, DNA);

    BuiltinCellGeometry& g = cell.geometry;
    g.centreUm = glm::vec3(model->membrane.centre);
    g.membraneRadiiUm = glm::vec3(model->membrane.radii);
    g.nucleusCentreUm = glm::vec3(model->nucleus.centre);
    g.nucleusRadiiUm = glm::vec3(model->nucleus.radii);
    g.centrosomeUm = glm::vec3(model->centrosome);
    g.mitochondria = model->mitochondrionCount;
    g.microtubules = static_cast<int>(model->microtubules.size());
    for (const Polyline& line : model->mitochondria) {
        g.mitochondriaLengthUm += length(line);
    }
    return cell;
}

} // namespace marion
