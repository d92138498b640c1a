#pragma once
// Scene plugins (paper §4.1.1, §4.2): a scene is a shared object with one C
// entry point, marion_scene_module(), that describes it (kind, name, the ABI
// it was built for) and creates it. Hosts load a private copy of the file, so
// the original can be rebuilt while the copy serves, and check the ABI before
// anything of the plugin runs beyond the entry point.
//
// In a plugin:
//
//     MARION_SCENE_PLUGIN(render, "cell", "illustrated cell", marion::CellRenderScene)
//
// In a host:
//
//     auto plugin = marion::ScenePlugin::load("marion-cell-render.so", copies);
//     std::shared_ptr<const marion::RenderScene> scene = plugin->renderScene();
//
// Every object a loaded plugin hands out (the scene, its schemas, renderers
// and datasets) keeps the plugin loaded: the copy is unloaded and deleted
// when the last of them goes.

#include <marion/core/Error.h>
#include <marion/core/Export.h>
#include <marion/scene/Scene.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <type_traits>

// Bumped whenever Scene.h, this header or anything a scene shares with its
// host across the boundary changes incompatibly.
#define MARION_SCENE_ABI_VERSION 1u

extern "C" {

// What marion_scene_module() returns. abi_version comes first and stays
// first in every version, so a host can refuse a module of another version
// without reading further.
typedef struct MarionSceneModule {
    std::uint32_t abi_version;    // MARION_SCENE_ABI_VERSION it was built with
    std::uint32_t cxx_abi;        // __GXX_ABI_VERSION of its compiler
    const char* pipeline_version; // marion::pipelineVersion() it was built against
    const char* kind;             // "data" or "render"
    const char* name;             // e.g. "cell"
    const char* description;      // one line
    // Creates the scene (a marion::DataScene* or marion::RenderScene*), or
    // returns null with the reason in error (NUL-terminated, at most
    // error_size bytes). Never throws.
    void* (*create)(char* error, std::size_t error_size);
    // Destroys what create returned. Never throws.
    void (*destroy)(void* scene);
} MarionSceneModule;

typedef const MarionSceneModule* (*MarionSceneEntryPoint)(void);

} // extern "C"

#define MARION_SCENE_ENTRY_POINT "marion_scene_module"

namespace marion {

enum class SceneKind : std::uint8_t { Data, Render };

// "data" or "render".
[[nodiscard]] MARION_EXPORT const char* sceneKindName(SceneKind kind) noexcept;

// The version of this library, as a plugin must have been built against.
[[nodiscard]] MARION_EXPORT const char* pipelineVersion() noexcept;

// A plugin could not be used: the file is missing or not a shared object,
// has no entry point, was built for another ABI, is of the other kind, or
// its scene threw while being created. what() names the file and the reason.
class MARION_EXPORT ScenePluginError : public Error {
public:
    using Error::Error;
};

class MARION_EXPORT ScenePlugin : public std::enable_shared_from_this<ScenePlugin> {
public:
    // Loads `file`: copied first into `copyDirectory` under a name of its own
    // (empty: loaded in place), then its entry point is checked and its scene
    // created. Throws ScenePluginError; nothing stays loaded then.
    [[nodiscard]] static std::shared_ptr<const ScenePlugin>
    load(const std::filesystem::path& file, const std::filesystem::path& copyDirectory = {});

    // Unloads the copy and deletes it.
    ~ScenePlugin();
    ScenePlugin(const ScenePlugin&) = delete;
    ScenePlugin& operator=(const ScenePlugin&) = delete;

    [[nodiscard]] SceneKind kind() const noexcept { return mKind; }
    [[nodiscard]] const std::string& name() const noexcept { return mName; }
    [[nodiscard]] const std::string& description() const noexcept { return mDescription; }
    // The file it was loaded from, and the private copy (equal when loaded in
    // place).
    [[nodiscard]] const std::filesystem::path& file() const noexcept { return mFile; }
    [[nodiscard]] const std::filesystem::path& copy() const noexcept { return mCopy; }
    // XXH3 of the file's bytes as loaded, in hex: which build this is.
    [[nodiscard]] const std::string& contentHash() const noexcept { return mContentHash; }

    // The scene; throws ScenePluginError when the plugin is of the other kind.
    [[nodiscard]] std::shared_ptr<const RenderScene> renderScene() const;
    [[nodiscard]] std::shared_ptr<const DataScene> dataScene() const;

    // Where hosts look for the scenes by default: $MARION_SCENE_DIR, else
    // lib/marion/scenes beside the executable's bin/ when it exists, else the
    // build tree's scenes/.
    [[nodiscard]] static std::filesystem::path defaultDirectory();
    // The cell's scenes there: the data scene (loading and processing) and
    // the render scene (parameters, rendering, compositing).
    [[nodiscard]] static std::filesystem::path defaultDataScene();
    [[nodiscard]] static std::filesystem::path defaultRenderScene();

private:
    struct Library;
    ScenePlugin() = default;

    std::shared_ptr<Library> mLibrary;
    SceneKind mKind = SceneKind::Render;
    std::string mName;
    std::string mDescription;
    std::filesystem::path mFile;
    std::filesystem::path mCopy;
    std::string mContentHash;
    void* mScene = nullptr; // what the module created
};

} // namespace marion

// Defines a plugin's entry point for `Class`, a DataScene or RenderScene
// (kind `data` or `render`) with a default constructor.
#define MARION_SCENE_PLUGIN(kind_, name_, description_, Class)                                     \
    extern "C" __attribute__((visibility("default"))) const MarionSceneModule*                     \
    marion_scene_module(void) {                                                                    \
        static_assert(std::is_base_of_v<::marion::detail::kind_##Scene_t, Class>,                  \
                      #Class " must derive from the scene interface of its kind");                 \
        static const MarionSceneModule module{                                                     \
            MARION_SCENE_ABI_VERSION,                                                              \
            static_cast<std::uint32_t>(__GXX_ABI_VERSION),                                         \
            MARION_PIPELINE_VERSION,                                                               \
            #kind_,                                                                                \
            name_,                                                                                 \
            description_,                                                                          \
            [](char* error, std::size_t size) noexcept -> void* {                                  \
                return ::marion::detail::createScene<::marion::detail::kind_##Scene_t, Class>(     \
                    error, size);                                                                  \
            },                                                                                     \
            [](void* scene) noexcept {                                                             \
                delete static_cast<::marion::detail::kind_##Scene_t*>(scene);                      \
            }};                                                                                    \
        return &module;                                                                            \
    }

namespace marion::detail {

// The interface of each kind, by the kind's name in MARION_SCENE_PLUGIN.
using dataScene_t = DataScene;
using renderScene_t = RenderScene;

// The entry point's create: no exception crosses the C boundary.
template <class Interface, class Class> void* createScene(char* error, std::size_t size) noexcept {
    const auto write = [&](const char* text) {
        if (error != nullptr && size > 0) {
            std::size_t n = 0;
            for (; n + 1 < size && text[n] != '\0'; ++n) {
                error[n] = text[n];
            }
            error[n] = '\0';
        }
    };
    try {
        return static_cast<Interface*>(new Class());
    } catch (const std::exception& e) {
        write(e.what());
    } catch (...) {
        write("an exception that is not a std::exception");
    }
    return nullptr;
}

} // namespace marion::detail
