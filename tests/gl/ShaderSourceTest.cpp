#include "TestSupport.h"

#include <marion/core/Error.h>
#include <marion/gl/ShaderSource.h>

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <sstream>

namespace marion {
namespace {

// Where a GLSL compiler would place the first line containing `marker`:
// follows #line directives as GLSL 4.50 defines them (the line after
// "#line N S" is line N of source string S), then decodes it as Marion does.
SourceLocation compilerLocationOf(const ShaderSource& source, const std::string& marker) {
    std::istringstream lines(source.text);
    std::string line;
    int number = 1;
    int string = 0;
    while (std::getline(lines, line)) {
        if (line.rfind("#line ", 0) == 0) {
            std::istringstream directive(line.substr(6));
            directive >> number >> string;
            continue;
        }
        if (line.find(marker) != std::string::npos) {
            const SourceLocation location = locateLine(source, number);
            EXPECT_EQ(location.file, source.files.at(static_cast<std::size_t>(string)))
                << "the line number and the source string disagree";
            return location;
        }
        ++number;
    }
    return {};
}

class ShaderSourceTest : public ::testing::Test {
protected:
    test::ScratchDir scratch;
};

TEST_F(ShaderSourceTest, IncludesExpandWithLinesThatPointBackToTheirFiles) {
    scratch.write("include/b.glsl", "// b\nfloat markerB() { return 2.0; }\n");
    scratch.write("include/a.glsl",
                  "// a\n#include \"b.glsl\"\n\nfloat markerA() { return 1.0; }\n");
    scratch.write("main.frag", "#version 450 core\n#include \"include/a.glsl\"\n"
                               "out vec4 c;\nvoid main() { c = vec4(markerA()); } // markerMain\n");
    const ShaderLibrary library(scratch.path());
    const ShaderSource source = library.load("main.frag");

    EXPECT_EQ(source.files,
              (std::vector<std::string>{"main.frag", "include/a.glsl", "include/b.glsl"}));
    EXPECT_EQ(source.dependencies.size(), 3u);
    EXPECT_EQ(source.text.rfind("#version 450 core\n", 0), 0u);

    const SourceLocation b = compilerLocationOf(source, "markerB()");
    EXPECT_EQ(b.file, "include/b.glsl");
    EXPECT_EQ(b.line, 2);
    const SourceLocation a = compilerLocationOf(source, "markerA() {");
    EXPECT_EQ(a.file, "include/a.glsl");
    EXPECT_EQ(a.line, 4);
    const SourceLocation main = compilerLocationOf(source, "markerMain");
    EXPECT_EQ(main.file, "main.frag");
    EXPECT_EQ(main.line, 4);
}

TEST_F(ShaderSourceTest, EachFileIsIncludedOnce) {
    scratch.write("common.glsl", "#pragma once\nconst float ONCE = 1.0;\n");
    scratch.write("x.glsl", "#include \"common.glsl\"\n");
    scratch.write("main.vert", "#version 450 core\n#include \"common.glsl\"\n#include \"x.glsl\"\n"
                               "#include \"common.glsl\"\nvoid main() {}\n");
    const ShaderSource source = ShaderLibrary(scratch.path()).load("main.vert");
    std::size_t count = 0;
    for (std::size_t at = source.text.find("ONCE"); at != std::string::npos;
         at = source.text.find("ONCE", at + 1)) {
        ++count;
    }
    EXPECT_EQ(count, 1u);
    EXPECT_EQ(source.text.find("#pragma once"), std::string::npos);
}

TEST_F(ShaderSourceTest, DefinesFollowTheVersionAndKeepLineNumbers) {
    scratch.write("main.frag", "// leading comment\n#version 450 core\nvoid main() {} // here\n");
    const ShaderDefine defines[] = {{"LAYERS", "4"}, {"WITH_FOG", "1"}};
    const ShaderSource source = ShaderLibrary(scratch.path()).load("main.frag", defines);
    const auto version = source.text.find("#version");
    EXPECT_LT(version, source.text.find("#define LAYERS 4"));
    EXPECT_LT(source.text.find("#define LAYERS 4"), source.text.find("#define WITH_FOG 1"));
    EXPECT_EQ(compilerLocationOf(source, "// here").line, 3);
}

TEST_F(ShaderSourceTest, ErrorsNameTheFileAndLine) {
    scratch.write("missing.frag", "#version 450 core\n\n#include \"nope.glsl\"\n");
    scratch.write("noversion.frag", "void main() {}\n");
    scratch.write("inc.glsl", "#version 450 core\n");
    scratch.write("versioned-include.frag", "#version 450 core\n#include \"inc.glsl\"\n");
    scratch.write("malformed.frag", "#version 450 core\n#include <inc.glsl>\n");
    scratch.write("escape.frag", "#version 450 core\n#include \"../../etc/passwd\"\n");
    scratch.write("absolute.frag", "#version 450 core\n#include \"/etc/passwd\"\n");
    const ShaderLibrary library(scratch.path());
    const struct {
        const char* file;
        int line;
        const char* says;
    } cases[] = {
        {"missing.frag", 3, "nope.glsl"},
        {"noversion.frag", 1, "#version"},
        {"versioned-include.frag", 1, "#version belongs"},
        {"malformed.frag", 2, "malformed #include"},
        {"escape.frag", 2, "../../etc/passwd"},
        {"absolute.frag", 2, "absolute paths"},
    };
    for (const auto& c : cases) {
        try {
            (void)library.load(c.file);
            ADD_FAILURE() << c.file << " loaded";
        } catch (const ShaderError& error) {
            const std::string what = error.what();
            EXPECT_NE(what.find(c.says), std::string::npos) << what;
            if (std::string(c.file) == "versioned-include.frag") {
                EXPECT_EQ(error.file(), "inc.glsl") << what;
            } else {
                EXPECT_EQ(error.file(), c.file) << what;
            }
            EXPECT_EQ(error.line(), c.line) << what;
        }
    }
    EXPECT_THROW((void)library.load("does-not-exist.frag"), ShaderError);
    EXPECT_THROW((void)library.load("../outside.frag"), ShaderError);
}

TEST_F(ShaderSourceTest, MissingRootIsAConfigError) {
    EXPECT_THROW(ShaderLibrary(scratch.path() / "nowhere"), ConfigError);
}

TEST(ShaderInfoLogTest, DriverLocationsAreMappedToFiles) {
    ShaderSource source;
    source.files = {"surface/shaded.frag", "include/lighting.glsl", "include/colour.glsl"};
    SourceLocation first;
    const std::string log = "0:12(5): error: `foo' undeclared\n"
                            "1(100007) : error C1008: undefined variable \"bar\"\n"
                            "ERROR: 2:200004: 'baz' : undeclared identifier\n"
                            "0:100003(9): error: Mesa reported string 0 for an include\n"
                            "warning: something without a location\n"
                            "9:900001(1): error: file 9 does not exist";
    const std::string mapped = mapInfoLog(log, source, &first);
    EXPECT_EQ(mapped, "surface/shaded.frag:12:5: error: `foo' undeclared\n"
                      "include/lighting.glsl:7: error C1008: undefined variable \"bar\"\n"
                      "ERROR: include/colour.glsl:4: 'baz' : undeclared identifier\n"
                      "include/lighting.glsl:3:9: error: Mesa reported string 0 for an include\n"
                      "warning: something without a location\n"
                      "9:900001(1): error: file 9 does not exist");
    EXPECT_EQ(first.file, "surface/shaded.frag");
    EXPECT_EQ(first.line, 12);
}

TEST(ShaderLibraryTest, SourcesAreTheGlslFilesAndNotWhatEditorsLeaveBeside) {
    for (const char* source : {"composite/present.frag", "a.vert", "x/y.geom", "c.comp", "t.tesc",
                               "t.tese", "include/lighting.glsl"}) {
        EXPECT_TRUE(ShaderLibrary::isSource(source)) << source;
    }
    for (const char* other :
         {"composite/present.frag.tmp", "composite/.present.frag.swp", "present.frag~",
          "#present.frag#", "NOTES.txt", "frag", ".frag.orig", "present.FRAG.bak", ""}) {
        EXPECT_FALSE(ShaderLibrary::isSource(other)) << other;
    }
    // Every file the project ships is one.
    for (const auto& entry :
         std::filesystem::recursive_directory_iterator(ShaderLibrary::defaultRoot())) {
        if (entry.is_regular_file()) {
            EXPECT_TRUE(ShaderLibrary::isSource(entry.path())) << entry.path();
        }
    }
}

TEST(ShaderLibraryTest, DefaultRootHonoursTheEnvironment) {
    ::setenv("MARION_SHADER_DIR", "/opt/marion-shaders", 1);
    EXPECT_EQ(ShaderLibrary::defaultRoot(), "/opt/marion-shaders");
    ::unsetenv("MARION_SHADER_DIR");
    EXPECT_FALSE(ShaderLibrary::defaultRoot().empty());
}

} // namespace
} // namespace marion
