#pragma once
// Fixture for tests that need an EGL context: one context on the default
// device per test suite, current on the test thread.

#include <marion/gl/Context.h>
#include <marion/gl/ShaderSource.h>

#include <gtest/gtest.h>

#include <memory>

namespace marion::test {

class GLTest : public ::testing::Test {
protected:
    static void SetUpTestSuite() { sContext = std::make_unique<Context>(); }
    static void TearDownTestSuite() { sContext.reset(); }

    [[nodiscard]] static Context& context() { return *sContext; }
    // The project's shaders/ folder.
    [[nodiscard]] static ShaderLibrary projectShaders() {
        return ShaderLibrary(MARION_TEST_SHADER_DIR);
    }

private:
    static inline std::unique_ptr<Context> sContext;
};

} // namespace marion::test
