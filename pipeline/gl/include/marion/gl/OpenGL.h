#pragma once
// The OpenGL 4.5 core API for Marion's GL code (pipeline, scenes, tests).
// Functions come straight from glvnd's libOpenGL.so.0, whose exported symbols
// dispatch to the vendor of the context current on the calling thread, so the
// same binary drives NVIDIA and Mesa contexts on different threads at once.
// Include this header only where GL is called.

#ifndef GL_GLEXT_PROTOTYPES
#define GL_GLEXT_PROTOTYPES 1
#endif
#include <GL/glcorearb.h>
