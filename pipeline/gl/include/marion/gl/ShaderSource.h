#pragma once
// GLSL sources as small files under one root folder (shaders/), joined by an
// `#include "file"` directive. Each expanded source carries a table of the
// files it was made from, so a driver's compile error is reported at the file
// and line that caused it.
//
// The #line directives number the lines of file n from n * SHADER_LINE_BLOCK:
// the file is encoded in the line number itself, not only in the source-string
// number, because drivers do not report the latter reliably (Mesa 22 gives
// string 0 for an undeclared identifier in an included file).

#include <marion/core/Export.h>

#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace marion {

// Lines of the n-th file of a source are numbered from n * SHADER_LINE_BLOCK + 1.
inline constexpr int SHADER_LINE_BLOCK = 100000;

struct ShaderDefine {
    std::string name;
    std::string value;
};

// A shader after #include expansion.
struct ShaderSource {
    std::string text;               // what the driver compiles
    std::vector<std::string> files; // files[n]: root-relative path of the n-th file
    std::vector<std::filesystem::path> dependencies; // absolute paths of every file read
};

// Where a driver message points, after mapping through the #line table.
struct SourceLocation {
    std::string file;
    int line = 0;
};

// The file and line of `reportedLine` as a driver reports it for `source`;
// an empty file when the line is outside every file's block.
[[nodiscard]] MARION_EXPORT SourceLocation locateLine(const ShaderSource& source, int reportedLine);

// Rewrites the locations in a driver info log ("0:12(5)" from Mesa, "0(12)"
// from NVIDIA, "ERROR: 0:12:" from others) to "file:line" using `source`;
// stores the first location found in `first` when given.
[[nodiscard]] MARION_EXPORT std::string mapInfoLog(std::string_view log, const ShaderSource& source,
                                                   SourceLocation* first = nullptr);

class MARION_EXPORT ShaderLibrary {
public:
    // Shaders are read from `root`; throws ConfigError when it is not a folder.
    explicit ShaderLibrary(std::filesystem::path root);

    // Expands `path` (relative to the root) and its includes; `defines` go
    // right after #version. Includes resolve against the including file's
    // folder, then the root, and never outside the root; each file is
    // included once per source. Throws ShaderError naming the file and line of
    // a missing #version, a missing or escaping include, a malformed
    // directive, or a file of SHADER_LINE_BLOCK lines or more.
    [[nodiscard]] ShaderSource load(std::string_view path,
                                    std::span<const ShaderDefine> defines = {}) const;

    [[nodiscard]] const std::filesystem::path& root() const noexcept { return mRoot; }

    // Whether `path` names a GLSL source a program may load or include (.vert,
    // .frag, .geom, .comp, .tesc, .tese, .glsl): what a hot-reload watcher
    // watches, and not an editor's temporary, swap or backup file beside it
    // (present.frag.tmp, .present.frag.swp, present.frag~).
    [[nodiscard]] static bool isSource(const std::filesystem::path& path);

    // The shader folder used when none is given: $MARION_SHADER_DIR, else
    // <prefix>/share/marion/shaders next to the installed executable, else the
    // source tree's shaders/ this build was configured from.
    [[nodiscard]] static std::filesystem::path defaultRoot();

private:
    std::filesystem::path mRoot;
};

} // namespace marion
