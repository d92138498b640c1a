#include "VoxelRows.h"
#include "ZarrCodecs.h"
#include "ZarrReader.h"

#include <marion/core/Error.h>
#include <marion/core/FileIo.h>
#include <marion/core/Parallel.h>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

// OME-NGFF: https://ngff.openmicroscopy.org/0.4/ and /0.5/; Zarr v2:
// https://zarr-specs.readthedocs.io/en/latest/v2/v2.0.html; Zarr v3 and its
// sharding codec: https://zarr-specs.readthedocs.io/en/latest/v3/core/ and
// .../v3/codecs/sharding-indexed/.

namespace marion::detail {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using zarr::BytesCodec;

// Metadata is a few KiB; a larger file is not Zarr metadata.
constexpr std::uintmax_t MAX_METADATA_BYTES = std::uintmax_t{16} << 20;
// No chunk decodes to more than this (typical chunks are 1-64 MiB), so a
// corrupt chunk shape never makes the reader allocate more.
constexpr double MAX_CHUNK_BYTES = 1024.0 * 1024.0 * 1024.0;
// Chunks (or shard entries) one read visits: 4 Mi is 64^3 chunks over a
// 2^40-voxel image, far beyond Volume::MAX_VOXELS.
constexpr double MAX_CHUNKS = 4.0 * 1024.0 * 1024.0;
constexpr std::int64_t MAX_CHANNELS = 1 << 16;
constexpr std::size_t MAX_LEVELS = 64;
constexpr std::uint64_t EMPTY_SHARD_ENTRY = std::numeric_limits<std::uint64_t>::max();

std::string join(const std::string& where, const std::string& key) {
    return where.empty() ? key : where + "." + key;
}

std::string item(const std::string& where, std::size_t index) {
    return where + "[" + std::to_string(index) + "]";
}

std::string listed(std::span<const std::int64_t> values) {
    std::string out = "(";
    for (std::size_t i = 0; i < values.size(); ++i) {
        out += (i > 0 ? ", " : "") + std::to_string(values[i]);
    }
    return out + ")";
}

std::string plural(std::size_t count, const char* one, const char* many) {
    return std::to_string(count) + " " + (count == 1 ? one : many);
}

// One JSON metadata file, read whole, with accessors whose errors name the
// file and the member ("multiscales[0].axes[2].unit").
class Metadata {
public:
    // Throws DataFileError when `file` is missing, too large or not JSON,
    // IoError when it cannot be read.
    explicit Metadata(fs::path file)
        : mFile(std::move(file)) {
        std::error_code error;
        const fs::file_status status = fs::status(mFile, error);
        if (status.type() == fs::file_type::not_found) {
            fail("metadata", "missing");
        }
        if (fs::is_directory(status)) {
            fail("metadata", "is a folder, not a metadata file");
        }
        const std::uintmax_t size = fs::file_size(mFile, error);
        if (!error && size > MAX_METADATA_BYTES) {
            fail("metadata", "holds " + std::to_string(size) + " bytes; Zarr metadata is small");
        }
        const std::string text = readFileText(mFile);
        try {
            mRoot = json::parse(text);
        } catch (const json::exception& parseError) {
            // nlohmann's text starts with "[json.exception.parse_error.101] ".
            std::string why = parseError.what();
            if (const auto end = why.find("] "); why.starts_with("[json.") && end != why.npos) {
                why.erase(0, end + 2);
            }
            fail("JSON", why);
        }
    }

    [[nodiscard]] const json& root() const noexcept { return mRoot; }
    [[nodiscard]] const fs::path& file() const noexcept { return mFile; }

    [[noreturn]] void fail(const std::string& where, const std::string& why) const {
        throw DataFileError(mFile.string(), where.empty() ? "top level" : where, why);
    }

    // The member `key` of `object`, or nullptr when absent (or `object` is
    // not an object).
    [[nodiscard]] static const json* find(const json& object, const char* key) {
        if (!object.is_object()) {
            return nullptr;
        }
        const auto it = object.find(key);
        return it == object.end() ? nullptr : &*it;
    }
    [[nodiscard]] const json& member(const json& object, const std::string& where,
                                     const char* key) const {
        requireObject(object, where);
        const json* value = find(object, key);
        if (value == nullptr) {
            fail(where, std::string("no \"") + key + "\"");
        }
        return *value;
    }
    void requireObject(const json& value, const std::string& where) const {
        if (!value.is_object()) {
            fail(where, "is not a JSON object");
        }
    }
    // NOLINTNEXTLINE(modernize-use-nodiscard): also called to check only
    const json& array(const json& value, const std::string& where) const {
        if (!value.is_array()) {
            fail(where, "is not a JSON array");
        }
        return value;
    }
    [[nodiscard]] std::string string(const json& value, const std::string& where) const {
        if (!value.is_string()) {
            fail(where, "is not a string");
        }
        return value.get<std::string>();
    }
    [[nodiscard]] std::int64_t integer(const json& value, const std::string& where,
                                       std::int64_t min, std::int64_t max) const {
        std::int64_t number = 0;
        if (value.is_number_unsigned()) {
            const auto u = value.get<std::uint64_t>();
            if (u > static_cast<std::uint64_t>(max)) {
                fail(where, std::to_string(u) + " is above " + std::to_string(max));
            }
            number = static_cast<std::int64_t>(u);
        } else if (value.is_number_integer()) {
            number = value.get<std::int64_t>();
        } else {
            fail(where, "is not an integer");
        }
        if (number < min || number > max) {
            fail(where, std::to_string(number) + " is outside " + std::to_string(min) + ".." +
                            std::to_string(max));
        }
        return number;
    }
    [[nodiscard]] double number(const json& value, const std::string& where) const {
        if (!value.is_number()) {
            fail(where, "is not a number");
        }
        return value.get<double>();
    }
    // An array of integers in [min, 2^53] (a shape or chunk shape).
    [[nodiscard]] std::vector<std::int64_t> shape(const json& value, const std::string& where,
                                                  std::int64_t min) const {
        array(value, where);
        if (value.empty() || value.size() > 5) {
            fail(where, "has " + std::to_string(value.size()) +
                            " dimensions; OME-Zarr images have 2 to 5");
        }
        std::vector<std::int64_t> out;
        for (std::size_t i = 0; i < value.size(); ++i) {
            out.push_back(integer(value[i], item(where, i), min, std::int64_t{1} << 53));
        }
        return out;
    }

private:
    fs::path mFile;
    json mRoot;
};

// ---- Data types ------------------------------------------------------------

enum class Sample : std::uint8_t { UInt8, UInt16, Int8, Int16, Float32, Float64 };

struct DataType {
    Sample sample = Sample::UInt8;
    int size = 1;
    bool bigEndian = false; // as stored (Zarr v2's dtype; v3's bytes codec decides)

    [[nodiscard]] bool isFloat() const noexcept {
        return sample == Sample::Float32 || sample == Sample::Float64;
    }
};

VoxelType voxelTypeOf(Sample sample) noexcept {
    switch (sample) {
    case Sample::UInt8:
        return VoxelType::UInt8;
    case Sample::UInt16:
        return VoxelType::UInt16;
    default:
        return VoxelType::Float32; // int8/int16 exactly, float64 rounded
    }
}

RowWriter rowWriterOf(Sample sample) noexcept {
    switch (sample) {
    case Sample::UInt8:
        return &writeVolumeRow<std::uint8_t, std::uint8_t>;
    case Sample::UInt16:
        return &writeVolumeRow<std::uint16_t, std::uint16_t>;
    case Sample::Int8:
        return &writeVolumeRow<std::int8_t, float>;
    case Sample::Int16:
        return &writeVolumeRow<std::int16_t, float>;
    case Sample::Float32:
        return &writeVolumeRow<float, float>;
    case Sample::Float64:
        return &writeVolumeRow<double, float>;
    }
    return nullptr;
}

constexpr const char* SUPPORTED_TYPES = "uint8, uint16, int8, int16, float32 or float64";

std::optional<Sample> sampleNamed(std::string_view name) {
    static constexpr std::array<std::pair<std::string_view, Sample>, 6> NAMES{{
        {"uint8", Sample::UInt8},
        {"uint16", Sample::UInt16},
        {"int8", Sample::Int8},
        {"int16", Sample::Int16},
        {"float32", Sample::Float32},
        {"float64", Sample::Float64},
    }};
    for (const auto& [known, sample] : NAMES) {
        if (known == name) {
            return sample;
        }
    }
    return std::nullopt;
}

int sampleSize(Sample sample) noexcept {
    switch (sample) {
    case Sample::UInt8:
    case Sample::Int8:
        return 1;
    case Sample::UInt16:
    case Sample::Int16:
        return 2;
    case Sample::Float32:
        return 4;
    case Sample::Float64:
        return 8;
    }
    return 1;
}

// Zarr v2's NumPy type string: "|u1", "<u2", ">i2", "<f4", "<f8".
DataType parseV2Type(const Metadata& meta, const json& value) {
    if (!value.is_string()) {
        meta.fail("\"dtype\"", "is not a type string (structured types are not supported)");
    }
    const std::string text = value.get<std::string>();
    const std::string where = "\"dtype\"";
    if (text.size() < 3 || std::string_view("<>|").find(text[0]) == std::string_view::npos) {
        meta.fail(where, "\"" + text + R"(" is not a NumPy type string such as "<u2")");
    }
    std::string name;
    const std::string_view bytes = std::string_view(text).substr(2);
    if (text[1] == 'u' && (bytes == "1" || bytes == "2")) {
        name = "uint" + std::to_string(8 * (bytes[0] - '0'));
    } else if (text[1] == 'i' && (bytes == "1" || bytes == "2")) {
        name = "int" + std::to_string(8 * (bytes[0] - '0'));
    } else if (text[1] == 'f' && (bytes == "4" || bytes == "8")) {
        name = "float" + std::to_string(8 * (bytes[0] - '0'));
    } else {
        meta.fail(where, "\"" + text + "\" is not a type Marion reads (" + SUPPORTED_TYPES + ")");
    }
    DataType type;
    type.sample = *sampleNamed(name);
    type.size = sampleSize(type.sample);
    type.bigEndian = text[0] == '>';
    return type;
}

DataType parseV3Type(const Metadata& meta, const json& value) {
    const std::string name = meta.string(value, "\"data_type\"");
    const std::optional<Sample> sample = sampleNamed(name);
    if (!sample) {
        meta.fail("\"data_type\"",
                  "\"" + name + "\" is not a type Marion reads (" + SUPPORTED_TYPES + ")");
    }
    return DataType{*sample, sampleSize(*sample), false};
}

// The fill value as a double (every supported type's values are doubles).
double parseFillValue(const Metadata& meta, const json& value, const DataType& type,
                      const char* key) {
    const std::string where = std::string("\"") + key + "\"";
    if (value.is_null()) {
        return 0.0; // Zarr v2: "no fill value"; missing chunks read as 0
    }
    double fill = 0.0;
    if (value.is_string() && type.isFloat()) {
        const std::string text = value.get<std::string>();
        if (text == "NaN") {
            fill = std::numeric_limits<double>::quiet_NaN();
        } else if (text == "Infinity") {
            fill = std::numeric_limits<double>::infinity();
        } else if (text == "-Infinity") {
            fill = -std::numeric_limits<double>::infinity();
        } else if (text.size() == 2 + 2 * static_cast<std::size_t>(type.size) &&
                   text.starts_with("0x")) {
            // Zarr v3: the value's bits in hex, big-endian.
            std::uint64_t bits = 0;
            for (std::size_t i = 2; i < text.size(); ++i) {
                const char c = text[i];
                const int digit = c >= '0' && c <= '9'   ? c - '0'
                                  : c >= 'a' && c <= 'f' ? c - 'a' + 10
                                  : c >= 'A' && c <= 'F' ? c - 'A' + 10
                                                         : -1;
                if (digit < 0) {
                    meta.fail(where, "\"" + text + "\" is not a hexadecimal bit pattern");
                }
                bits = bits << 4 | static_cast<std::uint64_t>(digit);
            }
            fill = type.size == 4
                       ? static_cast<double>(std::bit_cast<float>(static_cast<std::uint32_t>(bits)))
                       : std::bit_cast<double>(bits);
        } else {
            meta.fail(where, "\"" + text + "\" is not a fill value");
        }
        return fill;
    }
    if (!value.is_number()) {
        meta.fail(where, "is not a number");
    }
    fill = value.get<double>();
    if (!type.isFloat()) {
        const double lowest = type.sample == Sample::Int8    ? -128.0
                              : type.sample == Sample::Int16 ? -32768.0
                                                             : 0.0;
        const double highest = type.sample == Sample::UInt8    ? 255.0
                               : type.sample == Sample::UInt16 ? 65535.0
                               : type.sample == Sample::Int8   ? 127.0
                                                               : 32767.0;
        if (std::trunc(fill) != fill || fill < lowest || fill > highest) {
            meta.fail(where, value.dump() + " is not a value of the array's type");
        }
    }
    return fill;
}

// The fill value as one sample in native byte order.
std::array<std::uint8_t, 8> fillSample(double fill, Sample sample) {
    std::array<std::uint8_t, 8> out{};
    const auto store = [&out](auto value) {
        std::memcpy(out.data(), &value, sizeof(value));
    };
    switch (sample) {
    case Sample::UInt8:
        store(static_cast<std::uint8_t>(fill));
        break;
    case Sample::UInt16:
        store(static_cast<std::uint16_t>(fill));
        break;
    case Sample::Int8:
        store(static_cast<std::int8_t>(fill));
        break;
    case Sample::Int16:
        store(static_cast<std::int16_t>(fill));
        break;
    case Sample::Float32:
        store(static_cast<float>(fill));
        break;
    case Sample::Float64:
        store(fill);
        break;
    }
    return out;
}

// ---- Arrays ----------------------------------------------------------------

struct Sharding;

// How a chunk's stored bytes become its samples.
struct Codecs {
    std::vector<BytesCodec> bytes; // bytes-to-bytes codecs in encoding order
    bool bigEndian = false;        // sample byte order after them
    std::shared_ptr<const Sharding> sharding;
};

// Zarr v3's sharding_indexed codec: a stored chunk (a shard) holds a grid of
// inner chunks and an index of (offset, size) pairs, one per inner chunk.
struct Sharding {
    std::vector<std::int64_t> chunkShape;
    Codecs inner;
    std::vector<BytesCodec> index; // bytes-to-bytes codecs of the index (crc32c)
    bool indexBigEndian = false;
    bool indexAtEnd = true;
};

struct ChunkKeys {
    std::string prefix; // "c" for Zarr v3's default encoding, else empty
    char separator = '.';
};

struct ZarrArray {
    fs::path dir;
    fs::path metadataFile;
    std::vector<std::int64_t> shape;
    std::vector<std::int64_t> chunks; // the grid's chunks (shards when sharded)
    DataType type;
    double fill = 0.0;
    std::array<std::uint8_t, 8> fillBytes{};
    bool fortranOrder = false;
    Codecs codecs;
    ChunkKeys keys;

    [[nodiscard]] fs::path chunkPath(std::span<const std::int64_t> index) const {
        std::string key = keys.prefix;
        for (const std::int64_t i : index) {
            if (!key.empty()) {
                key += keys.separator;
            }
            key += std::to_string(i);
        }
        return dir / key;
    }
};

double product(std::span<const std::int64_t> values) {
    double out = 1.0;
    for (const std::int64_t v : values) {
        out *= static_cast<double>(v);
    }
    return out;
}

void checkChunkSize(const Metadata& meta, const std::string& where,
                    std::span<const std::int64_t> chunk, int sampleBytes) {
    if (product(chunk) * sampleBytes > MAX_CHUNK_BYTES) {
        meta.fail(where, "a chunk of " + listed(chunk) + " samples exceeds Marion's limit of " +
                             std::to_string(static_cast<std::int64_t>(MAX_CHUNK_BYTES)) +
                             " bytes per chunk");
    }
}

Codecs parseV2Codecs(const Metadata& meta, const json& root, const DataType& type) {
    Codecs codecs;
    codecs.bigEndian = type.bigEndian;
    const json& compressor = meta.member(root, "", "compressor");
    if (!compressor.is_null()) {
        const std::string id =
            meta.string(meta.member(compressor, "\"compressor\"", "id"), "\"compressor\".id");
        if (id == "blosc") {
            codecs.bytes.push_back(BytesCodec::Blosc);
        } else if (id == "zstd") {
            codecs.bytes.push_back(BytesCodec::Zstd);
        } else if (id == "zlib") {
            codecs.bytes.push_back(BytesCodec::Zlib);
        } else if (id == "gzip") {
            codecs.bytes.push_back(BytesCodec::Gzip);
        } else {
            meta.fail("\"compressor\".id",
                      "compressor \"" + id + "\" is not supported (blosc, zstd, zlib, gzip)");
        }
    }
    if (const json* filters = Metadata::find(root, "filters");
        filters != nullptr && !filters->is_null() && !(filters->is_array() && filters->empty())) {
        const json* first = filters->is_array() ? &filters->front() : filters;
        const json* id = Metadata::find(*first, "id");
        meta.fail("\"filters\"", "filter " + (id != nullptr ? id->dump() : first->dump()) +
                                     " is not supported (only filters: null)");
    }
    return codecs;
}

std::string codecName(const Metadata& meta, const json& codec, const std::string& where) {
    if (codec.is_string()) {
        return codec.get<std::string>();
    }
    return meta.string(meta.member(codec, where, "name"), join(where, "name"));
}

const json& codecConfiguration(const json& codec) {
    static const json EMPTY = json::object();
    const json* configuration = Metadata::find(codec, "configuration");
    return configuration != nullptr ? *configuration : EMPTY;
}

bool parseEndian(const Metadata& meta, const json& codec, const std::string& where) {
    const json* endian = Metadata::find(codecConfiguration(codec), "endian");
    if (endian == nullptr) {
        return false; // optional for one-byte types; little is the common case
    }
    const std::string value = meta.string(*endian, join(where, "configuration.endian"));
    if (value != "little" && value != "big") {
        meta.fail(join(where, "configuration.endian"), "\"" + value + "\" is not little or big");
    }
    return value == "big";
}

std::optional<BytesCodec> bytesCodecNamed(std::string_view name) {
    if (name == "blosc") {
        return BytesCodec::Blosc;
    }
    if (name == "zstd") {
        return BytesCodec::Zstd;
    }
    if (name == "gzip") {
        return BytesCodec::Gzip;
    }
    if (name == "crc32c") {
        return BytesCodec::Crc32c;
    }
    return std::nullopt;
}

Codecs parseV3Codecs(const Metadata& meta, const json& list, const std::string& where,
                     const std::vector<std::int64_t>& chunkShape, const DataType& type,
                     bool inShard);

std::shared_ptr<const Sharding> parseSharding(const Metadata& meta, const json& codec,
                                              const std::string& where,
                                              const std::vector<std::int64_t>& shardShape,
                                              const DataType& type) {
    const json& configuration = meta.member(codec, where, "configuration");
    const std::string at = join(where, "configuration");
    auto sharding = std::make_shared<Sharding>();
    sharding->chunkShape =
        meta.shape(meta.member(configuration, at, "chunk_shape"), join(at, "chunk_shape"), 1);
    if (sharding->chunkShape.size() != shardShape.size()) {
        meta.fail(join(at, "chunk_shape"), "has " + std::to_string(sharding->chunkShape.size()) +
                                               " dimensions, the shards " +
                                               std::to_string(shardShape.size()));
    }
    for (std::size_t i = 0; i < shardShape.size(); ++i) {
        if (shardShape[i] % sharding->chunkShape[i] != 0) {
            meta.fail(join(at, "chunk_shape"), "inner chunks " + listed(sharding->chunkShape) +
                                                   " do not divide shards " + listed(shardShape));
        }
    }
    checkChunkSize(meta, join(at, "chunk_shape"), sharding->chunkShape, type.size);
    std::vector<std::int64_t> perShard;
    for (std::size_t i = 0; i < shardShape.size(); ++i) {
        perShard.push_back(shardShape[i] / sharding->chunkShape[i]);
    }
    if (product(perShard) > MAX_CHUNKS) {
        meta.fail(join(at, "chunk_shape"),
                  "a shard of " + listed(perShard) + " inner chunks is more than Marion reads");
    }
    sharding->inner = parseV3Codecs(meta, meta.member(configuration, at, "codecs"),
                                    join(at, "codecs"), sharding->chunkShape, type, true);
    // The index is uint64 pairs through "bytes", optionally checksummed.
    const std::string indexWhere = join(at, "index_codecs");
    const json& index = meta.array(meta.member(configuration, at, "index_codecs"), indexWhere);
    if (index.empty() || codecName(meta, index[0], item(indexWhere, 0)) != "bytes") {
        meta.fail(indexWhere, "the index codecs must start with \"bytes\"");
    }
    sharding->indexBigEndian = parseEndian(meta, index[0], item(indexWhere, 0));
    for (std::size_t i = 1; i < index.size(); ++i) {
        const std::string name = codecName(meta, index[i], item(indexWhere, i));
        if (name != "crc32c") {
            meta.fail(item(indexWhere, i),
                      "index codec \"" + name + "\" is not supported (bytes, crc32c)");
        }
        sharding->index.push_back(BytesCodec::Crc32c);
    }
    if (const json* location = Metadata::find(configuration, "index_location")) {
        const std::string value = meta.string(*location, join(at, "index_location"));
        if (value != "start" && value != "end") {
            meta.fail(join(at, "index_location"), "\"" + value + "\" is not start or end");
        }
        sharding->indexAtEnd = value == "end";
    }
    return sharding;
}

Codecs parseV3Codecs(const Metadata& meta, const json& list, const std::string& where,
                     const std::vector<std::int64_t>& chunkShape, const DataType& type,
                     bool inShard) {
    meta.array(list, where);
    Codecs codecs;
    bool arrayToBytes = false;
    for (std::size_t i = 0; i < list.size(); ++i) {
        const std::string at = item(where, i);
        const std::string name = codecName(meta, list[i], at);
        if (!arrayToBytes) {
            if (name == "bytes") {
                codecs.bigEndian = parseEndian(meta, list[i], at);
            } else if (name == "sharding_indexed" && !inShard) {
                codecs.sharding = parseSharding(meta, list[i], at, chunkShape, type);
            } else if (name == "sharding_indexed") {
                meta.fail(at, "nested sharding is not supported");
            } else {
                meta.fail(at, "codec \"" + name +
                                  "\" is not supported before the bytes codec (no "
                                  "array-to-array codecs such as transpose)");
            }
            arrayToBytes = true;
            continue;
        }
        const std::optional<BytesCodec> codec = bytesCodecNamed(name);
        if (!codec) {
            meta.fail(at, "codec \"" + name +
                              "\" is not supported (bytes, sharding_indexed, blosc, zstd, "
                              "gzip, crc32c)");
        }
        codecs.bytes.push_back(*codec);
    }
    if (!arrayToBytes) {
        meta.fail(where, R"(has no "bytes" or "sharding_indexed" codec)");
    }
    return codecs;
}

void checkShapes(const Metadata& meta, const ZarrArray& array, const std::string& chunkWhere) {
    if (array.chunks.size() != array.shape.size()) {
        meta.fail(chunkWhere, "has " + std::to_string(array.chunks.size()) +
                                  " dimensions, the shape " + std::to_string(array.shape.size()));
    }
    checkChunkSize(meta, chunkWhere, array.chunks, array.type.size);
}

ZarrArray readV2Array(const fs::path& dir) {
    const Metadata meta(dir / ".zarray");
    const json& root = meta.root();
    meta.requireObject(root, "");
    ZarrArray array;
    array.dir = dir;
    array.metadataFile = meta.file();
    if (meta.integer(meta.member(root, "", "zarr_format"), "\"zarr_format\"", 0, 1000) != 2) {
        meta.fail("\"zarr_format\"", "is not 2");
    }
    array.shape = meta.shape(meta.member(root, "", "shape"), "\"shape\"", 1);
    array.chunks = meta.shape(meta.member(root, "", "chunks"), "\"chunks\"", 1);
    array.type = parseV2Type(meta, meta.member(root, "", "dtype"));
    checkShapes(meta, array, "\"chunks\"");
    array.fill =
        parseFillValue(meta, meta.member(root, "", "fill_value"), array.type, "fill_value");
    array.fillBytes = fillSample(array.fill, array.type.sample);
    if (const json* order = Metadata::find(root, "order")) {
        const std::string value = meta.string(*order, "\"order\"");
        if (value != "C" && value != "F") {
            meta.fail("\"order\"", "\"" + value + "\" is not C or F");
        }
        array.fortranOrder = value == "F";
    }
    array.codecs = parseV2Codecs(meta, root, array.type);
    if (const json* separator = Metadata::find(root, "dimension_separator")) {
        const std::string value = meta.string(*separator, "\"dimension_separator\"");
        if (value != "." && value != "/") {
            meta.fail("\"dimension_separator\"", "\"" + value + R"(" is not "." or "/")");
        }
        array.keys.separator = value[0];
    }
    return array;
}

ZarrArray readV3Array(const fs::path& dir) {
    const Metadata meta(dir / "zarr.json");
    const json& root = meta.root();
    meta.requireObject(root, "");
    ZarrArray array;
    array.dir = dir;
    array.metadataFile = meta.file();
    if (meta.integer(meta.member(root, "", "zarr_format"), "\"zarr_format\"", 0, 1000) != 3) {
        meta.fail("\"zarr_format\"", "is not 3");
    }
    if (meta.string(meta.member(root, "", "node_type"), "\"node_type\"") != "array") {
        meta.fail("\"node_type\"", "is not \"array\"");
    }
    array.shape = meta.shape(meta.member(root, "", "shape"), "\"shape\"", 1);
    array.type = parseV3Type(meta, meta.member(root, "", "data_type"));
    const json& grid = meta.member(root, "", "chunk_grid");
    if (const std::string name =
            meta.string(meta.member(grid, "\"chunk_grid\"", "name"), "\"chunk_grid\".name");
        name != "regular") {
        meta.fail("\"chunk_grid\".name", "chunk grid \"" + name + "\" is not supported (regular)");
    }
    const std::string chunkWhere = "\"chunk_grid\".configuration.chunk_shape";
    array.chunks = meta.shape(meta.member(meta.member(grid, "\"chunk_grid\"", "configuration"),
                                          "\"chunk_grid\".configuration", "chunk_shape"),
                              chunkWhere, 1);
    checkShapes(meta, array, chunkWhere);
    array.fill =
        parseFillValue(meta, meta.member(root, "", "fill_value"), array.type, "fill_value");
    array.fillBytes = fillSample(array.fill, array.type.sample);
    const json& encoding = meta.member(root, "", "chunk_key_encoding");
    const std::string encodingName = meta.string(
        meta.member(encoding, "\"chunk_key_encoding\"", "name"), "\"chunk_key_encoding\".name");
    if (encodingName == "default") {
        array.keys = ChunkKeys{"c", '/'};
    } else if (encodingName == "v2") {
        array.keys = ChunkKeys{"", '.'};
    } else {
        meta.fail("\"chunk_key_encoding\".name",
                  "\"" + encodingName + "\" is not a chunk key encoding (default, v2)");
    }
    if (const json* separator = Metadata::find(codecConfiguration(encoding), "separator")) {
        const std::string value =
            meta.string(*separator, "\"chunk_key_encoding\".configuration.separator");
        if (value != "." && value != "/") {
            meta.fail("\"chunk_key_encoding\".configuration.separator",
                      "\"" + value + R"(" is not "." or "/")");
        }
        array.keys.separator = value[0];
    }
    if (const json* transformers = Metadata::find(root, "storage_transformers");
        transformers != nullptr && !(transformers->is_array() && transformers->empty())) {
        meta.fail("\"storage_transformers\"", "storage transformers are not supported");
    }
    array.codecs = parseV3Codecs(meta, meta.member(root, "", "codecs"), "\"codecs\"", array.chunks,
                                 array.type, false);
    array.type.bigEndian = array.codecs.bigEndian;
    return array;
}

// ---- OME-NGFF images ---------------------------------------------------------

// Micrometres per unit of NGFF's space units (UDUNITS-2 names), or nullopt.
std::optional<double> micrometresPer(std::string_view unit) {
    static constexpr std::array<std::pair<std::string_view, double>, 20> UNITS{{
        {"micrometer", 1.0},  {"nanometer", 1e-3},  {"millimeter", 1e3}, {"picometer", 1e-6},
        {"angstrom", 1e-4},   {"centimeter", 1e4},  {"decimeter", 1e5},  {"meter", 1e6},
        {"femtometer", 1e-9}, {"attometer", 1e-12}, {"kilometer", 1e9},  {"inch", 25400.0},
        {"foot", 304800.0},   {"yard", 914400.0}, // NGFF lists them; common aliases:
        {"um", 1.0},          {"µm", 1.0},          {"micron", 1.0},     {"nm", 1e-3},
        {"mm", 1e3},          {"m", 1e6},
    }};
    for (const auto& [name, micrometres] : UNITS) {
        if (name == unit) {
            return micrometres;
        }
    }
    return std::nullopt;
}

struct OmeLevel {
    std::string path;
    std::vector<double> scale;       // per array axis, in the axis' unit
    std::vector<double> translation; // per array axis, in the axis' unit
};

struct OmeImage {
    fs::path root;
    std::unique_ptr<Metadata> metadata; // .zattrs or the group's zarr.json
    int zarrFormat = 2;
    std::string axes;                // axis names in array order: "czyx", "tczyx", "zyx"
    std::vector<double> micrometres; // per axis: µm per unit (1 for t and c)
    std::vector<OmeLevel> levels;
    std::vector<std::string> channelNames; // omero labels, may be fewer than channels
    std::string multiscalesWhere;

    [[nodiscard]] int axis(char name) const noexcept {
        const auto at = axes.find(name);
        return at == std::string::npos ? -1 : static_cast<int>(at);
    }
};

// scale and translation of a coordinateTransformations list (NGFF 0.4 §
// "coordinateTransformations"): identity, one scale, then at most one
// translation; the "path" forms are not supported.
void parseTransforms(const Metadata& meta, const json& list, const std::string& where,
                     std::size_t dims, std::vector<double>& scale,
                     std::vector<double>& translation) {
    scale.assign(dims, 1.0);
    translation.assign(dims, 0.0);
    meta.array(list, where);
    for (std::size_t i = 0; i < list.size(); ++i) {
        const std::string at = item(where, i);
        const std::string type = meta.string(meta.member(list[i], at, "type"), join(at, "type"));
        if (type == "identity") {
            continue;
        }
        if (type != "scale" && type != "translation") {
            meta.fail(join(at, "type"), "\"" + type + "\" is not scale or translation");
        }
        const json* values = Metadata::find(list[i], type.c_str());
        if (values == nullptr) {
            meta.fail(at, Metadata::find(list[i], "path") != nullptr
                              ? "transformations stored in a \"path\" are not supported"
                              : "no \"" + type + "\" values");
        }
        meta.array(*values, join(at, type));
        if (values->size() != dims) {
            meta.fail(join(at, type), "has " + std::to_string(values->size()) + " values for " +
                                          std::to_string(dims) + " axes");
        }
        std::vector<double>& out = type == "scale" ? scale : translation;
        for (std::size_t d = 0; d < dims; ++d) {
            out[d] = meta.number((*values)[d], item(join(at, type), d));
            if (!std::isfinite(out[d])) {
                meta.fail(item(join(at, type), d), "is not finite");
            }
        }
    }
}

void parseAxes(const Metadata& meta, const json& list, const std::string& where, OmeImage& image) {
    meta.array(list, where);
    if (list.size() < 2 || list.size() > 5) {
        meta.fail(where, "has " + std::to_string(list.size()) +
                             " axes; OME-NGFF images have 2 to 5 (t, c, z, y, x)");
    }
    for (std::size_t i = 0; i < list.size(); ++i) {
        const std::string at = item(where, i);
        // NGFF 0.3 listed names only; 0.4 and later give objects.
        const std::string name =
            list[i].is_string() ? list[i].get<std::string>()
                                : meta.string(meta.member(list[i], at, "name"), join(at, "name"));
        if (name.size() != 1 || std::string_view("tczyx").find(name[0]) == std::string::npos) {
            meta.fail(at, "axis \"" + name + "\" is not one Marion reads (t, c, z, y, x)");
        }
        if (image.axis(name[0]) >= 0) {
            meta.fail(at, "axis \"" + name + "\" appears twice");
        }
        const char* expected = name == "t" ? "time" : name == "c" ? "channel" : "space";
        if (const json* type = Metadata::find(list[i], "type")) {
            if (meta.string(*type, join(at, "type")) != expected) {
                meta.fail(join(at, "type"), "axis \"" + name + "\" has type " + type->dump() +
                                                ", not \"" + expected + "\"");
            }
        }
        double micrometres = 1.0;
        if (const json* unit = Metadata::find(list[i], "unit");
            unit != nullptr && std::string_view(expected) == "space") {
            const std::string unitName = meta.string(*unit, join(at, "unit"));
            const std::optional<double> factor = micrometresPer(unitName);
            if (!factor) {
                meta.fail(join(at, "unit"),
                          "\"" + unitName + "\" is not a length unit Marion converts");
            }
            micrometres = *factor;
        }
        // No unit: taken as micrometres, the unit of microscopy stacks (and
        // OME-XML's default).
        image.axes += name[0];
        image.micrometres.push_back(micrometres);
    }
    if (image.axis('x') < 0 || image.axis('y') < 0) {
        meta.fail(where, "has no x and y axes");
    }
}

std::vector<std::string> parseChannelNames(const json& ome) {
    std::vector<std::string> names;
    const json* omero = Metadata::find(ome, "omero");
    const json* channels = omero != nullptr ? Metadata::find(*omero, "channels") : nullptr;
    if (channels == nullptr || !channels->is_array()) {
        return names;
    }
    for (const json& channel : *channels) {
        const json* label = Metadata::find(channel, "label");
        names.push_back(label != nullptr && label->is_string() ? label->get<std::string>() : "");
    }
    return names;
}

OmeImage readOmeImage(const fs::path& root) {
    OmeImage image;
    image.root = root;
    std::error_code error;
    image.zarrFormat = fs::exists(root / "zarr.json", error) ? 3 : 2;
    image.metadata =
        std::make_unique<Metadata>(root / (image.zarrFormat == 3 ? "zarr.json" : ".zattrs"));
    const Metadata& meta = *image.metadata;
    meta.requireObject(meta.root(), "");
    const json* attributes = &meta.root();
    std::string where;
    if (image.zarrFormat == 3) {
        const json* type = Metadata::find(meta.root(), "node_type");
        if (type != nullptr && *type == "array") {
            meta.fail("\"node_type\"",
                      "is a Zarr array; an OME-Zarr image is a group with multiscales");
        }
        attributes = &meta.member(meta.root(), "", "attributes");
        where = "attributes";
    }
    // NGFF 0.5 keeps its metadata under "ome"; 0.4 at the top of .zattrs.
    const json* ome = attributes;
    if (const json* nested = Metadata::find(*attributes, "ome")) {
        ome = nested;
        where = join(where, "ome");
    }
    const json* list = Metadata::find(*ome, "multiscales");
    if (list == nullptr) {
        meta.fail(where, "no \"multiscales\": not an OME-Zarr image");
    }
    const std::string listWhere = join(where, "multiscales");
    meta.array(*list, listWhere);
    if (list->empty()) {
        meta.fail(listWhere, "is empty");
    }
    if (list->size() > 1) {
        spdlog::warn("{}: {} multiscale images; Marion reads the first only", meta.file().string(),
                     list->size());
    }
    const json& multiscale = (*list)[0];
    image.multiscalesWhere = item(listWhere, 0);
    const std::string& at = image.multiscalesWhere;
    meta.requireObject(multiscale, at);
    parseAxes(meta, meta.member(multiscale, at, "axes"), join(at, "axes"), image);
    const std::size_t dims = image.axes.size();

    std::vector<double> topScale(dims, 1.0);
    std::vector<double> topTranslation(dims, 0.0);
    if (const json* transforms = Metadata::find(multiscale, "coordinateTransformations")) {
        parseTransforms(meta, *transforms, join(at, "coordinateTransformations"), dims, topScale,
                        topTranslation);
    }
    const std::string datasetsWhere = join(at, "datasets");
    const json& datasets = meta.array(meta.member(multiscale, at, "datasets"), datasetsWhere);
    if (datasets.empty() || datasets.size() > MAX_LEVELS) {
        meta.fail(datasetsWhere, "has " + std::to_string(datasets.size()) +
                                     " levels; an image has 1 to " + std::to_string(MAX_LEVELS));
    }
    for (std::size_t i = 0; i < datasets.size(); ++i) {
        const std::string levelWhere = item(datasetsWhere, i);
        OmeLevel level;
        level.path =
            meta.string(meta.member(datasets[i], levelWhere, "path"), join(levelWhere, "path"));
        const fs::path relative(level.path);
        if (level.path.empty() || relative.is_absolute() ||
            std::any_of(relative.begin(), relative.end(),
                        [](const fs::path& part) { return part == ".."; })) {
            meta.fail(join(levelWhere, "path"),
                      "\"" + level.path + "\" is not a folder inside the image");
        }
        if (const json* transforms = Metadata::find(datasets[i], "coordinateTransformations")) {
            parseTransforms(meta, *transforms, join(levelWhere, "coordinateTransformations"), dims,
                            level.scale, level.translation);
        } else {
            level.scale.assign(dims, 1.0);
            level.translation.assign(dims, 0.0);
        }
        // The multiscale's transformations apply after the dataset's.
        for (std::size_t d = 0; d < dims; ++d) {
            level.translation[d] = level.translation[d] * topScale[d] + topTranslation[d];
            level.scale[d] *= topScale[d];
        }
        image.levels.push_back(std::move(level));
    }
    image.channelNames = parseChannelNames(*ome);
    return image;
}

// ---- Levels ----------------------------------------------------------------

struct ImageLevel {
    int level = 0;
    ZarrArray array;
    VolumeFileInfo info;
};

ZarrArray readLevelArray(const OmeImage& image, int level) {
    const fs::path dir = image.root / image.levels[static_cast<std::size_t>(level)].path;
    return image.zarrFormat == 3 ? readV3Array(dir) : readV2Array(dir);
}

// The extent of axis `name` (1 when the image has no such axis).
std::int64_t extent(const OmeImage& image, const ZarrArray& array, char name) {
    const int axis = image.axis(name);
    return axis < 0 ? 1 : array.shape[static_cast<std::size_t>(axis)];
}

// Checks the level's array against the image's axes; true when one channel
// fits Volume::MAX_VOXELS.
bool fitsVolume(const OmeImage& image, const ZarrArray& array) {
    if (array.shape.size() != image.axes.size()) {
        throw DataFileError(array.metadataFile.string(), "\"shape\"",
                            "has " + std::to_string(array.shape.size()) + " dimensions for the " +
                                std::to_string(image.axes.size()) + " axes " + image.axes +
                                " of the multiscales");
    }
    if (extent(image, array, 'c') > MAX_CHANNELS) {
        throw DataFileError(array.metadataFile.string(), "\"shape\"",
                            std::to_string(extent(image, array, 'c')) +
                                " channels are more than Marion reads");
    }
    double voxels = 1.0;
    for (const char axis : {'x', 'y', 'z'}) {
        const std::int64_t size = extent(image, array, axis);
        if (size > std::numeric_limits<int>::max()) {
            return false;
        }
        voxels *= static_cast<double>(size);
    }
    return voxels <= static_cast<double>(Volume::MAX_VOXELS);
}

VolumeFileInfo describe(const OmeImage& image, int level, const ZarrArray& array) {
    VolumeFileInfo info;
    // fitsVolume checked that each fits an int.
    info.dims = glm::ivec3(static_cast<int>(extent(image, array, 'x')),
                           static_cast<int>(extent(image, array, 'y')),
                           static_cast<int>(extent(image, array, 'z')));
    info.channels = static_cast<int>(extent(image, array, 'c'));
    info.type = voxelTypeOf(array.type.sample);
    info.format = "ome-zarr";
    info.levels = static_cast<int>(image.levels.size());
    info.level = level;
    const OmeLevel& transforms = image.levels[static_cast<std::size_t>(level)];
    const std::string where =
        join(image.multiscalesWhere, "datasets[" + std::to_string(level) + "]");
    glm::vec3 size(1.0f);
    glm::vec3 origin(0.0f);
    for (int i = 0; i < 3; ++i) {
        const int axis = image.axis("xyz"[i]);
        if (axis < 0) {
            continue;
        }
        const auto a = static_cast<std::size_t>(axis);
        size[i] = static_cast<float>(transforms.scale[a] * image.micrometres[a]);
        origin[i] = static_cast<float>(transforms.translation[a] * image.micrometres[a]);
        if (!std::isfinite(size[i]) || size[i] < std::numeric_limits<float>::min() ||
            !std::isfinite(origin[i])) {
            image.metadata->fail(join(where, "coordinateTransformations"),
                                 std::string("the ") + "xyz"[i] +
                                     " scale or translation is not a finite positive size in "
                                     "micrometres");
        }
    }
    if (image.axis('z') < 0) {
        size.z = size.x; // one z-slice: its depth is taken as the pixel width
    }
    info.voxelSizeUm = size;
    info.originUm = origin;
    info.channelNames.assign(static_cast<std::size_t>(info.channels), "");
    for (std::size_t c = 0; c < info.channelNames.size() && c < image.channelNames.size(); ++c) {
        info.channelNames[c] = image.channelNames[c];
    }
    if (const std::int64_t times = extent(image, array, 't'); times > 1) {
        spdlog::warn("{}: {} time points; Marion reads time point 0 only", image.root.string(),
                     times);
    }
    return info;
}

[[noreturn]] void tooLarge(const ZarrArray& array, const std::string& why) {
    throw DataFileError(array.metadataFile.string(), "\"shape\"",
                        "a channel of " + listed(array.shape) +
                            " exceeds Marion's volume limit of " +
                            std::to_string(Volume::MAX_VOXELS) + " voxels" + why);
}

ImageLevel selectLevel(const OmeImage& image, const VolumeReadOptions& options) {
    const int count = static_cast<int>(image.levels.size());
    if (options.level) {
        const int level = *options.level;
        if (level < 0 || level >= count) {
            image.metadata->fail("level " + std::to_string(level),
                                 "out of range: the image has " +
                                     plural(static_cast<std::size_t>(count), "level", "levels") +
                                     " (0 to " + std::to_string(count - 1) + ")");
        }
        ZarrArray array = readLevelArray(image, level);
        if (!fitsVolume(image, array)) {
            tooLarge(array, "");
        }
        VolumeFileInfo info = describe(image, level, array);
        return {level, std::move(array), std::move(info)};
    }
    for (int level = 0;; ++level) {
        ZarrArray array = readLevelArray(image, level);
        if (fitsVolume(image, array)) {
            if (level > 0) {
                spdlog::info("{}: level {} is the finest whose channel fits {} voxels",
                             image.root.string(), level, Volume::MAX_VOXELS);
            }
            VolumeFileInfo info = describe(image, level, array);
            return {level, std::move(array), std::move(info)};
        }
        if (level == count - 1) {
            tooLarge(array, count > 1
                                ? ", and it is the coarsest of " + std::to_string(count) + " levels"
                                : std::string());
        }
    }
}

// ---- Chunks ----------------------------------------------------------------

struct ChannelTarget {
    std::int64_t channel = 0;
    Volume* volume = nullptr;
};

// Where decoded chunks go: the level's axes, the channels asked for, and the
// volumes they fill (time point 0 only).
class ChunkScatter {
public:
    ChunkScatter(const OmeImage& image, const ZarrArray& array, std::vector<ChannelTarget> targets)
        : mArray(array)
        , mTargets(std::move(targets))
        , mWriter(rowWriterOf(array.type.sample))
        , mT(image.axis('t'))
        , mC(image.axis('c'))
        , mZ(image.axis('z'))
        , mY(image.axis('y'))
        , mX(image.axis('x')) {}

    // Whether the box [lo, lo + size) along `dim` holds voxels to read.
    [[nodiscard]] bool needed(std::size_t dim, std::int64_t lo, std::int64_t size) const {
        const auto d = static_cast<int>(dim);
        const std::int64_t hi = std::min(lo + size, mArray.shape[dim]);
        if (lo >= hi) {
            return false;
        }
        if (d == mT) {
            return lo == 0;
        }
        if (d == mC) {
            return std::any_of(mTargets.begin(), mTargets.end(), [&](const ChannelTarget& t) {
                return t.channel >= lo && t.channel < hi;
            });
        }
        return true;
    }

    // Writes the samples of the block of shape `shape` at `origin` (native
    // byte order, C or F order; `data` null: the fill value) into the volumes.
    void write(std::span<const std::int64_t> origin, std::span<const std::int64_t> shape,
               const std::uint8_t* data, const std::string& file, const std::string& where) const {
        const std::size_t dims = shape.size();
        std::array<std::int64_t, 5> stride{};
        if (data == nullptr) {
            if (!std::isfinite(mArray.fill) && mArray.type.isFloat()) {
                throw DataFileError(file, where,
                                    "missing, and the fill_value is not finite (Marion reads "
                                    "finite voxels only)");
            }
            if (mArray.fill == 0.0) {
                return; // volumes start zeroed
            }
            data = mArray.fillBytes.data(); // every stride 0: the one fill sample
        } else {
            std::int64_t step = 1;
            for (std::size_t k = 0; k < dims; ++k) {
                const std::size_t d = mArray.fortranOrder ? k : dims - 1 - k;
                stride[d] = step;
                step *= shape[d];
            }
        }
        const auto at = [&](int axis) {
            return axis < 0 ? std::int64_t{0} : origin[static_cast<std::size_t>(axis)];
        };
        const auto end = [&](int axis) {
            if (axis < 0) {
                return std::int64_t{1};
            }
            const auto a = static_cast<std::size_t>(axis);
            return std::min(origin[a] + shape[a], mArray.shape[a]);
        };
        const auto strideOf = [&](int axis) {
            return axis < 0 ? std::int64_t{0} : stride[static_cast<std::size_t>(axis)];
        };
        const std::int64_t x0 = at(mX);
        const auto count = static_cast<std::size_t>(end(mX) - x0);
        const auto sampleBytes = static_cast<std::int64_t>(mArray.type.size);
        for (const ChannelTarget& target : mTargets) {
            if (mC >= 0 && (target.channel < at(mC) || target.channel >= end(mC))) {
                continue;
            }
            Volume& volume = *target.volume;
            const std::int64_t base = (mT >= 0 ? (0 - at(mT)) * strideOf(mT) : 0) +
                                      (mC >= 0 ? (target.channel - at(mC)) * strideOf(mC) : 0);
            for (std::int64_t z = at(mZ); z < end(mZ); ++z) {
                for (std::int64_t y = at(mY); y < end(mY); ++y) {
                    const std::int64_t offset =
                        base + (z - at(mZ)) * strideOf(mZ) + (y - at(mY)) * strideOf(mY);
                    const std::size_t bad =
                        mWriter(data + offset * sampleBytes, static_cast<std::size_t>(strideOf(mX)),
                                count, volume,
                                volume.index(static_cast<int>(x0), static_cast<int>(y),
                                             static_cast<int>(z)));
                    if (bad != NO_BAD_SAMPLE) {
                        throw DataFileError(
                            file, where,
                            "NaN or infinite value at voxel (" +
                                std::to_string(x0 + static_cast<std::int64_t>(bad)) + ", " +
                                std::to_string(y) + ", " + std::to_string(z) + ") of channel " +
                                std::to_string(target.channel));
                    }
                }
            }
        }
    }

private:
    const ZarrArray& mArray;
    std::vector<ChannelTarget> mTargets;
    RowWriter mWriter;
    int mT, mC, mZ, mY, mX;
};

// The stored bytes of a chunk through `codecs` into its samples in native
// byte order; throws DataFileError unless they are exactly `expected` bytes.
std::vector<std::uint8_t> decodeChunk(const Codecs& codecs, const DataType& type,
                                      std::span<const std::uint8_t> stored, std::size_t expected,
                                      const std::string& file, const std::string& where) {
    std::vector<std::uint8_t> bytes(stored.begin(), stored.end());
    // Decoding undoes the codecs last first.
    for (std::size_t i = codecs.bytes.size(); i-- > 0;) {
        const BytesCodec codec = codecs.bytes[i];
        bytes = zarr::decodeBytes(codec, bytes, expected, file,
                                  where + " (" + zarr::bytesCodecName(codec) + ")");
    }
    if (bytes.size() != expected) {
        throw DataFileError(file, where,
                            "decodes to " + plural(bytes.size(), "byte", "bytes") +
                                ", not the chunk's " + std::to_string(expected) +
                                (codecs.bytes.empty() ? " (truncated or padded)" : ""));
    }
    if (codecs.bigEndian != (std::endian::native == std::endian::big) && type.size > 1) {
        for (std::size_t i = 0; i + static_cast<std::size_t>(type.size) <= bytes.size();
             i += static_cast<std::size_t>(type.size)) {
            std::reverse(bytes.begin() + static_cast<std::ptrdiff_t>(i),
                         bytes.begin() + static_cast<std::ptrdiff_t>(i) + type.size);
        }
    }
    return bytes;
}

// The chunk's bytes, or nullopt when it is missing (read as the fill value).
std::optional<std::vector<std::uint8_t>> readChunkFile(const fs::path& path,
                                                       const std::string& where) {
    std::error_code error;
    const fs::file_status status = fs::status(path, error);
    if (status.type() == fs::file_type::not_found) {
        return std::nullopt;
    }
    if (fs::is_directory(status)) {
        throw DataFileError(path.string(), where,
                            "is a folder, not a chunk (does the dimension separator match?)");
    }
    return readFileBytes(path);
}

std::uint64_t readUint64(const std::uint8_t* bytes, bool bigEndian) noexcept {
    std::uint64_t value = 0;
    for (int i = 0; i < 8; ++i) {
        const int at = bigEndian ? i : 7 - i;
        value = value << 8 | bytes[at];
    }
    return value;
}

std::string chunkWhere(std::span<const std::int64_t> index, const char* kind = "chunk") {
    return std::string(kind) + " " + listed(index);
}

// Indices k in [0, count) of the blocks of `size` starting at origin + k *
// size along `dim` that hold voxels to read.
std::vector<std::int64_t> neededBlocks(const ChunkScatter& scatter, std::size_t dim,
                                       std::int64_t origin, std::int64_t size, std::int64_t count) {
    std::vector<std::int64_t> out;
    for (std::int64_t k = 0; k < count; ++k) {
        if (scatter.needed(dim, origin + k * size, size)) {
            out.push_back(k);
        }
    }
    return out;
}

// Every combination of one index per dimension, in C order.
class BlockGrid {
public:
    explicit BlockGrid(std::vector<std::vector<std::int64_t>> perDim)
        : mPerDim(std::move(perDim)) {}
    [[nodiscard]] double countAsDouble() const {
        double n = 1.0;
        for (const auto& v : mPerDim) {
            n *= static_cast<double>(v.size());
        }
        return n;
    }
    [[nodiscard]] std::size_t count() const { return static_cast<std::size_t>(countAsDouble()); }
    [[nodiscard]] std::vector<std::int64_t> at(std::size_t i) const {
        std::vector<std::int64_t> index(mPerDim.size());
        for (std::size_t d = mPerDim.size(); d-- > 0;) {
            index[d] = mPerDim[d][i % mPerDim[d].size()];
            i /= mPerDim[d].size();
        }
        return index;
    }

private:
    std::vector<std::vector<std::int64_t>> mPerDim;
};

void readPlainChunk(const ZarrArray& array, const ChunkScatter& scatter,
                    std::span<const std::int64_t> index) {
    const std::size_t dims = array.shape.size();
    std::vector<std::int64_t> origin(dims);
    for (std::size_t d = 0; d < dims; ++d) {
        origin[d] = index[d] * array.chunks[d];
    }
    const fs::path path = array.chunkPath(index);
    const std::string file = path.string();
    const std::string where = chunkWhere(index);
    const auto stored = readChunkFile(path, where);
    if (!stored) {
        scatter.write(origin, array.chunks, nullptr, file, where);
        return;
    }
    const auto expected =
        static_cast<std::size_t>(product(array.chunks)) * static_cast<std::size_t>(array.type.size);
    const std::vector<std::uint8_t> samples =
        decodeChunk(array.codecs, array.type, *stored, expected, file, where);
    scatter.write(origin, array.chunks, samples.data(), file, where);
}

void readShard(const ZarrArray& array, const ChunkScatter& scatter,
               std::span<const std::int64_t> index) {
    const Sharding& sharding = *array.codecs.sharding;
    const std::size_t dims = array.shape.size();
    std::vector<std::int64_t> origin(dims);
    std::vector<std::int64_t> perShard(dims);
    for (std::size_t d = 0; d < dims; ++d) {
        origin[d] = index[d] * array.chunks[d];
        perShard[d] = array.chunks[d] / sharding.chunkShape[d];
    }
    const fs::path path = array.chunkPath(index);
    const std::string file = path.string();
    const std::string shardWhere = chunkWhere(index, "shard");
    const auto stored = readChunkFile(path, shardWhere);
    if (!stored) {
        scatter.write(origin, array.chunks, nullptr, file, shardWhere);
        return;
    }
    const auto entries = static_cast<std::size_t>(product(perShard));
    const std::size_t indexBytes =
        entries * 16 + 4 * static_cast<std::size_t>(std::count(
                               sharding.index.begin(), sharding.index.end(), BytesCodec::Crc32c));
    if (stored->size() < indexBytes) {
        throw DataFileError(file, shardWhere + " index",
                            "the shard's " + plural(stored->size(), "byte", "bytes") +
                                " cannot hold its index of " + std::to_string(indexBytes) +
                                " bytes (truncated)");
    }
    const std::span<const std::uint8_t> whole(*stored);
    std::span<const std::uint8_t> indexSpan =
        sharding.indexAtEnd ? whole.last(indexBytes) : whole.first(indexBytes);
    std::vector<std::uint8_t> table(indexSpan.begin(), indexSpan.end());
    for (std::size_t i = sharding.index.size(); i-- > 0;) {
        table =
            zarr::decodeBytes(sharding.index[i], table, table.size(), file, shardWhere + " index");
    }
    if (table.size() != entries * 16) {
        throw DataFileError(file, shardWhere + " index",
                            "decodes to " + std::to_string(table.size()) + " bytes, not " +
                                std::to_string(entries * 16));
    }
    std::vector<std::vector<std::int64_t>> needed(dims);
    for (std::size_t d = 0; d < dims; ++d) {
        needed[d] = neededBlocks(scatter, d, origin[d], sharding.chunkShape[d], perShard[d]);
    }
    const BlockGrid inner(std::move(needed));
    const auto expected = static_cast<std::size_t>(product(sharding.chunkShape)) *
                          static_cast<std::size_t>(array.type.size);
    std::vector<std::int64_t> innerOrigin(dims);
    std::vector<std::int64_t> global(dims);
    for (std::size_t i = 0; i < inner.count(); ++i) {
        const std::vector<std::int64_t> k = inner.at(i);
        std::size_t entry = 0;
        for (std::size_t d = 0; d < dims; ++d) {
            entry = entry * static_cast<std::size_t>(perShard[d]) + static_cast<std::size_t>(k[d]);
            innerOrigin[d] = origin[d] + k[d] * sharding.chunkShape[d];
            global[d] = innerOrigin[d] / sharding.chunkShape[d];
        }
        const std::string where =
            shardWhere + " entry " + std::to_string(entry) + " (chunk " + listed(global) + ")";
        const std::uint64_t offset = readUint64(table.data() + entry * 16, sharding.indexBigEndian);
        const std::uint64_t size =
            readUint64(table.data() + entry * 16 + 8, sharding.indexBigEndian);
        if (offset == EMPTY_SHARD_ENTRY && size == EMPTY_SHARD_ENTRY) {
            scatter.write(innerOrigin, sharding.chunkShape, nullptr, file, where);
            continue;
        }
        if (offset > whole.size() || size > whole.size() - offset) {
            throw DataFileError(file, where,
                                "the index points outside the shard (bytes " +
                                    std::to_string(offset) + " + " + std::to_string(size) + " of " +
                                    std::to_string(whole.size()) + ")");
        }
        const std::vector<std::uint8_t> samples = decodeChunk(
            sharding.inner, array.type, whole.subspan(offset, size), expected, file, where);
        scatter.write(innerOrigin, sharding.chunkShape, samples.data(), file, where);
    }
}

} // namespace

bool isZarrFolder(const std::filesystem::path& path) {
    std::error_code error;
    for (const char* name : {".zgroup", ".zattrs", ".zarray", "zarr.json"}) {
        if (fs::exists(path / name, error)) {
            return true;
        }
    }
    return false;
}

VolumeFileInfo inspectZarr(const std::filesystem::path& path, const VolumeReadOptions& options) {
    const OmeImage image = readOmeImage(path);
    return selectLevel(image, options).info;
}

std::vector<Volume> readZarrChannels(const std::filesystem::path& path,
                                     std::span<const int> channels,
                                     const VolumeReadOptions& options) {
    const OmeImage image = readOmeImage(path);
    const ImageLevel level = selectLevel(image, options);
    const VolumeFileInfo& info = level.info;
    const ZarrArray& array = level.array;
    for (const int channel : channels) {
        if (channel < 0 || channel >= info.channels) {
            image.metadata->fail(
                "channel " + std::to_string(channel),
                "out of range: the image has " +
                    plural(static_cast<std::size_t>(info.channels), "channel", "channels"));
        }
    }
    std::vector<Volume> volumes;
    volumes.reserve(channels.size());
    std::vector<ChannelTarget> targets;
    for (const int channel : channels) {
        Volume& volume =
            volumes.emplace_back(info.dims, info.type, *info.voxelSizeUm, info.originUm);
        volume.setName(info.channelNames[static_cast<std::size_t>(channel)]);
    }
    // Targets after every volume is placed: emplace_back may move them.
    for (std::size_t i = 0; i < channels.size(); ++i) {
        targets.push_back(ChannelTarget{channels[i], &volumes[i]});
    }
    const ChunkScatter scatter(image, array, std::move(targets));
    const std::size_t dims = array.shape.size();
    std::vector<std::vector<std::int64_t>> needed(dims);
    for (std::size_t d = 0; d < dims; ++d) {
        const std::int64_t grid = (array.shape[d] + array.chunks[d] - 1) / array.chunks[d];
        if (static_cast<double>(grid) > MAX_CHUNKS) {
            throw DataFileError(array.metadataFile.string(), "\"shape\"",
                                "more than " + std::to_string(static_cast<int>(MAX_CHUNKS)) +
                                    " chunks along one axis");
        }
        needed[d] = neededBlocks(scatter, d, 0, array.chunks[d], grid);
    }
    const BlockGrid grid(std::move(needed));
    if (grid.countAsDouble() > MAX_CHUNKS) {
        throw DataFileError(array.metadataFile.string(), "\"chunks\"",
                            "reading " + std::to_string(grid.countAsDouble()) +
                                " chunks is more than Marion's limit of " +
                                std::to_string(static_cast<int>(MAX_CHUNKS)));
    }
    // Chunks (or shards) are independent and write disjoint voxels.
    parallelFor(grid.count(), [&](std::size_t begin, std::size_t end) {
        for (std::size_t i = begin; i < end; ++i) {
            const std::vector<std::int64_t> index = grid.at(i);
            if (array.codecs.sharding) {
                readShard(array, scatter, index);
            } else {
                readPlainChunk(array, scatter, index);
            }
        }
    });
    return volumes;
}

} // namespace marion::detail
