#include <marion/core/Assert.h>
#include <marion/gl/FrameGraph.h>

#include <algorithm>
#include <sstream>

namespace marion {

FrameGraphBackend::~FrameGraphBackend() = default;

FrameResource FrameGraph::Builder::create(std::string name, const FrameTextureDesc& desc) {
    MARION_ASSERT(!desc.size.empty(), "FrameGraph::Builder::create(): empty texture size");
    const auto index = static_cast<std::uint32_t>(mGraph.mResources.size());
    mGraph.mResources.push_back({std::move(name), desc, std::nullopt, {mPass}, {}});
    mGraph.mPasses[mPass].writes.push_back(index);
    return {index};
}

FrameResource FrameGraph::Builder::read(FrameResource resource) {
    MARION_ASSERT(resource.index < mGraph.mResources.size(),
                  "FrameGraph::Builder::read(): invalid resource");
    Resource& r = mGraph.mResources[resource.index];
    MARION_ASSERT(!r.writers.empty() || r.imported,
                  "FrameGraph::Builder::read(): the resource is read before anything writes it");
    if (std::find(r.readers.begin(), r.readers.end(), mPass) == r.readers.end()) {
        r.readers.push_back(mPass);
        mGraph.mPasses[mPass].reads.push_back(resource.index);
    }
    return resource;
}

FrameResource FrameGraph::Builder::write(FrameResource resource) {
    MARION_ASSERT(resource.index < mGraph.mResources.size(),
                  "FrameGraph::Builder::write(): invalid resource");
    Resource& r = mGraph.mResources[resource.index];
    if (std::find(r.writers.begin(), r.writers.end(), mPass) == r.writers.end()) {
        r.writers.push_back(mPass);
        mGraph.mPasses[mPass].writes.push_back(resource.index);
    }
    if (r.imported) {
        mGraph.mPasses[mPass].sideEffect = true; // the frame's output
    }
    return resource;
}

void FrameGraph::Builder::sideEffect() {
    mGraph.mPasses[mPass].sideEffect = true;
}

std::uint32_t FrameGraph::Resources::texture(FrameResource resource) const {
    MARION_ASSERT(resource.index < mGraph.mResources.size(),
                  "FrameGraph::Resources::texture(): invalid resource");
    const Pass& pass = mGraph.mPasses[mPass];
    const bool declared =
        std::find(pass.reads.begin(), pass.reads.end(), resource.index) != pass.reads.end() ||
        std::find(pass.writes.begin(), pass.writes.end(), resource.index) != pass.writes.end();
    MARION_ASSERT(declared,
                  "FrameGraph::Resources::texture(): the pass did not declare this resource");
    return mGraph.mResources[resource.index].texture;
}

const FrameTextureDesc& FrameGraph::Resources::desc(FrameResource resource) const {
    MARION_ASSERT(resource.index < mGraph.mResources.size(),
                  "FrameGraph::Resources::desc(): invalid resource");
    return mGraph.mResources[resource.index].desc;
}

void FrameGraph::Resources::bindTargets(std::initializer_list<FrameResource> colour,
                                        FrameResource depth) const {
    const Pass& pass = mGraph.mPasses[mPass];
    const auto writes = [&pass](FrameResource r) {
        return std::find(pass.writes.begin(), pass.writes.end(), r.index) != pass.writes.end();
    };
    std::vector<std::uint32_t> names;
    Extent size;
    for (const FrameResource r : colour) {
        MARION_ASSERT(writes(r),
                      "FrameGraph::Resources::bindTargets(): the pass does not write this target");
        names.push_back(mGraph.mResources[r.index].texture);
        size = size.empty() ? mGraph.mResources[r.index].desc.size : size;
    }
    std::uint32_t depthName = 0;
    if (depth.valid()) {
        MARION_ASSERT(writes(depth),
                      "FrameGraph::Resources::bindTargets(): the pass does not write this depth");
        depthName = mGraph.mResources[depth.index].texture;
        size = size.empty() ? mGraph.mResources[depth.index].desc.size : size;
    }
    mBackend.bindTargets(names, depthName, size, renderArea(size));
}

PixelRect FrameGraph::Resources::renderArea(Extent size) const {
    const PixelRect whole = PixelRect::of(size);
    if (!mGraph.mRenderArea) {
        return whole;
    }
    // The area cut to the target: grown by nothing, cut to `size`.
    return grow(*mGraph.mRenderArea, 0, size);
}

FrameResource FrameGraph::importTexture(std::string name, const FrameTextureDesc& desc,
                                        std::uint32_t texture) {
    const auto index = static_cast<std::uint32_t>(mResources.size());
    mResources.push_back({std::move(name), desc, texture, {}, {}});
    mResources.back().texture = texture;
    return {index};
}

void FrameGraph::addPass(PassInfo info, const Setup& setup) {
    MARION_ASSERT(!mCompiled, "FrameGraph::addPass(): the graph is already compiled");
    mPasses.push_back({std::move(info), {}, {}, {}});
    Builder builder(*this, mPasses.size() - 1);
    Execute execute = setup(builder);
    mPasses.back().execute = std::move(execute);
}

void FrameGraph::compile() {
    MARION_ASSERT(!mCompiled, "FrameGraph::compile(): compiled twice");
    mCompiled = true;
    // Reference counts (Filament's FrameGraph): a pass counts the resources
    // it writes, a resource counts its readers. Unread resources release
    // their writers; a writer left with nothing read is culled and releases
    // what it read, and so on backwards. Side effects are never culled.
    for (Pass& pass : mPasses) {
        pass.references = pass.writes.size();
    }
    std::vector<std::uint32_t> unread;
    for (std::uint32_t r = 0; r < mResources.size(); ++r) {
        mResources[r].references = mResources[r].readers.size();
        if (mResources[r].references == 0) {
            unread.push_back(r);
        }
    }
    while (!unread.empty()) {
        const std::uint32_t r = unread.back();
        unread.pop_back();
        for (const std::size_t writer : mResources[r].writers) {
            Pass& pass = mPasses[writer];
            if (pass.sideEffect || pass.culled || pass.references == 0) {
                continue;
            }
            if (--pass.references == 0) {
                pass.culled = true;
                for (const std::uint32_t read : pass.reads) {
                    if (--mResources[read].references == 0) {
                        unread.push_back(read);
                    }
                }
            }
        }
    }
    // A pass that writes nothing and is no side effect does nothing useful.
    for (Pass& pass : mPasses) {
        pass.culled = pass.culled || (!pass.sideEffect && pass.writes.empty());
    }
    for (std::size_t p = 0; p < mPasses.size(); ++p) {
        if (mPasses[p].culled) {
            continue;
        }
        mExecuted.push_back(p);
        for (const auto& list : {mPasses[p].reads, mPasses[p].writes}) {
            for (const std::uint32_t r : list) {
                mResources[r].firstUse = std::min(mResources[r].firstUse, p);
                mResources[r].lastUse = std::max(mResources[r].lastUse, p);
            }
        }
    }
}

void FrameGraph::execute(FrameGraphBackend& backend) {
    MARION_ASSERT(mCompiled, "FrameGraph::execute(): compile() first");
    for (std::size_t ordinal = 0; ordinal < mExecuted.size(); ++ordinal) {
        const std::size_t p = mExecuted[ordinal];
        for (Resource& r : mResources) {
            if (!r.imported && r.firstUse == p) {
                r.texture = backend.acquire(r.desc);
            }
        }
        backend.beginPass(ordinal);
        if (mPasses[p].execute) {
            mPasses[p].execute(Resources(*this, p, backend));
        }
        backend.endPass(ordinal);
        for (Resource& r : mResources) {
            if (!r.imported && r.lastUse == p && r.firstUse != SIZE_MAX) {
                backend.release(r.texture, r.desc);
            }
        }
    }
}

std::vector<FrameGraph::ExecutedPass> FrameGraph::executedPasses(FrameGraphBackend& backend) const {
    std::vector<ExecutedPass> passes;
    for (std::size_t ordinal = 0; ordinal < mExecuted.size(); ++ordinal) {
        passes.push_back({mPasses[mExecuted[ordinal]].info, backend.passMilliseconds(ordinal)});
    }
    return passes;
}

std::vector<std::string> FrameGraph::culledPasses() const {
    std::vector<std::string> names;
    for (const Pass& pass : mPasses) {
        if (pass.culled) {
            names.push_back(pass.info.name);
        }
    }
    return names;
}

std::string FrameGraph::graphviz() const {
    std::ostringstream dot;
    dot << "digraph frame {\n  rankdir=LR;\n";
    for (std::size_t p = 0; p < mPasses.size(); ++p) {
        dot << "  p" << p << " [shape=box,label=\"" << mPasses[p].info.name << "\""
            << (mPasses[p].culled ? ",style=dashed" : "") << "];\n";
    }
    for (std::size_t r = 0; r < mResources.size(); ++r) {
        const Resource& resource = mResources[r];
        dot << "  r" << r << " [shape=ellipse,label=\"" << resource.name << "\\n"
            << resource.desc.size.width << "x" << resource.desc.size.height << "\""
            << (resource.imported ? ",peripheries=2" : "") << "];\n";
        for (const std::size_t w : resource.writers) {
            dot << "  p" << w << " -> r" << r << ";\n";
        }
        for (const std::size_t reader : resource.readers) {
            dot << "  r" << r << " -> p" << reader << ";\n";
        }
    }
    dot << "}\n";
    return dot.str();
}

} // namespace marion
