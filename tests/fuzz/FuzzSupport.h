#pragma once
// Shared pieces of the libFuzzer targets (tests/fuzz/README.md): the fuzz
// input as a file for the loaders that take paths, and the two ways a target
// fails on purpose. An error type a loader documents is the expected way to
// refuse bad bytes; anything else (another exception, a broken invariant of a
// result) is a finding, so it is printed and the process aborts, which
// libFuzzer records as a crash with the input that caused it.

#include <marion/core/Error.h>
#include <marion/data/FibreSet.h>
#include <marion/data/Mesh.h>

#include <glm/vec3.hpp>
#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cxxabi.h>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>
#include <typeinfo>
#include <unistd.h>

namespace marion::fuzz {

// The loaders log what they guess (a missing z step, unknown TIFF tags):
// millions of lines at fuzzing speed. Off unless MARION_LOG_LEVEL asks.
inline const bool LOGGING_CONFIGURED = [] {
    const char* level = std::getenv("MARION_LOG_LEVEL");
    spdlog::set_level(level != nullptr ? spdlog::level::from_str(level) : spdlog::level::off);
    return true;
}();

// Prints "marion-fuzz: WHAT" and aborts.
[[noreturn]] inline void fail(const std::string& what) {
    std::fprintf(stderr, "marion-fuzz: %s\n", what.c_str());
    std::fflush(stderr);
    std::abort();
}

// An invariant of a parsed result; aborts naming it when it does not hold.
inline void check(bool holds, const char* invariant) {
    if (!holds) {
        fail(std::string("invariant broken: ") + invariant);
    }
}

// Aborts for the exception in flight, which no documented error type caught.
// Call only inside a catch block.
[[noreturn]] inline void unexpectedException(const char* call) {
    try {
        throw;
    } catch (const std::exception& error) {
        int status = 0;
        char* type = abi::__cxa_demangle(typeid(error).name(), nullptr, nullptr, &status);
        const std::string name = status == 0 ? type : typeid(error).name();
        std::free(type);
        fail(std::string(call) + " threw an undocumented " + name + ": " + error.what());
    } catch (...) {
        fail(std::string(call) + " threw something that is not a std::exception");
    }
}

// Runs `call` and swallows the error types a loader documents: DataFileError
// for a malformed file and IoError for one that cannot be read. A plain
// DataError (DataFileError's base) is not swallowed: the loaders promise one
// that names the file and where it broke.
// With MARION_FUZZ_VERBOSE set, the swallowed errors are printed (to see
// what a seed or a reproducer exercises).
template <class F> void expectLoaderErrors(const char* name, F&& call) {
    static const bool verbose = std::getenv("MARION_FUZZ_VERBOSE") != nullptr;
    try {
        call();
        if (verbose) {
            std::fprintf(stderr, "marion-fuzz: %s: read\n", name);
        }
    } catch (const DataFileError& error) {
        if (verbose) {
            std::fprintf(stderr, "marion-fuzz: %s: DataFileError: %s\n", name, error.what());
        }
    } catch (const IoError& error) {
        if (verbose) {
            std::fprintf(stderr, "marion-fuzz: %s: IoError: %s\n", name, error.what());
        }
    } catch (...) {
        unexpectedException(name);
    }
}

// The fuzz input as a file named for this process, with the extension the
// loader expects, in /dev/shm when there is one (no disk writes per run).
// The same file is rewritten for every input and removed at exit.
class InputFile {
public:
    explicit InputFile(const std::string& extension) {
        std::error_code error;
        std::filesystem::path folder = "/dev/shm";
        if (!std::filesystem::is_directory(folder, error)) {
            folder = std::filesystem::temp_directory_path();
        }
        mPath = folder / ("marion-fuzz-" + std::to_string(::getpid()) + extension);
    }
    InputFile(const InputFile&) = delete;
    InputFile& operator=(const InputFile&) = delete;
    ~InputFile() {
        std::error_code error;
        std::filesystem::remove(mPath, error);
    }

    // Replaces the file's bytes with `data`; aborts when it cannot (that is
    // the harness failing, not the loader).
    const std::filesystem::path& write(const std::uint8_t* data, std::size_t size) {
        std::ofstream out(mPath, std::ios::binary | std::ios::trunc);
        out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
        out.close();
        if (!out) {
            fail("cannot write the fuzz input to " + mPath.string());
        }
        return mPath;
    }

    [[nodiscard]] const std::filesystem::path& path() const noexcept { return mPath; }

private:
    std::filesystem::path mPath;
};

inline bool finite(const glm::vec3& v) noexcept {
    return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

// What every loaded mesh must satisfy (Mesh::validate's list, checked here
// independently of it): whole triangles, indices in range, one normal per
// position or none, finite coordinates.
inline void checkMesh(const Mesh& mesh) {
    check(mesh.indices.size() % 3 == 0, "mesh index count is a multiple of 3");
    for (std::size_t i = 0; i < mesh.indices.size(); ++i) {
        check(mesh.indices[i] < mesh.vertexCount(), "mesh indices < vertex count");
    }
    check(mesh.normals.empty() || mesh.normals.size() == mesh.positions.size(),
          "mesh normals are empty or one per position");
    for (std::size_t i = 0; i < mesh.positions.size(); ++i) {
        check(finite(mesh.positions[i]), "mesh positions are finite");
    }
    for (std::size_t i = 0; i < mesh.normals.size(); ++i) {
        check(finite(mesh.normals[i]), "mesh normals are finite");
    }
}

// What every loaded fibre set must satisfy: fibres tile the points in order,
// points finite, radii one per point (or none) and finite, not negative.
inline void checkFibres(const FibreSet& fibres) {
    std::size_t next = 0;
    for (const FibreRange& range : fibres.fibres()) {
        check(range.first == next, "fibres follow each other in the point array");
        next += range.count;
    }
    check(next == fibres.vertexCount(), "fibres cover every point");
    for (std::size_t i = 0; i < fibres.points().size(); ++i) {
        check(finite(fibres.points()[i]), "fibre points are finite");
    }
    check(fibres.radii().size() == (fibres.hasRadii() ? fibres.vertexCount() : 0),
          "fibre radii are one per point, or none");
    for (std::size_t i = 0; i < fibres.radii().size(); ++i) {
        const float r = fibres.radii()[i];
        check(std::isfinite(r) && r >= 0.0f, "fibre radii are finite and not negative");
    }
}

// Ids that the format documents as the fibres' order (SWC, text).
inline void checkIdsInOrder(const FibreSet& fibres) {
    for (std::size_t f = 0; f < fibres.fibreCount(); ++f) {
        check(fibres.fibres()[f].id == f, "fibre ids are the fibres' order");
    }
}

} // namespace marion::fuzz
