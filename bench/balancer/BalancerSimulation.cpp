// marion-balancer-sim: a discrete-event simulation of the balancer of the
// paper's §5.4.2 on a cluster larger than this machine. The dispatching is
// the server's own: every request goes through marion::balancer::Dispatcher
// with its CostTable, on a clock that is the simulated time, and the cost
// policy refines its table from every simulated frame as the server does.
//
// Model: N closed-loop clients (think, render, wait for the frame, think...)
// with exponential think times; each request has a random visibility mask and
// a frame size. One FIFO queue per GPU, as the server's workers have. A GPU's
// service time is the reference device's cost-table estimate for the request
// (mask x resolution law) / its relative speed x a log-normal noise factor of
// mean 1. The dispatcher's table holds, per GPU, the reference table scaled
// by 1/speed (with a log-normal error per entry, as start-up sampling from a
// few renders gives), then learns online.
//
//   marion-balancer-sim --costs bench/balancer/costs-llvmpipe.json --out sim.csv

#include <marion/balancer/CostTable.h>
#include <marion/balancer/Dispatcher.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <fstream>
#include <iostream>
#include <iterator>
#include <limits>
#include <memory>
#include <numbers>
#include <optional>
#include <queue>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

using marion::balancer::CostModel;
using marion::balancer::CostTable;
using marion::balancer::Dispatcher;
using marion::balancer::Policy;
using marion::balancer::RequestShape;
using nlohmann::json;

// Bad options or a bad table: the message goes to the user, exit status 2.
struct UsageError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// --- options ------------------------------------------------------------------------

struct FrameSize {
    int width = 0;
    int height = 0;
};

// How visibility masks are drawn.
struct MaskLaw {
    enum class Kind : std::uint8_t { Uniform, AllVisible, PerLayer } kind = Kind::Uniform;
    double p = 0.0; // AllVisible: P(all visible), else uniform; PerLayer: P(a layer visible)
    std::string text = "uniform";
};

struct Options {
    std::string costs;
    std::size_t referenceWorker = 0;
    std::vector<double> speeds{1.0, 1.0, 0.8, 0.8, 0.6, 0.5, 0.35, 0.25};
    std::size_t clients = 1000;
    double load = 0.9;
    std::optional<double> thinkSeconds; // overrides --load for the main point
    std::vector<double> sweep{0.1, 0.2, 0.3, 0.35, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 1.0};
    double noiseSigma = 0.15;
    double tableSigma = 0.075; // 1/sqrt(4) of the frame noise: 2 views x 2 repeats
    MaskLaw masks;
    std::vector<FrameSize> sizes{{640, 360}, {1280, 720}};
    std::size_t frames = 100000;
    std::size_t warmupFrames = 20000;
    std::uint64_t seed = 1;
    std::string out;
    std::vector<Policy> policies{Policy::Cost, Policy::LeastQueue, Policy::RoundRobin};
    double minServiceMs = 0.01;
    std::optional<double> trueExponent; // the frames' resolution law, when not the table's
    std::size_t maxQueue = 0;           // 0: unbounded (the server's --max-queue, per GPU)
};

constexpr const char* USAGE = R"(marion-balancer-sim: the balancer's policies on a simulated cluster

  marion-balancer-sim --costs TABLE.json [options]

  --costs FILE         cost table of the reference device: CostTable::toJson() (the
                       server's cost cache) or the server's GET /api/costs answer
  --worker I           which worker of FILE is the reference device (default 0)
  --speeds LIST        relative speed of each simulated GPU
                       (default 1.0,1.0,0.8,0.8,0.6,0.5,0.35,0.25)
  --clients N          closed-loop clients (default 1000)
  --load F             offered load of the main point, a fraction of capacity (default 0.9)
  --think-s S          mean think time of the main point instead of --load
  --sweep LIST         offered loads of the sweep (default 0.1,0.2,0.3,0.35,0.4,0.5,0.6,
                       0.7,0.8,0.9,0.95,1.0); 'none' for no sweep
  --noise SIGMA        log-normal sigma of a frame's time around its mean (default 0.15)
  --table-noise SIGMA  log-normal sigma of each start-up table entry (default 0.075)
  --masks LAW          uniform | all:P (all visible with probability P, else uniform)
                       | layers:P (each layer visible with probability P); default uniform
  --sizes LIST         frame sizes, drawn uniformly (default 640x360,1280x720)
  --frames N           measured frames per point (default 100000)
  --warmup-frames N    frames before measuring (default 20000)
  --max-queue N        requests queued or in flight per GPU before 'overloaded' (the
                       client thinks and tries again); default 0, unbounded
  --min-service-ms MS  floor of a frame's time, for tables of zeros (default 0.01)
  --true-exponent E    frames take mean x (pixels/reference)^E, while the dispatcher's
                       table keeps its fitted exponent: a wrong resolution law
                       (default: the table's own)
  --policies LIST      default cost,least-queue,round-robin
  --seed N             default 1
  --out FILE           CSV of every point
)";

std::vector<std::string> splitList(const std::string& text) {
    std::vector<std::string> parts;
    std::stringstream stream(text);
    std::string part;
    while (std::getline(stream, part, ',')) {
        if (!part.empty()) {
            parts.push_back(part);
        }
    }
    return parts;
}

double parseNumber(const std::string& option, const std::string& text) {
    std::size_t used = 0;
    double value = 0.0;
    try {
        value = std::stod(text, &used);
    } catch (const std::exception&) {
        used = 0;
    }
    if (used != text.size() || !std::isfinite(value)) {
        throw UsageError(option + " takes a number, not '" + text + "'");
    }
    return value;
}

std::uint64_t parseCount(const std::string& option, const std::string& text) {
    std::size_t used = 0;
    unsigned long long value = 0;
    try {
        value = text.empty() || text[0] == '-' ? 0 : std::stoull(text, &used);
    } catch (const std::exception&) {
        used = 0;
    }
    if (used == 0 || used != text.size()) {
        throw UsageError(option + " takes a whole number, not '" + text + "'");
    }
    return value;
}

std::vector<double> parseNumbers(const std::string& option, const std::string& text) {
    std::vector<double> values;
    for (const std::string& part : splitList(text)) {
        values.push_back(parseNumber(option, part));
    }
    return values;
}

MaskLaw parseMasks(const std::string& text) {
    MaskLaw law;
    law.text = text;
    const auto probability = [&](const std::string& rest) {
        const double p = parseNumber("--masks", rest);
        if (!(p >= 0.0 && p <= 1.0)) {
            throw UsageError("--masks: a probability is 0..1, not " + rest);
        }
        return p;
    };
    if (text == "uniform") {
        law.kind = MaskLaw::Kind::Uniform;
    } else if (text.rfind("all:", 0) == 0) {
        law.kind = MaskLaw::Kind::AllVisible;
        law.p = probability(text.substr(4));
    } else if (text.rfind("layers:", 0) == 0) {
        law.kind = MaskLaw::Kind::PerLayer;
        law.p = probability(text.substr(7));
    } else {
        throw UsageError("--masks is uniform, all:P or layers:P, not '" + text + "'");
    }
    return law;
}

Options parseOptions(int argc, char** argv) {
    Options options;
    const std::vector<std::string> args(argv + 1, argv + argc);
    for (std::size_t i = 0; i < args.size(); ++i) {
        const std::string& name = args[i];
        if (name == "-h" || name == "--help") {
            std::cout << USAGE;
            std::exit(0);
        }
        if (i + 1 >= args.size()) {
            throw UsageError(name + ": unknown option or missing value (see --help)");
        }
        const std::string& value = args[++i];
        if (name == "--costs") {
            options.costs = value;
        } else if (name == "--worker") {
            options.referenceWorker = parseCount(name, value);
        } else if (name == "--speeds") {
            options.speeds = parseNumbers(name, value);
        } else if (name == "--clients") {
            options.clients = parseCount(name, value);
        } else if (name == "--load") {
            options.load = parseNumber(name, value);
        } else if (name == "--think-s") {
            options.thinkSeconds = parseNumber(name, value);
        } else if (name == "--sweep") {
            options.sweep = value == "none" ? std::vector<double>{} : parseNumbers(name, value);
        } else if (name == "--noise") {
            options.noiseSigma = parseNumber(name, value);
        } else if (name == "--table-noise") {
            options.tableSigma = parseNumber(name, value);
        } else if (name == "--masks") {
            options.masks = parseMasks(value);
        } else if (name == "--sizes") {
            options.sizes.clear();
            for (const std::string& part : splitList(value)) {
                const std::size_t x = part.find('x');
                if (x == std::string::npos) {
                    throw UsageError("--sizes: a size is WIDTHxHEIGHT, not '" + part + "'");
                }
                const auto w = parseCount(name, part.substr(0, x));
                const auto h = parseCount(name, part.substr(x + 1));
                if (w < 1 || h < 1 || w > 65536 || h > 65536) {
                    throw UsageError("--sizes: 1..65536 pixels a side, not '" + part + "'");
                }
                options.sizes.push_back({static_cast<int>(w), static_cast<int>(h)});
            }
        } else if (name == "--frames") {
            options.frames = parseCount(name, value);
        } else if (name == "--warmup-frames") {
            options.warmupFrames = parseCount(name, value);
        } else if (name == "--max-queue") {
            options.maxQueue = parseCount(name, value);
        } else if (name == "--true-exponent") {
            options.trueExponent = parseNumber(name, value);
        } else if (name == "--min-service-ms") {
            options.minServiceMs = parseNumber(name, value);
        } else if (name == "--policies") {
            options.policies.clear();
            for (const std::string& part : splitList(value)) {
                const std::optional<Policy> policy = marion::balancer::parsePolicy(part);
                if (!policy) {
                    throw UsageError("--policies: cost, least-queue or round-robin, not '" + part +
                                     "'");
                }
                options.policies.push_back(*policy);
            }
        } else if (name == "--seed") {
            options.seed = parseCount(name, value);
        } else if (name == "--out") {
            options.out = value;
        } else {
            throw UsageError(name + ": unknown option (see --help)");
        }
    }
    if (options.costs.empty()) {
        throw UsageError("--costs FILE is required (see --help)");
    }
    if (options.speeds.empty() || std::any_of(options.speeds.begin(), options.speeds.end(),
                                              [](double s) { return !(s > 0.0); })) {
        throw UsageError("--speeds: one or more speeds, each > 0");
    }
    const auto badLoad = [](double load) {
        return !(load > 0.0 && load <= 10.0);
    };
    if (badLoad(options.load) || std::any_of(options.sweep.begin(), options.sweep.end(), badLoad)) {
        throw UsageError("--load and --sweep: offered loads in (0, 10]");
    }
    if (options.thinkSeconds && !(*options.thinkSeconds >= 0.0)) {
        throw UsageError("--think-s must be >= 0");
    }
    if (options.clients < 1 || options.frames < 1 || options.sizes.empty() ||
        options.policies.empty()) {
        throw UsageError("--clients, --frames, --sizes and --policies must not be empty or 0");
    }
    if (!(options.noiseSigma >= 0.0) || !(options.tableSigma >= 0.0) ||
        !(options.minServiceMs > 0.0)) {
        throw UsageError("--noise and --table-noise must be >= 0, --min-service-ms > 0");
    }
    return options;
}

// --- random numbers -------------------------------------------------------------------

// The engine's output is fixed by the standard; the distributions are not
// (libstdc++ and libc++ differ), so they are written out here and a seed
// gives the same run everywhere.
class Random {
public:
    explicit Random(std::initializer_list<std::uint64_t> seeds) {
        std::vector<std::uint32_t> words;
        for (const std::uint64_t s : seeds) {
            words.push_back(static_cast<std::uint32_t>(s));
            words.push_back(static_cast<std::uint32_t>(s >> 32));
        }
        std::seed_seq sequence(words.begin(), words.end());
        mEngine.seed(sequence);
    }
    [[nodiscard]] std::uint64_t bits() { return mEngine(); }
    // Uniform in [0, 1).
    [[nodiscard]] double uniform() { return static_cast<double>(mEngine() >> 11) * 0x1.0p-53; }
    [[nodiscard]] double exponential(double mean) { return -mean * std::log1p(-uniform()); }
    [[nodiscard]] double normal() {
        // Box-Muller; the second value is thrown away to keep streams simple.
        const double u = 1.0 - uniform(); // (0, 1]
        const double v = uniform();
        return std::sqrt(-2.0 * std::log(u)) * std::cos(2.0 * std::numbers::pi * v);
    }
    // A log-normal factor of mean 1.
    [[nodiscard]] double lognormalFactor(double sigma) {
        return sigma > 0.0 ? std::exp(sigma * normal() - 0.5 * sigma * sigma) : 1.0;
    }
    [[nodiscard]] std::size_t below(std::size_t n) {
        return static_cast<std::size_t>(uniform() * static_cast<double>(n)) % n;
    }

private:
    std::mt19937_64 mEngine;
};

// --- the reference table -----------------------------------------------------------------

struct Reference {
    CostTable table; // one worker: the reference device
    std::string device;
    std::string source; // "CostTable JSON" or "/api/costs"
    json worker;        // its worker in CostTable::toJson() form, to scale per GPU
    json header;        // model, reference_pixels, layers
};

// Reads the table of worker `index` from either format into a one-worker
// CostTable, through CostTable::fromJson so that its checks apply.
Reference loadReference(const std::string& path, std::size_t index) {
    std::ifstream file(path);
    if (!file) {
        throw UsageError("--costs: cannot read " + path);
    }
    const std::string text((std::istreambuf_iterator<char>(file)),
                           std::istreambuf_iterator<char>());
    json j;
    try {
        j = json::parse(text);
    } catch (const json::exception& error) {
        throw UsageError(path + " is not JSON: " + error.what());
    }
    if (!j.is_object() || !j.contains("layers") || !j.contains("workers") ||
        !j["workers"].is_array()) {
        std::string why = path + " holds no cost table";
        if (j.is_object() && j.contains("policy")) {
            why += " (an /api/costs answer with policy " + j["policy"].dump() + ", ready " +
                   j.value("ready", json(false)).dump() +
                   ": the table is there only with --balancer cost once sampled)";
        }
        throw UsageError(why);
    }
    const json& workers = j["workers"];
    if (index >= workers.size()) {
        throw UsageError("--worker " + std::to_string(index) + ": " + path + " has " +
                         std::to_string(workers.size()) + " worker(s)");
    }
    const bool api = j.contains("policy");
    const json& w = workers[index];
    const std::size_t layerCount = j["layers"].size();
    json worker = {{"resolution_exponent", w.value("resolution_exponent", 1.0)},
                   {"base_ms", w.value("base_ms", 0.0)},
                   {"layer_ms", w.value("layer_ms", std::vector<double>(layerCount, 0.0))},
                   {"entries", w.value("entries", json::array())}};
    if (api && j.value("model", std::string("full")) == "additive" && !w.contains("base_ms")) {
        throw UsageError(path +
                         ": /api/costs does not carry the additive model's base and layer "
                         "costs; give the server's cost cache file (CostTable JSON) instead");
    }
    json header = {{"model", j.value("model", json("full"))},
                   {"reference_pixels", j.value("reference_pixels", json(1.0))},
                   {"layers", j["layers"]}};
    json single = header;
    single["workers"] = json::array({worker});
    std::optional<CostTable> table = CostTable::fromJson(single.dump());
    if (!table) {
        throw UsageError(path + ": worker " + std::to_string(index) +
                         " is not a cost table CostTable::fromJson() accepts (model, "
                         "reference_pixels >= 1, one entry per mask)");
    }
    return {std::move(*table), w.value("device", std::string("?")),
            api ? "/api/costs" : "CostTable JSON", std::move(worker), std::move(header)};
}

// The dispatcher's start-up table: the reference scaled by 1/speed for every
// GPU, each entry off by a log-normal sampling error.
std::shared_ptr<CostTable> deviceTable(const Reference& reference,
                                       const std::vector<double>& speeds, double sigma,
                                       std::uint64_t seed) {
    json all = reference.header;
    all["workers"] = json::array();
    for (std::size_t g = 0; g < speeds.size(); ++g) {
        Random random({seed, 0x7ab1e, g});
        json worker = reference.worker;
        const double scale = 1.0 / speeds[g];
        worker["base_ms"] = worker["base_ms"].get<double>() * scale * random.lognormalFactor(sigma);
        for (json& layer : worker["layer_ms"]) {
            layer = layer.get<double>() * scale * random.lognormalFactor(sigma);
        }
        for (json& entry : worker["entries"]) {
            const double factor = scale * random.lognormalFactor(sigma);
            entry["mean_ms"] = entry["mean_ms"].get<double>() * factor;
            entry["spread_ms"] = entry["spread_ms"].get<double>() * scale;
        }
        all["workers"].push_back(std::move(worker));
    }
    std::optional<CostTable> table = CostTable::fromJson(all.dump());
    if (!table) {
        throw std::logic_error("deviceTable(): the scaled table does not read back");
    }
    return std::make_shared<CostTable>(std::move(*table));
}

// --- the workload ------------------------------------------------------------------------

struct Workload {
    const Reference* reference = nullptr;
    MaskLaw masks;
    std::vector<FrameSize> sizes;
    double minServiceMs = 0.01;
    std::optional<double> trueExponent;

    [[nodiscard]] std::uint64_t allVisible() const { return reference->table.maskCount() - 1; }

    [[nodiscard]] std::uint64_t drawMask(Random& random) const {
        const std::size_t k = reference->table.layers().size();
        const std::uint64_t all = allVisible();
        switch (masks.kind) {
        case MaskLaw::Kind::AllVisible:
            if (random.uniform() < masks.p) {
                return all;
            }
            return random.bits() & all;
        case MaskLaw::Kind::PerLayer: {
            std::uint64_t mask = 0;
            for (std::size_t i = 0; i < k; ++i) {
                if (random.uniform() < masks.p) {
                    mask |= std::uint64_t{1} << i;
                }
            }
            return mask;
        }
        case MaskLaw::Kind::Uniform:
            break;
        }
        return random.bits() & all;
    }

    [[nodiscard]] double maskProbability(std::uint64_t mask) const {
        const double count = static_cast<double>(reference->table.maskCount());
        switch (masks.kind) {
        case MaskLaw::Kind::AllVisible:
            return (mask == allVisible() ? masks.p : 0.0) + (1.0 - masks.p) / count;
        case MaskLaw::Kind::PerLayer: {
            double p = 1.0;
            for (std::size_t i = 0; i < reference->table.layers().size(); ++i) {
                p *= ((mask >> i) & 1u) != 0 ? masks.p : 1.0 - masks.p;
            }
            return p;
        }
        case MaskLaw::Kind::Uniform:
            break;
        }
        return 1.0 / count;
    }

    [[nodiscard]] RequestShape draw(Random& random) const {
        const std::uint64_t mask = drawMask(random);
        const FrameSize size = sizes[random.below(sizes.size())];
        return {mask, static_cast<double>(size.width) * static_cast<double>(size.height)};
    }

    // The mean frame time on the reference device, without the floor: the
    // table's estimate, or its entry under another resolution law.
    [[nodiscard]] double referenceMs(const RequestShape& shape) const {
        if (!trueExponent) {
            return reference->table.estimateMs(0, shape);
        }
        const std::optional<marion::balancer::CostStats> entry =
            reference->table.entry(0, shape.mask);
        const double ms =
            (entry ? entry->meanMs : 0.0) *
            std::pow(shape.pixels / reference->table.referencePixels(), *trueExponent);
        return std::isfinite(ms) ? std::max(ms, 0.0) : 0.0;
    }

    // E[frame time] at speed 1 over the request law: exact below 4096 masks,
    // else by drawing a million requests.
    [[nodiscard]] double meanServiceMs(std::uint64_t seed) const {
        const std::uint64_t count = reference->table.maskCount();
        double sum = 0.0;
        if (count <= 4096) {
            for (std::uint64_t mask = 0; mask < count; ++mask) {
                const double p = maskProbability(mask);
                for (const FrameSize& size : sizes) {
                    const RequestShape shape{mask, static_cast<double>(size.width) *
                                                       static_cast<double>(size.height)};
                    sum += p * std::max(referenceMs(shape), minServiceMs);
                }
            }
            return sum / static_cast<double>(sizes.size());
        }
        Random random({seed, 0x3ea9});
        constexpr int DRAWS = 1 << 20;
        for (int i = 0; i < DRAWS; ++i) {
            sum += std::max(referenceMs(draw(random)), minServiceMs);
        }
        return sum / DRAWS;
    }
};

// --- the simulation ----------------------------------------------------------------------

struct PointResult {
    Policy policy = Policy::Cost;
    double offeredLoad = 0.0;
    double thinkSeconds = 0.0;
    std::size_t frames = 0;
    std::size_t overloaded = 0;
    double seconds = 0.0; // simulated seconds measured
    double throughput = 0.0;
    double p50 = 0.0, p95 = 0.0, p99 = 0.0, meanMs = 0.0, meanQueueMs = 0.0;
    std::vector<double> utilisation; // per GPU, busy fraction of the window
    std::vector<double> share;       // per GPU, fraction of the frames
    bool main = false;
};

// Linear interpolation between order statistics (numpy's default).
double percentile(const std::vector<double>& sorted, double q) {
    if (sorted.empty()) {
        return std::nan("");
    }
    const double rank = q / 100.0 * static_cast<double>(sorted.size() - 1);
    const auto low = static_cast<std::size_t>(std::floor(rank));
    const std::size_t high = std::min(low + 1, sorted.size() - 1);
    return sorted[low] + (rank - static_cast<double>(low)) * (sorted[high] - sorted[low]);
}

class Simulation {
public:
    Simulation(const Options& options, const Workload& workload, Policy policy,
               std::shared_ptr<CostTable> table, double thinkMs)
        : mOptions(options)
        , mWorkload(workload)
        , mThinkMs(thinkMs)
        , mDispatcher(policy, options.speeds.size(), [this] { return mNow; })
        , mGpus(options.speeds.size()) {
        if (policy == Policy::Cost) {
            mDispatcher.setTable(std::move(table));
        }
        for (std::size_t g = 0; g < mGpus.size(); ++g) {
            mGpus[g].speed = options.speeds[g];
        }
        // Every client starts thinking; with exponential think times the
        // residual is exponential too, so the start is near steady state.
        for (std::size_t c = 0; c < options.clients; ++c) {
            mClients.emplace_back(Random({options.seed, 0xc11e47, c}));
            schedule(mClients.back().exponential(mThinkMs), Event::Kind::Arrival, c);
        }
    }

    PointResult run() {
        const std::size_t total = mOptions.warmupFrames + mOptions.frames;
        while (mCompleted < total && !mEvents.empty()) {
            const Event event = mEvents.top();
            mEvents.pop();
            mNow = event.timeMs;
            if (event.kind == Event::Kind::Arrival) {
                arrive(event.index);
            } else {
                complete(event.index);
            }
        }
        PointResult result;
        result.policy = mDispatcher.policy();
        result.frames = mLatencies.size();
        result.overloaded = mOverloaded;
        const double windowMs = mNow - mWindowStartMs;
        result.seconds = windowMs / 1000.0;
        result.throughput =
            windowMs > 0.0 ? 1000.0 * static_cast<double>(result.frames) / windowMs : std::nan("");
        std::vector<double> sorted = mLatencies;
        std::sort(sorted.begin(), sorted.end());
        result.p50 = percentile(sorted, 50);
        result.p95 = percentile(sorted, 95);
        result.p99 = percentile(sorted, 99);
        double sum = 0.0;
        for (const double v : sorted) {
            sum += v;
        }
        result.meanMs = sorted.empty() ? std::nan("") : sum / static_cast<double>(sorted.size());
        result.meanQueueMs =
            sorted.empty() ? std::nan("") : mQueueSumMs / static_cast<double>(sorted.size());
        for (std::size_t g = 0; g < mGpus.size(); ++g) {
            const double busy = busyMs(g) - mGpus[g].busyAtWindowMs;
            result.utilisation.push_back(windowMs > 0.0 ? busy / windowMs : std::nan(""));
            result.share.push_back(result.frames > 0 ? static_cast<double>(mGpus[g].frames) /
                                                           static_cast<double>(result.frames)
                                                     : 0.0);
        }
        return result;
    }

private:
    struct Event {
        enum class Kind : std::uint8_t { Arrival, Completion };
        double timeMs = 0.0;
        std::uint64_t order = 0; // ties in time: first scheduled, first served
        Kind kind = Kind::Arrival;
        std::size_t index = 0; // the client (arrival) or the GPU (completion)
        bool operator>(const Event& other) const {
            return timeMs != other.timeMs ? timeMs > other.timeMs : order > other.order;
        }
    };
    struct Job {
        std::size_t client = 0;
        RequestShape shape;
        double arrivalMs = 0.0;
        double startMs = 0.0;
        double serviceMs = 0.0;
        Dispatcher::Ticket ticket;
    };
    struct Gpu {
        double speed = 1.0;
        std::deque<Job> queue; // FIFO, the front one in service while busy
        double busyTotalMs = 0.0;
        double busyAtWindowMs = 0.0;
        std::size_t frames = 0; // completed in the window
    };

    void schedule(double delayMs, Event::Kind kind, std::size_t index) {
        mEvents.push({mNow + delayMs, mOrder++, kind, index});
    }

    [[nodiscard]] double busyMs(std::size_t g) const {
        const Gpu& gpu = mGpus[g];
        return gpu.busyTotalMs + (gpu.queue.empty() ? 0.0 : mNow - gpu.queue.front().startMs);
    }

    void arrive(std::size_t client) {
        Random& random = mClients[client];
        Job job;
        job.client = client;
        job.shape = mWorkload.draw(random);
        job.arrivalMs = mNow;
        // The frame's own variation belongs to the request, so that every
        // policy sees the same frames (common random numbers).
        const double noise = random.lognormalFactor(mOptions.noiseSigma);
        const std::optional<Dispatcher::Ticket> ticket =
            mDispatcher.assign(job.shape, mOptions.maxQueue == 0 ? SIZE_MAX : mOptions.maxQueue);
        if (!ticket) {
            ++mOverloaded;
            schedule(random.exponential(mThinkMs), Event::Kind::Arrival, client);
            return;
        }
        job.ticket = *ticket;
        Gpu& gpu = mGpus[ticket->worker];
        job.serviceMs =
            std::max(mWorkload.referenceMs(job.shape) / gpu.speed * noise, mOptions.minServiceMs);
        gpu.queue.push_back(job);
        if (gpu.queue.size() == 1) {
            start(ticket->worker);
        }
    }

    void start(std::size_t g) {
        Job& job = mGpus[g].queue.front();
        job.startMs = mNow;
        mDispatcher.started(job.ticket);
        schedule(job.serviceMs, Event::Kind::Completion, g);
    }

    void complete(std::size_t g) {
        Gpu& gpu = mGpus[g];
        const Job job = gpu.queue.front();
        gpu.busyTotalMs += mNow - job.startMs;
        gpu.queue.pop_front();
        // The server passes the worker's measured render time.
        mDispatcher.completed(job.ticket, job.shape, job.serviceMs);
        // The next one starts before the window may open: busyMs() reads
        // the start of the job at the front.
        if (!gpu.queue.empty()) {
            start(g);
        }
        ++mCompleted;
        if (mCompleted == mOptions.warmupFrames) {
            openWindow();
        } else if (mCompleted > mOptions.warmupFrames) {
            mLatencies.push_back(mNow - job.arrivalMs);
            mQueueSumMs += job.startMs - job.arrivalMs;
            ++gpu.frames;
        }
        schedule(mClients[job.client].exponential(mThinkMs), Event::Kind::Arrival, job.client);
    }

    void openWindow() {
        mWindowStartMs = mNow;
        for (std::size_t g = 0; g < mGpus.size(); ++g) {
            mGpus[g].busyAtWindowMs = busyMs(g);
        }
        mOverloaded = 0;
    }

    const Options& mOptions;
    const Workload& mWorkload;
    const double mThinkMs;
    double mNow = 0.0;
    Dispatcher mDispatcher;
    std::vector<Gpu> mGpus;
    std::vector<Random> mClients;
    std::priority_queue<Event, std::vector<Event>, std::greater<>> mEvents;
    std::uint64_t mOrder = 0;
    std::size_t mCompleted = 0;
    std::size_t mOverloaded = 0;
    double mWindowStartMs = 0.0;
    std::vector<double> mLatencies;
    double mQueueSumMs = 0.0;
};

// --- output ---------------------------------------------------------------------------------

std::string fixed(double value, int digits) {
    if (!std::isfinite(value)) {
        return "—";
    }
    std::ostringstream out;
    out.setf(std::ios::fixed);
    out.precision(digits);
    out << value;
    return out.str();
}

std::string joinNumbers(const std::vector<double>& values, int digits) {
    std::string text;
    for (std::size_t i = 0; i < values.size(); ++i) {
        text += (i != 0 ? "," : "") + fixed(values[i], digits);
    }
    return text;
}

void writeCsv(const std::string& path, const std::vector<PointResult>& results,
              const std::vector<double>& speeds, double capacity) {
    const std::size_t gpus = speeds.size();
    std::ofstream out(path);
    if (!out) {
        throw UsageError("--out: cannot write " + path);
    }
    out << "policy,main,offered_load,think_s,capacity_fps,throughput_fps,frames,overloaded,"
           "simulated_s,p50_ms,p95_ms,p99_ms,mean_ms,mean_queue_ms";
    for (std::size_t g = 0; g < gpus; ++g) {
        out << ",util_" << g;
    }
    for (std::size_t g = 0; g < gpus; ++g) {
        out << ",share_" << g;
    }
    for (std::size_t g = 0; g < gpus; ++g) {
        out << ",speed_" << g;
    }
    out << "\n";
    out.precision(10);
    for (const PointResult& r : results) {
        out << marion::balancer::policyName(r.policy) << "," << (r.main ? 1 : 0) << ","
            << r.offeredLoad << "," << r.thinkSeconds << "," << capacity << "," << r.throughput
            << "," << r.frames << "," << r.overloaded << "," << r.seconds << "," << r.p50 << ","
            << r.p95 << "," << r.p99 << "," << r.meanMs << "," << r.meanQueueMs;
        for (const double u : r.utilisation) {
            out << "," << u;
        }
        for (const double s : r.share) {
            out << "," << s;
        }
        for (const double s : speeds) {
            out << "," << s;
        }
        out << "\n";
    }
}

const PointResult* find(const std::vector<PointResult>& results, Policy policy, double load,
                        bool main) {
    for (const PointResult& r : results) {
        if (r.policy == policy && r.main == main && r.offeredLoad == load) {
            return &r;
        }
    }
    return nullptr;
}

int run(const Options& options) {
    const Reference reference = loadReference(options.costs, options.referenceWorker);
    Workload workload{&reference, options.masks, options.sizes, options.minServiceMs,
                      options.trueExponent};
    const std::size_t gpus = options.speeds.size();
    double speedSum = 0.0;
    for (const double s : options.speeds) {
        speedSum += s;
    }
    const double slowest = *std::min_element(options.speeds.begin(), options.speeds.end());
    const double meanMs = workload.meanServiceMs(options.seed);
    // Perfect balance: every GPU busy all the time.
    const double capacity = 1000.0 * speedSum / meanMs;
    // Round-robin gives every GPU the same share, so the slowest one caps it.
    const double capacityRoundRobin = 1000.0 * static_cast<double>(gpus) * slowest / meanMs;
    bool zeroTable = true;
    for (std::uint64_t mask = 0; mask < reference.table.maskCount() && zeroTable; ++mask) {
        for (const FrameSize& size : options.sizes) {
            const RequestShape shape{mask, static_cast<double>(size.width) * size.height};
            zeroTable = zeroTable && !(workload.referenceMs(shape) > 0.0);
        }
        if (mask == 4095) {
            break; // large additive tables: a sample of masks tells
        }
    }

    const auto thinkMsFor = [&](double load) {
        // Offered load = N / (Z C): the arrival rate were every client thinking.
        return 1000.0 * static_cast<double>(options.clients) / (load * capacity);
    };
    std::vector<PointResult> results;
    const auto simulate = [&](double load, double thinkMs, bool main) {
        for (const Policy policy : options.policies) {
            Simulation simulation(
                options, workload, policy,
                deviceTable(reference, options.speeds, options.tableSigma, options.seed), thinkMs);
            PointResult result = simulation.run();
            result.offeredLoad = load;
            result.thinkSeconds = thinkMs / 1000.0;
            result.main = main;
            results.push_back(std::move(result));
        }
    };
    const double mainThinkMs =
        options.thinkSeconds ? *options.thinkSeconds * 1000.0 : thinkMsFor(options.load);
    const double mainLoad =
        mainThinkMs > 0.0 ? 1000.0 * static_cast<double>(options.clients) / (mainThinkMs * capacity)
                          : std::numeric_limits<double>::infinity();
    simulate(mainLoad, mainThinkMs, true);
    for (const double load : options.sweep) {
        simulate(load, thinkMsFor(load), false);
    }
    if (!options.out.empty()) {
        writeCsv(options.out, results, options.speeds, capacity);
    }

    // Markdown on stdout.
    const auto& layers = reference.table.layers();
    std::cout << "Reference device: worker " << options.referenceWorker << " of " << options.costs
              << " (" << reference.source << ", " << reference.device << "), " << layers.size()
              << " layer(s), " << (reference.table.model() == CostModel::Full ? "full" : "additive")
              << " model, reference " << fixed(reference.table.referencePixels(), 0)
              << " pixels, resolution exponent " << fixed(reference.table.resolutionExponent(0), 3)
              << (options.trueExponent
                      ? " (the frames follow " + fixed(*options.trueExponent, 3) + " instead)"
                      : std::string())
              << ".\n";
    std::cout << gpus << " GPU(s), relative speeds " << joinNumbers(options.speeds, 2) << "; "
              << options.clients << " closed-loop clients; masks " << options.masks.text
              << "; sizes ";
    for (std::size_t i = 0; i < options.sizes.size(); ++i) {
        std::cout << (i != 0 ? "," : "") << options.sizes[i].width << "x"
                  << options.sizes[i].height;
    }
    std::cout << "; frame noise sigma " << options.noiseSigma << ", table noise sigma "
              << options.tableSigma << "; seed " << options.seed << "; " << options.frames
              << " frames measured per point after " << options.warmupFrames << ".\n\n";
    if (zeroTable) {
        std::cout << "The table's costs are all zero: every frame takes the floor, "
                  << options.minServiceMs << " ms (--min-service-ms).\n\n";
    }
    std::cout << "Mean frame time at speed 1: " << fixed(meanMs, 2)
              << " ms. Capacity (every GPU busy): " << fixed(capacity, 2)
              << " frames/s; round-robin's (the slowest GPU's share caps it): "
              << fixed(capacityRoundRobin, 2)
              << " frames/s = " << fixed(100.0 * capacityRoundRobin / capacity, 0)
              << " % of capacity.\n\n";

    std::cout << "Offered load " << fixed(100.0 * mainLoad, 0) << " % of capacity: think time "
              << fixed(mainThinkMs / 1000.0, 3) << " s.\n\n";
    std::cout << "| policy | frames/s | p50 ms | p95 ms | p99 ms | mean queue ms | "
                 "utilisation per GPU | overloaded |\n|---|---:|---:|---:|---:|---:|---|---:|\n";
    for (const Policy policy : options.policies) {
        const PointResult* r = find(results, policy, mainLoad, true);
        std::cout << "| " << marion::balancer::policyName(policy) << " | "
                  << fixed(r->throughput, 1) << " | " << fixed(r->p50, 1) << " | "
                  << fixed(r->p95, 1) << " | " << fixed(r->p99, 1) << " | "
                  << fixed(r->meanQueueMs, 1) << " | " << joinNumbers(r->utilisation, 2) << " | "
                  << r->overloaded << " |\n";
    }
    const PointResult* cost = find(results, Policy::Cost, mainLoad, true);
    const PointResult* roundRobin = find(results, Policy::RoundRobin, mainLoad, true);
    const PointResult* leastQueue = find(results, Policy::LeastQueue, mainLoad, true);
    std::cout << "\n";
    if (cost != nullptr && roundRobin != nullptr) {
        std::cout << "cost / round-robin: p50 " << fixed(cost->p50 / roundRobin->p50, 3) << ", p95 "
                  << fixed(cost->p95 / roundRobin->p95, 3) << ", p99 "
                  << fixed(cost->p99 / roundRobin->p99, 3) << ", throughput "
                  << fixed(cost->throughput / roundRobin->throughput, 3) << ".\n";
    }
    if (cost != nullptr && leastQueue != nullptr) {
        std::cout << "cost / least-queue: p50 " << fixed(cost->p50 / leastQueue->p50, 3) << ", p95 "
                  << fixed(cost->p95 / leastQueue->p95, 3) << ", p99 "
                  << fixed(cost->p99 / leastQueue->p99, 3) << ", throughput "
                  << fixed(cost->throughput / leastQueue->throughput, 3) << ".\n";
    }
    if (options.sweep.empty()) {
        return 0;
    }
    std::cout << "\nSweep (p95 ms at frames/s; 'equal' when the policies' throughputs are "
                 "within 2 % of each other):\n\n| offered load | think s |";
    for (const Policy policy : options.policies) {
        std::cout << " " << marion::balancer::policyName(policy) << " frames/s | "
                  << marion::balancer::policyName(policy) << " p95 |";
    }
    std::cout << " cost p95 / round-robin p95 | equal throughput |\n|---:|---:|";
    for (std::size_t i = 0; i < options.policies.size(); ++i) {
        std::cout << "---:|---:|";
    }
    std::cout << "---:|---|\n";
    for (const double load : options.sweep) {
        std::cout << "| " << fixed(100.0 * load, 0) << " % | "
                  << fixed(thinkMsFor(load) / 1000.0, 2) << " |";
        double lowest = std::numeric_limits<double>::infinity();
        double highest = 0.0;
        for (const Policy policy : options.policies) {
            const PointResult* r = find(results, policy, load, false);
            std::cout << " " << fixed(r->throughput, 1) << " | " << fixed(r->p95, 1) << " |";
            lowest = std::min(lowest, r->throughput);
            highest = std::max(highest, r->throughput);
        }
        const PointResult* c = find(results, Policy::Cost, load, false);
        const PointResult* rr = find(results, Policy::RoundRobin, load, false);
        std::cout << " " << (c != nullptr && rr != nullptr ? fixed(c->p95 / rr->p95, 3) : "—")
                  << " | " << (highest <= 1.02 * lowest ? "equal" : "no") << " |\n";
    }
    return 0;
}

} // namespace

int main(int argc, char** argv) {
    try {
        return run(parseOptions(argc, argv));
    } catch (const UsageError& error) {
        std::cerr << "marion-balancer-sim: " << error.what() << "\n";
        return 2;
    } catch (const std::exception& error) {
        std::cerr << "marion-balancer-sim: " << error.what() << "\n";
        return 1;
    }
}
