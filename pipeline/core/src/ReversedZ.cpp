#include <marion/core/OpenGL.h>
#include <marion/core/ReversedZ.h>

namespace marion {

ReversedZScope::ReversedZScope() {
    glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE);
}

ReversedZScope::~ReversedZScope() {
    glClipControl(GL_LOWER_LEFT, GL_NEGATIVE_ONE_TO_ONE);
}

} // namespace marion
