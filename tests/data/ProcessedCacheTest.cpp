#include "TestSupport.h"

#include <marion/core/ContentHash.h>
#include <marion/core/Error.h>
#include <marion/core/FileIo.h>
#include <marion/data/DatasetCodec.h>
#include <marion/data/ProcessedCache.h>

#include <gtest/gtest.h>

#include <cstring>

namespace marion {
namespace {

FibreSet sampleFibres(bool radii) {
    FibreSet set;
    const glm::vec3 a[] = {{0, 0, 0}, {1, 2, 3}, {4, 5, 6}};
    const float r[] = {0.1f, 0.2f, 0.3f};
    set.addFibre(4, a, radii ? std::span<const float>(r) : std::span<const float>());
    set.addFibre(9, std::span<const glm::vec3>(a, 1),
                 radii ? std::span<const float>(r, 1) : std::span<const float>());
    return set;
}

Volume sampleVolume(VoxelType type) {
    Volume volume({5, 4, 3}, type, {0.054f, 0.054f, 0.29f}, {1, 2, 3});
    volume.setName("mito");
    volume.visit([](auto& voxels) {
        for (std::size_t i = 0; i < voxels.size(); ++i) {
            voxels[i] =
                static_cast<typename std::decay_t<decltype(voxels)>::value_type>(i * 7 % 200);
        }
    });
    return volume;
}

TEST(DatasetCodecTest, RoundTripsAreExact) {
    const Mesh mesh = makeIcosphere(3);
    const Mesh back = decodeMesh(encodeMesh(mesh), "mem");
    EXPECT_TRUE(back.positions == mesh.positions);
    EXPECT_TRUE(back.normals == mesh.normals);
    EXPECT_TRUE(back.indices == mesh.indices);

    for (const bool radii : {false, true}) {
        const FibreSet fibres = sampleFibres(radii);
        const FibreSet again = decodeFibres(encodeFibres(fibres), "mem");
        ASSERT_EQ(again.fibreCount(), 2u);
        EXPECT_EQ(again.fibres()[1].id, 9u);
        EXPECT_TRUE(again.points() == fibres.points());
        EXPECT_EQ(again.hasRadii(), radii);
        EXPECT_TRUE(again.radii() == fibres.radii());
    }
    for (const VoxelType type : {VoxelType::UInt8, VoxelType::UInt16, VoxelType::Float32}) {
        const Volume volume = sampleVolume(type);
        const Volume again = decodeVolume(encodeVolume(volume), "mem");
        EXPECT_EQ(again.dims(), volume.dims());
        EXPECT_EQ(again.type(), type);
        EXPECT_EQ(again.voxelSizeUm(), volume.voxelSizeUm());
        EXPECT_EQ(again.originUm(), volume.originUm());
        EXPECT_EQ(again.name(), "mito");
        EXPECT_EQ(again.valueAt(4, 3, 2), volume.valueAt(4, 3, 2));
    }
}

TEST(DatasetCodecTest, CorruptBytesAreRefusedWithoutHugeAllocations) {
    std::vector<std::uint8_t> mesh = encodeMesh(makeIcosphere(1));
    // Claim 2^60 positions.
    const std::uint64_t huge = std::uint64_t{1} << 60;
    std::memcpy(mesh.data() + 4, &huge, sizeof huge);
    EXPECT_THROW((void)decodeMesh(mesh, "m"), DataFileError);

    std::vector<std::uint8_t> volume = encodeVolume(sampleVolume(VoxelType::UInt8));
    const glm::ivec3 big{100000, 100000, 100000};
    std::memcpy(volume.data() + 4, &big, sizeof big);
    EXPECT_THROW((void)decodeVolume(volume, "v"), DataFileError);

    std::vector<std::uint8_t> truncated = encodeFibres(sampleFibres(true));
    truncated.resize(truncated.size() - 3);
    EXPECT_THROW((void)decodeFibres(truncated, "f"), DataFileError);

    std::vector<std::uint8_t> badIndex = encodeMesh(makeIcosphere(0));
    badIndex[badIndex.size() - 4] = 0xFF; // last index far out of range
    EXPECT_THROW((void)decodeMesh(badIndex, "m"), DataError);
    EXPECT_THROW((void)decodeMesh(encodeVolume(sampleVolume(VoxelType::UInt8)), "m"), DataFileError)
        << "a volume is not a mesh";
}

class ProcessedCacheTest : public ::testing::Test {
protected:
    test::ScratchDir scratch;
    ProcessedCache cache{scratch.path() / "cache"};

    CellLayer meshLayer() {
        CellLayer layer;
        layer.name = "membrane";
        layer.kind = LayerKind::Surface;
        layer.mesh = std::make_shared<const Mesh>(makeIcosphere(2));
        layer.key = ContentHash().add("membrane-inputs").hex();
        return layer;
    }
};

TEST_F(ProcessedCacheTest, StoredEntriesComeBackAndMissesSaySo) {
    const CellLayer layer = meshLayer();
    CacheLookup lookup = CacheLookup::Hit;
    EXPECT_FALSE(cache.load(layer.key, LayerKind::Surface, &lookup));
    EXPECT_EQ(lookup, CacheLookup::Miss);
    cache.store(layer);
    const auto loaded = cache.load(layer.key, LayerKind::Surface, &lookup);
    ASSERT_TRUE(loaded);
    EXPECT_EQ(lookup, CacheLookup::Hit);
    EXPECT_EQ(loaded->mesh->triangleCount(), layer.mesh->triangleCount());
    EXPECT_EQ(loaded->key, layer.key);
}

TEST_F(ProcessedCacheTest, CorruptEntriesAreDetectedDeletedAndMissed) {
    const CellLayer layer = meshLayer();
    cache.store(layer);
    const auto path = cache.entryPath(layer.key);
    std::vector<std::uint8_t> bytes = readFileBytes(path);

    const auto expectCorrupt = [&](std::vector<std::uint8_t> damaged, const char* what) {
        writeFileAtomically(path, damaged);
        CacheLookup lookup = CacheLookup::Hit;
        EXPECT_FALSE(cache.load(layer.key, LayerKind::Surface, &lookup)) << what;
        EXPECT_EQ(lookup, CacheLookup::Corrupt) << what;
        EXPECT_FALSE(std::filesystem::exists(path)) << what << ": a corrupt entry is removed";
    };
    std::vector<std::uint8_t> flipped = bytes;
    flipped[bytes.size() / 2] ^= 0x40;
    expectCorrupt(flipped, "a flipped payload byte");
    expectCorrupt(std::vector<std::uint8_t>(bytes.begin(),
                                            bytes.begin() + static_cast<long>(bytes.size() / 3)),
                  "truncation");
    expectCorrupt({'n', 'o', 'p', 'e'}, "garbage");
    std::vector<std::uint8_t> version = bytes;
    version[4] = 99;
    expectCorrupt(version, "another format version");

    cache.store(layer);
    CacheLookup lookup = CacheLookup::Hit;
    EXPECT_FALSE(cache.load(layer.key, LayerKind::Fibres, &lookup)) << "the kind is checked";
    EXPECT_EQ(lookup, CacheLookup::Corrupt);
}

TEST_F(ProcessedCacheTest, UnusableDirectoryIsAnIoError) {
    writeFileAtomically(scratch.path() / "file", std::vector<std::uint8_t>{1});
    EXPECT_THROW(ProcessedCache(scratch.path() / "file"), IoError);
}

TEST(ContentHashTest, HashesDependOnContentAndBoundaries) {
    EXPECT_EQ(ContentHash().add("abc").hex(), ContentHash().add("abc").hex());
    EXPECT_NE(ContentHash().add("ab").add("c").hex(), ContentHash().add("a").add("bc").hex());
    EXPECT_EQ(ContentHash().add("x").hex().size(), 32u);
    test::ScratchDir scratch;
    const auto file = scratch.write("data.bin", std::string(200000, 'q'));
    const std::vector<std::uint8_t> bytes = readFileBytes(file);
    EXPECT_EQ(ContentHash().addFile(file).hex(), ContentHash().add(bytes).hex());
    EXPECT_THROW((void)ContentHash().addFile(scratch.path() / "missing"), IoError);
}

} // namespace
} // namespace marion
