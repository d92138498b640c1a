// GL object owners in the states that need no context at all.
#include <marion/gl/GlObject.h>

#include <gtest/gtest.h>

#include <type_traits>
#include <utility>

namespace marion::gl {
namespace {

static_assert(!std::is_copy_constructible_v<Buffer>);
static_assert(!std::is_copy_assignable_v<Texture>);
static_assert(std::is_nothrow_move_constructible_v<Program>);
static_assert(std::is_nothrow_move_assignable_v<Framebuffer>);

TEST(GlObjectTest, NoCreateIsEmptyAndNeedsNoContext) {
    Buffer buffer{NoCreate};
    EXPECT_FALSE(buffer);
    EXPECT_EQ(buffer.id(), 0u);
    Texture texture{NoCreate};
    EXPECT_FALSE(texture);
}

TEST(GlObjectTest, MovingAnEmptyOwnerStaysEmpty) {
    Query a{NoCreate};
    Query b = std::move(a);
    EXPECT_FALSE(b);
    a = std::move(b);
    EXPECT_FALSE(a);
}

TEST(GlObjectTest, ReleaseOfEmptyGivesZero) {
    VertexArray array{NoCreate};
    EXPECT_EQ(array.release(), 0u);
}

} // namespace
} // namespace marion::gl
