#include <marion/core/Error.h>
#include <marion/core/FileIo.h>
#include <marion/gl/ShaderSource.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstdlib>
#include <optional>
#include <set>
#include <sstream>
#include <system_error>

#ifndef MARION_SOURCE_SHADER_DIR
#define MARION_SOURCE_SHADER_DIR ""
#endif

namespace marion {
namespace fs = std::filesystem;

namespace {

std::string_view trimLeft(std::string_view text) {
    const auto first = text.find_first_not_of(" \t");
    return first == std::string_view::npos ? std::string_view{} : text.substr(first);
}

// A preprocessor directive's name and argument, or nullopt for other lines.
struct Directive {
    std::string_view name;
    std::string_view argument;
};

std::optional<Directive> parseDirective(std::string_view line) {
    line = trimLeft(line);
    if (!line.starts_with('#')) {
        return std::nullopt;
    }
    line = trimLeft(line.substr(1));
    std::size_t end = 0;
    while (end < line.size() && (std::isalpha(static_cast<unsigned char>(line[end])) != 0)) {
        ++end;
    }
    return Directive{line.substr(0, end), trimLeft(line.substr(end))};
}

// Whether a line is blank or a // comment (all that may precede #version).
bool isBlankOrComment(std::string_view line) {
    line = trimLeft(line);
    return line.empty() || line.starts_with("//") || line == "\r";
}

class Expander {
public:
    Expander(const fs::path& root, ShaderSource& out)
        : mRoot(root)
        , mOut(out) {}

    void expandMain(const fs::path& file, std::string_view relative,
                    std::span<const ShaderDefine> defines) {
        mOut.files.emplace_back(relative);
        expand(file, 0, true, defines);
    }

private:
    [[noreturn]] void fail(const std::string& file, int line, const std::string& why) const {
        throw ShaderError(file + ":" + std::to_string(line) + ": " + why, file, line);
    }

    fs::path resolveInclude(const fs::path& includer, const std::string& fileName, int line,
                            std::string_view requested) const {
        const fs::path relative(std::string{requested});
        if (relative.is_absolute()) {
            fail(fileName, line,
                 "#include \"" + std::string(requested) +
                     "\": absolute paths are not allowed; use a path relative "
                     "to the including file or to " +
                     mRoot.string());
        }
        for (const fs::path& base : {includer.parent_path(), mRoot}) {
            std::error_code ec;
            const fs::path candidate = fs::weakly_canonical(base / relative, ec);
            if (ec || !fs::is_regular_file(candidate, ec)) {
                continue;
            }
            const fs::path inside = candidate.lexically_relative(mRoot);
            if (inside.empty() || *inside.begin() == "..") {
                fail(fileName, line,
                     "#include \"" + std::string(requested) +
                         "\" resolves outside the shader folder " + mRoot.string());
            }
            return candidate;
        }
        fail(fileName, line,
             "#include \"" + std::string(requested) + "\": no such file next to " + fileName +
                 " or in " + mRoot.string());
    }

    void expand(const fs::path& file, std::size_t index, bool isMain,
                std::span<const ShaderDefine> defines) {
        const std::string fileName = mOut.files[index];
        mIncluded.insert(file);
        mOut.dependencies.push_back(file);
        const std::string text = readFileText(file);

        std::istringstream lines(text);
        std::string line;
        int number = 0;
        bool seenVersion = !isMain;
        bool inBlockComment = false;
        while (std::getline(lines, line)) {
            if (++number >= SHADER_LINE_BLOCK) {
                fail(fileName, number,
                     "shader files are limited to " + std::to_string(SHADER_LINE_BLOCK - 1) +
                         " lines");
            }
            const bool startsInComment = inBlockComment;
            updateBlockComment(line, inBlockComment);
            const auto directive = startsInComment ? std::nullopt : parseDirective(line);
            if (!seenVersion) {
                if (directive && directive->name == "version") {
                    seenVersion = true;
                    mOut.text += line;
                    mOut.text += '\n';
                    for (const ShaderDefine& define : defines) {
                        mOut.text += "#define " + define.name + " " + define.value + "\n";
                    }
                    mOut.text += lineDirective(number + 1, 0);
                    continue;
                }
                if (!isBlankOrComment(line) && !startsInComment) {
                    fail(fileName, number, "the first directive of a shader must be #version");
                }
                mOut.text += '\n';
                continue;
            }
            if (directive && directive->name == "version") {
                fail(fileName, number,
                     "#version belongs only in the first line of the main "
                     "shader, not in an included file");
            }
            if (directive && directive->name == "pragma" &&
                trimLeft(directive->argument).starts_with("once")) {
                mOut.text += '\n'; // every file is included once anyway
                continue;
            }
            if (directive && directive->name == "include") {
                const std::string_view argument = directive->argument;
                const auto close = argument.find('"', 1);
                if (!argument.starts_with('"') || close == std::string_view::npos) {
                    fail(fileName, number, "malformed #include: write #include \"file.glsl\"");
                }
                const fs::path target =
                    resolveInclude(file, fileName, number, argument.substr(1, close - 1));
                if (mIncluded.contains(target)) {
                    mOut.text += '\n';
                    continue;
                }
                const std::size_t childIndex = mOut.files.size();
                mOut.files.push_back(target.lexically_relative(mRoot).generic_string());
                mOut.text += lineDirective(1, childIndex);
                expand(target, childIndex, false, {});
                mOut.text += lineDirective(number + 1, index);
                continue;
            }
            mOut.text += line;
            mOut.text += '\n';
        }
        if (!seenVersion) {
            fail(fileName, 1, "no #version directive; the main shader must start with one");
        }
    }

    // "#line" for `line` of file `index`, in the encoding of SHADER_LINE_BLOCK.
    static std::string lineDirective(int line, std::size_t index) {
        const long long encoded = static_cast<long long>(index) * SHADER_LINE_BLOCK + line;
        return "#line " + std::to_string(encoded) + " " + std::to_string(index) + "\n";
    }

    // Tracks /* */ comments so directives inside them are left alone.
    static void updateBlockComment(std::string_view line, bool& inComment) {
        for (std::size_t i = 0; i + 1 < line.size(); ++i) {
            if (!inComment && line[i] == '/' && line[i + 1] == '/') {
                return;
            }
            if (!inComment && line[i] == '/' && line[i + 1] == '*') {
                inComment = true;
                ++i;
            } else if (inComment && line[i] == '*' && line[i + 1] == '/') {
                inComment = false;
                ++i;
            }
        }
    }

    const fs::path& mRoot;
    ShaderSource& mOut;
    std::set<fs::path> mIncluded;
};

bool parseNumber(std::string_view text, std::size_t& position, int& value) {
    const char* begin = text.data() + position;
    const auto [end, ec] = std::from_chars(begin, text.data() + text.size(), value);
    if (ec != std::errc{} || end == begin) {
        return false;
    }
    position = static_cast<std::size_t>(end - text.data());
    return true;
}

// Recognises a driver location at the start of `line` and rewrites it.
std::optional<std::string> mapLine(std::string_view line, const ShaderSource& source,
                                   SourceLocation& location) {
    std::string prefix;
    for (const std::string_view tag : {"ERROR: ", "WARNING: "}) {
        if (line.starts_with(tag)) {
            prefix = std::string(tag);
            line.remove_prefix(tag.size());
        }
    }
    std::size_t position = 0;
    int stringNumber = 0;
    int lineNumber = 0;
    if (!parseNumber(line, position, stringNumber) || position >= line.size()) {
        return std::nullopt;
    }
    std::string column;
    if (line[position] == ':') { // Mesa "0:12(5):" or others "0:12:"
        ++position;
        if (!parseNumber(line, position, lineNumber)) {
            return std::nullopt;
        }
        if (position < line.size() && line[position] == '(') {
            const auto close = line.find(')', position);
            if (close == std::string_view::npos) {
                return std::nullopt;
            }
            column = ":" + std::string(line.substr(position + 1, close - position - 1));
            position = close + 1;
        }
    } else if (line[position] == '(') { // NVIDIA "0(12) :"
        ++position;
        if (!parseNumber(line, position, lineNumber) || position >= line.size() ||
            line[position] != ')') {
            return std::nullopt;
        }
        ++position;
        while (position < line.size() && line[position] == ' ') {
            ++position;
        }
    } else {
        return std::nullopt;
    }
    // The line number alone says which file; the string number is only
    // checked to be plausible (see SHADER_LINE_BLOCK).
    location = locateLine(source, lineNumber);
    if (location.file.empty() || stringNumber < 0) {
        return std::nullopt;
    }
    std::string rest(line.substr(position));
    if (!rest.starts_with(':')) {
        rest = ":" + rest;
    }
    return prefix + location.file + ":" + std::to_string(location.line) + column + rest;
}

} // namespace

SourceLocation locateLine(const ShaderSource& source, int reportedLine) {
    if (reportedLine < 0) {
        return {};
    }
    const auto index = static_cast<std::size_t>(reportedLine / SHADER_LINE_BLOCK);
    if (index >= source.files.size()) {
        return {};
    }
    return {source.files[index], reportedLine % SHADER_LINE_BLOCK};
}

std::string mapInfoLog(std::string_view log, const ShaderSource& source, SourceLocation* first) {
    std::string mapped;
    bool found = false;
    std::size_t start = 0;
    while (start < log.size()) {
        const std::size_t end = std::min(log.find('\n', start), log.size());
        const std::string_view line = log.substr(start, end - start);
        SourceLocation location;
        if (auto rewritten = mapLine(line, source, location)) {
            mapped += *rewritten;
            if (!found && first != nullptr) {
                *first = location;
            }
            found = true;
        } else {
            mapped += line;
        }
        if (end < log.size()) {
            mapped += '\n';
        }
        start = end + 1;
    }
    return mapped;
}

ShaderLibrary::ShaderLibrary(fs::path root) {
    std::error_code ec;
    if (!fs::is_directory(root, ec)) {
        throw ConfigError("shader folder " + root.string() + " is not a folder" +
                          (ec ? " (" + ec.message() + ")" : std::string()) +
                          "; pass --shader-dir or set MARION_SHADER_DIR");
    }
    mRoot = fs::canonical(root);
}

ShaderSource ShaderLibrary::load(std::string_view path,
                                 std::span<const ShaderDefine> defines) const {
    const fs::path relative(std::string{path});
    std::error_code ec;
    const fs::path file = fs::weakly_canonical(mRoot / relative, ec);
    if (ec || !fs::is_regular_file(file, ec)) {
        throw ShaderError("shader " + std::string(path) + " not found in " + mRoot.string(),
                          std::string(path), 0);
    }
    const fs::path inside = file.lexically_relative(mRoot);
    if (relative.is_absolute() || inside.empty() || *inside.begin() == "..") {
        throw ShaderError("shader " + std::string(path) + " lies outside the shader folder " +
                              mRoot.string(),
                          std::string(path), 0);
    }
    ShaderSource source;
    Expander(mRoot, source).expandMain(file, inside.generic_string(), defines);
    return source;
}

bool ShaderLibrary::isSource(const fs::path& path) {
    static constexpr std::string_view kExtensions[] = {".vert", ".frag", ".geom", ".comp",
                                                       ".tesc", ".tese", ".glsl"};
    const std::string extension = path.extension().string();
    return std::find(std::begin(kExtensions), std::end(kExtensions), extension) !=
           std::end(kExtensions);
}

fs::path ShaderLibrary::defaultRoot() {
    return shippedFolder("MARION_SHADER_DIR", "share/marion/shaders", MARION_SOURCE_SHADER_DIR);
}

} // namespace marion
