// SWC (Cannon et al. 1998; neuromorpho.org's "Standardized" format): one
// sample per line, `n type x y z radius parent`, a tree (or forest) given by
// each sample's parent. Marion draws centre-lines as polylines, so the tree
// is cut at its branch points into unbranched segments.

#include "GeometryParsing.h"

#include <marion/core/FileIo.h>
#include <marion/data/FibreFile.h>

#include <array>
#include <unordered_map>
#include <utility>
#include <vector>

namespace marion {
namespace {

using namespace geometryfile;

constexpr std::size_t NONE = static_cast<std::size_t>(-1);

struct Sample {
    std::int64_t id = 0;
    std::int64_t parentId = -1;
    glm::vec3 position{0.0f};
    float radius = 0.0f;
    std::size_t line = 0;
    std::size_t parent = NONE; // index into the samples
};

std::vector<Sample> readSamples(const std::filesystem::path& file, std::string_view text) {
    std::vector<Sample> samples;
    LineReader lines(text);
    for (std::string_view line; lines.next(line);) {
        std::string_view rest = line.substr(0, line.find('#'));
        if (trim(rest).empty()) {
            continue;
        }
        std::array<std::string_view, 7> columns{};
        for (std::string_view& column : columns) {
            column = nextWord(rest);
            if (column.empty()) {
                failAtLine(file, lines.number(),
                           "an SWC sample has 7 columns: n type x y z radius parent");
            }
        }
        // Extra columns (some tools append their own) are ignored.
        Sample sample;
        sample.line = lines.number();
        std::int64_t type = 0;
        const auto integer = [&](std::string_view word, std::int64_t& out, const char* what) {
            if (const char* why = parseInteger(word, out)) {
                failAtLine(file, lines.number(),
                           std::string(what) + " " + excerpt(word) + " " + why);
            }
        };
        const auto real = [&](std::string_view word, float& out, const char* what) {
            if (const char* why = parseFloat(word, out)) {
                failAtLine(file, lines.number(),
                           std::string(what) + " " + excerpt(word) + " " + why);
            }
        };
        integer(columns[0], sample.id, "id");
        integer(columns[1], type, "type");
        real(columns[2], sample.position.x, "x");
        real(columns[3], sample.position.y, "y");
        real(columns[4], sample.position.z, "z");
        real(columns[5], sample.radius, "radius");
        integer(columns[6], sample.parentId, "parent");
        if (sample.id < 0) {
            failAtLine(file, lines.number(), "id " + std::to_string(sample.id) + " is negative");
        }
        if (sample.radius < 0.0f) {
            failAtLine(file, lines.number(), "radius " + std::string(columns[5]) + " is negative");
        }
        if (sample.parentId < -1) {
            failAtLine(file, lines.number(),
                       "parent " + std::to_string(sample.parentId) + " is neither -1 nor an id");
        }
        samples.push_back(sample);
    }
    return samples;
}

} // namespace

FibreSet readSwc(const std::filesystem::path& file) {
    const std::string text = readFileText(file);
    std::vector<Sample> samples = readSamples(file, text);

    std::unordered_map<std::int64_t, std::size_t> indexOf;
    indexOf.reserve(samples.size());
    for (std::size_t i = 0; i < samples.size(); ++i) {
        const auto [it, inserted] = indexOf.try_emplace(samples[i].id, i);
        if (!inserted) {
            failAtLine(file, samples[i].line,
                       "id " + std::to_string(samples[i].id) + " is also on line " +
                           std::to_string(samples[it->second].line));
        }
    }
    // Children of each sample in file order, as compressed rows.
    std::vector<std::size_t> firstChild(samples.size() + 1, 0);
    for (Sample& sample : samples) {
        if (sample.parentId == -1) {
            continue;
        }
        const auto parent = indexOf.find(sample.parentId);
        if (parent == indexOf.end()) {
            failAtLine(file, sample.line,
                       "parent " + std::to_string(sample.parentId) + " is not in the file");
        }
        sample.parent = parent->second;
        ++firstChild[sample.parent + 1];
    }
    for (std::size_t i = 0; i < samples.size(); ++i) {
        firstChild[i + 1] += firstChild[i];
    }
    std::vector<std::size_t> children(firstChild.back());
    {
        std::vector<std::size_t> filled(firstChild.begin(), firstChild.end() - 1);
        for (std::size_t i = 0; i < samples.size(); ++i) {
            if (samples[i].parent != NONE) {
                children[filled[samples[i].parent]++] = i;
            }
        }
    }
    const auto childCount = [&](std::size_t i) {
        return firstChild[i + 1] - firstChild[i];
    };

    // Depth-first from each root in file order. A segment starts at a root
    // or branch point (`start`) with one of its children and follows single
    // children until a leaf or the next branch point, which ends it and
    // starts one segment per child. An explicit stack: neurons are deep.
    FibreSet fibres;
    std::vector<bool> visited(samples.size(), false);
    std::vector<std::pair<std::size_t, std::size_t>> pending; // (start, child)
    std::vector<glm::vec3> points;
    std::vector<float> radii;
    const auto emit = [&](std::size_t line) {
        addFibre(fibres, file, "line " + std::to_string(line),
                 static_cast<std::uint32_t>(fibres.fibreCount()), points, radii);
        points.clear();
        radii.clear();
    };
    const auto pushChildren = [&](std::size_t node) {
        for (std::size_t c = firstChild[node + 1]; c > firstChild[node]; --c) {
            pending.emplace_back(node, children[c - 1]);
        }
    };
    for (std::size_t root = 0; root < samples.size(); ++root) {
        if (samples[root].parent != NONE) {
            continue;
        }
        visited[root] = true;
        if (childCount(root) == 0) {
            points.push_back(samples[root].position);
            radii.push_back(samples[root].radius);
            emit(samples[root].line);
            continue;
        }
        pushChildren(root);
        while (!pending.empty()) {
            auto [start, node] = pending.back();
            pending.pop_back();
            points.push_back(samples[start].position);
            radii.push_back(samples[start].radius);
            while (true) {
                visited[node] = true;
                points.push_back(samples[node].position);
                radii.push_back(samples[node].radius);
                if (childCount(node) != 1) {
                    break;
                }
                node = children[firstChild[node]];
            }
            emit(samples[start].line);
            pushChildren(node);
        }
    }
    // Every sample has one parent that exists, so one that no root reaches
    // has a chain of parents that never ends: a cycle.
    for (std::size_t i = 0; i < samples.size(); ++i) {
        if (!visited[i]) {
            failAtLine(file, samples[i].line,
                       "sample " + std::to_string(samples[i].id) +
                           " is on a cycle of parents (or below one) and reaches no root");
        }
    }
    return fibres;
}

} // namespace marion
