#version 450 core
// Surfaces in eye space for the illustrated style.

layout(location = 0) in vec3 inPosition;
layout(location = 1) in vec3 inNormal;

layout(location = 0) uniform mat4 uModelViewProjection;
layout(location = 1) uniform mat4 uModelView;

out vec3 vEyePosition;
out vec3 vEyeNormal;

void main() {
    vec4 eye = uModelView * vec4(inPosition, 1.0);
    vEyePosition = eye.xyz;
    vEyeNormal = mat3(uModelView) * inNormal; // a rigid view: normals transform alike
    gl_Position = uModelViewProjection * vec4(inPosition, 1.0);
}
