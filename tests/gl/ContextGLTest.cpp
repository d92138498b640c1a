// One context per worker thread (paper §5.4.2): contexts on separate threads
// render independently and identically.
#include <marion/gl/Context.h>
#include <marion/gl/GlObject.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/PixelReadback.h>
#include <marion/gl/ResourceManager.h>
#include <marion/scene/SphereScene.h>

#include <gtest/gtest.h>

#include <barrier>
#include <thread>
#include <vector>

namespace marion {
namespace {

std::vector<std::uint8_t> renderSphere(Extent size) {
    ResourceManager resources(ShaderLibrary(MARION_TEST_SHADER_DIR));
    SphereScene scene(resources, 4);
    const Image image = readColour(scene.render({size, SphereScene::defaultCamera()}));
    return {image.bytes().begin(), image.bytes().end()};
}

TEST(ContextGLTest, TwoThreadsRenderTheSameFrameConcurrently) {
    constexpr Extent SIZE{320, 180};
    std::vector<std::uint8_t> reference;
    {
        Context context;
        reference = renderSphere(SIZE);
    }
    std::vector<std::uint8_t> results[2];
    std::barrier ready(2);
    std::vector<std::thread> workers;
    for (int i = 0; i < 2; ++i) {
        workers.emplace_back([&, i] {
            Context context;
            EXPECT_EQ(Context::current(), &context);
            ready.arrive_and_wait(); // both contexts exist before either renders
            for (int frame = 0; frame < 3; ++frame) {
                results[i] = renderSphere(SIZE);
            }
        });
    }
    for (auto& worker : workers) {
        worker.join();
    }
    ASSERT_EQ(results[0].size(), reference.size());
    EXPECT_TRUE(results[0] == reference) << "thread 0 differs from the single-threaded frame";
    EXPECT_TRUE(results[1] == reference) << "thread 1 differs from the single-threaded frame";
}

TEST(ContextGLTest, EachThreadSeesOnlyItsOwnContext) {
    Context mine;
    Context* seen = &mine;
    std::thread([&seen] { seen = Context::current(); }).join();
    EXPECT_EQ(seen, nullptr);
    EXPECT_EQ(Context::current(), &mine);
}

TEST(ContextGLTest, AContextCanFollowAnotherOnTheSameThread) {
    for (int i = 0; i < 3; ++i) {
        Context context;
        gl::Buffer buffer;
        EXPECT_NE(buffer.id(), 0u);
    }
    EXPECT_EQ(Context::current(), nullptr);
}

TEST(ContextGLDeathTest, ASecondContextOnOneThreadIsABug) {
    GTEST_FLAG_SET(death_test_style, "threadsafe");
    EXPECT_DEATH(
        {
            Context first;
            Context second;
        },
        "one per thread");
}

TEST(ContextGLDeathTest, GlObjectsDieOnTheirOwnThread) {
    GTEST_FLAG_SET(death_test_style, "threadsafe");
    EXPECT_DEATH(
        {
            Context context;
            gl::Buffer escaped{gl::NoCreate};
            std::thread([&escaped] {
                Context other;
                escaped = gl::Buffer{}; // owned by `other`, which ends with the thread
            }).join();
            // `escaped` is destroyed here, on the main thread, under `context`.
        },
        "destroyed");
}

} // namespace
} // namespace marion
