#include <marion/core/Error.h>
#include <marion/data/DatasetCodec.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <limits>

namespace marion {
namespace {

static_assert(std::endian::native == std::endian::little,
              "the dataset encoding is little-endian and written as in memory");

constexpr std::uint32_t MESH_TAG = 0x4853454D;   // "MESH"
constexpr std::uint32_t FIBRES_TAG = 0x52424946; // "FIBR"
constexpr std::uint32_t VOLUME_TAG = 0x4C4F5656; // "VVOL"

class Writer {
public:
    template <class T> void put(const T& value) {
        const auto* bytes = reinterpret_cast<const std::uint8_t*>(&value);
        mOut.insert(mOut.end(), bytes, bytes + sizeof(T));
    }
    template <class T> void putArray(const PagedArray<T>& values) {
        mOut.reserve(mOut.size() + values.byteSize());
        values.forEachBlock([this](std::span<const T> block, std::size_t) {
            const auto* bytes = reinterpret_cast<const std::uint8_t*>(block.data());
            mOut.insert(mOut.end(), bytes, bytes + block.size_bytes());
        });
    }
    void putBytes(std::span<const std::uint8_t> bytes) {
        mOut.insert(mOut.end(), bytes.begin(), bytes.end());
    }
    std::vector<std::uint8_t> take() { return std::move(mOut); }

private:
    std::vector<std::uint8_t> mOut;
};

class Reader {
public:
    Reader(std::span<const std::uint8_t> bytes, const std::string& source)
        : mBytes(bytes)
        , mSource(source) {}

    [[noreturn]] void fail(const std::string& why) const {
        throw DataFileError(mSource, "byte " + std::to_string(mAt), why);
    }
    template <class T> T get() {
        if (mBytes.size() - mAt < sizeof(T)) {
            fail("truncated: " + std::to_string(sizeof(T)) + " more bytes expected");
        }
        T value;
        std::memcpy(&value, mBytes.data() + mAt, sizeof(T));
        mAt += sizeof(T);
        return value;
    }
    // A count of elements of `elementBytes` that must fit in what is left.
    std::uint64_t count(std::size_t elementBytes, const char* what) {
        const auto n = get<std::uint64_t>();
        if (n > (mBytes.size() - mAt) / elementBytes) {
            fail(std::string(what) + " count " + std::to_string(n) + " exceeds the data present");
        }
        return n;
    }
    template <class T> void getArray(PagedArray<T>& out, std::uint64_t n) {
        if (n > (mBytes.size() - mAt) / sizeof(T)) {
            fail("truncated array of " + std::to_string(n) + " elements");
        }
        out.resize(static_cast<std::size_t>(n));
        out.forEachBlock([this](std::span<T> block, std::size_t) {
            std::memcpy(block.data(), mBytes.data() + mAt, block.size_bytes());
            mAt += block.size_bytes();
        });
    }
    void expectTag(std::uint32_t tag, const char* what) {
        if (get<std::uint32_t>() != tag) {
            fail(std::string("not an encoded ") + what);
        }
    }
    [[nodiscard]] std::size_t remaining() const noexcept { return mBytes.size() - mAt; }
    void expectEnd() const {
        if (mAt != mBytes.size()) {
            fail(std::to_string(mBytes.size() - mAt) + " unexpected trailing bytes");
        }
    }

private:
    std::span<const std::uint8_t> mBytes;
    const std::string& mSource;
    std::size_t mAt = 0;
};

} // namespace

std::vector<std::uint8_t> encodeMesh(const Mesh& mesh) {
    Writer out;
    out.put(MESH_TAG);
    out.put(static_cast<std::uint64_t>(mesh.positions.size()));
    out.putArray(mesh.positions);
    out.put(static_cast<std::uint64_t>(mesh.normals.size()));
    out.putArray(mesh.normals);
    out.put(static_cast<std::uint64_t>(mesh.indices.size()));
    out.putArray(mesh.indices);
    return out.take();
}

Mesh decodeMesh(std::span<const std::uint8_t> bytes, const std::string& source) {
    Reader in(bytes, source);
    in.expectTag(MESH_TAG, "mesh");
    Mesh mesh;
    in.getArray(mesh.positions, in.count(sizeof(glm::vec3), "position"));
    in.getArray(mesh.normals, in.count(sizeof(glm::vec3), "normal"));
    in.getArray(mesh.indices, in.count(sizeof(std::uint32_t), "index"));
    in.expectEnd();
    mesh.validate();
    return mesh;
}

std::vector<std::uint8_t> encodeFibres(const FibreSet& fibres) {
    Writer out;
    out.put(FIBRES_TAG);
    out.put(static_cast<std::uint8_t>(fibres.hasRadii() ? 1 : 0));
    out.put(static_cast<std::uint64_t>(fibres.fibreCount()));
    for (const FibreRange& range : fibres.fibres()) {
        out.put(range.id);
        out.put(range.count);
    }
    out.put(static_cast<std::uint64_t>(fibres.vertexCount()));
    out.putArray(fibres.points());
    if (fibres.hasRadii()) {
        out.putArray(fibres.radii());
    }
    return out.take();
}

FibreSet decodeFibres(std::span<const std::uint8_t> bytes, const std::string& source) {
    Reader in(bytes, source);
    in.expectTag(FIBRES_TAG, "fibre set");
    const bool hasRadii = in.get<std::uint8_t>() != 0;
    const std::uint64_t fibreCount = in.count(2 * sizeof(std::uint32_t), "fibre");
    std::vector<std::pair<std::uint32_t, std::uint32_t>> ranges(
        static_cast<std::size_t>(fibreCount));
    std::uint64_t total = 0;
    for (auto& [id, count] : ranges) {
        id = in.get<std::uint32_t>();
        count = in.get<std::uint32_t>();
        total += count;
    }
    PagedArray<glm::vec3> points;
    const std::uint64_t pointCount = in.count(sizeof(glm::vec3), "point");
    if (pointCount != total) {
        in.fail("the fibres hold " + std::to_string(total) + " points but " +
                std::to_string(pointCount) + " are stored");
    }
    in.getArray(points, pointCount);
    PagedArray<float> radii;
    if (hasRadii) {
        in.getArray(radii, pointCount);
    }
    in.expectEnd();
    FibreSet fibres;
    std::size_t first = 0;
    for (const auto& [id, count] : ranges) {
        std::vector<glm::vec3> p(count);
        points.copyTo(first, p);
        std::vector<float> r(hasRadii ? count : 0);
        if (hasRadii) {
            radii.copyTo(first, r);
        }
        fibres.addFibre(id, p, r);
        first += count;
    }
    return fibres;
}

std::vector<std::uint8_t> encodeVolume(const Volume& volume) {
    Writer out;
    out.put(VOLUME_TAG);
    out.put(volume.dims());
    out.put(static_cast<std::uint8_t>(volume.type()));
    out.put(volume.voxelSizeUm());
    out.put(volume.originUm());
    out.put(static_cast<std::uint64_t>(volume.name().size()));
    out.putBytes(
        {reinterpret_cast<const std::uint8_t*>(volume.name().data()), volume.name().size()});
    volume.visit([&out](const auto& voxels) { out.putArray(voxels); });
    return out.take();
}

Volume decodeVolume(std::span<const std::uint8_t> bytes, const std::string& source) {
    Reader in(bytes, source);
    in.expectTag(VOLUME_TAG, "volume");
    const auto dims = in.get<glm::ivec3>();
    const auto type = in.get<std::uint8_t>();
    if (type > static_cast<std::uint8_t>(VoxelType::Float32)) {
        in.fail("unknown voxel type " + std::to_string(type));
    }
    const auto voxel = in.get<glm::vec3>();
    const auto origin = in.get<glm::vec3>();
    const std::uint64_t nameLength = in.count(1, "name byte");
    std::string name;
    for (std::uint64_t i = 0; i < nameLength; ++i) {
        name.push_back(static_cast<char>(in.get<std::uint8_t>()));
    }
    const auto voxelType = static_cast<VoxelType>(type);
    const std::uint64_t bytesPerVoxel = voxelType == VoxelType::UInt8    ? 1
                                        : voxelType == VoxelType::UInt16 ? 2
                                                                         : 4;
    // Checked before anything is allocated: a corrupt header must not ask
    // for gigabytes.
    if (dims.x <= 0 || dims.y <= 0 || dims.z <= 0 ||
        static_cast<std::uint64_t>(dims.x) * static_cast<std::uint64_t>(dims.y) *
                static_cast<std::uint64_t>(dims.z) * bytesPerVoxel !=
            in.remaining()) {
        in.fail("a " + std::to_string(dims.x) + "x" + std::to_string(dims.y) + "x" +
                std::to_string(dims.z) + " volume does not match the " +
                std::to_string(in.remaining()) + " voxel bytes present");
    }
    Volume volume(dims, voxelType, voxel, origin); // throws DataError for bad geometry
    volume.setName(std::move(name));
    volume.visit([&](auto& voxels) { in.getArray(voxels, voxels.size()); });
    in.expectEnd();
    if (voxelType == VoxelType::Float32) {
        for (const float v : volume.voxels<float>()) {
            if (!std::isfinite(v)) {
                in.fail("a voxel value is not finite");
            }
        }
    }
    return volume;
}

} // namespace marion
