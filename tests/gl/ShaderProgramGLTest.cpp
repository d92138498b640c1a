// Compile and link errors from the real driver, mapped through #include.
#include "GlTest.h"
#include "TestSupport.h"

#include <marion/core/Error.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/ResourceManager.h>
#include <marion/gl/ShaderProgram.h>

#include <gtest/gtest.h>

namespace marion {
namespace {

class ShaderProgramGLTest : public test::GLTest {
protected:
    test::ScratchDir scratch;
};

TEST_F(ShaderProgramGLTest, ProjectShadersCompile) {
    ResourceManager resources(projectShaders());
    EXPECT_NO_THROW(
        (void)resources.program("shaded", {"surface/shaded.vert", "surface/shaded.frag", "", {}}));
}

TEST_F(ShaderProgramGLTest, CompileErrorInAnIncludeNamesThatFileAndLine) {
    scratch.write("lib/ok.glsl", "float ok() { return 1.0; }\n");
    scratch.write("lib/broken.glsl",
                  "// a helper\n\nfloat broken() {\n    return undeclaredThing;\n}\n");
    scratch.write("main.frag",
                  "#version 450 core\n#include \"lib/ok.glsl\"\n#include \"lib/broken.glsl\"\n"
                  "out vec4 colour;\nvoid main() { colour = vec4(ok() + broken()); }\n");
    scratch.write("main.vert", "#version 450 core\nvoid main() { gl_Position = vec4(0.0); }\n");
    ResourceManager resources{ShaderLibrary(scratch.path())};
    try {
        (void)resources.program("broken", {"main.vert", "main.frag", "", {}});
        ADD_FAILURE() << "a broken shader compiled";
    } catch (const ShaderError& error) {
        EXPECT_EQ(error.file(), "lib/broken.glsl") << error.what();
        EXPECT_EQ(error.line(), 4) << error.what();
        EXPECT_NE(std::string(error.what()).find("lib/broken.glsl:4"), std::string::npos)
            << error.what();
        EXPECT_NE(std::string(error.what()).find("fragment"), std::string::npos) << error.what();
    }
    EXPECT_THROW((void)resources.program("broken"), ResourceNotFound)
        << "a failed program must not be stored";
}

TEST_F(ShaderProgramGLTest, CompileErrorInTheMainFileAfterIncludes) {
    scratch.write("lib/a.glsl", "float a() { return 1.0; }\nfloat b() { return 2.0; }\n");
    scratch.write("main.vert", "#version 450 core\n#include \"lib/a.glsl\"\n\nvoid main() {\n"
                               "    gl_Position = vec4(a(), b(), 0.0, 1.0) + missing;\n}\n");
    const ShaderSource source = ShaderLibrary(scratch.path()).load("main.vert");
    const ShaderStageSource stages[] = {{ShaderStage::Vertex, &source}};
    try {
        (void)linkProgram(stages, "main");
        ADD_FAILURE();
    } catch (const ShaderError& error) {
        EXPECT_EQ(error.file(), "main.vert") << error.what();
        EXPECT_EQ(error.line(), 5) << error.what();
    }
}

TEST_F(ShaderProgramGLTest, LinkErrorIsAShaderError) {
    scratch.write("a.vert", "#version 450 core\nout vec3 vOnlyHere;\nvoid main() { vOnlyHere = "
                            "vec3(1); gl_Position = vec4(0); }\n");
    scratch.write("a.frag", "#version 450 core\nin vec4 vNeverWritten;\nout vec4 c;\nvoid main() { "
                            "c = vNeverWritten; }\n");
    ResourceManager resources{ShaderLibrary(scratch.path())};
    EXPECT_THROW((void)resources.program("mismatch", {"a.vert", "a.frag", "", {}}), ShaderError);
}

TEST_F(ShaderProgramGLTest, DefinesReachTheCompiler) {
    scratch.write("d.vert",
                  "#version 450 core\nvoid main() { gl_Position = vec4(float(VALUE)); }\n");
    ResourceManager resources{ShaderLibrary(scratch.path())};
    EXPECT_THROW((void)resources.program("nodefine", {"d.vert", "", "", {}}), ShaderError);
    EXPECT_NO_THROW((void)resources.program("define", {"d.vert", "", "", {{"VALUE", "2"}}}));
}

} // namespace
} // namespace marion
