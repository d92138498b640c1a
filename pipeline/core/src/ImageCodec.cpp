#include <marion/core/Error.h>
#include <marion/core/FileIo.h>
#include <marion/core/ImageCodec.h>

#include <png.h>
#include <turbojpeg.h>

#include <algorithm>
#include <cctype>
#include <string>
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

struct TurboBuffer {
    unsigned char* data = nullptr;
    unsigned long capacity = 0;
};

// Per-thread output buffer reused between frames: TurboJPEG writes into it
// without reallocating (TJFLAG_NOREALLOC), then the compressed bytes (tens of
// kilobytes, not a frame) are copied to the caller's vector.
TurboBuffer& threadBuffer(unsigned long needed) {
    struct Owner {
        TurboBuffer buffer;
        ~Owner() { tjFree(buffer.data); }
    };
    thread_local Owner owner;
    if (owner.buffer.capacity < needed) {
        tjFree(owner.buffer.data);
        owner.buffer.data = tjAlloc(static_cast<int>(needed));
        owner.buffer.capacity = owner.buffer.data != nullptr ? needed : 0;
        if (owner.buffer.data == nullptr) {
            throw ImageError("cannot allocate " + std::to_string(needed) + " bytes for a JPEG");
        }
    }
    return owner.buffer;
}

} // namespace

JpegEncoder::JpegEncoder()
    : mHandle(tjInitCompress()) {
    if (mHandle == nullptr) {
        throw ImageError(std::string("cannot initialise the TurboJPEG encoder: ") +
                         tjGetErrorStr2(nullptr));
    }
}

JpegEncoder::~JpegEncoder() {
    if (mHandle != nullptr) {
        tjDestroy(mHandle);
    }
}

JpegEncoder::JpegEncoder(JpegEncoder&& other) noexcept
    : mHandle(std::exchange(other.mHandle, nullptr)) {}

JpegEncoder& JpegEncoder::operator=(JpegEncoder&& other) noexcept {
    std::swap(mHandle, other.mHandle);
    return *this;
}

void JpegEncoder::encode(const ImageView& image, const JpegSettings& settings,
                         std::vector<std::uint8_t>& out) {
    requireImage(image, "JPEG-encode");
    if (settings.quality < 1 || settings.quality > 100) {
        throw ImageError("JPEG quality must be 1..100, not " + std::to_string(settings.quality));
    }
    const int subsampling =
        image.format == PixelFormat::Gray8 ? TJSAMP_GRAY : turboSubsampling(settings.subsampling);
    TurboBuffer& buffer = threadBuffer(tjBufSize(image.width, image.height, subsampling));
    unsigned char* destination = buffer.data;
    unsigned long size = buffer.capacity;
    int flags = TJFLAG_NOREALLOC;
    if (image.rowOrder == RowOrder::BottomUp) {
        flags |= TJFLAG_BOTTOMUP; // TurboJPEG walks the rows upward: no flip copy
    }
    if (settings.accurateDct) {
        flags |= TJFLAG_ACCURATEDCT;
    }
    if (tjCompress2(mHandle, image.data, image.width, static_cast<int>(image.stride), image.height,
                    turboFormat(image.format), &destination, &size, subsampling, settings.quality,
                    flags) != 0) {
        throw ImageError(std::string("JPEG encoding failed: ") + tjGetErrorStr2(mHandle));
    }
    out.assign(destination, destination + size);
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
