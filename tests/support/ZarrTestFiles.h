#pragma once
// OME-Zarr inputs of the Zarr reader tests, written at run time by
// tests/data/zarr/write_zarr.py through Debian's /usr/bin/python3: zarr 2.13
// (python3-zarr) for Zarr v2, the script's own writer for Zarr v3 and its
// sharding. A test that needs them skips, saying why, when that Python lacks
// numpy, numcodecs or zarr.

#include "TestSupport.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

namespace marion::test {

// Debian's interpreter: the `python3` first on PATH may be another one.
inline const char* const ZARR_PYTHON = "/usr/bin/python3";

// Empty when /usr/bin/python3 can write the fixtures, else why not.
inline const std::string& zarrWriterMissing() {
    static const std::string why = [] {
        if (!std::filesystem::exists(ZARR_PYTHON)) {
            return std::string(ZARR_PYTHON) + " is absent";
        }
        const ProcessResult result =
            runProcess({ZARR_PYTHON, "-c", "import numpy, numcodecs, zarr"});
        return result.exitCode == 0
                   ? std::string()
                   : std::string(ZARR_PYTHON) +
                         " cannot import numpy, numcodecs and zarr (install python3-zarr): " +
                         result.output;
    }();
    return why;
}

#define MARION_REQUIRE_ZARR_WRITER()                                                               \
    if (!::marion::test::zarrWriterMissing().empty()) {                                            \
        GTEST_SKIP() << ::marion::test::zarrWriterMissing() << "; skipping";                       \
    }

// Writes the OME-Zarr image `config` describes (write_zarr.py's keys) to
// `out`; throws when the script fails, which fails the test with its output.
inline std::filesystem::path writeZarr(const std::filesystem::path& out,
                                       const nlohmann::json& config) {
    const ProcessResult result = runProcess(
        {ZARR_PYTHON, testData("zarr/write_zarr.py").string(), out.string(), config.dump()});
    if (result.exitCode != 0) {
        throw std::runtime_error("write_zarr.py failed for " + config.dump() + ":\n" +
                                 result.output);
    }
    return out;
}

inline nlohmann::json readJsonFile(const std::filesystem::path& path) {
    std::ifstream in(path);
    return nlohmann::json::parse(in);
}

inline void writeJsonFile(const std::filesystem::path& path, const nlohmann::json& value) {
    std::ofstream out(path, std::ios::trunc);
    out << value.dump(1);
}

} // namespace marion::test
