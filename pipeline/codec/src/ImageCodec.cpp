#include "JpegStrips.h"

#include <marion/codec/ImageCodec.h>
#include <marion/core/Error.h>
#include <marion/core/FileIo.h>

#include <png.h>
#include <turbojpeg.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <span>
#include <string>
#include <thread>
#include <utility>

namespace marion {
namespace {

std::string lowerExtension(const std::filesystem::path& path) {
    std::string extension = path.extension().string();
    std::transform(extension.begin(), extension.end(), extension.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return extension;
}

void requireImage(const ImageView& image, const char* what) {
    if (image.empty()) {
        throw ImageError(std::string("cannot ") + what + " an empty image");
    }
    const std::ptrdiff_t rowBytes = std::ptrdiff_t{image.width} * bytesPerPixel(image.format);
    if (image.stride < rowBytes) {
        throw ImageError(std::string("cannot ") + what + " an image whose stride " +
                         std::to_string(image.stride) + " is shorter than its rows (" +
                         std::to_string(rowBytes) + " bytes)");
    }
}

TJPF turboFormat(PixelFormat format) {
    switch (format) {
    case PixelFormat::RGBA8:
        return TJPF_RGBX; // alpha is not encoded
    case PixelFormat::RGB8:
        return TJPF_RGB;
    case PixelFormat::Gray8:
        return TJPF_GRAY;
    }
    return TJPF_UNKNOWN;
}

int turboSubsampling(ChromaSubsampling subsampling) {
    switch (subsampling) {
    case ChromaSubsampling::S444:
        return TJSAMP_444;
    case ChromaSubsampling::S422:
        return TJSAMP_422;
    case ChromaSubsampling::S420:
        return TJSAMP_420;
    }
    return TJSAMP_420;
}

struct TurboFree {
    void operator()(unsigned char* data) const noexcept { tjFree(data); }
};

// An output buffer TurboJPEG writes into without reallocating
// (TJFLAG_NOREALLOC), kept from frame to frame.
struct TurboBuffer {
    std::unique_ptr<unsigned char, TurboFree> data;
    unsigned long capacity = 0;
    unsigned long size = 0; // of the last encode

    void reserve(unsigned long needed) {
        if (capacity >= needed) {
            return;
        }
        data.reset();
        capacity = 0;
        data.reset(tjAlloc(static_cast<int>(needed)));
        if (data == nullptr) {
            throw ImageError("cannot allocate " + std::to_string(needed) + " bytes for a JPEG");
        }
        capacity = needed;
    }
};

struct TurboHandle {
    tjhandle handle = tjInitCompress();
    TurboHandle() {
        if (handle == nullptr) {
            throw ImageError(std::string("cannot initialise the TurboJPEG encoder: ") +
                             tjGetErrorStr2(nullptr));
        }
    }
    ~TurboHandle() { tjDestroy(handle); }
    TurboHandle(const TurboHandle&) = delete;
    TurboHandle& operator=(const TurboHandle&) = delete;
};

// Rows [top, top + rows) of the picture (top counted from its top), as a
// view of the same memory and row order.
ImageView rowsOf(const ImageView& image, int top, int rows) {
    ImageView part = image;
    part.height = rows;
    // The first stored row of the block: its top row when stored top-down,
    // its bottom row when stored bottom-up.
    part.data = image.row(image.rowOrder == RowOrder::TopDown ? top : top + rows - 1);
    return part;
}

} // namespace

// One frame's work: the image, how it is cut, and each strip's result.
// Strips are claimed one at a time, by the calling thread and the helpers
// alike, so a helper that wakes late (its core was asleep, or the scheduler
// queued it behind the caller) takes what is left or nothing, and the
// frame ends when its last strip does, never waiting for a helper that
// claimed none.
struct JpegEncoder::Impl {
    explicit Impl(int threadCount)
        : handles(static_cast<std::size_t>(threadCount)) {
        helpers.reserve(handles.size() - 1);
        for (std::size_t i = 1; i < handles.size(); ++i) {
            helpers.emplace_back([this, i] { helperMain(i); });
        }
    }

    ~Impl() {
        {
            const std::lock_guard lock(mutex);
            stopping = true;
        }
        wake.notify_all();
        for (std::thread& helper : helpers) {
            helper.join();
        }
    }

    Impl(const Impl&) = delete;
    Impl& operator=(const Impl&) = delete;

    // The claim word: the frame (32 bits), its strip count and the next
    // strip to take (16 bits each), swapped as one, so that a helper still
    // holding an earlier frame's number can claim nothing of this one.
    static constexpr std::uint64_t claimWord(std::uint32_t frame, std::uint32_t count,
                                             std::uint32_t next) {
        return (std::uint64_t{frame} << 32U) | (std::uint64_t{count} << 16U) | next;
    }
    static constexpr std::uint32_t frameOf(std::uint64_t word) {
        return static_cast<std::uint32_t>(word >> 32U);
    }
    static constexpr std::uint32_t countOf(std::uint64_t word) {
        return static_cast<std::uint32_t>((word >> 16U) & 0xFFFFU);
    }
    static constexpr std::uint32_t nextOf(std::uint64_t word) {
        return static_cast<std::uint32_t>(word & 0xFFFFU);
    }

    // Rows of strip `strip` of the frame in hand: the plan's height, less
    // for the last.
    [[nodiscard]] int stripRows(std::size_t strip) const noexcept {
        return std::min(plan.height, image.height - static_cast<int>(strip) * plan.height);
    }

    void encodeStrip(std::size_t participant, std::size_t strip) noexcept {
        TurboBuffer& buffer = outputs[strip];
        const ImageView part =
            rowsOf(image, static_cast<int>(strip) * plan.height, stripRows(strip));
        unsigned char* destination = buffer.data.get();
        unsigned long size = buffer.capacity;
        if (tjCompress2(handles[participant].handle, part.data, part.width,
                        static_cast<int>(part.stride), part.height, format, &destination, &size,
                        subsampling, quality, flags) != 0) {
            errors[strip] = tjGetErrorStr2(handles[participant].handle);
            buffer.size = 0;
            return;
        }
        buffer.size = size;
    }

    // Takes strips of frame `frame` until none is left.
    void runStrips(std::size_t participant, std::uint32_t frame) noexcept {
        std::uint64_t word = claim.load();
        for (;;) {
            if (frameOf(word) != frame || nextOf(word) >= countOf(word)) {
                return;
            }
            if (!claim.compare_exchange_weak(word, word + 1)) {
                continue; // `word` now holds the claim word as it is
            }
            encodeStrip(participant, nextOf(word));
            if (stripsDone.fetch_add(1) + 1 == countOf(word) && participant != 0) {
                // The last strip: wake the caller if it stopped yielding.
                // Only then, as a wake-up would pull it onto this helper's
                // core (the scheduler's wake affinity) for the next frame.
                bool asleep = false;
                {
                    const std::lock_guard lock(mutex);
                    asleep = callerWaiting;
                }
                if (asleep) {
                    finished.notify_one();
                }
            }
            word = claim.load();
        }
    }

    void helperMain(std::size_t participant) {
        std::uint32_t seen = 0;
        for (;;) {
            {
                std::unique_lock lock(mutex);
                wake.wait(lock, [&] { return stopping || frameNumber != seen; });
                if (stopping) {
                    return;
                }
                seen = frameNumber;
            }
            runStrips(participant, seen);
        }
    }

    // After the caller's own strips, until the helpers' are done: yielding
    // at first (a helper queued on this core then runs), asleep after
    // kYieldFor (helpers slowed down by other work on the machine).
    void waitForStrips(std::uint32_t count) {
        constexpr auto kYieldFor = std::chrono::milliseconds(2);
        const auto until = std::chrono::steady_clock::now() + kYieldFor;
        while (stripsDone.load() < count) {
            if (std::chrono::steady_clock::now() > until) {
                std::unique_lock lock(mutex);
                callerWaiting = true;
                finished.wait(lock, [&] { return stripsDone.load() >= count; });
                callerWaiting = false;
                return;
            }
            std::this_thread::yield();
        }
    }

    void encode(const ImageView& picture, const JpegSettings& settings,
                std::vector<std::uint8_t>& out) {
        image = picture;
        format = turboFormat(picture.format);
        subsampling = picture.format == PixelFormat::Gray8 ? TJSAMP_GRAY
                                                           : turboSubsampling(settings.subsampling);
        quality = settings.quality;
        flags = TJFLAG_NOREALLOC;
        if (picture.rowOrder == RowOrder::BottomUp) {
            flags |= TJFLAG_BOTTOMUP; // TurboJPEG walks the rows upward: no flip copy
        }
        if (settings.accurateDct) {
            flags |= TJFLAG_ACCURATEDCT;
        }
        // Strips are cut in whole MCUs (minimum coded units: the blocks whose
        // chroma is sampled together).
        plan = jpeg_strips::planStrips(picture.width, picture.height, tjMCUWidth[subsampling],
                                       tjMCUHeight[subsampling], static_cast<int>(handles.size()),
                                       kMinStripPixels);
        const auto count = static_cast<std::size_t>(plan.count);
        if (outputs.size() < count) {
            outputs.resize(count);
        }
        for (std::size_t strip = 0; strip < count; ++strip) {
            outputs[strip].reserve(tjBufSize(picture.width, stripRows(strip), subsampling));
        }
        errors.assign(count, {});
        if (count == 1) {
            encodeStrip(0, 0);
        } else {
            std::uint32_t frame = 0;
            {
                const std::lock_guard lock(mutex);
                frame = ++frameNumber;
                stripsDone.store(0);
                // Published last: a helper that claims a strip sees the
                // frame written above.
                claim.store(claimWord(frame, static_cast<std::uint32_t>(count), 0));
            }
            wake.notify_all();
            runStrips(0, frame);
            waitForStrips(static_cast<std::uint32_t>(count));
        }
        for (std::size_t strip = 0; strip < count; ++strip) {
            if (!errors[strip].empty()) {
                throw ImageError("JPEG encoding failed: " + errors[strip]);
            }
        }
        if (count == 1) {
            out.assign(outputs[0].data.get(), outputs[0].data.get() + outputs[0].size);
            return;
        }
        scans.clear();
        for (std::size_t strip = 0; strip < count; ++strip) {
            scans.emplace_back(outputs[strip].data.get(), outputs[strip].size);
        }
        jpeg_strips::joinStrips(scans, picture.height, plan.restartMcus, out);
    }

    std::vector<TurboHandle> handles;                 // [0]: the calling thread's
    std::vector<std::thread> helpers;                 // helper i - 1 uses handles[i]
    std::vector<TurboBuffer> outputs;                 // one per strip
    std::vector<std::string> errors;                  // one per strip; empty: it encoded
    std::vector<std::span<const std::uint8_t>> scans; // the strips' JPEGs, to join

    // The frame in hand; written by the calling thread before it publishes
    // the claim word, read by whoever claims a strip of it.
    ImageView image;
    TJPF format = TJPF_RGBX;
    int subsampling = TJSAMP_420;
    int quality = 85;
    int flags = 0;
    jpeg_strips::StripPlan plan;
    std::atomic<std::uint64_t> claim{0};
    std::atomic<std::uint32_t> stripsDone{0};

    std::mutex mutex;
    std::condition_variable wake;
    std::condition_variable finished;
    std::uint32_t frameNumber = 0; // the frame helpers are woken for
    bool callerWaiting = false;    // asleep on `finished`
    bool stopping = false;
};

JpegEncoder::JpegEncoder(int threads) {
    if (threads < 1 || threads > 64) {
        throw ImageError("a JPEG encoder runs on 1..64 threads, not " + std::to_string(threads));
    }
    mImpl = std::make_unique<Impl>(threads);
}

JpegEncoder::~JpegEncoder() = default;
JpegEncoder::JpegEncoder(JpegEncoder&&) noexcept = default;
JpegEncoder& JpegEncoder::operator=(JpegEncoder&&) noexcept = default;

int JpegEncoder::threads() const noexcept {
    return mImpl != nullptr ? static_cast<int>(mImpl->handles.size()) : 0;
}

void JpegEncoder::encode(const ImageView& image, const JpegSettings& settings,
                         std::vector<std::uint8_t>& out) {
    requireImage(image, "JPEG-encode");
    if (settings.quality < 1 || settings.quality > 100) {
        throw ImageError("JPEG quality must be 1..100, not " + std::to_string(settings.quality));
    }
    if (mImpl == nullptr) {
        throw ImageError("cannot encode with a JPEG encoder that was moved from");
    }
    mImpl->encode(image, settings, out);
}

std::vector<std::uint8_t> JpegEncoder::encode(const ImageView& image,
                                              const JpegSettings& settings) {
    std::vector<std::uint8_t> out;
    encode(image, settings, out);
    return out;
}

Image decodeJpeg(std::span<const std::uint8_t> jpeg) {
    tjhandle handle = tjInitDecompress();
    if (handle == nullptr) {
        throw ImageError(std::string("cannot initialise the TurboJPEG decoder: ") +
                         tjGetErrorStr2(nullptr));
    }
    struct Guard {
        tjhandle handle;
        ~Guard() { tjDestroy(handle); }
    } guard{handle};
    int width = 0;
    int height = 0;
    int subsampling = 0;
    int colourspace = 0;
    if (tjDecompressHeader3(handle, jpeg.data(), static_cast<unsigned long>(jpeg.size()), &width,
                            &height, &subsampling, &colourspace) != 0) {
        throw ImageError(std::string("not a readable JPEG: ") + tjGetErrorStr2(handle));
    }
    Image image(width, height, PixelFormat::RGBA8);
    if (tjDecompress2(handle, jpeg.data(), static_cast<unsigned long>(jpeg.size()),
                      image.bytes().data(), width, static_cast<int>(image.stride()), height,
                      TJPF_RGBA, 0) != 0) {
        throw ImageError(std::string("JPEG decoding failed: ") + tjGetErrorStr2(handle));
    }
    return image;
}

std::vector<std::uint8_t> encodePng(const ImageView& image) {
    requireImage(image, "PNG-encode");
    png_image png{};
    png.version = PNG_IMAGE_VERSION;
    png.width = static_cast<png_uint_32>(image.width);
    png.height = static_cast<png_uint_32>(image.height);
    switch (image.format) {
    case PixelFormat::RGBA8:
        png.format = PNG_FORMAT_RGBA;
        break;
    case PixelFormat::RGB8:
        png.format = PNG_FORMAT_RGB;
        break;
    case PixelFormat::Gray8:
        png.format = PNG_FORMAT_GRAY;
        break;
    }
    // libpng's simplified API: a negative stride means the bottom row is first.
    const auto stride = static_cast<png_int_32>(image.stride);
    const png_int_32 rowStride = image.rowOrder == RowOrder::BottomUp ? -stride : stride;
    // One pass into a buffer of the format's worst-case size, rather than a
    // size query that would compress the image twice.
    std::vector<std::uint8_t> out(PNG_IMAGE_PNG_SIZE_MAX(png));
    png_alloc_size_t size = out.size();
    if (png_image_write_to_memory(&png, out.data(), &size, 0, image.data, rowStride, nullptr) ==
        0) {
        const std::string message = png.message;
        png_image_free(&png);
        throw ImageError("PNG encoding failed: " + message);
    }
    out.resize(size);
    return out;
}

Image decodePng(std::span<const std::uint8_t> bytes) {
    png_image png{};
    png.version = PNG_IMAGE_VERSION;
    if (png_image_begin_read_from_memory(&png, bytes.data(), bytes.size()) == 0) {
        const std::string message = png.message;
        png_image_free(&png);
        throw ImageError("not a readable PNG: " + message);
    }
    png.format = PNG_FORMAT_RGBA;
    if (png.width > (1u << 15) || png.height > (1u << 15)) {
        png_image_free(&png);
        throw ImageError("PNG of " + std::to_string(png.width) + "x" + std::to_string(png.height) +
                         " is larger than Marion reads");
    }
    Image image(static_cast<int>(png.width), static_cast<int>(png.height), PixelFormat::RGBA8);
    if (png_image_finish_read(&png, nullptr, image.bytes().data(),
                              static_cast<png_int_32>(image.stride()), nullptr) == 0) {
        const std::string message = png.message;
        png_image_free(&png);
        throw ImageError("PNG decoding failed: " + message);
    }
    return image;
}

void writeImageFile(const std::filesystem::path& path, const ImageView& image,
                    const JpegSettings& jpeg) {
    const std::string extension = lowerExtension(path);
    std::vector<std::uint8_t> bytes;
    if (extension == ".jpg" || extension == ".jpeg") {
        JpegEncoder encoder;
        encoder.encode(image, jpeg, bytes);
    } else if (extension == ".png") {
        bytes = encodePng(image);
    } else {
        throw ImageError("cannot write " + path.string() +
                         ": the extension must be .jpg, .jpeg or .png");
    }
    writeFileAtomically(path, bytes);
}

Image readImageFile(const std::filesystem::path& path) {
    const std::string extension = lowerExtension(path);
    if (extension != ".jpg" && extension != ".jpeg" && extension != ".png") {
        throw ImageError("cannot read " + path.string() +
                         ": the extension must be .jpg, .jpeg or .png");
    }
    const auto bytes = readFileBytes(path);
    try {
        return extension == ".png" ? decodePng(bytes) : decodeJpeg(bytes);
    } catch (const ImageError& error) {
        throw ImageError(path.string() + ": " + error.what());
    }
}

} // namespace marion
