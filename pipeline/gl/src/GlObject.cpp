#include <marion/core/Assert.h>
#include <marion/gl/Context.h>
#include <marion/gl/GlObject.h>
#include <marion/gl/OpenGL.h>

#include <cstdio>
#include <cstdlib>

namespace marion::gl {

namespace detail {

const Context* requireCurrentContext(const char* typeName) noexcept {
    const Context* current = Context::current();
    if (current == nullptr) [[unlikely]] {
        std::fprintf(stderr, "%s: created with no Marion context current on this thread\n",
                     typeName);
        MARION_ASSERT(current != nullptr, "gl::Object::Object(): no current context");
    }
    return current;
}

void checkDestroyContext(const Context* owner, const char* typeName, std::uint32_t id) noexcept {
    const Context* current = Context::current();
    if (current != owner) [[unlikely]] {
        std::fprintf(stderr,
                     "%s %u: destroyed %s; GL objects must be destroyed on the thread that "
                     "owns their context, while it is current\n",
                     typeName, id,
                     current == nullptr ? "with no context current on this thread"
                                        : "while another context is current");
        MARION_ASSERT(current == owner, "gl::Object::~Object(): wrong thread or context");
    }
}

} // namespace detail

namespace {
template <auto CreateFn> GLuint createOne() {
    GLuint id = 0;
    CreateFn(1, &id);
    return id;
}
} // namespace

std::uint32_t BufferTraits::create() {
    return createOne<glCreateBuffers>();
}
void BufferTraits::destroy(std::uint32_t id) noexcept {
    glDeleteBuffers(1, &id);
}

std::uint32_t TextureTraits::create(std::uint32_t target) {
    GLuint id = 0;
    glCreateTextures(target, 1, &id);
    return id;
}
void TextureTraits::destroy(std::uint32_t id) noexcept {
    glDeleteTextures(1, &id);
}

std::uint32_t FramebufferTraits::create() {
    return createOne<glCreateFramebuffers>();
}
void FramebufferTraits::destroy(std::uint32_t id) noexcept {
    glDeleteFramebuffers(1, &id);
}

std::uint32_t RenderbufferTraits::create() {
    return createOne<glCreateRenderbuffers>();
}
void RenderbufferTraits::destroy(std::uint32_t id) noexcept {
    glDeleteRenderbuffers(1, &id);
}

std::uint32_t VertexArrayTraits::create() {
    return createOne<glCreateVertexArrays>();
}
void VertexArrayTraits::destroy(std::uint32_t id) noexcept {
    glDeleteVertexArrays(1, &id);
}

std::uint32_t QueryTraits::create(std::uint32_t target) {
    GLuint id = 0;
    glCreateQueries(target, 1, &id);
    return id;
}
void QueryTraits::destroy(std::uint32_t id) noexcept {
    glDeleteQueries(1, &id);
}

std::uint32_t SamplerTraits::create() {
    return createOne<glCreateSamplers>();
}
void SamplerTraits::destroy(std::uint32_t id) noexcept {
    glDeleteSamplers(1, &id);
}

std::uint32_t ProgramTraits::create() {
    return glCreateProgram();
}
void ProgramTraits::destroy(std::uint32_t id) noexcept {
    glDeleteProgram(id);
}

std::uint32_t ShaderTraits::create(std::uint32_t type) {
    return glCreateShader(type);
}
void ShaderTraits::destroy(std::uint32_t id) noexcept {
    glDeleteShader(id);
}

} // namespace marion::gl
