#include <marion/processing/Skeleton.h>

#include <glm/geometric.hpp>

#include <algorithm>
#include <array>
#include <cstdint>
#include <map>
#include <numeric>
#include <unordered_map>
#include <vector>

namespace marion {
namespace {

// A copy of the mask with one voxel of background around it, so every voxel
// of the object has all 26 neighbours in memory.
class PaddedGrid {
public:
    explicit PaddedGrid(const Volume& mask)
        : mDims(mask.dims() + 2)
        , mCells(static_cast<std::size_t>(mDims.x) * static_cast<std::size_t>(mDims.y) *
                     static_cast<std::size_t>(mDims.z),
                 0) {
        const glm::ivec3 dims = mask.dims();
        mask.visit([&](const auto& voxels) {
            for (int z = 0; z < dims.z; ++z) {
                for (int y = 0; y < dims.y; ++y) {
                    for (int x = 0; x < dims.x; ++x) {
                        if (voxels[mask.index(x, y, z)] != 0) {
                            mCells[index(x + 1, y + 1, z + 1)] = 1;
                        }
                    }
                }
            }
        });
        for (int dz = -1; dz <= 1; ++dz) {
            for (int dy = -1; dy <= 1; ++dy) {
                for (int dx = -1; dx <= 1; ++dx) {
                    mOffsets[static_cast<std::size_t>((dz + 1) * 9 + (dy + 1) * 3 + dx + 1)] =
                        static_cast<std::ptrdiff_t>(dx) +
                        static_cast<std::ptrdiff_t>(mDims.x) *
                            (dy + static_cast<std::ptrdiff_t>(mDims.y) * dz);
                }
            }
        }
    }

    [[nodiscard]] std::size_t index(int x, int y, int z) const noexcept {
        return static_cast<std::size_t>(x) +
               static_cast<std::size_t>(mDims.x) *
                   (static_cast<std::size_t>(y) +
                    static_cast<std::size_t>(mDims.y) * static_cast<std::size_t>(z));
    }
    [[nodiscard]] glm::ivec3 coordinates(std::size_t i) const noexcept {
        const auto nx = static_cast<std::size_t>(mDims.x);
        const auto ny = static_cast<std::size_t>(mDims.y);
        return {static_cast<int>(i % nx), static_cast<int>((i / nx) % ny),
                static_cast<int>(i / (nx * ny))};
    }
    // Offset of neighbour n (0..26, 13 is the centre) in the cell array.
    [[nodiscard]] std::ptrdiff_t offset(int n) const noexcept {
        return mOffsets[static_cast<std::size_t>(n)];
    }
    [[nodiscard]] std::uint8_t& operator[](std::size_t i) noexcept { return mCells[i]; }
    [[nodiscard]] std::uint8_t operator[](std::size_t i) const noexcept { return mCells[i]; }
    [[nodiscard]] std::size_t size() const noexcept { return mCells.size(); }
    [[nodiscard]] std::size_t at(std::size_t i, int n) const noexcept {
        return static_cast<std::size_t>(static_cast<std::ptrdiff_t>(i) + offset(n));
    }

    // Neighbourhood of cell i as 27 bits (bit n set when neighbour n is object).
    [[nodiscard]] std::uint32_t neighbourhood(std::size_t i) const noexcept {
        std::uint32_t bits = 0;
        for (int n = 0; n < 27; ++n) {
            bits |= static_cast<std::uint32_t>(mCells[at(i, n)] != 0) << n;
        }
        return bits;
    }

private:
    glm::ivec3 mDims;
    std::vector<std::uint8_t> mCells;
    std::array<std::ptrdiff_t, 27> mOffsets{};
};

constexpr int CENTRE = 13;

glm::ivec3 delta(int n) {
    return {n % 3 - 1, (n / 3) % 3 - 1, n / 9 - 1};
}

// Adjacency inside the 3x3x3 neighbourhood, without the centre, as bit
// masks: adjacent26[p] has bit q set when positions p and q are 26-adjacent;
// adjacent6[p] likewise for face adjacency. Bit sets make the component
// counts below a few dozen mask operations instead of a search over lists:
// the simple-point test is the inner loop of thinning.
struct NeighbourhoodTables {
    std::array<std::uint32_t, 27> adjacent26{};
    std::array<std::uint32_t, 27> adjacent6{};
    std::uint32_t within18 = 0;       // the 18-neighbourhood without the centre
    std::uint32_t faceNeighbours = 0; // the six face neighbours of the centre
    NeighbourhoodTables() {
        for (int a = 0; a < 27; ++a) {
            const glm::ivec3 da = delta(a);
            const int manhattan = std::abs(da.x) + std::abs(da.y) + std::abs(da.z);
            if (a != CENTRE && manhattan <= 2) {
                within18 |= 1u << a;
            }
            if (manhattan == 1) {
                faceNeighbours |= 1u << a;
            }
            for (int b = 0; b < 27; ++b) {
                if (a == b || a == CENTRE || b == CENTRE) {
                    continue;
                }
                const glm::ivec3 d = glm::abs(delta(a) - delta(b));
                if (d.x <= 1 && d.y <= 1 && d.z <= 1) {
                    adjacent26[static_cast<std::size_t>(a)] |= 1u << b;
                }
                if (d.x + d.y + d.z == 1) {
                    adjacent6[static_cast<std::size_t>(a)] |= 1u << b;
                }
            }
        }
    }
};

const NeighbourhoodTables& tables() {
    static const NeighbourhoodTables instance;
    return instance;
}

// Number of components among the positions in `members` (a bit set), using
// `adjacency`, counting only components that contain a position in `seeds`.
// Each component is grown a whole frontier at a time.
int countComponents(std::uint32_t members, std::uint32_t seeds,
                    const std::array<std::uint32_t, 27>& adjacency) {
    int components = 0;
    std::uint32_t unvisited = members;
    while ((unvisited & seeds) != 0) {
        std::uint32_t frontier = 1u << std::countr_zero(unvisited & seeds);
        unvisited &= ~frontier;
        while (frontier != 0) {
            std::uint32_t reached = 0;
            for (std::uint32_t f = frontier; f != 0; f &= f - 1) {
                reached |= adjacency[static_cast<std::size_t>(std::countr_zero(f))];
            }
            frontier = reached & unvisited;
            unvisited &= ~frontier;
        }
        ++components;
    }
    return components;
}

// Bertrand & Malandain's characterisation of a simple point in (26, 6)
// topology: T26 = 1 and T6 = 1.
bool isSimple(std::uint32_t bits) {
    const NeighbourhoodTables& t = tables();
    const std::uint32_t object = bits & ~(1u << CENTRE) & ((1u << 27) - 1);
    if (countComponents(object, object, t.adjacent26) != 1) {
        return false;
    }
    const std::uint32_t background = ~bits & t.within18;
    return countComponents(background, background & t.faceNeighbours, t.adjacent6) == 1;
}

// Set bits by the SWAR method: without -mpopcnt (Marion targets plain
// x86-64), std::popcount is a library call, and this is the inner loop.
int objectNeighbours(std::uint32_t bits) {
    std::uint32_t v = bits & ~(1u << CENTRE);
    v = v - ((v >> 1) & 0x55555555u);
    v = (v & 0x33333333u) + ((v >> 2) & 0x33333333u);
    return static_cast<int>((((v + (v >> 4)) & 0x0F0F0F0Fu) * 0x01010101u) >> 24);
}

// The six face neighbours, as neighbourhood positions: -x, +x, -y, +y, -z, +z.
constexpr std::array<int, 6> BORDER_DIRECTIONS = {12, 14, 10, 16, 4, 22};

} // namespace

Volume skeletonize(const Volume& mask) {
    PaddedGrid grid(mask);
    std::vector<std::size_t> object;
    for (std::size_t i = 0; i < grid.size(); ++i) {
        if (grid[i] != 0) {
            object.push_back(i);
        }
    }
    std::vector<std::size_t> candidates;
    bool changed = true;
    while (changed) {
        changed = false;
        for (const int direction : BORDER_DIRECTIONS) {
            candidates.clear();
            for (const std::size_t i : object) {
                if (grid[grid.at(i, direction)] != 0) {
                    continue; // not a border voxel in this direction
                }
                const std::uint32_t bits = grid.neighbourhood(i);
                if (objectNeighbours(bits) > 1 && isSimple(bits)) {
                    candidates.push_back(i);
                }
            }
            // Sequential re-check: deleting one candidate can make the next
            // one essential, and only one-at-a-time deletion of simple
            // points is guaranteed to preserve topology.
            for (const std::size_t i : candidates) {
                const std::uint32_t bits = grid.neighbourhood(i);
                if (objectNeighbours(bits) > 1 && isSimple(bits)) {
                    grid[i] = 0;
                    changed = true;
                }
            }
            std::erase_if(object, [&grid](std::size_t i) { return grid[i] == 0; });
        }
    }
    Volume out(mask.dims(), VoxelType::UInt8, mask.voxelSizeUm(), mask.originUm());
    out.setName(mask.name());
    auto& voxels = out.voxels<std::uint8_t>();
    for (const std::size_t i : object) {
        const glm::ivec3 c = grid.coordinates(i) - 1;
        voxels[out.index(c.x, c.y, c.z)] = 1;
    }
    return out;
}

namespace {

struct Branch {
    int from = -1; // node index, or -1 for a closed loop
    int to = -1;
    std::vector<glm::vec3> points;
    bool removed = false;
};

double polylineLength(const std::vector<glm::vec3>& points) {
    double length = 0.0;
    for (std::size_t i = 1; i < points.size(); ++i) {
        length += glm::length(glm::dvec3(points[i]) - glm::dvec3(points[i - 1]));
    }
    return length;
}

} // namespace

FibreSet traceSkeleton(const Volume& skeleton, const SkeletonTraceOptions& options) {
    const PaddedGrid grid(skeleton);
    const glm::vec3 origin = skeleton.originUm();
    const glm::vec3 voxel = skeleton.voxelSizeUm();
    const auto position = [&](std::size_t i) {
        return origin + glm::vec3(grid.coordinates(i) - 1) * voxel;
    };
    const auto neighboursOf = [&grid](std::size_t i) {
        std::vector<std::size_t> found;
        for (int n = 0; n < 27; ++n) {
            if (n != CENTRE && grid[grid.at(i, n)] != 0) {
                found.push_back(grid.at(i, n));
            }
        }
        return found;
    };

    std::vector<std::size_t> cells;
    std::unordered_map<std::size_t, int> degree;
    for (std::size_t i = 0; i < grid.size(); ++i) {
        if (grid[i] != 0) {
            cells.push_back(i);
            degree[i] = objectNeighbours(grid.neighbourhood(i));
        }
    }

    // Nodes: clusters of 26-adjacent voxels whose degree is not 2 (curve
    // ends, junctions, isolated voxels), placed at their centroid.
    std::unordered_map<std::size_t, int> nodeOf;
    std::vector<glm::vec3> nodePosition;
    std::vector<std::vector<std::size_t>> nodeCells;
    for (const std::size_t start : cells) {
        if (degree[start] == 2 || nodeOf.contains(start)) {
            continue;
        }
        const int node = static_cast<int>(nodeCells.size());
        std::vector<std::size_t> members;
        std::vector<std::size_t> stack{start};
        nodeOf[start] = node;
        glm::dvec3 sum(0.0);
        while (!stack.empty()) {
            const std::size_t c = stack.back();
            stack.pop_back();
            members.push_back(c);
            sum += glm::dvec3(position(c));
            for (const std::size_t q : neighboursOf(c)) {
                if (degree[q] != 2 && !nodeOf.contains(q)) {
                    nodeOf[q] = node;
                    stack.push_back(q);
                }
            }
        }
        nodePosition.push_back(glm::vec3(sum / static_cast<double>(members.size())));
        nodeCells.push_back(std::move(members));
    }

    // Branches: from every node along the chain of degree-2 voxels (each has
    // exactly one way on) to the node at its other end.
    std::vector<Branch> branches;
    std::unordered_map<std::size_t, bool> walked;
    for (std::size_t node = 0; node < nodeCells.size(); ++node) {
        for (const std::size_t c : nodeCells[node]) {
            for (const std::size_t first : neighboursOf(c)) {
                if (nodeOf.contains(first) || walked[first]) {
                    continue;
                }
                Branch branch{static_cast<int>(node), -1, {nodePosition[node]}};
                std::size_t previous = c;
                std::size_t current = first;
                while (true) {
                    walked[current] = true;
                    branch.points.push_back(position(current));
                    const auto next = neighboursOf(current);
                    const std::size_t onward = next[0] == previous ? next[1] : next[0];
                    if (const auto hit = nodeOf.find(onward); hit != nodeOf.end()) {
                        branch.to = hit->second;
                        branch.points.push_back(
                            nodePosition[static_cast<std::size_t>(hit->second)]);
                        break;
                    }
                    if (walked[onward]) {
                        break; // cannot happen on a skeleton; ends the branch safely
                    }
                    previous = current;
                    current = onward;
                }
                branches.push_back(std::move(branch));
            }
        }
    }

    // Loops: chains of degree-2 voxels that no node reaches.
    for (const std::size_t start : cells) {
        if (degree[start] != 2 || walked[start]) {
            continue;
        }
        Branch loop;
        std::size_t previous = start;
        std::size_t current = start;
        while (true) {
            walked[current] = true;
            loop.points.push_back(position(current));
            const auto next = neighboursOf(current);
            const std::size_t onward = next[0] == previous ? next[1] : next[0];
            if (walked[onward]) {
                break;
            }
            previous = current;
            current = onward;
        }
        loop.points.push_back(loop.points.front());
        branches.push_back(std::move(loop));
    }

    std::vector<int> incident(nodeCells.size(), 0);
    const auto countIncident = [&] {
        std::fill(incident.begin(), incident.end(), 0);
        for (const Branch& b : branches) {
            if (!b.removed && b.from >= 0) {
                ++incident[static_cast<std::size_t>(b.from)];
                ++incident[static_cast<std::size_t>(b.to)];
            }
        }
    };
    countIncident();

    // Spurs: short branches from a junction to a free end. A branch free at
    // both ends is a whole organelle and stays.
    if (options.minSpurLengthUm > 0.0f) {
        for (Branch& b : branches) {
            if (b.from < 0) {
                continue;
            }
            const bool fromFree = incident[static_cast<std::size_t>(b.from)] == 1;
            const bool toFree = incident[static_cast<std::size_t>(b.to)] == 1;
            if (fromFree != toFree &&
                polylineLength(b.points) < static_cast<double>(options.minSpurLengthUm)) {
                b.removed = true;
            }
        }
        countIncident();
    }

    // Join the two branches at every node where exactly two meet (after
    // pruning, or where voxels clustered without a real fork).
    for (std::size_t node = 0; node < incident.size(); ++node) {
        if (incident[node] != 2) {
            continue;
        }
        std::vector<std::size_t> meeting;
        for (std::size_t b = 0; b < branches.size(); ++b) {
            const Branch& branch = branches[b];
            if (!branch.removed &&
                (branch.from == static_cast<int>(node) || branch.to == static_cast<int>(node))) {
                meeting.push_back(b);
            }
        }
        if (meeting.size() != 2) {
            continue; // one branch leaving and returning: a loop through the node
        }
        Branch& a = branches[meeting[0]];
        Branch& b = branches[meeting[1]];
        if (a.from == static_cast<int>(node)) {
            std::reverse(a.points.begin(), a.points.end());
            std::swap(a.from, a.to);
        }
        if (b.to == static_cast<int>(node)) {
            std::reverse(b.points.begin(), b.points.end());
            std::swap(b.from, b.to);
        }
        a.points.insert(a.points.end(), b.points.begin() + 1, b.points.end());
        a.to = b.to;
        b.removed = true;
    }

    // One fibre id per connected skeleton: union the nodes of every branch.
    std::vector<int> parent(nodeCells.size());
    std::iota(parent.begin(), parent.end(), 0);
    const auto find = [&parent](int x) {
        while (parent[static_cast<std::size_t>(x)] != x) {
            x = parent[static_cast<std::size_t>(x)];
        }
        return x;
    };
    for (const Branch& b : branches) {
        if (!b.removed && b.from >= 0) {
            parent[static_cast<std::size_t>(find(b.from))] = find(b.to);
        }
    }
    FibreSet fibres;
    std::map<int, std::uint32_t> idOfRoot;
    std::uint32_t nextId = 0;
    const auto idOf = [&](int node) {
        const auto [it, inserted] = idOfRoot.try_emplace(find(node), nextId);
        nextId += inserted ? 1 : 0;
        return it->second;
    };
    std::vector<bool> hadBranch(nodeCells.size(), false);
    for (const Branch& b : branches) {
        if (b.from >= 0) { // pruned ones too: their free ends are not organelles
            hadBranch[static_cast<std::size_t>(b.from)] = true;
            hadBranch[static_cast<std::size_t>(b.to)] = true;
        }
    }
    for (std::size_t node = 0; node < nodeCells.size(); ++node) {
        if (!hadBranch[node]) { // an isolated voxel or cluster: a one-point fibre
            fibres.addFibre(idOf(static_cast<int>(node)),
                            std::span<const glm::vec3>(&nodePosition[node], 1));
        }
    }
    for (const Branch& b : branches) {
        if (!b.removed) {
            fibres.addFibre(b.from >= 0 ? idOf(b.from) : nextId++, b.points);
        }
    }
    return fibres;
}

} // namespace marion
