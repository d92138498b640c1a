#include "GlTest.h"

#include <marion/gl/GlObject.h>
#include <marion/gl/OpenGL.h>

#include <gtest/gtest.h>

#include <utility>

namespace marion::gl {
namespace {

using GlObjectGLTest = test::GLTest;

TEST_F(GlObjectGLTest, EveryKindCreatesAndDeletesAName) {
    GLuint bufferId = 0;
    GLuint textureId = 0;
    {
        Buffer buffer;
        Texture texture{GL_TEXTURE_2D};
        Framebuffer framebuffer;
        Renderbuffer renderbuffer;
        VertexArray vertexArray;
        Query query{GL_TIME_ELAPSED};
        Sampler sampler;
        Program program;
        Shader shader{GL_FRAGMENT_SHADER};
        bufferId = buffer.id();
        textureId = texture.id();
        EXPECT_TRUE(glIsBuffer(bufferId));
        EXPECT_TRUE(glIsTexture(textureId));
        EXPECT_TRUE(glIsFramebuffer(framebuffer.id()));
        EXPECT_TRUE(glIsRenderbuffer(renderbuffer.id()));
        EXPECT_TRUE(glIsVertexArray(vertexArray.id()));
        EXPECT_TRUE(glIsQuery(query.id()));
        EXPECT_TRUE(glIsSampler(sampler.id()));
        EXPECT_TRUE(glIsProgram(program.id()));
        EXPECT_TRUE(glIsShader(shader.id()));
    }
    EXPECT_FALSE(glIsBuffer(bufferId));
    EXPECT_FALSE(glIsTexture(textureId));
    EXPECT_EQ(glGetError(), static_cast<GLenum>(GL_NO_ERROR));
}

TEST_F(GlObjectGLTest, MoveTransfersOwnership) {
    Buffer a;
    const GLuint id = a.id();
    Buffer b = std::move(a);
    EXPECT_FALSE(a); // NOLINT(bugprone-use-after-move): the moved-from state is the point
    EXPECT_EQ(b.id(), id);
    Buffer c;
    const GLuint replaced = c.id();
    c = std::move(b);
    EXPECT_EQ(c.id(), id);
    EXPECT_FALSE(glIsBuffer(replaced)) << "move-assignment must delete the name it replaces";
    EXPECT_TRUE(glIsBuffer(id));
}

TEST_F(GlObjectGLTest, WrapBorrowsOrOwns) {
    GLuint id = 0;
    glCreateBuffers(1, &id);
    { const Buffer borrowed = Buffer::wrap(id); }
    EXPECT_TRUE(glIsBuffer(id)) << "a borrowed name outlives its owner";
    { const Buffer owned = Buffer::wrap(id, Ownership::Owned); }
    EXPECT_FALSE(glIsBuffer(id)) << "an owned name dies with its owner";
}

TEST_F(GlObjectGLTest, ReleaseGivesUpTheName) {
    GLuint id = 0;
    {
        Texture texture{GL_TEXTURE_2D};
        id = texture.release();
        EXPECT_FALSE(texture);
    }
    EXPECT_TRUE(glIsTexture(id));
    glDeleteTextures(1, &id);
}

} // namespace
} // namespace marion::gl
