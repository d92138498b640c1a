#pragma once
// Faults injected on purpose, to test that the server survives them: a render
// that throws, a context lost to a GPU reset, an encoder failure, a disk error
// in the processed-data cache, a render that stalls its worker for a second
// (a GPU shared with another tenant; the saturated server of a test). Off unless configured
// (marion-server reads MARION_FAULTS at start-up); when off, a check is one relaxed atomic load.
//
// A specification is a comma-separated list of faults, each a point and
// optional settings:  point[:worker=N][:after=K][:times=T]
//   point   render-throw | context-lost | encode-throw | cache-write | cache-read |
//           render-stall
//   worker  only that render worker's hits count (default: any)
//   after   the first K hits pass (default 0)
//   times   then it fires T times (default 1; 0: every hit from then on)
// e.g. "context-lost:worker=0:after=2,cache-write:times=0".

#include <marion/core/Export.h>

#include <string>
#include <string_view>

namespace marion::faults {

// Replaces the configured faults with `spec` (empty: none). Throws
// ConfigError naming the entry and what is wrong with it.
MARION_EXPORT void configure(std::string_view spec);

// Whether the fault at `point` fires for this hit; `worker` is the render
// worker's index, or -1 outside a worker. Thread-safe.
[[nodiscard]] MARION_EXPORT bool fire(std::string_view point, int worker = -1);

// The configured faults, as configure() would accept them ("" when none).
[[nodiscard]] MARION_EXPORT std::string describe();

} // namespace marion::faults
