#include <marion/core/Error.h>
#include <marion/core/FaultInjection.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <charconv>
#include <cstdint>
#include <mutex>
#include <vector>

namespace marion::faults {

namespace {

constexpr std::array<std::string_view, 6> POINTS{"render-throw", "context-lost", "encode-throw",
                                                 "cache-write",  "cache-read",   "render-stall"};

struct Fault {
    std::string point;
    int worker = -1; // -1: any
    std::uint64_t after = 0;
    std::uint64_t times = 1; // 0: unbounded
    std::uint64_t hits = 0;  // counted hits so far
};

struct Registry {
    std::mutex mutex;
    std::vector<Fault> faults;
    std::atomic<bool> armed{false};
};

Registry& registry() {
    static Registry instance;
    return instance;
}

std::string_view trim(std::string_view text) {
    const auto first = text.find_first_not_of(" \t");
    if (first == std::string_view::npos) {
        return {};
    }
    const auto last = text.find_last_not_of(" \t");
    return text.substr(first, last - first + 1);
}

std::string knownPoints() {
    std::string names;
    for (const std::string_view point : POINTS) {
        names += std::string(names.empty() ? "" : ", ") + std::string(point);
    }
    return names;
}

std::uint64_t number(std::string_view entry, std::string_view key, std::string_view value) {
    std::uint64_t parsed = 0;
    const auto [end, error] = std::from_chars(value.data(), value.data() + value.size(), parsed);
    if (error != std::errc() || end != value.data() + value.size() || value.empty()) {
        throw ConfigError("fault \"" + std::string(entry) + "\": " + std::string(key) +
                          " must be a whole number, not \"" + std::string(value) + "\"");
    }
    return parsed;
}

Fault parseEntry(std::string_view entry) {
    Fault fault;
    std::size_t start = 0;
    bool first = true;
    while (start <= entry.size()) {
        const std::size_t colon = std::min(entry.find(':', start), entry.size());
        const std::string_view part = trim(entry.substr(start, colon - start));
        start = colon + 1;
        if (first) {
            first = false;
            if (std::find(POINTS.begin(), POINTS.end(), part) == POINTS.end()) {
                throw ConfigError("fault \"" + std::string(entry) + "\": unknown point \"" +
                                  std::string(part) + "\" (known: " + knownPoints() + ")");
            }
            fault.point = std::string(part);
            continue;
        }
        const std::size_t equals = part.find('=');
        if (equals == std::string_view::npos) {
            throw ConfigError("fault \"" + std::string(entry) + "\": \"" + std::string(part) +
                              "\" is not key=value (keys: worker, after, times)");
        }
        const std::string_view key = trim(part.substr(0, equals));
        const std::string_view value = trim(part.substr(equals + 1));
        if (key == "worker") {
            const std::uint64_t worker = number(entry, key, value);
            if (worker > 1u << 20) {
                throw ConfigError("fault \"" + std::string(entry) + "\": worker " +
                                  std::string(value) + " is not a worker index");
            }
            fault.worker = static_cast<int>(worker);
        } else if (key == "after") {
            fault.after = number(entry, key, value);
        } else if (key == "times") {
            fault.times = number(entry, key, value);
        } else {
            throw ConfigError("fault \"" + std::string(entry) + "\": unknown key \"" +
                              std::string(key) + "\" (keys: worker, after, times)");
        }
    }
    return fault;
}

} // namespace

void configure(std::string_view spec) {
    std::vector<Fault> faults;
    std::size_t start = 0;
    while (start <= spec.size()) {
        const std::size_t comma = std::min(spec.find(',', start), spec.size());
        const std::string_view entry = trim(spec.substr(start, comma - start));
        start = comma + 1;
        if (entry.empty()) {
            if (comma < spec.size()) {
                throw ConfigError("fault specification \"" + std::string(spec) +
                                  "\" has an empty entry");
            }
            continue;
        }
        faults.push_back(parseEntry(entry));
    }
    Registry& reg = registry();
    const std::lock_guard lock(reg.mutex);
    reg.faults = std::move(faults);
    reg.armed.store(!reg.faults.empty(), std::memory_order_relaxed);
}

bool fire(std::string_view point, int worker) {
    Registry& reg = registry();
    if (!reg.armed.load(std::memory_order_relaxed)) {
        return false;
    }
    const std::lock_guard lock(reg.mutex);
    bool fires = false;
    for (Fault& fault : reg.faults) {
        if (fault.point != point || (fault.worker >= 0 && fault.worker != worker)) {
            continue;
        }
        const std::uint64_t hit = fault.hits++;
        fires =
            fires || (hit >= fault.after && (fault.times == 0 || hit < fault.after + fault.times));
    }
    return fires;
}

std::string describe() {
    Registry& reg = registry();
    const std::lock_guard lock(reg.mutex);
    std::string text;
    for (const Fault& fault : reg.faults) {
        text += (text.empty() ? "" : ",") + fault.point;
        if (fault.worker >= 0) {
            text += ":worker=" + std::to_string(fault.worker);
        }
        if (fault.after != 0) {
            text += ":after=" + std::to_string(fault.after);
        }
        if (fault.times != 1) {
            text += ":times=" + std::to_string(fault.times);
        }
    }
    return text;
}

} // namespace marion::faults
