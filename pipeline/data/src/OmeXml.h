#pragma once
// OME-XML as OME-TIFF writers put it in the first page's ImageDescription
// (OME data model, https://docs.openmicroscopy.org/ome-model/latest/): the
// first Image's Pixels, Channel and TiffData elements. Element names are
// matched by local name, so every schema version and namespace prefix reads.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace marion::detail {

struct OmeTiffData {
    std::int64_t ifd = 0;
    std::optional<std::int64_t> planeCount; // absent: see OmePixels::planeIfds
    bool hasIfd = false;
    int firstZ = 0;
    int firstC = 0;
    int firstT = 0;
};

struct OmePixels {
    std::int64_t sizeX = 0;
    std::int64_t sizeY = 0;
    int sizeZ = 1;
    int sizeC = 1;
    int sizeT = 1;
    std::string dimensionOrder; // "XYZCT", "XYCZT", ...
    std::string type;           // "uint8", "uint16", "float", ...
    // PhysicalSizeX/Y/Z in µm; nullopt when absent or given in pixels.
    std::array<std::optional<float>, 3> physicalSizeUm;
    std::vector<std::string> channelNames; // one per Channel element
    std::vector<OmeTiffData> tiffData;
    int imageCount = 1; // Image elements in the document; only the first is read
};

// The first Image's Pixels when `description` is XML whose root element is
// OME, nullopt for any other description. Throws DataFileError(file,
// "OME-XML", why) for a description that starts like XML ("<?xml", "<OME")
// but does not parse (read as a plain z-stack, its channels would silently
// become z), a missing or malformed element or attribute, an unknown unit,
// metadata in a companion file (BinaryOnly) or planes in another file (UUID
// FileName).
[[nodiscard]] std::optional<OmePixels> parseOmeXml(std::string_view description,
                                                   const std::string& file);

// The IFD of every plane of time point 0, indexed channelPlane * sizeZ + z,
// where channelPlane counts the pages of one z (sizeC / samplesPerPage).
// Throws DataFileError when the planes do not fit the page count, a TiffData
// points past the last page, or a plane has no page.
[[nodiscard]] std::vector<int> planeIfds(const OmePixels& pixels, int samplesPerPage, int pageCount,
                                         const std::string& file);

} // namespace marion::detail
