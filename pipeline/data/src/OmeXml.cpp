#include "OmeXml.h"

#include <marion/core/Error.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <limits>
#include <pugixml.hpp>

namespace marion::detail {
namespace {

[[noreturn]] void fail(const std::string& file, const std::string& why) {
    throw DataFileError(file, "OME-XML", why);
}

// Schema versions differ in namespace (2008-02 .. 2016-06) and writers in
// prefixes ("ome:Pixels"), so elements are compared by the name after ':'.
std::string_view localName(const pugi::xml_node& node) {
    const std::string_view name = node.name();
    const std::size_t colon = name.rfind(':');
    return colon == std::string_view::npos ? name : name.substr(colon + 1);
}

pugi::xml_node firstChild(const pugi::xml_node& parent, std::string_view name) {
    for (const pugi::xml_node& child : parent.children()) {
        if (child.type() == pugi::node_element && localName(child) == name) {
            return child;
        }
    }
    return {};
}

std::vector<pugi::xml_node> children(const pugi::xml_node& parent, std::string_view name) {
    std::vector<pugi::xml_node> found;
    for (const pugi::xml_node& child : parent.children()) {
        if (child.type() == pugi::node_element && localName(child) == name) {
            found.push_back(child);
        }
    }
    return found;
}

std::string_view trimmed(std::string_view text) {
    const std::size_t first = text.find_first_not_of(" \t\r\n");
    if (first == std::string_view::npos) {
        return {};
    }
    return text.substr(first, text.find_last_not_of(" \t\r\n") - first + 1);
}

// The integer attribute `name` of `element` in [low, high]; `fallback` when
// absent, or a DataFileError when absent and required.
std::int64_t integerAttribute(const pugi::xml_node& element, const char* name,
                              std::optional<std::int64_t> fallback, std::int64_t low,
                              std::int64_t high, const std::string& file) {
    const pugi::xml_attribute attribute = element.attribute(name);
    const std::string where = std::string(localName(element)) + " " + name;
    if (!attribute) {
        if (!fallback) {
            fail(file, std::string(localName(element)) + " has no " + name + " attribute");
        }
        return *fallback;
    }
    const std::string_view text = trimmed(attribute.value());
    std::int64_t value = 0;
    const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (error != std::errc() || end != text.data() + text.size()) {
        fail(file, where + "=\"" + attribute.value() + "\" is not an integer");
    }
    if (value < low || value > high) {
        fail(file, where + "=" + std::to_string(value) + " is outside " + std::to_string(low) +
                       " .. " + std::to_string(high));
    }
    return value;
}

// Micrometres per unit of the OME UnitsLength enumeration, or nullopt for the
// non-physical "pixel" and "reference frame".
std::optional<double> micrometresPer(std::string_view unit, const std::string& where,
                                     const std::string& file) {
    struct Unit {
        std::string_view name;
        double micrometres;
    };
    // µm appears as U+00B5 (the schema's spelling) or U+03BC; Å as U+00C5 or
    // U+212B. "um" and "micron" are not in the schema but some writers use them.
    static constexpr Unit UNITS[] = {{"m", 1e6},      {"dm", 1e5},         {"cm", 1e4},
                                     {"mm", 1e3},     {"\xC2\xB5m", 1.0},  {"\xCE\xBCm", 1.0},
                                     {"um", 1.0},     {"micron", 1.0},     {"nm", 1e-3},
                                     {"pm", 1e-6},    {"\xC3\x85", 1e-4},  {"\xE2\x84\xAB", 1e-4},
                                     {"in", 25400.0}, {"ft", 304800.0},    {"yd", 914400.0},
                                     {"thou", 25.4},  {"pt", 25400.0 / 72}};
    for (const Unit& known : UNITS) {
        if (known.name == unit) {
            return known.micrometres;
        }
    }
    if (unit == "pixel" || unit == "reference frame") {
        return std::nullopt;
    }
    fail(file, where + "=\"" + std::string(unit) + "\" is not a length unit Marion converts");
}

std::optional<float> physicalSize(const pugi::xml_node& pixels, const char* axis,
                                  const std::string& file) {
    const std::string name = std::string("PhysicalSize") + axis;
    const pugi::xml_attribute attribute = pixels.attribute(name.c_str());
    if (!attribute) {
        return std::nullopt;
    }
    const std::string_view text = trimmed(attribute.value());
    double value = 0.0;
    const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (error != std::errc() || end != text.data() + text.size()) {
        fail(file, "Pixels " + name + "=\"" + attribute.value() + "\" is not a number");
    }
    const std::string unitName = name + "Unit";
    const pugi::xml_attribute unit = pixels.attribute(unitName.c_str());
    // The schema's default unit is µm.
    const std::optional<double> scale =
        unit ? micrometresPer(trimmed(unit.value()), "Pixels " + unitName, file) : 1.0;
    if (!scale) {
        return std::nullopt;
    }
    const auto micrometres = static_cast<float>(value * *scale);
    if (!std::isfinite(micrometres) || micrometres < std::numeric_limits<float>::min()) {
        fail(file, "Pixels " + name + "=\"" + attribute.value() +
                       "\" is not a finite positive size in micrometres");
    }
    return micrometres;
}

constexpr std::int64_t MAX_INT = std::numeric_limits<int>::max();

OmeTiffData readTiffData(const pugi::xml_node& element, const std::string& file) {
    OmeTiffData data;
    data.hasIfd = static_cast<bool>(element.attribute("IFD"));
    data.ifd = integerAttribute(element, "IFD", 0, 0, MAX_INT, file);
    if (element.attribute("PlaneCount")) {
        data.planeCount = integerAttribute(element, "PlaneCount", 0, 0, MAX_INT, file);
    }
    data.firstZ = static_cast<int>(integerAttribute(element, "FirstZ", 0, 0, MAX_INT, file));
    data.firstC = static_cast<int>(integerAttribute(element, "FirstC", 0, 0, MAX_INT, file));
    data.firstT = static_cast<int>(integerAttribute(element, "FirstT", 0, 0, MAX_INT, file));
    // A UUID naming another file is a multi-file OME-TIFF (one file per
    // channel or time point, metadata in each).
    const pugi::xml_node uuid = firstChild(element, "UUID");
    const pugi::xml_attribute fileName = uuid ? uuid.attribute("FileName") : pugi::xml_attribute();
    if (fileName && std::string_view(fileName.value()) != std::string_view() &&
        std::filesystem::path(fileName.value()).filename() !=
            std::filesystem::path(file).filename()) {
        fail(file, std::string("TiffData puts planes in another file (\"") + fileName.value() +
                       "\"); multi-file OME-TIFF is not supported");
    }
    return data;
}

bool startsLikeXml(std::string_view text) {
    return text.starts_with("<?xml") || text.starts_with("<OME") || text.starts_with("<ome:");
}

} // namespace

std::optional<OmePixels> parseOmeXml(std::string_view description, const std::string& file) {
    const std::string_view text = trimmed(description);
    if (!text.starts_with('<')) {
        return std::nullopt;
    }
    pugi::xml_document document;
    const pugi::xml_parse_result parsed =
        document.load_buffer(text.data(), text.size(), pugi::parse_default, pugi::encoding_utf8);
    if (!parsed) {
        if (startsLikeXml(text)) {
            fail(file, std::string("ImageDescription does not parse as XML: ") +
                           parsed.description() + " at character " + std::to_string(parsed.offset));
        }
        return std::nullopt;
    }
    const pugi::xml_node root = document.document_element();
    if (localName(root) != "OME") {
        return std::nullopt;
    }
    if (firstChild(root, "BinaryOnly")) {
        fail(file, "metadata is in a companion file (BinaryOnly), which Marion does not read");
    }
    const std::vector<pugi::xml_node> images = children(root, "Image");
    if (images.empty()) {
        fail(file, "OME has no Image element");
    }
    const pugi::xml_node element = firstChild(images.front(), "Pixels");
    if (!element) {
        fail(file, "the first Image has no Pixels element");
    }

    OmePixels pixels;
    pixels.imageCount = static_cast<int>(images.size());
    pixels.sizeX = integerAttribute(element, "SizeX", std::nullopt, 1, MAX_INT, file);
    pixels.sizeY = integerAttribute(element, "SizeY", std::nullopt, 1, MAX_INT, file);
    pixels.sizeZ =
        static_cast<int>(integerAttribute(element, "SizeZ", std::nullopt, 1, MAX_INT, file));
    pixels.sizeC =
        static_cast<int>(integerAttribute(element, "SizeC", std::nullopt, 1, MAX_INT, file));
    pixels.sizeT =
        static_cast<int>(integerAttribute(element, "SizeT", std::nullopt, 1, MAX_INT, file));
    pixels.dimensionOrder = trimmed(element.attribute("DimensionOrder").value());
    std::string axes = pixels.dimensionOrder.size() == 5 ? pixels.dimensionOrder.substr(2) : "";
    std::sort(axes.begin(), axes.end());
    if (!pixels.dimensionOrder.starts_with("XY") || axes != "CTZ") {
        fail(file, "Pixels DimensionOrder=\"" + pixels.dimensionOrder +
                       "\" is not XY followed by Z, C and T in some order");
    }
    pixels.type = trimmed(element.attribute("Type").value());
    if (pixels.type.empty()) {
        fail(file, "Pixels has no Type attribute");
    }
    pixels.physicalSizeUm = {physicalSize(element, "X", file), physicalSize(element, "Y", file),
                             physicalSize(element, "Z", file)};
    for (const pugi::xml_node& channel : children(element, "Channel")) {
        pixels.channelNames.emplace_back(channel.attribute("Name").value());
    }
    for (const pugi::xml_node& data : children(element, "TiffData")) {
        pixels.tiffData.push_back(readTiffData(data, file));
    }
    return pixels;
}

std::vector<int> planeIfds(const OmePixels& pixels, int samplesPerPage, int pageCount,
                           const std::string& file) {
    if (pixels.sizeC % samplesPerPage != 0) {
        fail(file, "Pixels SizeC=" + std::to_string(pixels.sizeC) +
                       " is not a multiple of the pages' " + std::to_string(samplesPerPage) +
                       " samples per pixel");
    }
    const int channelPlanes = pixels.sizeC / samplesPerPage;
    const std::int64_t planes =
        std::int64_t{pixels.sizeZ} * channelPlanes * std::int64_t{pixels.sizeT};
    if (planes > pageCount) {
        fail(file, "Pixels SizeZ x SizeC x SizeT = " + std::to_string(pixels.sizeZ) + " x " +
                       std::to_string(channelPlanes) + " x " + std::to_string(pixels.sizeT) +
                       " planes, but the file has only " + std::to_string(pageCount) + " pages");
    }

    // DimensionOrder lists the axes fastest first after XY: a plane's index is
    // a0 + n0 * (a1 + n1 * a2). Coordinates are kept as {z, c, t}.
    const std::string_view order = std::string_view(pixels.dimensionOrder).substr(2);
    const auto slot = [](char axis) -> std::size_t {
        return axis == 'Z' ? 0 : axis == 'C' ? 1 : 2;
    };
    const std::array<std::int64_t, 3> extents = {pixels.sizeZ, channelPlanes, pixels.sizeT};
    const std::int64_t n0 = extents[slot(order[0])];
    const std::int64_t n1 = extents[slot(order[1])];
    const auto planeOf = [&](const std::array<std::int64_t, 3>& zct) {
        return zct[slot(order[0])] + n0 * (zct[slot(order[1])] + n1 * zct[slot(order[2])]);
    };

    std::vector<int> ifds(
        static_cast<std::size_t>(pixels.sizeZ) * static_cast<std::size_t>(channelPlanes), -1);
    std::vector<OmeTiffData> blocks = pixels.tiffData;
    if (blocks.empty()) {
        blocks.emplace_back(); // no TiffData: the planes are the pages, in order
    }
    std::int64_t mapped = 0;
    for (const OmeTiffData& block : blocks) {
        if (block.firstZ >= pixels.sizeZ || block.firstC >= channelPlanes ||
            block.firstT >= pixels.sizeT) {
            fail(file, "TiffData FirstZ/FirstC/FirstT = " + std::to_string(block.firstZ) + "/" +
                           std::to_string(block.firstC) + "/" + std::to_string(block.firstT) +
                           " lies outside the Pixels sizes");
        }
        const std::int64_t first = planeOf({block.firstZ, block.firstC, block.firstT});
        // OME-TIFF spec: PlaneCount defaults to 1 when IFD is given, else to
        // every IFD (here: every plane from the first one on).
        const std::int64_t count = block.planeCount ? *block.planeCount
                                   : block.hasIfd   ? 1
                                                    : planes - first;
        if (first + count > planes) {
            fail(file, "TiffData IFD=" + std::to_string(block.ifd) +
                           " PlaneCount=" + std::to_string(count) + " runs past the " +
                           std::to_string(planes) + " planes of Pixels");
        }
        if (block.ifd + count > pageCount) {
            fail(file, "TiffData IFD=" + std::to_string(block.ifd) +
                           " PlaneCount=" + std::to_string(count) + " points past page " +
                           std::to_string(pageCount - 1) + ", the file's last");
        }
        // Each plane is in one block; more would be a malformed file, and
        // unbounded work for a crafted one.
        mapped += count;
        if (mapped > planes) {
            fail(file, "TiffData elements map more than the " + std::to_string(planes) +
                           " planes of Pixels");
        }
        for (std::int64_t k = 0; k < count; ++k) {
            const std::int64_t plane = first + k;
            const std::array<std::int64_t, 3> along = {plane % n0, (plane / n0) % n1,
                                                       plane / (n0 * n1)};
            std::array<std::int64_t, 3> zct{};
            for (std::size_t i = 0; i < 3; ++i) {
                zct[slot(order[i])] = along[i];
            }
            if (zct[2] == 0) {
                ifds[static_cast<std::size_t>(zct[1] * pixels.sizeZ + zct[0])] =
                    static_cast<int>(block.ifd + k);
            }
        }
    }
    for (std::size_t i = 0; i < ifds.size(); ++i) {
        if (ifds[i] < 0) {
            const auto z = static_cast<int>(i % static_cast<std::size_t>(pixels.sizeZ));
            const auto c = static_cast<int>(i / static_cast<std::size_t>(pixels.sizeZ));
            fail(file, "no TiffData maps plane Z=" + std::to_string(z) + " C=" + std::to_string(c) +
                           " T=0 to a page");
        }
    }
    return ifds;
}

} // namespace marion::detail
