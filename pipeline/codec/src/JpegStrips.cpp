#include "JpegStrips.h"

#include <algorithm>
#include <cstring>
#include <string>

namespace marion::jpeg_strips {
namespace {

constexpr std::uint8_t kMarker = 0xFF;
constexpr std::uint8_t kSoi = 0xD8;
constexpr std::uint8_t kEoi = 0xD9;
constexpr std::uint8_t kSos = 0xDA;
constexpr std::uint8_t kDri = 0xDD;
constexpr std::uint8_t kRst0 = 0xD0;
constexpr std::uint8_t kSof0 = 0xC0; // baseline
constexpr std::uint8_t kSof1 = 0xC1; // extended sequential, Huffman
constexpr unsigned kMaxRestartMcus = 0xFFFF;

// Where the parts of one strip's JPEG are.
struct Layout {
    std::size_t sofHeight = 0; // the frame header's two-byte row count
    std::size_t sos = 0;       // the start-of-scan marker
    std::size_t scan = 0;      // the first byte of entropy-coded data
    std::size_t eoi = 0;       // the end-of-image marker, the last two bytes
};

[[noreturn]] void malformed(std::size_t strip, const std::string& why) {
    throw ImageError("cannot join JPEG strip " + std::to_string(strip) + ": " + why);
}

unsigned readU16(std::span<const std::uint8_t> bytes, std::size_t at) {
    return (unsigned{bytes[at]} << 8U) | unsigned{bytes[at + 1]};
}

// Walks the marker segments from SOI to SOS; everything after SOS up to the
// final EOI is the one scan (TurboJPEG writes baseline, single-scan files).
Layout layoutOf(std::span<const std::uint8_t> jpeg, std::size_t strip) {
    if (jpeg.size() < 4 || jpeg[0] != kMarker || jpeg[1] != kSoi) {
        malformed(strip, "it does not start with SOI");
    }
    Layout layout; // sofHeight stays 0 until a frame header is found
    std::size_t at = 2;
    for (;;) {
        if (at + 4 > jpeg.size() || jpeg[at] != kMarker) {
            malformed(strip, "no marker segment at byte " + std::to_string(at));
        }
        const std::uint8_t marker = jpeg[at + 1];
        const unsigned length = readU16(jpeg, at + 2);
        if (length < 2 || at + 2 + length > jpeg.size()) {
            malformed(strip, "a segment of length " + std::to_string(length) + " at byte " +
                                 std::to_string(at) + " runs past the end");
        }
        if (marker == kSof0 || marker == kSof1) {
            if (length < 8) {
                malformed(strip, "its frame header is too short");
            }
            layout.sofHeight = at + 5; // length (2), precision (1), then rows
        } else if (marker >= 0xC2 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 &&
                   marker != 0xCC) {
            malformed(strip, "it is not a sequential Huffman JPEG");
        } else if (marker == kDri) {
            malformed(strip, "it has a restart interval of its own");
        } else if (marker == kSos) {
            layout.sos = at;
            layout.scan = at + 2 + length;
            break;
        }
        at += 2 + length;
    }
    if (layout.sofHeight == 0) {
        malformed(strip, "it has no frame header before its scan");
    }
    if (jpeg.size() < layout.scan + 2 || jpeg[jpeg.size() - 2] != kMarker ||
        jpeg[jpeg.size() - 1] != kEoi) {
        malformed(strip, "it does not end with EOI after its scan");
    }
    layout.eoi = jpeg.size() - 2;
    return layout;
}

} // namespace

StripPlan planStrips(int width, int height, int mcuWidth, int mcuHeight, int threads,
                     long minPixels) {
    StripPlan plan;
    plan.height = height;
    // Beyond JPEG's 65535 rows or columns TurboJPEG refuses the frame whole.
    if (width <= 0 || height <= 0 || width > 0xFFFF || height > 0xFFFF || mcuWidth <= 0 ||
        mcuHeight <= 0 || threads <= 1) {
        return plan;
    }
    const long mcuColumns = (long{width} + mcuWidth - 1) / mcuWidth;
    const long mcuRows = (long{height} + mcuHeight - 1) / mcuHeight;
    const long pixels = long{width} * height;
    // Rows of MCUs one restart interval can hold.
    const long maxRows = static_cast<long>(kMaxRestartMcus) / mcuColumns;
    if (maxRows == 0) {
        return plan; // a row of MCUs wider than any restart interval
    }
    long wanted = std::min({long{threads}, mcuRows, pixels / std::max(1L, minPixels)});
    wanted = std::max(wanted, 1L);
    long rows = std::min((mcuRows + wanted - 1) / wanted, maxRows);
    const long count = (mcuRows + rows - 1) / rows;
    if (count <= 1) {
        return plan;
    }
    plan.count = static_cast<int>(count);
    plan.height = static_cast<int>(rows * mcuHeight);
    plan.restartMcus = static_cast<unsigned>(rows * mcuColumns);
    return plan;
}

void joinStrips(std::span<const std::span<const std::uint8_t>> strips, int height,
                unsigned restartMcus, std::vector<std::uint8_t>& out) {
    if (strips.size() < 2 || height <= 0 || height > 0xFFFF || restartMcus == 0 ||
        restartMcus > kMaxRestartMcus) {
        throw ImageError("cannot join " + std::to_string(strips.size()) + " JPEG strips into " +
                         std::to_string(height) + " rows with a restart interval of " +
                         std::to_string(restartMcus) + " MCUs");
    }
    const std::span<const std::uint8_t> first = strips[0];
    const Layout head = layoutOf(first, 0);
    std::size_t total = first.size() + 6;
    for (const auto& strip : strips) {
        total += strip.size() + 2;
    }
    out.clear();
    out.reserve(total);
    // The first strip's tables and frame header, with the whole frame's rows,
    // then the restart interval, then its scan header and data.
    out.insert(out.end(), first.begin(), first.begin() + static_cast<std::ptrdiff_t>(head.sos));
    out[head.sofHeight] = static_cast<std::uint8_t>(static_cast<unsigned>(height) >> 8U);
    out[head.sofHeight + 1] = static_cast<std::uint8_t>(static_cast<unsigned>(height) & 0xFFU);
    const std::uint8_t restart[] = {kMarker,
                                    kDri,
                                    0,
                                    4,
                                    static_cast<std::uint8_t>(restartMcus >> 8U),
                                    static_cast<std::uint8_t>(restartMcus & 0xFFU)};
    out.insert(out.end(), std::begin(restart), std::end(restart));
    out.insert(out.end(), first.begin() + static_cast<std::ptrdiff_t>(head.sos),
               first.begin() + static_cast<std::ptrdiff_t>(head.eoi));
    for (std::size_t i = 1; i < strips.size(); ++i) {
        const std::span<const std::uint8_t> strip = strips[i];
        const Layout layout = layoutOf(strip, i);
        // The same tables, frame header (but its rows) and scan header as the
        // first strip's, or its data would not decode with them.
        const bool sameHeaders =
            layout.sofHeight == head.sofHeight && layout.scan == head.scan &&
            std::memcmp(strip.data(), first.data(), head.sofHeight) == 0 &&
            std::memcmp(strip.data() + head.sofHeight + 2, first.data() + head.sofHeight + 2,
                        head.scan - head.sofHeight - 2) == 0;
        if (!sameHeaders) {
            malformed(i, "its tables or headers differ from the first strip's");
        }
        out.push_back(kMarker);
        out.push_back(static_cast<std::uint8_t>(kRst0 + ((i - 1) & 7U)));
        out.insert(out.end(), strip.begin() + static_cast<std::ptrdiff_t>(layout.scan),
                   strip.begin() + static_cast<std::ptrdiff_t>(layout.eoi));
    }
    out.push_back(kMarker);
    out.push_back(kEoi);
}

} // namespace marion::jpeg_strips
