#pragma once
// Paged memory for datasets (paper §4.1.2): an array stored as a number of
// fixed-size contiguous blocks, so a large volume or point set never needs
// one contiguous allocation. Code that touches the elements in bulk walks the
// blocks (forEachBlock, block()); element access and the iterators hide them.

#include <marion/core/Assert.h>

#include <algorithm>
#include <bit>
#include <cstddef>
#include <initializer_list>
#include <iterator>
#include <memory>
#include <span>
#include <type_traits>
#include <vector>

namespace marion {

template <class T> class PagedArray {
    static_assert(std::is_trivially_copyable_v<T>, "paged elements are copied as bytes");

public:
    using value_type = T;

    // 4 MiB blocks: large enough that per-block overhead vanishes, small
    // enough that a 1024x1024x58 channel is 60 blocks, not one allocation.
    static constexpr std::size_t DEFAULT_BLOCK_BYTES = std::size_t{4} << 20;

    // An empty array whose blocks hold the largest power of two of elements
    // that fits in `blockBytes` (at least one element).
    PagedArray()
        : PagedArray(DEFAULT_BLOCK_BYTES) {}
    explicit PagedArray(std::size_t blockBytes)
        : mShift(static_cast<unsigned>(
              std::bit_width(std::max<std::size_t>(1, blockBytes / sizeof(T))) - 1))
        , mMask((std::size_t{1} << mShift) - 1) {}
    PagedArray(std::initializer_list<T> values)
        : PagedArray() {
        assign(values);
    }

    PagedArray(const PagedArray& other)
        : mShift(other.mShift)
        , mMask(other.mMask) {
        copyFrom(other);
    }
    PagedArray& operator=(const PagedArray& other) {
        if (this != &other) {
            mShift = other.mShift;
            mMask = other.mMask;
            clear();
            copyFrom(other);
        }
        return *this;
    }
    PagedArray(PagedArray&&) noexcept = default;
    PagedArray& operator=(PagedArray&&) noexcept = default;
    ~PagedArray() = default;

    [[nodiscard]] std::size_t size() const noexcept { return mSize; }
    [[nodiscard]] bool empty() const noexcept { return mSize == 0; }
    [[nodiscard]] std::size_t byteSize() const noexcept { return mSize * sizeof(T); }
    [[nodiscard]] std::size_t elementsPerBlock() const noexcept { return mMask + 1; }
    [[nodiscard]] std::size_t blockCount() const noexcept { return mBlocks.size(); }

    // Block `b`: full except the last, which holds what is left.
    [[nodiscard]] std::span<T> block(std::size_t b) noexcept {
        MARION_ASSERT(b < mBlocks.size(), "PagedArray::block(): no such block");
        return {mBlocks[b].get(), blockLength(b)};
    }
    [[nodiscard]] std::span<const T> block(std::size_t b) const noexcept {
        MARION_ASSERT(b < mBlocks.size(), "PagedArray::block(): no such block");
        return {mBlocks[b].get(), blockLength(b)};
    }

    [[nodiscard]] T& operator[](std::size_t i) noexcept { return mBlocks[i >> mShift][i & mMask]; }
    [[nodiscard]] const T& operator[](std::size_t i) const noexcept {
        return mBlocks[i >> mShift][i & mMask];
    }

    void push_back(const T& value) {
        if ((mSize & mMask) == 0 && (mSize >> mShift) == mBlocks.size()) {
            mBlocks.push_back(std::make_unique_for_overwrite<T[]>(elementsPerBlock()));
        }
        (*this)[mSize++] = value;
    }

    // Grows with copies of `value` or shrinks (freeing blocks no longer used).
    void resize(std::size_t count, const T& value = T{}) {
        const std::size_t needed = (count + mMask) >> mShift;
        while (mBlocks.size() < needed) {
            mBlocks.push_back(std::make_unique_for_overwrite<T[]>(elementsPerBlock()));
        }
        // Fill block by block: a per-element loop through operator[] runs at
        // a fraction of memory bandwidth on 60-Mvoxel volumes.
        for (std::size_t at = mSize; at < count;) {
            const std::size_t run = std::min(elementsPerBlock() - (at & mMask), count - at);
            std::fill_n(&(*this)[at], run, value);
            at += run;
        }
        mBlocks.resize(needed);
        mSize = count;
    }

    void clear() noexcept {
        mBlocks.clear();
        mSize = 0;
    }

    // Replaces the contents with `values`.
    void assign(std::span<const T> values) {
        clear();
        append(values);
    }
    void assign(std::initializer_list<T> values) {
        assign(std::span<const T>(values.begin(), values.size()));
    }

    // Appends `values`, block by block.
    void append(std::span<const T> values) {
        std::size_t done = 0;
        const std::size_t start = mSize;
        resizeForOverwrite(mSize + values.size());
        while (done < values.size()) {
            const std::size_t at = start + done;
            const std::size_t room = elementsPerBlock() - (at & mMask);
            const std::size_t count = std::min(room, values.size() - done);
            std::copy_n(values.data() + done, count, &(*this)[at]);
            done += count;
        }
    }

    // Calls f(span, firstIndex) for every block in order.
    template <class F> void forEachBlock(F&& f) const {
        for (std::size_t b = 0; b < mBlocks.size(); ++b) {
            f(block(b), b << mShift);
        }
    }
    template <class F> void forEachBlock(F&& f) {
        for (std::size_t b = 0; b < mBlocks.size(); ++b) {
            f(block(b), b << mShift);
        }
    }

    // Copies elements [first, first + out.size()) into `out`.
    void copyTo(std::size_t first, std::span<T> out) const noexcept {
        MARION_ASSERT(first + out.size() <= mSize, "PagedArray::copyTo(): range out of bounds");
        std::size_t done = 0;
        while (done < out.size()) {
            const std::size_t at = first + done;
            const std::size_t count =
                std::min(elementsPerBlock() - (at & mMask), out.size() - done);
            std::copy_n(&(*this)[at], count, out.data() + done);
            done += count;
        }
    }
    // Overwrites elements [first, first + in.size()) with `in`.
    void copyFrom(std::size_t first, std::span<const T> in) noexcept {
        MARION_ASSERT(first + in.size() <= mSize, "PagedArray::copyFrom(): range out of bounds");
        std::size_t done = 0;
        while (done < in.size()) {
            const std::size_t at = first + done;
            const std::size_t count = std::min(elementsPerBlock() - (at & mMask), in.size() - done);
            std::copy_n(in.data() + done, count, &(*this)[at]);
            done += count;
        }
    }

    // A contiguous copy, for code that must hand one pointer to a library.
    [[nodiscard]] std::vector<T> toVector() const {
        std::vector<T> out(mSize);
        copyTo(0, out);
        return out;
    }

    [[nodiscard]] bool operator==(const PagedArray& other) const {
        if (mSize != other.mSize) {
            return false;
        }
        for (std::size_t i = 0; i < mSize; ++i) {
            if (!((*this)[i] == other[i])) {
                return false;
            }
        }
        return true;
    }

    template <bool Const> class Iterator {
        using Owner = std::conditional_t<Const, const PagedArray, PagedArray>;

    public:
        using iterator_category = std::random_access_iterator_tag;
        using iterator_concept = std::random_access_iterator_tag;
        using value_type = T;
        using difference_type = std::ptrdiff_t;
        using reference = std::conditional_t<Const, const T&, T&>;
        using pointer = std::conditional_t<Const, const T*, T*>;

        Iterator() = default;
        Iterator(Owner* owner, std::size_t index)
            : mOwner(owner)
            , mIndex(index) {}
        reference operator*() const { return (*mOwner)[mIndex]; }
        pointer operator->() const { return &(*mOwner)[mIndex]; }
        reference operator[](difference_type n) const {
            return (*mOwner)[static_cast<std::size_t>(static_cast<difference_type>(mIndex) + n)];
        }
        Iterator& operator++() {
            ++mIndex;
            return *this;
        }
        Iterator operator++(int) {
            Iterator old = *this;
            ++mIndex;
            return old;
        }
        Iterator& operator--() {
            --mIndex;
            return *this;
        }
        Iterator operator--(int) {
            Iterator old = *this;
            --mIndex;
            return old;
        }
        Iterator& operator+=(difference_type n) {
            mIndex = static_cast<std::size_t>(static_cast<difference_type>(mIndex) + n);
            return *this;
        }
        Iterator& operator-=(difference_type n) { return *this += -n; }
        friend Iterator operator+(Iterator it, difference_type n) { return it += n; }
        friend Iterator operator+(difference_type n, Iterator it) { return it += n; }
        friend Iterator operator-(Iterator it, difference_type n) { return it -= n; }
        friend difference_type operator-(const Iterator& a, const Iterator& b) {
            return static_cast<difference_type>(a.mIndex) - static_cast<difference_type>(b.mIndex);
        }
        friend bool operator==(const Iterator& a, const Iterator& b) {
            return a.mIndex == b.mIndex;
        }
        friend auto operator<=>(const Iterator& a, const Iterator& b) {
            return a.mIndex <=> b.mIndex;
        }

    private:
        Owner* mOwner = nullptr;
        std::size_t mIndex = 0;
    };
    using iterator = Iterator<false>;
    using const_iterator = Iterator<true>;

    [[nodiscard]] iterator begin() noexcept { return {this, 0}; }
    [[nodiscard]] iterator end() noexcept { return {this, mSize}; }
    [[nodiscard]] const_iterator begin() const noexcept { return {this, 0}; }
    [[nodiscard]] const_iterator end() const noexcept { return {this, mSize}; }

private:
    [[nodiscard]] std::size_t blockLength(std::size_t b) const noexcept {
        return b + 1 < mBlocks.size() ? elementsPerBlock() : mSize - (b << mShift);
    }
    void resizeForOverwrite(std::size_t count) {
        const std::size_t needed = (count + mMask) >> mShift;
        while (mBlocks.size() < needed) {
            mBlocks.push_back(std::make_unique_for_overwrite<T[]>(elementsPerBlock()));
        }
        mSize = count;
    }
    void copyFrom(const PagedArray& other) {
        resizeForOverwrite(other.mSize);
        for (std::size_t b = 0; b < mBlocks.size(); ++b) {
            const auto source = other.block(b);
            std::copy(source.begin(), source.end(), mBlocks[b].get());
        }
    }

    unsigned mShift;
    std::size_t mMask;
    std::vector<std::unique_ptr<T[]>> mBlocks;
    std::size_t mSize = 0;
};

} // namespace marion
