#include <marion/core/Assert.h>
#include <marion/core/Error.h>
#include <marion/gl/OpenGL.h>
#include <marion/gl/ShaderProgram.h>

#include <algorithm>
#include <cstring>
#include <vector>

namespace marion {
namespace {

GLenum glStage(ShaderStage stage) {
    switch (stage) {
    case ShaderStage::Vertex:
        return GL_VERTEX_SHADER;
    case ShaderStage::Fragment:
        return GL_FRAGMENT_SHADER;
    case ShaderStage::Geometry:
        return GL_GEOMETRY_SHADER;
    case ShaderStage::Compute:
        return GL_COMPUTE_SHADER;
    }
    return GL_NONE;
}

const char* stageName(ShaderStage stage) {
    switch (stage) {
    case ShaderStage::Vertex:
        return "vertex";
    case ShaderStage::Fragment:
        return "fragment";
    case ShaderStage::Geometry:
        return "geometry";
    case ShaderStage::Compute:
        return "compute";
    }
    return "?";
}

// The info log of a shader or program, through its glGet*iv / glGet*InfoLog pair.
template <auto GetParameter, auto GetLog> std::string infoLog(GLuint object) {
    GLint length = 0;
    GetParameter(object, GL_INFO_LOG_LENGTH, &length);
    std::string log(static_cast<std::size_t>(std::max(length, 1)), '\0');
    GetLog(object, length, nullptr, log.data());
    log.resize(std::strlen(log.c_str()));
    return log;
}

std::string shaderLog(GLuint shader) {
    return infoLog<glGetShaderiv, glGetShaderInfoLog>(shader);
}

std::string programLog(GLuint program) {
    return infoLog<glGetProgramiv, glGetProgramInfoLog>(program);
}

} // namespace

gl::Program linkProgram(std::span<const ShaderStageSource> stages, std::string_view label) {
    MARION_ASSERT(!stages.empty(), "linkProgram(): no shader stages given");
    std::vector<gl::Shader> shaders;
    shaders.reserve(stages.size());
    for (const ShaderStageSource& stage : stages) {
        MARION_ASSERT(stage.source != nullptr, "linkProgram(): a stage has no source");
        gl::Shader shader{glStage(stage.stage)};
        const char* text = stage.source->text.c_str();
        glShaderSource(shader.id(), 1, &text, nullptr);
        glCompileShader(shader.id());
        GLint ok = GL_FALSE;
        glGetShaderiv(shader.id(), GL_COMPILE_STATUS, &ok);
        if (ok != GL_TRUE) {
            SourceLocation location;
            const std::string log = mapInfoLog(shaderLog(shader.id()), *stage.source, &location);
            throw ShaderError(std::string(label) + ": " + stageName(stage.stage) +
                                  " shader does not compile:\n" + log,
                              location.file.empty() ? stage.source->files.front() : location.file,
                              location.line);
        }
        shaders.push_back(std::move(shader));
    }

    gl::Program program;
    for (const gl::Shader& shader : shaders) {
        glAttachShader(program.id(), shader.id());
    }
    glLinkProgram(program.id());
    for (const gl::Shader& shader : shaders) {
        glDetachShader(program.id(), shader.id());
    }
    GLint ok = GL_FALSE;
    glGetProgramiv(program.id(), GL_LINK_STATUS, &ok);
    if (ok != GL_TRUE) {
        // Link logs point at no particular stage; map through the first.
        SourceLocation location;
        const std::string log =
            mapInfoLog(programLog(program.id()), *stages.front().source, &location);
        throw ShaderError(std::string(label) + ": program does not link:\n" + log, location.file,
                          location.line);
    }
    glObjectLabel(GL_PROGRAM, program.id(), static_cast<GLsizei>(label.size()), label.data());
    return program;
}

} // namespace marion
