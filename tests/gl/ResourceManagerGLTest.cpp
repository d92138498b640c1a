#include "GlTest.h"
#include "TestSupport.h"

#include <marion/core/Error.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/ResourceManager.h>

#include <gtest/gtest.h>

#include <functional>
#include <memory>

namespace marion {
namespace {

class ResourceManagerGLTest : public test::GLTest {
protected:
    ResourceManager resources{projectShaders()};
};

struct FakeVolume final : GpuResource {
    int voxels = 7;
};
struct FakeMesh final : GpuResource {};

const ProgramDesc SHADED{"surface/shaded.vert", "surface/shaded.frag", "", {}};

TEST_F(ResourceManagerGLTest, CreateOrGetReturnsTheSameResource) {
    int made = 0;
    gl::Buffer& first = resources.buffer("mesh/vertices", [&] {
        ++made;
        return gl::Buffer{};
    });
    gl::Buffer& again = resources.buffer("mesh/vertices", [&] {
        ++made;
        return gl::Buffer{};
    });
    EXPECT_EQ(&first, &again);
    EXPECT_EQ(made, 1);
    EXPECT_EQ(&resources.buffer("mesh/vertices"), &first);

    gl::Program& program = resources.program("shaded", SHADED);
    EXPECT_TRUE(glIsProgram(program.id()));
    EXPECT_EQ(&resources.program("shaded", SHADED), &program);
    EXPECT_EQ(&resources.program("shaded"), &program);
    EXPECT_EQ(resources.counts().programs, 1u);
}

TEST_F(ResourceManagerGLTest, ReferencesStayValidAsDictionariesGrow) {
    gl::Texture& first = resources.texture("t0", [] { return gl::Texture{GL_TEXTURE_2D}; });
    const GLuint id = first.id();
    for (int i = 1; i < 200; ++i) {
        (void)resources.texture("t" + std::to_string(i), [] { return gl::Texture{GL_TEXTURE_2D}; });
    }
    EXPECT_EQ(first.id(), id);
    EXPECT_EQ(&resources.texture("t0"), &first);
}

TEST_F(ResourceManagerGLTest, MissingIdThrowsATypedErrorNamingIt) {
    for (const auto& lookup : std::initializer_list<std::function<void()>>{
             [&] { (void)resources.program("surface/missing"); },
             [&] { (void)resources.buffer("surface/missing"); },
             [&] { (void)resources.texture("surface/missing"); },
             [&] { (void)resources.renderTarget("surface/missing"); },
             [&] {
                 (void)resources.dataset<FakeMesh>("surface/missing");
             }}) {
        try {
            lookup();
            ADD_FAILURE() << "a missing ID was found";
        } catch (const ResourceNotFound& error) {
            EXPECT_EQ(error.id(), "surface/missing");
            EXPECT_NE(std::string(error.what()).find("\"surface/missing\""), std::string::npos);
            EXPECT_FALSE(error.kind().empty());
        }
    }
}

TEST_F(ResourceManagerGLTest, RenderTargetsFollowTheOutputSize) {
    const RenderTargetDesc full{{TextureFormat::RGBA8}, TextureFormat::Depth24, 1.0f};
    const RenderTargetDesc half{{TextureFormat::RGBA16F}, std::nullopt, 0.5f};
    resources.setOutputSize({640, 360});
    RenderTarget& frame = resources.renderTarget("frame", full);
    EXPECT_EQ(frame.size(), (Extent{640, 360}));
    EXPECT_EQ(resources.renderTarget("ao", half).size(), (Extent{320, 180}));

    const GLuint before = frame.framebuffer().id();
    EXPECT_EQ(resources.renderTarget("frame", full).framebuffer().id(), before)
        << "an unchanged size must not reallocate";

    resources.setOutputSize({1280, 721});
    EXPECT_EQ(resources.renderTarget("frame").size(), (Extent{1280, 721}));
    EXPECT_EQ(resources.renderTarget("ao").size(), (Extent{640, 361}));
    EXPECT_EQ(&resources.renderTarget("frame"), &frame) << "resizing keeps the entry";

    // A changed description remakes the target under the same ID.
    const RenderTargetDesc floatFrame{{TextureFormat::RGBA32F}, TextureFormat::Depth32F, 1.0f};
    EXPECT_EQ(resources.renderTarget("frame", floatFrame).desc(), floatFrame);
    EXPECT_EQ(resources.counts().renderTargets, 2u);
}

TEST_F(ResourceManagerGLTest, RenderTargetOverDeviceLimitIsAGlError) {
    GLint maxSize = 0;
    glGetIntegerv(GL_MAX_TEXTURE_SIZE, &maxSize);
    resources.setOutputSize({maxSize + 1, 16});
    EXPECT_THROW((void)resources.renderTarget("huge", {{TextureFormat::RGBA8}, std::nullopt, 1.0f}),
                 GlError);
}

TEST_F(ResourceManagerGLTest, DatasetsAreTypedAndMadeOnce) {
    int made = 0;
    FakeVolume& volume = resources.dataset<FakeVolume>("cell/dna", [&] {
        ++made;
        return std::make_unique<FakeVolume>();
    });
    EXPECT_EQ(volume.voxels, 7);
    EXPECT_EQ(&resources.dataset<FakeVolume>("cell/dna"), &volume);
    (void)resources.dataset<FakeVolume>("cell/dna", [&] {
        ++made;
        return std::make_unique<FakeVolume>();
    });
    EXPECT_EQ(made, 1);
    EXPECT_THROW((void)resources.dataset<FakeMesh>("cell/dna"), ResourceConflict);
    EXPECT_TRUE(resources.eraseDataset("cell/dna"));
    EXPECT_THROW((void)resources.dataset<FakeVolume>("cell/dna"), ResourceNotFound);
}

TEST_F(ResourceManagerGLTest, SameProgramIdWithOtherSourcesIsAConflict) {
    (void)resources.program("p", SHADED);
    ProgramDesc other = SHADED;
    other.defines.push_back({"VARIANT", "1"});
    EXPECT_THROW((void)resources.program("p", other), ResourceConflict);
    resources.clearPrograms();
    EXPECT_NO_THROW((void)resources.program("p", other)) << "after a clear the ID is free again";
}

// Hot reload: every program is rebuilt from the files as they are now, or,
// when one does not build, every program stays as it was and the error names
// the file and line.
TEST_F(ResourceManagerGLTest, ReloadRebuildsEveryProgramOrNoneAndNamesTheBrokenLine) {
    const test::ScratchDir dir;
    const std::string vertex = "#version 450 core\nvoid main() { gl_Position = vec4(0.0); }\n";
    const auto fragment = [](const char* body) {
        return std::string("#version 450 core\nlayout(location = 0) out vec4 c;\nvoid main() {\n") +
               body + "\n}\n";
    };
    (void)dir.write("a.vert", vertex);
    (void)dir.write("a.frag", fragment("c = vec4(1.0);"));
    (void)dir.write("b.frag", fragment("c = vec4(0.5);"));
    ResourceManager manager{ShaderLibrary(dir.path())};
    const ProgramDesc a{"a.vert", "a.frag", "", {}};
    const ProgramDesc b{"a.vert", "b.frag", "", {}};
    gl::Program& programA = manager.program("a", a);
    gl::Program& programB = manager.program("b", b);
    const GLuint firstA = programA.id();
    const GLuint firstB = programB.id();

    (void)dir.write("a.frag", fragment("c = vec4(0.25);"));
    EXPECT_EQ(manager.reloadPrograms(), 2u);
    EXPECT_NE(programA.id(), firstA) << "the same entry holds a new program";
    EXPECT_NE(programB.id(), firstB);
    EXPECT_EQ(&manager.program("a"), &programA);

    const GLuint goodA = programA.id();
    const GLuint goodB = programB.id();
    (void)dir.write("b.frag", fragment("c = vec4(0.5);\nthis is not glsl;"));
    try {
        (void)manager.reloadPrograms();
        ADD_FAILURE() << "a broken shader reloaded";
    } catch (const ShaderError& error) {
        EXPECT_NE(std::string(error.what()).find("b.frag"), std::string::npos) << error.what();
        EXPECT_EQ(error.file(), "b.frag");
        EXPECT_EQ(error.line(), 5);
    }
    EXPECT_EQ(programA.id(), goodA) << "nothing is swapped when one program fails";
    EXPECT_EQ(programB.id(), goodB);
    EXPECT_TRUE(glIsProgram(goodA));

    (void)dir.write("b.frag", fragment("c = vec4(0.75);"));
    EXPECT_EQ(manager.reloadPrograms(), 2u);
    EXPECT_NE(programB.id(), goodB);
}

} // namespace
} // namespace marion
