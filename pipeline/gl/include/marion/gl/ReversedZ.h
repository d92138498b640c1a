#pragma once
// Scoped reversed-Z state for a frame: clip z in [0, 1]
// (glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE)), restored to GL's default
// on destruction. Passes that write depth clear it to 0 and test GL_GREATER
// against a floating-point depth buffer.

#include <marion/core/Export.h>

namespace marion {

class MARION_EXPORT ReversedZScope {
public:
    ReversedZScope();
    ~ReversedZScope();
    ReversedZScope(const ReversedZScope&) = delete;
    ReversedZScope& operator=(const ReversedZScope&) = delete;
    ReversedZScope(ReversedZScope&&) = delete;
    ReversedZScope& operator=(ReversedZScope&&) = delete;
};

} // namespace marion
