#pragma once
// The robust mean and spread behind robustStats(), for any finite values
// (robustStats() takes timings, so it drops negative ones first; paired
// differences of timings may be negative).

#include <marion/balancer/CostTable.h>

#include <vector>

namespace marion::balancer {

// A 25 % trimmed mean (at least one value off each end from three on) and
// 1.4826 x the median absolute deviation; non-finite values are dropped.
[[nodiscard]] CostStats robustSummary(std::vector<double> values);

} // namespace marion::balancer
