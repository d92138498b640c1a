#pragma once
// Per-context dictionaries of GPU resources keyed by string ID (paper
// §4.1.1): shader programs, buffers, textures, render targets and the GPU
// copies of datasets. Each worker's context has its own manager, so every
// resource is made once per context and found again by name; create-or-get is
// one call. Render targets follow the output size: one whose size no longer
// matches is reallocated when it is next asked for.

#include <marion/core/Error.h>
#include <marion/core/Export.h>
#include <marion/gl/GlObject.h>
#include <marion/gl/RenderTarget.h>
#include <marion/gl/ShaderSource.h>

#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <type_traits>
#include <unordered_map>
#include <utility>
#include <vector>

namespace marion {

// A program described by its stage files (relative to the shader root) and
// preprocessor defines; two descriptions are the same program when equal.
struct ProgramDesc {
    std::string vertex;
    std::string fragment;
    std::string compute;
    std::vector<ShaderDefine> defines;
    [[nodiscard]] MARION_EXPORT bool operator==(const ProgramDesc& other) const;
};

// Base of the per-context GPU copy of a dataset (a mesh's buffers, a volume's
// 3D texture).
class MARION_EXPORT GpuResource {
public:
    virtual ~GpuResource();
    GpuResource() = default;
    GpuResource(const GpuResource&) = delete;
    GpuResource& operator=(const GpuResource&) = delete;
    GpuResource(GpuResource&&) = delete;
    GpuResource& operator=(GpuResource&&) = delete;
};

namespace detail {
struct StringHash {
    using is_transparent = void;
    [[nodiscard]] std::size_t operator()(std::string_view text) const noexcept {
        return std::hash<std::string_view>{}(text);
    }
};

// One dictionary: node-based, so references stay valid while others are added.
template <class T> class ResourceDictionary {
public:
    explicit ResourceDictionary(const char* kind)
        : mKind(kind) {}

    [[nodiscard]] T* find(std::string_view id) noexcept {
        const auto it = mEntries.find(id);
        return it == mEntries.end() ? nullptr : &it->second;
    }
    [[nodiscard]] T& get(std::string_view id) {
        if (T* entry = find(id)) {
            return *entry;
        }
        throw ResourceNotFound(mKind, std::string(id));
    }
    T& put(std::string_view id, T value) {
        return mEntries.insert_or_assign(std::string(id), std::move(value)).first->second;
    }
    bool erase(std::string_view id) {
        const auto it = mEntries.find(id);
        if (it == mEntries.end()) {
            return false;
        }
        mEntries.erase(it);
        return true;
    }
    void clear() noexcept { mEntries.clear(); }
    template <class F> void forEach(F&& visit) {
        for (auto& [id, value] : mEntries) {
            visit(std::string_view(id), value);
        }
    }
    [[nodiscard]] std::size_t size() const noexcept { return mEntries.size(); }
    [[nodiscard]] const char* kind() const noexcept { return mKind; }

private:
    const char* mKind;
    std::unordered_map<std::string, T, StringHash, std::equal_to<>> mEntries;
};
} // namespace detail

class MARION_EXPORT ResourceManager {
public:
    // Programs are loaded from `shaders`; the output size starts at 1x1.
    explicit ResourceManager(ShaderLibrary shaders);
    ~ResourceManager();
    ResourceManager(const ResourceManager&) = delete;
    ResourceManager& operator=(const ResourceManager&) = delete;
    ResourceManager(ResourceManager&&) = delete;
    ResourceManager& operator=(ResourceManager&&) = delete;

    // The program `id`, compiled from `desc` on first use. Throws ShaderError
    // when it does not compile, ResourceConflict when `id` exists with another
    // description.
    gl::Program& program(std::string_view id, const ProgramDesc& desc);
    // The existing program `id`; throws ResourceNotFound.
    [[nodiscard]] gl::Program& program(std::string_view id);

    // The buffer `id`, made by `create()` on first use.
    template <class F> gl::Buffer& buffer(std::string_view id, F&& create) {
        return getOrCreate(mBuffers, id, std::forward<F>(create));
    }
    // The existing buffer `id`; throws ResourceNotFound.
    [[nodiscard]] gl::Buffer& buffer(std::string_view id) { return mBuffers.get(id); }

    // The texture `id`, made by `create()` on first use.
    template <class F> gl::Texture& texture(std::string_view id, F&& create) {
        return getOrCreate(mTextures, id, std::forward<F>(create));
    }
    // The existing texture `id`; throws ResourceNotFound.
    [[nodiscard]] gl::Texture& texture(std::string_view id) { return mTextures.get(id); }

    // The render target `id` with `desc`, at desc.sizeFor(outputSize()):
    // made on first use, and remade when the size or the description changed.
    // Throws GlError when the driver cannot make it.
    RenderTarget& renderTarget(std::string_view id, const RenderTargetDesc& desc);
    // The existing render target `id`, resized first if the output size
    // changed; throws ResourceNotFound.
    [[nodiscard]] RenderTarget& renderTarget(std::string_view id);

    // The GPU copy of dataset `id`, made by `create()` (returning
    // std::unique_ptr<T>) on first use. Throws ResourceConflict when `id`
    // holds another type.
    template <class T, class F> T& dataset(std::string_view id, F&& create) {
        static_assert(std::is_base_of_v<GpuResource, T>, "datasets derive from GpuResource");
        if (auto* existing = mDatasets.find(id)) {
            return castDataset<T>(id, **existing);
        }
        std::unique_ptr<GpuResource> made = std::forward<F>(create)();
        return castDataset<T>(id, *mDatasets.put(id, std::move(made)));
    }
    // The existing dataset `id` as T; throws ResourceNotFound or ResourceConflict.
    template <class T> [[nodiscard]] T& dataset(std::string_view id) {
        return castDataset<T>(id, *mDatasets.get(id));
    }

    // Sets the size that render targets follow; non-positive sizes abort.
    void setOutputSize(Extent size) noexcept;
    [[nodiscard]] Extent outputSize() const noexcept { return mOutputSize; }

    // Drops every compiled program (they are recompiled on next use), e.g.
    // after the shader files changed.
    void clearPrograms() noexcept;
    // Recompiles every program from the shader files as they are now (hot
    // reload, between frames). All or nothing: when one fails to compile or
    // link, every program stays as it was and its ShaderError (naming the file
    // and line) is thrown. Returns how many programs were recompiled.
    std::size_t reloadPrograms();
    // Drops the GPU copy of dataset `id`; returns whether there was one.
    bool eraseDataset(std::string_view id) { return mDatasets.erase(id); }

    struct Counts {
        std::size_t programs, buffers, textures, renderTargets, datasets;
    };
    [[nodiscard]] Counts counts() const noexcept;
    [[nodiscard]] const ShaderLibrary& shaders() const noexcept { return mShaders; }

private:
    struct ProgramEntry {
        ProgramDesc desc;
        gl::Program program;
    };

    template <class T, class F>
    static T& getOrCreate(detail::ResourceDictionary<T>& dictionary, std::string_view id,
                          F&& create) {
        if (T* existing = dictionary.find(id)) {
            return *existing;
        }
        return dictionary.put(id, std::forward<F>(create)());
    }
    template <class T> static T& castDataset(std::string_view id, GpuResource& resource) {
        if (auto* typed = dynamic_cast<T*>(&resource)) {
            return *typed;
        }
        throwDatasetConflict(id);
    }
    [[noreturn]] static void throwDatasetConflict(std::string_view id);
    RenderTarget& fitToOutput(std::string_view id, RenderTarget& target,
                              const RenderTargetDesc& desc);
    [[nodiscard]] gl::Program compile(std::string_view id, const ProgramDesc& desc) const;

    ShaderLibrary mShaders;
    Extent mOutputSize{1, 1};
    detail::ResourceDictionary<ProgramEntry> mPrograms{"program"};
    detail::ResourceDictionary<gl::Buffer> mBuffers{"buffer"};
    detail::ResourceDictionary<gl::Texture> mTextures{"texture"};
    detail::ResourceDictionary<RenderTarget> mRenderTargets{"render target"};
    detail::ResourceDictionary<std::unique_ptr<GpuResource>> mDatasets{"dataset"};
};

} // namespace marion
