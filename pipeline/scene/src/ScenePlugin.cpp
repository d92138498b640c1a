#include <marion/core/ContentHash.h>
#include <marion/core/FileIo.h>
#include <marion/scene/ScenePlugin.h>

#include <spdlog/spdlog.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <dlfcn.h>
#include <unistd.h>

namespace marion {

namespace fs = std::filesystem;

const char* sceneKindName(SceneKind kind) noexcept {
    return kind == SceneKind::Data ? "data" : "render";
}

const char* pipelineVersion() noexcept {
    return MARION_PIPELINE_VERSION;
}

namespace {

// `object`, holding `keep` until the last copy of the result goes; `object`
// is released first. The holder is made here, in the host, so releasing it
// runs no code of the plugin that `keep` keeps loaded beyond the object's
// own destructor.
template <class T>
std::shared_ptr<T> pinned(std::shared_ptr<T> object, std::shared_ptr<const void> keep) {
    if (!object) {
        return nullptr;
    }
    struct Holder {
        std::shared_ptr<const void> keep; // destroyed last
        std::shared_ptr<T> object;
    };
    auto holder = std::make_shared<Holder>(Holder{std::move(keep), std::move(object)});
    T* raw = holder->object.get();
    return std::shared_ptr<T>(std::move(holder), raw);
}

// A plugin's renderer, keeping the plugin loaded while it lives.
class PinnedRenderer final : public SceneRenderer {
public:
    PinnedRenderer(std::unique_ptr<SceneRenderer> inner, std::shared_ptr<const void> keep)
        : mKeep(std::move(keep))
        , mInner(std::move(inner)) {}
    ~PinnedRenderer() override { mInner.reset(); }
    PinnedRenderer(const PinnedRenderer&) = delete;
    PinnedRenderer& operator=(const PinnedRenderer&) = delete;

    [[nodiscard]] std::shared_ptr<const ParameterSchema> schema() const override {
        return pinned(mInner->schema(), mKeep);
    }
    const RenderTarget& render(const SceneFrameRequest& request, const ParameterSet& parameters,
                               FrameReport* report) override {
        return mInner->render(request, parameters, report);
    }
    [[nodiscard]] Camera framingCamera(float fovDeg, float aspect) const override {
        return mInner->framingCamera(fovDeg, aspect);
    }

private:
    std::shared_ptr<const void> mKeep;
    std::unique_ptr<SceneRenderer> mInner;
};

class PinnedRenderScene final : public RenderScene {
public:
    PinnedRenderScene(const RenderScene& inner, std::shared_ptr<const void> keep)
        : mKeep(std::move(keep))
        , mInner(inner) {}

    [[nodiscard]] std::shared_ptr<const ParameterSchema>
    schema(const CellData& cell) const override {
        return pinned(mInner.schema(cell), mKeep);
    }
    [[nodiscard]] std::optional<SceneTimeline> timeline() const override {
        return mInner.timeline();
    }
    [[nodiscard]] std::unique_ptr<SceneRenderer>
    createRenderer(ResourceManager& resources,
                   std::shared_ptr<const CellData> cell) const override {
        std::unique_ptr<SceneRenderer> inner = mInner.createRenderer(resources, std::move(cell));
        if (!inner) {
            throw ScenePluginError("the render scene created no renderer");
        }
        return std::make_unique<PinnedRenderer>(std::move(inner), mKeep);
    }

private:
    std::shared_ptr<const void> mKeep;
    const RenderScene& mInner;
};

class PinnedDataScene final : public DataScene {
public:
    PinnedDataScene(const DataScene& inner, std::shared_ptr<const void> keep)
        : mKeep(std::move(keep))
        , mInner(inner) {}

    [[nodiscard]] std::shared_ptr<const CellData>
    layers(const DataSceneInput& input) const override {
        return pinned(mInner.layers(input), mKeep);
    }
    [[nodiscard]] std::shared_ptr<const CellData> load(const DataSceneInput& input) const override {
        return pinned(mInner.load(input), mKeep);
    }

private:
    std::shared_ptr<const void> mKeep;
    const DataScene& mInner;
};

std::string hex64(std::uint64_t value) {
    char text[17];
    std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(value));
    return text;
}

} // namespace

// The loaded copy: its scene is destroyed, the copy unloaded and (when it is
// a copy) deleted, in that order.
struct ScenePlugin::Library {
    void* handle = nullptr;
    fs::path file;
    fs::path copy;
    void* scene = nullptr;
    void (*destroy)(void*) = nullptr;

    Library() = default;
    Library(const Library&) = delete;
    Library& operator=(const Library&) = delete;
    ~Library() {
        if (scene != nullptr && destroy != nullptr) {
            destroy(scene);
        }
        if (handle != nullptr && dlclose(handle) != 0) {
            spdlog::warn("unloading scene plugin {}: {}", copy.string(), dlerror());
        }
        if (copy != file) {
            std::error_code ignored;
            fs::remove(copy, ignored);
        }
    }
};

std::shared_ptr<const ScenePlugin> ScenePlugin::load(const fs::path& file,
                                                     const fs::path& copyDirectory) {
    const std::string name = file.string();
    const auto fail = [&](const std::string& why) -> ScenePluginError {
        return ScenePluginError("scene plugin " + name + ": " + why);
    };
    std::error_code error;
    if (!fs::is_regular_file(file, error)) {
        throw fail(fs::exists(file, error) ? "is not a regular file" : "no such file");
    }
    std::vector<std::uint8_t> bytes;
    try {
        bytes = readFileBytes(file);
    } catch (const std::exception& unreadable) {
        throw fail(unreadable.what());
    }

    auto library = std::make_shared<Library>();
    library->file = file;
    library->copy = file;
    if (!copyDirectory.empty()) {
        // A name of its own per load: the dynamic loader keeps one mapping
        // per path, and the original may be rebuilt under its name meanwhile.
        static std::atomic<std::uint64_t> loads{0};
        fs::create_directories(copyDirectory, error);
        library->copy = copyDirectory / (file.stem().string() + "." + std::to_string(getpid()) +
                                         "." + std::to_string(++loads) + ".so");
        try {
            writeFileAtomically(library->copy, bytes);
        } catch (const std::exception& unwritable) {
            library->copy = file; // nothing to delete
            throw fail(std::string("cannot make its private copy: ") + unwritable.what());
        }
    }

    dlerror();
    library->handle = dlopen(library->copy.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (library->handle == nullptr) {
        const char* why = dlerror();
        throw fail(std::string("cannot be loaded: ") + (why != nullptr ? why : "unknown reason"));
    }
    auto* entry =
        reinterpret_cast<MarionSceneEntryPoint>(dlsym(library->handle, MARION_SCENE_ENTRY_POINT));
    if (entry == nullptr) {
        throw fail("has no " MARION_SCENE_ENTRY_POINT "() entry point; is it a Marion scene?");
    }
    const MarionSceneModule* module = entry();
    if (module == nullptr) {
        throw fail(MARION_SCENE_ENTRY_POINT "() returned no module");
    }
    if (module->abi_version != MARION_SCENE_ABI_VERSION) {
        throw fail("was built for scene ABI version " + std::to_string(module->abi_version) +
                   ", this host loads version " + std::to_string(MARION_SCENE_ABI_VERSION) +
                   "; rebuild it against Marion " + pipelineVersion());
    }
    if (module->cxx_abi != static_cast<std::uint32_t>(__GXX_ABI_VERSION)) {
        throw fail("was built with C++ ABI " + std::to_string(module->cxx_abi) +
                   ", this host with " + std::to_string(__GXX_ABI_VERSION) +
                   "; build both with the same compiler");
    }
    if (module->pipeline_version == nullptr ||
        std::strcmp(module->pipeline_version, pipelineVersion()) != 0) {
        throw fail(std::string("was built against Marion ") +
                   (module->pipeline_version != nullptr ? module->pipeline_version : "(none)") +
                   ", this host runs Marion " + pipelineVersion());
    }
    std::shared_ptr<ScenePlugin> plugin(new ScenePlugin());
    const std::string kind = module->kind != nullptr ? module->kind : "";
    if (kind == "data") {
        plugin->mKind = SceneKind::Data;
    } else if (kind == "render") {
        plugin->mKind = SceneKind::Render;
    } else {
        throw fail("declares kind \"" + kind + "\"; a scene is \"data\" or \"render\"");
    }
    plugin->mName = module->name != nullptr ? module->name : "";
    plugin->mDescription = module->description != nullptr ? module->description : "";
    if (plugin->mName.empty() || module->create == nullptr || module->destroy == nullptr) {
        throw fail("has an incomplete module (a name, create and destroy are required)");
    }
    char why[1024] = {};
    void* scene = module->create(why, sizeof why);
    if (scene == nullptr) {
        throw fail("its " + kind + " scene \"" + plugin->mName +
                   "\" failed to initialise: " + (why[0] != '\0' ? why : "no reason given"));
    }
    library->scene = scene;
    library->destroy = module->destroy;
    plugin->mScene = scene;
    plugin->mFile = file;
    plugin->mCopy = library->copy;
    plugin->mContentHash = hex64(checksum64(bytes));
    plugin->mLibrary = std::move(library);
    spdlog::info("loaded {} scene \"{}\" from {} ({})", kind, plugin->mName, name,
                 plugin->mContentHash);
    return plugin;
}

ScenePlugin::~ScenePlugin() = default;

std::shared_ptr<const RenderScene> ScenePlugin::renderScene() const {
    if (mKind != SceneKind::Render) {
        throw ScenePluginError("scene plugin " + mFile.string() + ": is a data scene (\"" + mName +
                               "\"), not a render scene");
    }
    const std::shared_ptr<const void> self = shared_from_this();
    return std::make_shared<PinnedRenderScene>(*static_cast<const RenderScene*>(mScene), self);
}

std::shared_ptr<const DataScene> ScenePlugin::dataScene() const {
    if (mKind != SceneKind::Data) {
        throw ScenePluginError("scene plugin " + mFile.string() + ": is a render scene (\"" +
                               mName + "\"), not a data scene");
    }
    const std::shared_ptr<const void> self = shared_from_this();
    return std::make_shared<PinnedDataScene>(*static_cast<const DataScene*>(mScene), self);
}

fs::path ScenePlugin::defaultDirectory() {
    return shippedFolder("MARION_SCENE_DIR", "lib/marion/scenes", MARION_BUILD_SCENE_DIR);
}

fs::path ScenePlugin::defaultDataScene() {
    return defaultDirectory() / MARION_DATA_SCENE_FILE;
}

fs::path ScenePlugin::defaultRenderScene() {
    return defaultDirectory() / MARION_RENDER_SCENE_FILE;
}

} // namespace marion
