#pragma once
// The command line every rendering study shares (--out, --cell, --width,
// --height, --repeats, --views), checked alike; a study's own options
// through `extra`.

#include <marion/core/Error.h>
#include <marion/gl/RenderTarget.h>

#include <filesystem>
#include <functional>
#include <string>

namespace marion::bench {

struct StudyOptions {
    std::filesystem::path out;
    std::string cell;
    Extent size{1280, 720};
    int repeats = 3;
    int views = 3;
};

// Fills `options` (a StudyOptions or a study's type derived from it) from
// argv. `extra(arg, value)` takes an option of the study's own and says
// whether it knew it (value() reads its argument); `usage` is named in the
// error of an unknown one. Throws ConfigError naming what is wrong.
template <class Options>
void parseStudyOptions(
    int argc, char** argv, Options& options,
    const std::function<bool(const std::string&, const std::function<std::string()>&)>& extra,
    const std::string& usage) {
    StudyOptions& common = options;
    for (int i = 1; i < argc; ++i) {
        const std::string arg = argv[i];
        const std::function<std::string()> value = [&]() -> std::string {
            if (i + 1 >= argc) {
                throw ConfigError(arg + " needs a value");
            }
            return argv[++i];
        };
        if (arg == "--out") {
            common.out = value();
        } else if (arg == "--cell") {
            common.cell = value();
        } else if (arg == "--width") {
            common.size.width = std::stoi(value());
        } else if (arg == "--height") {
            common.size.height = std::stoi(value());
        } else if (arg == "--repeats") {
            common.repeats = std::stoi(value());
        } else if (arg == "--views") {
            common.views = std::stoi(value());
        } else if (!extra(arg, value)) {
            throw ConfigError("unknown option " + arg + "; use " + usage);
        }
    }
    if (common.out.empty()) {
        throw ConfigError("--out is required; use " + usage);
    }
    if (common.repeats < 1 || common.views < 1 || common.size.width < 16 ||
        common.size.height < 16) {
        throw ConfigError("--repeats and --views must be >= 1, the size at least 16x16");
    }
}

} // namespace marion::bench
