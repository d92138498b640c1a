#include <marion/gl/OpenGL.h>
#include <marion/gl/ReversedZ.h>

namespace marion {

ReversedZScope::ReversedZScope() {
    glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE);
}

ReversedZScope::~ReversedZScope() {
    glClipControl(GL_LOWER_LEFT, GL_NEGATIVE_ONE_TO_ONE);
}

} // namespace marion
