#pragma once
// A minimal fork-join loop for the processing modules, which run off the
// render threads (start-up and background re-processing).

#include <algorithm>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace marion::detail {

// Threads a processing loop may use: the hardware's, at least one.
inline unsigned processingThreads() noexcept {
    return std::max(1u, std::thread::hardware_concurrency());
}

// Calls body(begin, end) on contiguous chunks covering [0, count), on up to
// processingThreads() threads; the first exception thrown is rethrown here.
template <class F> void parallelFor(std::size_t count, F&& body) {
    const std::size_t threads = std::min<std::size_t>(processingThreads(), count);
    if (threads <= 1) {
        if (count > 0) {
            body(std::size_t{0}, count);
        }
        return;
    }
    std::exception_ptr failure;
    std::mutex failureMutex;
    std::vector<std::thread> pool;
    pool.reserve(threads);
    for (std::size_t t = 0; t < threads; ++t) {
        const std::size_t begin = count * t / threads;
        const std::size_t end = count * (t + 1) / threads;
        pool.emplace_back([&, begin, end] {
            try {
                body(begin, end);
            } catch (...) {
                const std::lock_guard lock(failureMutex);
                if (!failure) {
                    failure = std::current_exception();
                }
            }
        });
    }
    for (std::thread& thread : pool) {
        thread.join();
    }
    if (failure) {
        std::rethrow_exception(failure);
    }
}

} // namespace marion::detail
