#include <marion/data/PagedArray.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <vector>

namespace marion {
namespace {

TEST(PagedArrayTest, BlocksArePowersOfTwoOfElements) {
    const PagedArray<float> array(100); // 25 floats fit; 16 is the power of two below
    EXPECT_EQ(array.elementsPerBlock(), 16u);
    EXPECT_EQ(PagedArray<double>(1).elementsPerBlock(), 1u) << "at least one element";
    EXPECT_EQ(PagedArray<std::uint8_t>().elementsPerBlock(),
              PagedArray<std::uint8_t>::DEFAULT_BLOCK_BYTES);
}

TEST(PagedArrayTest, ElementsSpanManyBlocksAndReadBackInOrder) {
    PagedArray<int> array(64); // 16 ints per block
    for (int i = 0; i < 1000; ++i) {
        array.push_back(i);
    }
    EXPECT_EQ(array.size(), 1000u);
    EXPECT_EQ(array.blockCount(), 63u);
    EXPECT_EQ(array.block(62).size(), 1000u - 62u * 16u);
    for (int i = 0; i < 1000; ++i) {
        ASSERT_EQ(array[static_cast<std::size_t>(i)], i);
    }
    std::size_t seen = 0;
    array.forEachBlock([&](std::span<const int> block, std::size_t first) {
        EXPECT_EQ(first, seen);
        for (std::size_t i = 0; i < block.size(); ++i) {
            ASSERT_EQ(block[i], static_cast<int>(first + i));
        }
        seen += block.size();
    });
    EXPECT_EQ(seen, 1000u);
    EXPECT_EQ(std::accumulate(array.begin(), array.end(), 0), 999 * 1000 / 2);
}

TEST(PagedArrayTest, AppendCopyToAndToVectorCrossBlockBoundaries) {
    PagedArray<int> array(32); // 8 per block
    std::vector<int> values(37);
    std::iota(values.begin(), values.end(), 100);
    array.push_back(1);
    array.append(values);
    EXPECT_EQ(array.size(), 38u);
    std::vector<int> window(20);
    array.copyTo(5, window);
    for (int i = 0; i < 20; ++i) {
        EXPECT_EQ(window[static_cast<std::size_t>(i)], 104 + i);
    }
    const std::vector<int> all = array.toVector();
    EXPECT_EQ(all.front(), 1);
    EXPECT_EQ(all.back(), 136);
}

TEST(PagedArrayTest, ResizeGrowsWithTheValueAndShrinksFreeingBlocks) {
    PagedArray<std::uint16_t> array(8); // 4 per block
    array.resize(10, 7);
    EXPECT_EQ(array.blockCount(), 3u);
    EXPECT_EQ(array[9], 7);
    array.resize(3);
    EXPECT_EQ(array.blockCount(), 1u);
    array.resize(6, 9);
    EXPECT_EQ(array[2], 7);
    EXPECT_EQ(array[3], 9) << "regrown elements take the new value, not stale memory";
    EXPECT_EQ(array[5], 9);
    array.clear();
    EXPECT_TRUE(array.empty());
    EXPECT_EQ(array.blockCount(), 0u);
}

TEST(PagedArrayTest, CopiesAreDeepAndEqualityComparesElements) {
    PagedArray<int> a(16);
    a.assign({1, 2, 3, 4, 5, 6, 7});
    PagedArray<int> b = a;
    EXPECT_EQ(a, b);
    b[6] = 70;
    EXPECT_EQ(a[6], 7);
    EXPECT_FALSE(a == b);
    PagedArray<int> c = std::move(b);
    EXPECT_EQ(c[6], 70);
}

TEST(PagedArrayTest, IteratorsWorkWithStandardAlgorithms) {
    PagedArray<int> array(16);
    for (int i = 50; i > 0; --i) {
        array.push_back(i);
    }
    std::sort(array.begin(), array.end());
    EXPECT_TRUE(std::is_sorted(array.begin(), array.end()));
    EXPECT_EQ(array[0], 1);
    EXPECT_EQ(*std::max_element(array.begin(), array.end()), 50);
    EXPECT_EQ(array.end() - array.begin(), 50);
}

} // namespace
} // namespace marion
