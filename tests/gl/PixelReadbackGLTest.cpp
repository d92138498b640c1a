// Read-back orientation and alignment: the picture's top row is row 0 of
// every image Marion produces, whatever GL's storage order.
#include "GlTest.h"

#include <marion/codec/ImageCodec.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/PixelReadback.h>
#include <marion/gl/RenderTarget.h>

#include <gtest/gtest.h>

namespace marion {
namespace {

using PixelReadbackGLTest = test::GLTest;

// Top half green, bottom half red, one blue pixel at the top-left corner,
// drawn in GL's coordinates (y up).
RenderTarget markedTarget(Extent size) {
    RenderTarget target({{TextureFormat::RGBA8}, std::nullopt, 1.0f}, size, "test/marked");
    target.bindForDrawing();
    glEnable(GL_SCISSOR_TEST);
    const auto fill = [&](int x, int y, int w, int h, float r, float g, float b) {
        glScissor(x, y, w, h);
        const float colour[4] = {r, g, b, 1.0f};
        glClearBufferfv(GL_COLOR, 0, colour);
    };
    fill(0, 0, size.width, size.height / 2, 1, 0, 0);
    fill(0, size.height / 2, size.width, size.height - size.height / 2, 0, 1, 0);
    fill(0, size.height - 1, 1, 1, 0, 0, 1);
    glDisable(GL_SCISSOR_TEST);
    return target;
}

void expectUpright(const ImageView& image) {
    const std::uint8_t* corner = image.pixel(0, 0);
    EXPECT_EQ(corner[2], 255) << "the top-left pixel must be the blue marker";
    EXPECT_EQ(corner[0], 0);
    EXPECT_EQ(image.pixel(image.width / 2, 1)[1], 255) << "the top must be green";
    EXPECT_EQ(image.pixel(image.width / 2, image.height - 1)[0], 255) << "the bottom must be red";
}

TEST_F(PixelReadbackGLTest, ReadBackIsUprightForOddWidths) {
    // 37 and 1 are not multiples of any alignment: rows must still line up.
    for (const Extent size : {Extent{37, 21}, Extent{1, 4}, Extent{640, 360}}) {
        const RenderTarget target = markedTarget(size);
        PixelReadback readback;
        const auto ticket = readback.start(target);
        const ImageView view = readback.wait(ticket);
        EXPECT_EQ(view.rowOrder, RowOrder::BottomUp);
        EXPECT_EQ(view.width, size.width);
        EXPECT_GE(view.stride, size.width * 4);
        expectUpright(view);
        readback.release(ticket);
        expectUpright(readColour(target).view());
    }
}

TEST_F(PixelReadbackGLTest, EncodedImagesAreUpright) {
    const RenderTarget target = markedTarget({64, 32});
    PixelReadback readback;
    const auto ticket = readback.start(target);
    const ImageView view = readback.wait(ticket);
    const Image fromPng = decodePng(encodePng(view));
    expectUpright(fromPng.view());
    JpegEncoder encoder;
    const Image fromJpeg =
        decodeJpeg(encoder.encode(view, {.quality = 100, .subsampling = ChromaSubsampling::S444}));
    EXPECT_GT(fromJpeg.view().pixel(32, 2)[1], 200);
    EXPECT_GT(fromJpeg.view().pixel(32, 30)[0], 200);
    readback.release(ticket);
}

TEST_F(PixelReadbackGLTest, RingOverlapsFramesAndReusesSlots) {
    PixelReadback readback(2);
    const RenderTarget a = markedTarget({16, 16});
    const auto first = readback.start(a);
    EXPECT_TRUE(readback.hasFreeSlot());
    const RenderTarget b = markedTarget({24, 8});
    const auto second = readback.start(b);
    EXPECT_FALSE(readback.hasFreeSlot());
    EXPECT_EQ(readback.wait(second).width, 24);
    EXPECT_EQ(readback.wait(first).width, 16);
    readback.release(first);
    EXPECT_TRUE(readback.hasFreeSlot());
    const RenderTarget c = markedTarget({48, 48}); // grows the slot's buffer
    const auto third = readback.start(c);
    expectUpright(readback.wait(third));
    readback.release(third);
    readback.release(second);
}

TEST_F(PixelReadbackGLTest, ExhaustingTheRingIsABug) {
    GTEST_FLAG_SET(death_test_style, "threadsafe");
    EXPECT_DEATH(
        {
            PixelReadback readback(1);
            const RenderTarget target = markedTarget({4, 4});
            (void)readback.start(target);
            (void)readback.start(target);
        },
        "every slot is still held");
}

} // namespace
} // namespace marion
