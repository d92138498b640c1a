#pragma once
// How JpegEncoder encodes one frame in several pieces at once: the frame is
// cut into horizontal strips of whole MCU rows, each strip is encoded as a
// JPEG of its own, and the strips' entropy-coded data are joined into one
// baseline JPEG whose restart interval is one strip (JPEG's restart markers,
// ITU T.81 §B.2.4.4 and §F.1.2.3: at a marker the decoder resets its DC
// predictions and drops the bit padding, which is where a strip's encode
// started and ended). The pixels decode exactly as a one-piece encode's; the
// file grows by 6 bytes for the restart interval and 2 per strip boundary.

#include <marion/core/Error.h>

#include <cstdint>
#include <span>
#include <vector>

namespace marion::jpeg_strips {

struct StripPlan {
    int count = 1;            // strips; 1: encode in one piece
    int height = 0;           // rows per strip (a multiple of the MCU height); the last may be less
    unsigned restartMcus = 0; // MCUs per strip: the restart interval
};

// Cuts a width x height frame of the given MCU size into at most `threads`
// strips of at least `minPixels` pixels each, more only where one strip
// would hold more MCUs than a restart interval can count (65535).
[[nodiscard]] StripPlan planStrips(int width, int height, int mcuWidth, int mcuHeight, int threads,
                                   long minPixels);

// Joins `strips` (TurboJPEG's baseline JPEGs of the plan's strips, top to
// bottom, made with the same settings) into `out`, a JPEG of `height` rows.
// Throws ImageError when a strip is not the JPEG the plan expects.
void joinStrips(std::span<const std::span<const std::uint8_t>> strips, int height,
                unsigned restartMcus, std::vector<std::uint8_t>& out);

} // namespace marion::jpeg_strips
