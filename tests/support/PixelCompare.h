#pragma once
// Exact pixel comparisons for the scene properties ("hiding a layer changes
// exactly its pixels", "the same request twice gives identical pixels").

#include <marion/core/Image.h>

#include <cstddef>
#include <cstring>
#include <optional>

namespace marion::test {

[[nodiscard]] inline bool samePixel(const Image& a, const Image& b, int x, int y) {
    return std::memcmp(a.view().pixel(x, y), b.view().pixel(x, y), 4) == 0;
}

// Pixels whose RGBA8 bytes differ between two images of the same size.
[[nodiscard]] inline std::size_t differingPixels(const Image& a, const Image& b) {
    std::size_t count = 0;
    for (int y = 0; y < a.height(); ++y) {
        for (int x = 0; x < a.width(); ++x) {
            count += samePixel(a, b, x, y) ? 0u : 1u;
        }
    }
    return count;
}

struct PixelChanges {
    std::size_t inside = 0;           // changed where the layer covers
    std::optional<int> firstOutsideX; // the first changed pixel it does not cover
    std::optional<int> firstOutsideY;
};

// Where `before` and `after` differ, split by whether `layerAlone` differs
// from `background` there (the pixels the layer covers).
[[nodiscard]] inline PixelChanges changesByCoverage(const Image& before, const Image& after,
                                                    const Image& layerAlone,
                                                    const Image& background) {
    PixelChanges changes;
    for (int y = 0; y < before.height(); ++y) {
        for (int x = 0; x < before.width(); ++x) {
            if (samePixel(before, after, x, y)) {
                continue;
            }
            if (!samePixel(layerAlone, background, x, y)) {
                ++changes.inside;
            } else if (!changes.firstOutsideX) {
                changes.firstOutsideX = x;
                changes.firstOutsideY = y;
            }
        }
    }
    return changes;
}

} // namespace marion::test
