#include <marion/core/Error.h>
#include <marion/processing/Threshold.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace marion {

double otsuThreshold(const Volume& volume, int bins) {
    if (bins < 2) {
        throw DataError("Otsu's threshold needs at least 2 histogram bins");
    }
    const ValueRange range = volume.valueRange();
    if (!(range.max > range.min)) {
        return range.min;
    }
    // Integer data with a narrow range: one bin per value, so the threshold
    // falls exactly between two occurring values.
    const bool integer = volume.type() != VoxelType::Float32;
    const double span = range.max - range.min;
    const bool exact = integer && span + 1.0 <= bins;
    const auto binCount = static_cast<std::size_t>(exact ? span + 1.0 : double(bins));
    const double scale = exact ? 1.0 : static_cast<double>(binCount) / span;
    std::vector<std::uint64_t> histogram(binCount, 0);
    volume.visit([&](const auto& voxels) {
        voxels.forEachBlock([&](auto block, std::size_t) {
            for (const auto v : block) {
                const auto bin =
                    static_cast<std::size_t>((static_cast<double>(v) - range.min) * scale);
                ++histogram[std::min(bin, binCount - 1)];
            }
        });
    });

    double total = 0.0;
    double weightedTotal = 0.0;
    for (std::size_t b = 0; b < binCount; ++b) {
        total += static_cast<double>(histogram[b]);
        weightedTotal += static_cast<double>(b) * static_cast<double>(histogram[b]);
    }
    double background = 0.0;
    double weightedBackground = 0.0;
    double best = -1.0;
    std::size_t bestBin = 0;
    for (std::size_t b = 0; b + 1 < binCount; ++b) {
        background += static_cast<double>(histogram[b]);
        weightedBackground += static_cast<double>(b) * static_cast<double>(histogram[b]);
        const double foreground = total - background;
        if (background == 0.0 || foreground == 0.0) {
            continue;
        }
        const double meanBack = weightedBackground / background;
        const double meanFore = (weightedTotal - weightedBackground) / foreground;
        const double between =
            background * foreground * (meanBack - meanFore) * (meanBack - meanFore);
        if (between > best) {
            best = between;
            bestBin = b;
        }
    }
    // The upper edge of the background's last bin: for one bin per value
    // that is the largest background value itself.
    return exact ? range.min + static_cast<double>(bestBin)
                 : range.min + static_cast<double>(bestBin + 1) / scale;
}

Volume binarize(const Volume& volume, double value) {
    Volume mask(volume.dims(), VoxelType::UInt8, volume.voxelSizeUm(), volume.originUm());
    mask.setName(volume.name());
    auto& out = mask.voxels<std::uint8_t>();
    volume.visit([&](const auto& voxels) {
        voxels.forEachBlock([&](auto block, std::size_t first) {
            for (std::size_t i = 0; i < block.size(); ++i) {
                out[first + i] = static_cast<double>(block[i]) > value ? 1 : 0;
            }
        });
    });
    return mask;
}

std::size_t countNonZero(const Volume& volume) noexcept {
    std::size_t count = 0;
    volume.visit([&count](const auto& voxels) {
        voxels.forEachBlock([&count](auto block, std::size_t) {
            for (const auto v : block) {
                count += v != 0 ? 1 : 0;
            }
        });
    });
    return count;
}

} // namespace marion
