// What the field-of-view steps cost and buy (bench/README.md, "Real cells as
// they come"): the tubeness scale against MitoGraph's skeleton and cell06's
// plate, the cell bound and the seeded watershed against the label field's
// true cells (Dice per cell). Reads ../shared/data; prints Markdown tables.
//
//   marion-field-study [tubeness|bound|watershed|all]
#include <marion/data/FibreFile.h>
#include <marion/data/VolumeFile.h>
#include <marion/processing/CellBound.h>
#include <marion/processing/CellProcessing.h>
#include <marion/processing/ConnectedComponents.h>
#include <marion/processing/FibreProcessing.h>
#include <marion/processing/Gaussian.h>
#include <marion/processing/Segmentation.h>
#include <marion/processing/Skeleton.h>
#include <marion/processing/Threshold.h>
#include <marion/processing/Tubeness.h>

#include <glm/geometric.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace {

using namespace marion;
using Clock = std::chrono::steady_clock;
const std::filesystem::path DATA = MARION_SHARED_DATA_DIR;

double seconds(Clock::time_point since) {
    return std::chrono::duration<double>(Clock::now() - since).count();
}

// Centre-lines as the recipe makes them, with the tubeness gate at `scale`.
FibreSet centreLines(const Volume& volume, float scale, double& tubenessSeconds) {
    const Recipe recipe = defaultRecipe(LayerKind::Fibres, SourceKind::Volume);
    const Volume field = gaussianBlur(volume, recipe.smoothingUm);
    Volume mask = binarize(field, otsuThreshold(field));
    const glm::vec3 v = mask.voxelSizeUm();
    const auto minVoxels = static_cast<std::size_t>(
        std::ceil(double(recipe.minComponentUm3) / (double(v.x) * double(v.y) * double(v.z))));
    mask = removeSmallComponents(mask, minVoxels, Connectivity::Full26);
    tubenessSeconds = 0.0;
    if (scale > 0.0f) {
        const auto start = Clock::now();
        const Volume t = tubeness(field, scale, &mask);
        mask = keepTubes(mask, t, recipe.tubenessMin, 2.0f * scale, minVoxels);
        mask = removeSmallComponents(mask, minVoxels, Connectivity::Full26);
        tubenessSeconds = seconds(start);
    }
    return removeShortFibres(
        traceSkeleton(skeletonize(mask), {.minSpurLengthUm = recipe.minSpurUm}),
        recipe.minLengthUm);
}

double plateRun(const FibreSet& fibres) {
    double longest = 0.0;
    for (std::size_t f = 0; f < fibres.fibreCount(); ++f) {
        const auto p = fibres.fibrePoints(f);
        std::size_t start = 0;
        double arc = 0.0;
        for (std::size_t k = 0; k <= p.size(); ++k) {
            const bool in = k < p.size() && p[k].z > 34.5f * 0.29f && p[k].z < 37.5f * 0.29f;
            if (in && k > start) {
                arc += double(glm::distance(p[k - 1], p[k]));
            }
            if (!in) {
                if (k > start + 1) {
                    const double chord = double(glm::distance(p[start], p[k - 1]));
                    longest = chord >= 0.9 * arc ? std::max(longest, chord) : longest;
                }
                start = k + 1;
                arc = 0.0;
            }
        }
    }
    return longest;
}

double outsideFraction(const FibreSet& fibres, const CellBound& cell) {
    double out = 0.0, total = 0.0;
    for (std::size_t f = 0; f < fibres.fibreCount(); ++f) {
        const auto p = fibres.fibrePoints(f);
        for (std::size_t k = 1; k < p.size(); ++k) {
            const double l = double(glm::distance(p[k - 1], p[k]));
            total += l;
            out += cell.contains(0.5f * (p[k - 1] + p[k])) ? 0.0 : l;
        }
    }
    return total > 0.0 ? out / total : 0.0;
}

void tubenessStudy() {
    const auto mitoGraphStack = DATA / "mitograph-samples/020714_1_61.tif";
    const auto cell06 = DATA / "allen-hipsc-cell06/cell06.ome.tif";
    if (!std::filesystem::exists(mitoGraphStack) || !std::filesystem::exists(cell06)) {
        std::printf("tubeness: shared data absent, skipped\n");
        return;
    }
    Volume mg = readVolumeChannel(mitoGraphStack);
    mg.setVoxelSizeUm({0.056f, 0.056f, 0.2f});
    const double reference =
        readFibres(DATA / "mitograph-samples/020714_1_61_skeleton.vtk").totalLength();
    Volume mito = readVolumeChannel(cell06, 2);
    mito.setVoxelSizeUm({0.0541f, 0.0541f, 0.29f});
    // The membrane, for what lies outside it (margin 0: the surface itself).
    const Manifest manifest = parseManifest(
        R"({"name": "c", "voxel_size_um": [0.0541, 0.0541, 0.29], "layers": [{"name": "membrane",
            "kind": "surface", "source": {"volume": ")" +
            cell06.string() + R"(", "channel": 0}}]})",
        cell06.parent_path(), "study.json");
    const CellBound membrane(*processCell(manifest)->layers[0].mesh, 0.0f);
    std::printf("\n### Tubeness scale (tubeness_min 0.1)\n\n"
                "| tubeness_um | MitoGraph 020714: length | vs MitoGraph | tubeness s | "
                "cell06: length | outside membrane | longest plate run | tubeness s |\n"
                "|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for (const float scale : {0.0f, 0.06f, 0.08f, 0.1f, 0.12f, 0.15f, 0.2f}) {
        double mgSeconds = 0.0, cellSeconds = 0.0;
        const FibreSet a = centreLines(mg, scale, mgSeconds);
        const FibreSet b = centreLines(mito, scale, cellSeconds);
        std::printf("| %s | %.1f µm | %+.0f %% | %.2f | %.0f µm | %.1f %% | %.1f µm | %.2f |\n",
                    scale > 0.0f ? std::to_string(scale).substr(0, 4).c_str() : "off",
                    a.totalLength(), 100.0 * (a.totalLength() / reference - 1.0), mgSeconds,
                    b.totalLength(), 100.0 * outsideFraction(b, membrane), plateRun(b),
                    cellSeconds);
    }
    std::printf("\nMitoGraph's own skeleton: %.1f µm.\n", reference);
}

void boundStudy() {
    const auto folder = DATA / "allen-hipsc-cell06";
    if (!std::filesystem::exists(folder)) {
        std::printf("bound: shared data absent, skipped\n");
        return;
    }
    const std::string stack = (folder / "cell06.ome.tif").string();
    std::printf("\n### cell06 with and without \"cell\" (cold, no cache)\n\n"
                "| manifest | membrane s | nucleus s | mitochondria s | microtubules s | dna s | "
                "total s | mitochondria µm |\n|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for (const bool bounded : {false, true}) {
        const Manifest manifest = parseManifest(
            std::string(R"({"name": "cell06", )") + (bounded ? R"("cell": "membrane", )" : "") +
                R"("voxel_size_um": [0.0541, 0.0541, 0.29], "layers": [
            {"name": "membrane", "kind": "surface", "source": {"volume": ")" +
                stack + R"(", "channel": 0}},
            {"name": "nucleus", "kind": "surface", "source": {"volume": ")" +
                stack + R"(", "channel": 1}},
            {"name": "mitochondria", "kind": "fibres", "source": {"volume": ")" +
                stack + R"(", "channel": 2}},
            {"name": "microtubules", "kind": "fibres", "source": {"fibres": ")" +
                (folder / "tub_seg_skeleton.vtk").string() + R"(", "units": "voxel"}},
            {"name": "dna", "kind": "volume", "source": {"volume": ")" +
                stack + R"(", "channel": 3}}]})",
            folder, "study.json");
        CellReport report;
        const auto cell = processCell(manifest, nullptr, &report);
        std::printf("| %s |", bounded ? "\"cell\": \"membrane\"" : "no cell");
        for (const LayerReport& layer : report.layers) {
            std::printf(" %.2f |", layer.seconds);
        }
        std::printf(" %.2f | %.0f |\n", report.seconds,
                    cell->find("mitochondria")->fibres->totalLength());
    }
    // Margin: what lies outside the membrane (margin 0) per margin.
    const Manifest membraneOnly = parseManifest(
        R"({"name": "c", "voxel_size_um": [0.0541, 0.0541, 0.29], "layers": [{"name": "membrane",
            "kind": "surface", "source": {"volume": ")" +
            stack + R"(", "channel": 0}}]})",
        folder, "study.json");
    const auto membrane = processCell(membraneOnly);
    const CellBound surface(*membrane->layers[0].mesh, 0.0f);
    double unused = 0.0;
    Volume mito = readVolumeChannel(folder / "cell06.ome.tif", 2);
    mito.setVoxelSizeUm({0.0541f, 0.0541f, 0.29f});
    const FibreSet lines =
        smoothFibres(resampleFibres(centreLines(mito, 0.1f, unused), 0.03f), 0.1f);
    std::printf("\n### within_margin_um and the excursion limit (cell06 mitochondria, "
                "membrane bound)\n\n"
                "| margin | excursion limit | bound fill s | clip s | kept | outside the "
                "membrane |\n|---:|---:|---:|---:|---:|---:|\n");
    for (const float margin : {0.0f, 0.1f, 0.3f, 0.5f}) {
        for (const float times : {1.0f, 2.0f, 3.0f, 1.0e9f}) {
            if (margin == 0.0f && times != 1.0e9f) {
                continue; // no margin to stray into
            }
            const float excursion = times * margin;
            const auto start = Clock::now();
            const CellBound bound(*membrane->layers[0].mesh, margin, excursion);
            const double fill = seconds(start);
            const auto clipStart = Clock::now();
            ClipReport report;
            const FibreSet kept = bound.clip(lines, &report);
            char limit[16];
            std::snprintf(limit, sizeof limit, times < 1.0e8f ? "%.1f" : "none", double(excursion));
            std::printf("| %.1f | %s | %.2f | %.3f | %.1f %% | %.2f %% |\n", double(margin), limit,
                        fill, seconds(clipStart), 100.0 * report.keptFraction,
                        100.0 * outsideFraction(kept, surface));
        }
    }
}

void watershedStudy() {
    const auto cellsFile = DATA / "allen-aicsimage-labels/input_1_cellWholeIndex.tiff";
    const auto nucleiFile = DATA / "allen-aicsimage-labels/input_2_nucWholeIndex.tiff";
    if (!std::filesystem::exists(cellsFile)) {
        std::printf("watershed: shared data absent, skipped\n");
        return;
    }
    Volume labels = readVolumeChannel(cellsFile);
    Volume nuclei = readVolumeChannel(nucleiFile);
    const glm::vec3 voxel(0.108f, 0.108f, 0.29f);
    labels.setVoxelSizeUm(voxel);
    nuclei.setVoxelSizeUm(voxel);
    const Volume mask = binarize(labels, 0.0);
    const ComponentLabels nucleusMask =
        labelComponents(binarize(nuclei, 0.0), Connectivity::Full26);
    const ComponentLabels nucleusLabels = instanceLabels(nuclei, mask);
    std::printf("\n### Seeded watershed on the 30-cell label field (all cells as one mask, "
                "seeds: the nuclei)\n\n| seeds | field | seeds | s | median Dice | mean Dice | "
                "cells with Dice > 0.9 |\n|---|---|---:|---:|---:|---:|---:|\n");
    for (const bool byLabel : {false, true}) {
        for (const WatershedField field : {WatershedField::Distance, WatershedField::Intensity}) {
            const ComponentLabels& seeds = byLabel ? nucleusLabels : nucleusMask;
            const auto start = Clock::now();
            // The field has no membrane channel: flooding the binary mask by
            // "intensity" is a geodesic flood from the seeds.
            const ComponentLabels regions = seededWatershed(mask, seeds, field, &mask);
            const double time = seconds(start);
            // Per true cell: the region it overlaps most, and their Dice.
            std::map<std::pair<std::uint32_t, std::uint32_t>, std::size_t> overlap;
            std::map<std::uint32_t, std::size_t> truth;
            for (std::size_t i = 0; i < regions.labels.size(); ++i) {
                const auto t = static_cast<std::uint32_t>(labels.voxels<std::uint16_t>()[i]);
                if (t != 0) {
                    ++truth[t];
                    ++overlap[{t, regions.labels[i]}];
                }
            }
            std::vector<double> dice;
            for (const auto& [t, size] : truth) {
                std::size_t best = 0;
                std::uint32_t region = 0;
                for (const auto& [key, count] : overlap) {
                    if (key.first == t && count > best && key.second != 0) {
                        best = count;
                        region = key.second;
                    }
                }
                dice.push_back(
                    region == 0 ? 0.0 : 2.0 * double(best) / double(size + regions.sizes[region]));
            }
            std::sort(dice.begin(), dice.end());
            double mean = 0.0;
            std::size_t good = 0;
            for (const double d : dice) {
                mean += d / double(dice.size());
                good += d > 0.9 ? 1 : 0;
            }
            std::printf("| %s | %s | %zu | %.1f | %.3f | %.3f | %zu of %zu |\n",
                        byLabel ? "label objects" : "mask components",
                        field == WatershedField::Distance ? "distance" : "geodesic", seeds.count(),
                        time, dice[dice.size() / 2], mean, good, dice.size());
        }
    }
}

} // namespace

int main(int argc, char** argv) {
    spdlog::set_level(spdlog::level::warn);
    const std::string what = argc > 1 ? argv[1] : "all";
    if (what == "tubeness" || what == "all") {
        tubenessStudy();
    }
    if (what == "bound" || what == "all") {
        boundStudy();
    }
    if (what == "watershed" || what == "all") {
        watershedStudy();
    }
    return 0;
}
