#pragma once
// Contract checks: a failed one is a bug in Marion, not bad input, so it
// prints "Class::method(): why" with the location and aborts (Magnum's
// CORRADE_ASSERT, Filament's FILAMENT_CHECK_PRECONDITION). They stay on in
// release builds: every check guards a GL or memory invariant whose violation
// would otherwise corrupt state silently, and none sits in a per-pixel loop.

#include <marion/core/Export.h>

namespace marion::detail {
[[noreturn]] MARION_EXPORT void contractViolation(const char* condition, const char* message,
                                                  const char* file, int line) noexcept;
} // namespace marion::detail

#define MARION_ASSERT(condition, message)                                                          \
    do {                                                                                           \
        if (!(condition)) [[unlikely]] {                                                           \
            ::marion::detail::contractViolation(#condition, message, __FILE__, __LINE__);          \
        }                                                                                          \
    } while (false)
