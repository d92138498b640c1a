#pragma once
// Move-only owners of OpenGL object names, written once as a traits template
// (Magnum's GL/Buffer.h). `gl::Buffer buffer;` creates a name through DSA;
// `gl::Buffer buffer{gl::NoCreate};` makes an empty owner usable with no
// context at all; wrap() adopts a name made elsewhere; release() gives the
// name up. A non-empty owner must be destroyed on the thread whose Marion
// context created it, with that context still current: this is checked.

#include <marion/core/Export.h>

#include <cstdint>
#include <utility>

namespace marion {
class Context;
}

namespace marion::gl {

struct NoCreateT {
    explicit constexpr NoCreateT() = default;
};
// Tag for an empty owner that holds no GL name and needs no context.
inline constexpr NoCreateT NoCreate{};

// Whether a wrapped name is deleted when its owner is destroyed.
enum class Ownership : std::uint8_t { Borrowed, Owned };

namespace detail {
// Checks that a name owned by `owner` may be deleted now: a context is current
// on this thread and it is `owner`. Aborts with `typeName` otherwise.
MARION_EXPORT void checkDestroyContext(const Context* owner, const char* typeName,
                                       std::uint32_t id) noexcept;
// The current context, checked to exist; aborts naming `typeName` otherwise.
MARION_EXPORT const Context* requireCurrentContext(const char* typeName) noexcept;
} // namespace detail

template <class Traits> class Object {
public:
    // Creates a new name in the current context; extra arguments go to the
    // traits (a texture's or query's target).
    // GL enums arrive as the int literals of glcorearb.h, hence the cast.
    template <class... Args>
    explicit Object(Args... args)
        : mOwner(detail::requireCurrentContext(Traits::NAME))
        , mId(Traits::create(static_cast<std::uint32_t>(args)...))
        , mOwnership(Ownership::Owned) {}
    // An empty owner; no context needed.
    explicit Object(NoCreateT) noexcept {}

    // Adopts `id`, made elsewhere in the current context; Borrowed leaves it
    // alive when this owner goes.
    [[nodiscard]] static Object wrap(std::uint32_t id, Ownership ownership = Ownership::Borrowed) {
        Object object{NoCreate};
        object.mOwner = detail::requireCurrentContext(Traits::NAME);
        object.mId = id;
        object.mOwnership = ownership;
        return object;
    }

    ~Object() { destroy(); }
    Object(const Object&) = delete;
    Object& operator=(const Object&) = delete;
    Object(Object&& other) noexcept
        : mOwner(std::exchange(other.mOwner, nullptr))
        , mId(std::exchange(other.mId, 0u))
        , mOwnership(other.mOwnership) {}
    Object& operator=(Object&& other) noexcept {
        if (this != &other) {
            destroy();
            mOwner = std::exchange(other.mOwner, nullptr);
            mId = std::exchange(other.mId, 0u);
            mOwnership = other.mOwnership;
        }
        return *this;
    }

    // The GL name, 0 when empty.
    [[nodiscard]] std::uint32_t id() const noexcept { return mId; }
    // Whether this owner holds a name.
    [[nodiscard]] explicit operator bool() const noexcept { return mId != 0; }
    // Whether the name is deleted with this owner.
    [[nodiscard]] Ownership ownership() const noexcept { return mOwnership; }
    // Gives up the name without deleting it and leaves this owner empty.
    [[nodiscard]] std::uint32_t release() noexcept {
        mOwner = nullptr;
        return std::exchange(mId, 0u);
    }

private:
    void destroy() noexcept {
        if (mId != 0 && mOwnership == Ownership::Owned) {
            detail::checkDestroyContext(mOwner, Traits::NAME, mId);
            Traits::destroy(mId);
        }
        mId = 0;
        mOwner = nullptr;
    }

    const Context* mOwner = nullptr;
    std::uint32_t mId = 0;
    Ownership mOwnership = Ownership::Owned;
};

// The traits: create() returns a new name (DSA where GL has it), destroy()
// deletes one. Defined in GlObject.cpp, so this header needs no GL header.
#define MARION_GL_OBJECT_TRAITS(Type, ...)                                                         \
    struct MARION_EXPORT Type##Traits {                                                            \
        static constexpr const char* NAME = "gl::" #Type;                                          \
        static std::uint32_t create(__VA_ARGS__);                                                  \
        static void destroy(std::uint32_t id) noexcept;                                            \
    };                                                                                             \
    using Type = Object<Type##Traits>;

MARION_GL_OBJECT_TRAITS(Buffer)
MARION_GL_OBJECT_TRAITS(Texture, std::uint32_t target)
MARION_GL_OBJECT_TRAITS(Framebuffer)
MARION_GL_OBJECT_TRAITS(Renderbuffer)
MARION_GL_OBJECT_TRAITS(VertexArray)
MARION_GL_OBJECT_TRAITS(Query, std::uint32_t target)
MARION_GL_OBJECT_TRAITS(Sampler)
MARION_GL_OBJECT_TRAITS(Program)
MARION_GL_OBJECT_TRAITS(Shader, std::uint32_t type)

#undef MARION_GL_OBJECT_TRAITS

} // namespace marion::gl
