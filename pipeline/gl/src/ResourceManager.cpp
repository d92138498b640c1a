#include <marion/core/Assert.h>
#include <marion/gl/ResourceManager.h>
#include <marion/gl/ShaderProgram.h>

namespace marion {

bool ProgramDesc::operator==(const ProgramDesc& other) const {
    const auto sameDefines = [&] {
        if (defines.size() != other.defines.size()) {
            return false;
        }
        for (std::size_t i = 0; i < defines.size(); ++i) {
            if (defines[i].name != other.defines[i].name ||
                defines[i].value != other.defines[i].value) {
                return false;
            }
        }
        return true;
    };
    return vertex == other.vertex && fragment == other.fragment && compute == other.compute &&
           sameDefines();
}

GpuResource::~GpuResource() = default;

ResourceManager::ResourceManager(ShaderLibrary shaders)
    : mShaders(std::move(shaders)) {}

ResourceManager::~ResourceManager() = default;

gl::Program& ResourceManager::program(std::string_view id, const ProgramDesc& desc) {
    if (ProgramEntry* existing = mPrograms.find(id)) {
        if (!(existing->desc == desc)) {
            throw ResourceConflict("program \"" + std::string(id) +
                                   "\" already exists with other sources or defines");
        }
        return existing->program;
    }
    return mPrograms.put(id, ProgramEntry{desc, compile(id, desc)}).program;
}

gl::Program ResourceManager::compile(std::string_view id, const ProgramDesc& desc) const {
    std::vector<ShaderSource> sources;
    std::vector<ShaderStage> stageKinds;
    for (const auto& [file, stage] : {std::pair{&desc.vertex, ShaderStage::Vertex},
                                      std::pair{&desc.fragment, ShaderStage::Fragment},
                                      std::pair{&desc.compute, ShaderStage::Compute}}) {
        if (!file->empty()) {
            sources.push_back(mShaders.load(*file, desc.defines));
            stageKinds.push_back(stage);
        }
    }
    MARION_ASSERT(!sources.empty(), "ResourceManager::program(): a program needs a shader file");
    std::vector<ShaderStageSource> stages;
    for (std::size_t i = 0; i < sources.size(); ++i) {
        stages.push_back({stageKinds[i], &sources[i]});
    }
    return linkProgram(stages, id);
}

std::size_t ResourceManager::reloadPrograms() {
    std::vector<std::pair<ProgramEntry*, gl::Program>> fresh;
    mPrograms.forEach([&](std::string_view id, ProgramEntry& entry) {
        fresh.emplace_back(&entry, compile(id, entry.desc)); // throws: nothing swapped
    });
    for (auto& [entry, program] : fresh) {
        entry->program = std::move(program);
    }
    return fresh.size();
}

gl::Program& ResourceManager::program(std::string_view id) {
    return mPrograms.get(id).program;
}

RenderTarget& ResourceManager::renderTarget(std::string_view id, const RenderTargetDesc& desc) {
    if (RenderTarget* existing = mRenderTargets.find(id)) {
        return fitToOutput(id, *existing, desc);
    }
    return mRenderTargets.put(id, RenderTarget(desc, desc.sizeFor(mOutputSize), id));
}

RenderTarget& ResourceManager::renderTarget(std::string_view id) {
    RenderTarget& target = mRenderTargets.get(id);
    return fitToOutput(id, target, target.desc());
}

RenderTarget& ResourceManager::fitToOutput(std::string_view id, RenderTarget& target,
                                           const RenderTargetDesc& desc) {
    const Extent wanted = desc.sizeFor(mOutputSize);
    if (target.size() == wanted && target.desc() == desc) {
        return target;
    }
    // Copy desc first: it may refer to the target being replaced.
    const RenderTargetDesc keep = desc;
    target = RenderTarget(keep, wanted, id);
    return target;
}

void ResourceManager::setOutputSize(Extent size) noexcept {
    MARION_ASSERT(!size.empty(), "ResourceManager::setOutputSize(): empty size");
    mOutputSize = size;
}

void ResourceManager::clearPrograms() noexcept {
    mPrograms.clear();
}

ResourceManager::Counts ResourceManager::counts() const noexcept {
    return {mPrograms.size(), mBuffers.size(), mTextures.size(), mRenderTargets.size(),
            mDatasets.size()};
}

void ResourceManager::throwDatasetConflict(std::string_view id) {
    throw ResourceConflict("dataset \"" + std::string(id) + "\" holds another type than asked for");
}

} // namespace marion
