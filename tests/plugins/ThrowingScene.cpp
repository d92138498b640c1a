// A render scene whose constructor throws: loading it must fail with the
// reason, and a host must keep what it had.

#include <marion/core/Error.h>
#include <marion/scene/ScenePlugin.h>

namespace {

class ThrowingScene final : public marion::RenderScene {
public:
    ThrowingScene() { throw marion::ConfigError("this test scene refuses to start"); }

    [[nodiscard]] std::shared_ptr<const marion::ParameterSchema>
    schema(const marion::CellData&) const override {
        return nullptr;
    }
    [[nodiscard]] std::unique_ptr<marion::SceneRenderer>
    createRenderer(marion::ResourceManager&,
                   std::shared_ptr<const marion::CellData>) const override {
        return nullptr;
    }
};

} // namespace

MARION_SCENE_PLUGIN(render, "throwing", "throws while it starts", ThrowingScene)
