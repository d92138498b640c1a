#pragma once
// The balancer has no dependency on the pipeline, so it carries its own
// contract check rather than the pipeline's MARION_ASSERT.

#include <cstdio>
#include <cstdlib>

namespace marion::balancer {

inline void require(bool condition, const char* message) {
    if (!condition) {
        std::fprintf(stderr, "contract violated: %s\n", message);
        std::abort();
    }
}

} // namespace marion::balancer
