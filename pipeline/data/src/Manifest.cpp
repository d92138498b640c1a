#include <marion/core/Error.h>
#include <marion/core/FileIo.h>
#include <marion/data/Manifest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <initializer_list>
#include <optional>
#include <set>
#include <tuple>

namespace marion {
namespace {

using nlohmann::json;

// Walks the JSON with the path of every value at hand, so each error says
// exactly which entry is wrong.
class Reader {
public:
    explicit Reader(const std::string& file)
        : mFile(file) {}

    [[noreturn]] void fail(const std::string& where, const std::string& why) const {
        throw DataFileError(mFile, where.empty() ? "top level" : where, why);
    }

    void requireObject(const json& value, const std::string& where) const {
        if (!value.is_object()) {
            fail(where, std::string("must be a JSON object, not ") + value.type_name());
        }
    }

    void allowOnly(const json& object, const std::string& where,
                   std::initializer_list<const char*> keys) const {
        for (const auto& item : object.items()) {
            const std::string& key = item.key();
            if (std::none_of(keys.begin(), keys.end(), [&](const char* k) { return key == k; })) {
                std::string allowed;
                for (const char* k : keys) {
                    allowed += std::string(allowed.empty() ? "" : ", ") + k;
                }
                fail(join(where, key), "unknown key; allowed here: " + allowed);
            }
        }
    }

    [[nodiscard]] const json& require(const json& object, const std::string& where,
                                      const char* key) const {
        const auto it = object.find(key);
        if (it == object.end()) {
            fail(where, std::string("missing required key \"") + key + "\"");
        }
        return *it;
    }

    [[nodiscard]] std::string string(const json& value, const std::string& where) const {
        if (!value.is_string() || value.get_ref<const std::string&>().empty()) {
            fail(where, "must be a non-empty string");
        }
        return value.get<std::string>();
    }

    [[nodiscard]] double number(const json& value, const std::string& where, double low,
                                double high) const {
        if (!value.is_number()) {
            fail(where, std::string("must be a number, not ") + value.type_name());
        }
        const double v = value.get<double>();
        if (!std::isfinite(v) || v < low || v > high) {
            fail(where,
                 "must be between " + format(low) + " and " + format(high) + ", not " + format(v));
        }
        return v;
    }

    [[nodiscard]] int integer(const json& value, const std::string& where, int low,
                              int high) const {
        if (!value.is_number_integer() && !value.is_number_unsigned()) {
            fail(where, "must be a whole number");
        }
        const auto v = value.get<std::int64_t>();
        if (v < low || v > high) {
            fail(where, "must be between " + std::to_string(low) + " and " + std::to_string(high) +
                            ", not " + std::to_string(v));
        }
        return static_cast<int>(v);
    }

    // [x, y, z] of positive numbers, or (when `scalarAllowed`) one number for all three.
    [[nodiscard]] glm::vec3 vec3(const json& value, const std::string& where, double low,
                                 bool scalarAllowed) const {
        if (scalarAllowed && value.is_number()) {
            return glm::vec3(static_cast<float>(number(value, where, low, 1.0e4)));
        }
        if (!value.is_array() || value.size() != 3) {
            fail(where, scalarAllowed ? "must be a number or an array of 3 numbers"
                                      : "must be an array of 3 numbers [x, y, z]");
        }
        glm::vec3 v;
        for (int i = 0; i < 3; ++i) {
            v[i] = static_cast<float>(number(value[static_cast<std::size_t>(i)],
                                             where + "[" + std::to_string(i) + "]", low, 1.0e4));
        }
        return v;
    }

    [[nodiscard]] static std::string join(const std::string& where, const std::string& key) {
        return where.empty() ? key : where + "." + key;
    }

private:
    static std::string format(double v) {
        std::string text = json(v).dump();
        return text;
    }

    const std::string& mFile;
};

bool validLayerName(const std::string& name) {
    if (name.empty() || name.size() > 64 ||
        std::isalpha(static_cast<unsigned char>(name[0])) == 0) {
        return false;
    }
    return std::all_of(name.begin(), name.end(), [](char c) {
        return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_' || c == '-';
    });
}

LayerKind parseKind(const Reader& reader, const json& value, const std::string& where) {
    const std::string kind = reader.string(value, where);
    if (kind == "surface") {
        return LayerKind::Surface;
    }
    if (kind == "fibres") {
        return LayerKind::Fibres;
    }
    if (kind == "volume") {
        return LayerKind::Volume;
    }
    reader.fail(where, "\"" + kind + "\" is not a layer kind; use surface, fibres or volume");
}

LayerSource parseSource(const Reader& reader, const json& value, const std::string& where,
                        LayerKind kind, const std::filesystem::path& base) {
    reader.requireObject(value, where);
    reader.allowOnly(value, where,
                     {"volume", "slices", "mesh", "fibres", "channel", "units", "level"});
    LayerSource source;
    int found = 0;
    for (const auto& [key, sourceKind] :
         {std::pair{"volume", SourceKind::Volume}, std::pair{"slices", SourceKind::Slices},
          std::pair{"mesh", SourceKind::Mesh}, std::pair{"fibres", SourceKind::Fibres}}) {
        if (const auto it = value.find(key); it != value.end()) {
            ++found;
            source.kind = sourceKind;
            const std::filesystem::path path(reader.string(*it, Reader::join(where, key)));
            source.path = (path.is_absolute() ? path : base / path).lexically_normal();
        }
    }
    if (found != 1) {
        reader.fail(where, "needs exactly one of \"volume\", \"slices\", \"mesh\", \"fibres\"");
    }
    const bool fromVolume = source.kind == SourceKind::Volume || source.kind == SourceKind::Slices;
    if (const auto it = value.find("channel"); it != value.end()) {
        if (!fromVolume) {
            reader.fail(Reader::join(where, "channel"),
                        "only volume and slices sources have channels");
        }
        source.channel = reader.integer(*it, Reader::join(where, "channel"), 0, 1023);
    }
    if (const auto it = value.find("level"); it != value.end()) {
        if (source.kind != SourceKind::Volume) {
            reader.fail(Reader::join(where, "level"),
                        "only volume sources have pyramid levels (OME-Zarr)");
        }
        source.level = reader.integer(*it, Reader::join(where, "level"), 0, 63);
    }
    if (const auto it = value.find("units"); it != value.end()) {
        if (fromVolume) {
            reader.fail(Reader::join(where, "units"),
                        "volume sources are placed by their voxel size; units apply to mesh and "
                        "fibres sources");
        }
        const std::string units = reader.string(*it, Reader::join(where, "units"));
        if (units == "um") {
            source.units = SourceUnits::Micrometre;
        } else if (units == "voxel") {
            source.units = SourceUnits::Voxel;
        } else {
            reader.fail(Reader::join(where, "units"), "\"" + units + "\" is not um or voxel");
        }
    }
    const bool fits = (kind == LayerKind::Surface && source.kind != SourceKind::Fibres) ||
                      (kind == LayerKind::Fibres && source.kind != SourceKind::Mesh) ||
                      (kind == LayerKind::Volume && fromVolume);
    if (!fits) {
        reader.fail(where, std::string("a ") + layerKindName(kind) +
                               " layer cannot be made from a " +
                               (source.kind == SourceKind::Mesh     ? "mesh"
                                : source.kind == SourceKind::Fibres ? "fibres file"
                                                                    : "volume") +
                               " source");
    }
    return source;
}

void parseRecipe(const Reader& reader, const json& value, const std::string& where,
                 const LayerSpec& layer, Recipe& recipe) {
    reader.requireObject(value, where);
    const bool fromVolume =
        layer.source.kind == SourceKind::Volume || layer.source.kind == SourceKind::Slices;
    switch (layer.kind) {
    case LayerKind::Surface:
        if (fromVolume) {
            reader.allowOnly(value, where,
                             {"threshold", "smoothing_um", "iso_value", "resample_um",
                              "min_component_um3", "keep_largest", "surface_smoothing_iterations",
                              "target_triangles", "watershed"});
        } else {
            reader.allowOnly(value, where, {"surface_smoothing_iterations", "target_triangles"});
        }
        break;
    case LayerKind::Fibres:
        if (fromVolume) {
            reader.allowOnly(value, where,
                             {"threshold", "smoothing_um", "min_component_um3", "min_spur_um",
                              "upsample_um", "fibre_smoothing_um", "min_length_um", "tubeness_um",
                              "tubeness_min"});
        } else {
            reader.allowOnly(value, where, {"upsample_um", "fibre_smoothing_um", "min_length_um"});
        }
        break;
    case LayerKind::Volume:
        reader.allowOnly(value, where, {"smoothing_um"});
        break;
    }
    const auto key = [&](const char* name) {
        return Reader::join(where, name);
    };
    if (const auto it = value.find("threshold"); it != value.end()) {
        if (it->is_string()) {
            if (it->get<std::string>() != "otsu") {
                reader.fail(key("threshold"), "must be \"otsu\" or a number");
            }
            recipe.threshold.reset();
        } else {
            recipe.threshold = reader.number(*it, key("threshold"), -1.0e30, 1.0e30);
        }
    }
    if (const auto it = value.find("smoothing_um"); it != value.end()) {
        recipe.smoothingUm = reader.vec3(*it, key("smoothing_um"), 0.0, true);
    }
    if (const auto it = value.find("iso_value"); it != value.end()) {
        recipe.isoValue = static_cast<float>(reader.number(*it, key("iso_value"), 0.0, 1.0));
    }
    if (const auto it = value.find("resample_um"); it != value.end()) {
        recipe.resampleUm = static_cast<float>(reader.number(*it, key("resample_um"), 0.0, 100.0));
        if (recipe.resampleUm > 0.0f && recipe.resampleUm < 0.005f) {
            reader.fail(key("resample_um"), "must be 0 (keep the voxels) or at least 0.005 µm");
        }
    }
    if (const auto it = value.find("min_component_um3"); it != value.end()) {
        recipe.minComponentUm3 =
            static_cast<float>(reader.number(*it, key("min_component_um3"), 0.0, 1.0e9));
    }
    if (const auto it = value.find("keep_largest"); it != value.end()) {
        if (!it->is_boolean()) {
            reader.fail(key("keep_largest"), "must be true or false");
        }
        recipe.keepLargest = it->get<bool>();
    }
    if (const auto it = value.find("surface_smoothing_iterations"); it != value.end()) {
        recipe.surfaceSmoothingIterations =
            reader.integer(*it, key("surface_smoothing_iterations"), 0, 1000);
    }
    if (const auto it = value.find("target_triangles"); it != value.end()) {
        recipe.targetTriangles =
            static_cast<std::size_t>(reader.integer(*it, key("target_triangles"), 0, 100'000'000));
        if (recipe.targetTriangles > 0 && recipe.targetTriangles < 4) {
            reader.fail(key("target_triangles"), "must be 0 (keep all) or at least 4");
        }
    }
    if (const auto it = value.find("min_spur_um"); it != value.end()) {
        recipe.minSpurUm = static_cast<float>(reader.number(*it, key("min_spur_um"), 0.0, 1.0e4));
    }
    if (const auto it = value.find("upsample_um"); it != value.end()) {
        recipe.upsampleUm = static_cast<float>(reader.number(*it, key("upsample_um"), 0.0, 1.0e4));
        if (recipe.upsampleUm > 0.0f && recipe.upsampleUm < 1.0e-3f) {
            reader.fail(key("upsample_um"), "must be 0 (keep the points) or at least 0.001 µm");
        }
    }
    if (const auto it = value.find("fibre_smoothing_um"); it != value.end()) {
        recipe.fibreSmoothingUm =
            static_cast<float>(reader.number(*it, key("fibre_smoothing_um"), 0.0, 1.0e4));
    }
    if (const auto it = value.find("min_length_um"); it != value.end()) {
        recipe.minLengthUm =
            static_cast<float>(reader.number(*it, key("min_length_um"), 0.0, 1.0e6));
    }
    if (const auto it = value.find("tubeness_um"); it != value.end()) {
        recipe.tubenessUm = static_cast<float>(reader.number(*it, key("tubeness_um"), 0.0, 100.0));
        if (recipe.tubenessUm > 0.0f && recipe.tubenessUm < 0.005f) {
            reader.fail(key("tubeness_um"), "must be 0 (no tubeness filter) or at least 0.005 µm");
        }
    }
    if (const auto it = value.find("tubeness_min"); it != value.end()) {
        recipe.tubenessMin = static_cast<float>(reader.number(*it, key("tubeness_min"), 0.0, 1.0));
    }
    if (const auto it = value.find("watershed"); it != value.end()) {
        const std::string field = it->is_string() ? it->get<std::string>() : std::string();
        if (field == "distance") {
            recipe.watershed = WatershedField::Distance;
        } else if (field == "intensity") {
            recipe.watershed = WatershedField::Intensity;
        } else {
            reader.fail(key("watershed"), "must be \"distance\" or \"intensity\"");
        }
    }
}

bool fromVolumeSource(const LayerSource& source) {
    return source.kind == SourceKind::Volume || source.kind == SourceKind::Slices ||
           source.kind == SourceKind::Memory;
}

// "select": "largest" | "centre" | {"label": N} | {"containing": LAYER}.
Selection parseSelect(const Reader& reader, const json& value, const std::string& where) {
    Selection select;
    if (value.is_string()) {
        const std::string mode = value.get<std::string>();
        if (mode == "largest") {
            select.mode = SelectMode::Largest;
        } else if (mode == "centre") {
            select.mode = SelectMode::Centre;
        } else {
            reader.fail(where, "\"" + mode +
                                   "\" is not a selection; use \"largest\", \"centre\", "
                                   "{\"label\": N} or {\"containing\": LAYER}");
        }
        return select;
    }
    if (!value.is_object() || value.size() != 1) {
        reader.fail(where, "must be \"largest\", \"centre\", {\"label\": N} or "
                           "{\"containing\": LAYER}");
    }
    if (const auto it = value.find("label"); it != value.end()) {
        select.mode = SelectMode::Label;
        select.label =
            static_cast<std::uint32_t>(reader.integer(*it, where + ".label", 1, 2'000'000'000));
    } else if (const auto it2 = value.find("containing"); it2 != value.end()) {
        select.mode = SelectMode::Containing;
        select.layer = reader.string(*it2, where + ".containing");
    } else {
        reader.fail(where + "." + value.begin().key(),
                    "unknown key; allowed here: label, containing");
    }
    return select;
}

// The layer `name` refers to, or a DataFileError at `where`.
std::size_t referencedLayer(const Reader& reader, const Manifest& manifest, const std::string& name,
                            const std::string& where) {
    for (std::size_t i = 0; i < manifest.layers.size(); ++i) {
        if (manifest.layers[i].name == name) {
            return i;
        }
    }
    reader.fail(where, "\"" + name + "\" names no layer of this manifest");
}

// Kahn's order of the edges (a layer after the layers it depends on); when
// they hold a cycle, the names along one cycle ("a -> b -> a").
struct LayerOrder {
    std::vector<std::size_t> order;
    std::string cycle;
};

LayerOrder orderLayers(const Manifest& manifest,
                       const std::function<std::string(const LayerSpec&)>& dependency) {
    const std::size_t n = manifest.layers.size();
    std::vector<std::optional<std::size_t>> depends(n);
    for (std::size_t i = 0; i < n; ++i) {
        const std::string name = dependency(manifest.layers[i]);
        if (!name.empty()) {
            for (std::size_t j = 0; j < n; ++j) {
                if (manifest.layers[j].name == name) {
                    depends[i] = j;
                }
            }
        }
    }
    // Every layer depends on at most one other: the graph is a functional
    // graph, so following the dependencies from a layer either ends or loops.
    LayerOrder result;
    std::vector<int> state(n, 0); // 0 new, 1 on the path, 2 placed
    for (std::size_t start = 0; start < n; ++start) {
        std::vector<std::size_t> path;
        std::size_t at = start;
        while (state[at] == 0) {
            state[at] = 1;
            path.push_back(at);
            if (!depends[at]) {
                break;
            }
            at = *depends[at];
        }
        // Stopped on a layer of this very path that depends on another: a loop.
        if (state[at] == 1 && depends[at] && result.cycle.empty()) {
            const auto first = std::find(path.begin(), path.end(), at);
            for (auto it = first; it != path.end(); ++it) {
                result.cycle += manifest.layers[*it].name + " -> ";
            }
            result.cycle += manifest.layers[*first].name;
        }
        for (auto it = path.rbegin(); it != path.rend(); ++it) {
            state[*it] = 2;
            result.order.push_back(*it);
        }
    }
    return result;
}

std::string selectionDependency(const LayerSpec& layer) {
    return layer.select.mode == SelectMode::Containing ? layer.select.layer : std::string();
}

std::string boundDependency(const LayerSpec& layer) {
    return layer.within;
}

} // namespace

const char* layerKindName(LayerKind kind) noexcept {
    switch (kind) {
    case LayerKind::Surface:
        return "surface";
    case LayerKind::Fibres:
        return "fibres";
    case LayerKind::Volume:
        return "volume";
    }
    return "?";
}

const LayerSpec* Manifest::find(std::string_view layerName) const noexcept {
    const auto it = std::find_if(layers.begin(), layers.end(), [layerName](const LayerSpec& layer) {
        return layer.name == layerName;
    });
    return it == layers.end() ? nullptr : &*it;
}

std::vector<std::size_t> Manifest::selectionOrder() const {
    LayerOrder order = orderLayers(*this, &selectionDependency);
    if (!order.cycle.empty()) {
        throw DataError("the layers' selections form a cycle: " + order.cycle);
    }
    return std::move(order.order);
}

std::vector<std::size_t> Manifest::boundOrder() const {
    LayerOrder order = orderLayers(*this, &boundDependency);
    if (!order.cycle.empty()) {
        throw DataError("the layers' bounds form a cycle: " + order.cycle);
    }
    return std::move(order.order);
}

const char* selectModeName(SelectMode mode) noexcept {
    switch (mode) {
    case SelectMode::All:
        return "all";
    case SelectMode::Largest:
        return "largest";
    case SelectMode::Centre:
        return "centre";
    case SelectMode::Label:
        return "label";
    case SelectMode::Containing:
        return "containing";
    }
    return "?";
}

Recipe defaultRecipe(LayerKind kind, SourceKind source) noexcept {
    const bool fromVolume = source == SourceKind::Volume || source == SourceKind::Slices ||
                            source == SourceKind::Memory;
    Recipe recipe;
    switch (kind) {
    case LayerKind::Surface:
        if (fromVolume) {
            // 0.3 µm rounds voxel steps off a mask without losing the shape
            // of a 10-20 µm cell or nucleus, and is above half the 0.29 µm
            // z step of confocal stacks, below which terraces survive.
            // The iso-surface runs on 0.15 µm voxels: about 1.7 per sigma.
            recipe.smoothingUm = glm::vec3(0.3f);
            recipe.resampleUm = 0.15f;
            recipe.minComponentUm3 = 1.0f;
            recipe.keepLargest = true;
            recipe.surfaceSmoothingIterations = 10;
            recipe.targetTriangles = 120'000;
        }
        break;
    case LayerKind::Fibres:
        if (fromVolume) {
            recipe.smoothingUm = glm::vec3(0.06f);
            recipe.minComponentUm3 = 0.01f;
            recipe.minSpurUm = 0.3f;
            recipe.minLengthUm = 0.3f;
            // Tubeness at 0.1 µm, kept from 0.1 up: on cell06 it removes the
            // bright plate of slices 35-37 (3.1 M mask voxels) and keeps the
            // mitochondria (bench/README.md, "Tubeness").
            recipe.tubenessUm = 0.1f;
            recipe.tubenessMin = 0.1f;
        }
        // Dense enough for overlapping metaball spheres of ~0.15 µm radius.
        recipe.upsampleUm = 0.03f;
        recipe.fibreSmoothingUm = 0.1f;
        break;
    case LayerKind::Volume:
        break;
    }
    return recipe;
}

Manifest parseManifest(std::string_view text, const std::filesystem::path& baseDirectory,
                       const std::string& fileName) {
    const Reader reader(fileName);
    json root;
    try {
        root = json::parse(text);
    } catch (const json::parse_error& error) {
        reader.fail("byte " + std::to_string(error.byte),
                    std::string("not valid JSON: ") + error.what());
    } catch (const json::exception& error) {
        // A number too large for a double (out_of_range.406), found by
        // tests/fuzz: nlohmann says so with another exception type.
        reader.fail("", std::string("not valid JSON: ") + error.what());
    }
    reader.requireObject(root, "");
    reader.allowOnly(root, "",
                     {"name", "voxel_size_um", "layers", "cell", "$schema", "description"});
    Manifest manifest;
    manifest.name = reader.string(reader.require(root, "", "name"), "name");
    if (const auto it = root.find("voxel_size_um"); it != root.end()) {
        manifest.voxelSizeUm = reader.vec3(*it, "voxel_size_um", 1.0e-6, false);
        if (manifest.voxelSizeUm->x <= 0.0f || manifest.voxelSizeUm->y <= 0.0f ||
            manifest.voxelSizeUm->z <= 0.0f) {
            reader.fail("voxel_size_um", "every component must be positive");
        }
    }
    const json& layers = reader.require(root, "", "layers");
    if (!layers.is_array() || layers.empty()) {
        reader.fail("layers", "must be a non-empty array of layers");
    }
    std::set<std::string> names;
    for (std::size_t i = 0; i < layers.size(); ++i) {
        const std::string where = "layers[" + std::to_string(i) + "]";
        const json& entry = layers[i];
        reader.requireObject(entry, where);
        reader.allowOnly(
            entry, where,
            {"name", "kind", "source", "process", "select", "seeds", "within", "within_margin_um"});
        LayerSpec layer;
        layer.name = reader.string(reader.require(entry, where, "name"), where + ".name");
        if (!validLayerName(layer.name)) {
            reader.fail(where + ".name", "\"" + layer.name +
                                             "\" must start with a letter and hold only letters, "
                                             "digits, _ and - (at most 64)");
        }
        if (!names.insert(layer.name).second) {
            reader.fail(where + ".name", "\"" + layer.name + "\" names two layers");
        }
        layer.kind = parseKind(reader, reader.require(entry, where, "kind"), where + ".kind");
        layer.source = parseSource(reader, reader.require(entry, where, "source"),
                                   where + ".source", layer.kind, baseDirectory);
        if (layer.source.units == SourceUnits::Voxel && !manifest.voxelSizeUm) {
            reader.fail(where + ".source.units",
                        "\"voxel\" units need voxel_size_um at the top of the manifest");
        }
        layer.recipe = defaultRecipe(layer.kind, layer.source.kind);
        if (const auto it = entry.find("process"); it != entry.end()) {
            parseRecipe(reader, *it, where + ".process", layer, layer.recipe);
        }
        const bool surfaceFromVolume =
            layer.kind == LayerKind::Surface && fromVolumeSource(layer.source);
        layer.select.mode = layer.recipe.keepLargest ? SelectMode::Largest : SelectMode::All;
        if (const auto it = entry.find("select"); it != entry.end()) {
            if (!surfaceFromVolume) {
                reader.fail(where + ".select", "only surface layers made from a volume select "
                                               "an object of their mask");
            }
            if (const auto p = entry.find("process");
                p != entry.end() && p->is_object() && p->contains("keep_largest")) {
                reader.fail(where + ".select", "says the same as process.keep_largest; use one");
            }
            layer.select = parseSelect(reader, *it, where + ".select");
        }
        if (const auto it = entry.find("seeds"); it != entry.end()) {
            if (!surfaceFromVolume) {
                reader.fail(where + ".seeds",
                            "only surface layers made from a volume are split by seeds");
            }
            layer.seeds = reader.string(*it, where + ".seeds");
            if (layer.select.mode == SelectMode::Label) {
                reader.fail(where + ".seeds", "a label selection takes its voxels exactly; "
                                              "seeds would split nothing");
            }
        } else if (const auto p = entry.find("process");
                   p != entry.end() && p->is_object() && p->contains("watershed")) {
            reader.fail(where + ".process.watershed", "applies only with \"seeds\"");
        }
        manifest.layers.push_back(std::move(layer));
    }

    // References between layers, once every name is known.
    if (const auto it = root.find("cell"); it != root.end()) {
        manifest.cell = reader.string(*it, "cell");
        const std::size_t cell = referencedLayer(reader, manifest, manifest.cell, "cell");
        if (manifest.layers[cell].kind != LayerKind::Surface) {
            reader.fail("cell", "\"" + manifest.cell + "\" is a " +
                                    layerKindName(manifest.layers[cell].kind) +
                                    " layer; the cell is bounded by a surface layer");
        }
    }
    for (std::size_t i = 0; i < manifest.layers.size(); ++i) {
        const std::string where = "layers[" + std::to_string(i) + "]";
        const json& entry = layers[i];
        LayerSpec& layer = manifest.layers[i];
        if (layer.name != manifest.cell) {
            layer.within = manifest.cell;
        }
        if (const auto it = entry.find("within"); it != entry.end()) {
            if (it->is_null()) {
                layer.within.clear();
            } else {
                layer.within = reader.string(*it, where + ".within");
                const std::size_t bound =
                    referencedLayer(reader, manifest, layer.within, where + ".within");
                if (bound == i) {
                    reader.fail(where + ".within", "a layer cannot be bounded by itself");
                }
                if (manifest.layers[bound].kind != LayerKind::Surface) {
                    reader.fail(where + ".within", "\"" + layer.within + "\" is a " +
                                                       layerKindName(manifest.layers[bound].kind) +
                                                       " layer; a bound is a surface layer");
                }
            }
        }
        if (const auto it = entry.find("within_margin_um"); it != entry.end()) {
            if (layer.within.empty()) {
                reader.fail(where + ".within_margin_um",
                            "the layer has no bound (no \"cell\" or \"within\")");
            }
            layer.withinMarginUm =
                static_cast<float>(reader.number(*it, where + ".within_margin_um", 0.0, 100.0));
        }
        if (layer.select.mode == SelectMode::Containing) {
            const std::size_t other =
                referencedLayer(reader, manifest, layer.select.layer, where + ".select.containing");
            if (other == i) {
                reader.fail(where + ".select.containing", "a layer cannot contain itself");
            }
        }
        if (!layer.seeds.empty()) {
            const std::size_t seeds =
                referencedLayer(reader, manifest, layer.seeds, where + ".seeds");
            if (seeds == i) {
                reader.fail(where + ".seeds", "a layer cannot seed itself");
            }
            if (!fromVolumeSource(manifest.layers[seeds].source)) {
                reader.fail(where + ".seeds", "\"" + layer.seeds +
                                                  "\" is not made from a volume, so it has no "
                                                  "mask to seed with");
            }
        }
    }
    for (const auto& [what, key, dependency] :
         {std::tuple{"selections", "select.containing", &selectionDependency},
          std::tuple{"bounds", "within", &boundDependency}}) {
        const LayerOrder order = orderLayers(manifest, dependency);
        if (!order.cycle.empty()) {
            reader.fail("layers", std::string("the layers' ") + what + " (" + key +
                                      ") form a cycle: " + order.cycle);
        }
    }
    return manifest;
}

Manifest readManifest(const std::filesystem::path& file) {
    const std::string text = readFileText(file);
    Manifest manifest = parseManifest(text, file.parent_path(), file.string());
    manifest.file = file;
    return manifest;
}

std::string canonicalRecipe(const LayerSpec& layer) {
    const Recipe& r = layer.recipe;
    json recipe = {
        {"kind", layerKindName(layer.kind)},
        {"source", static_cast<int>(layer.source.kind)},
        {"channel", layer.source.channel},
        {"units", layer.source.units == SourceUnits::Voxel ? "voxel" : "um"},
        {"threshold", r.threshold ? json(*r.threshold) : json("otsu")},
        {"smoothing_um", {r.smoothingUm.x, r.smoothingUm.y, r.smoothingUm.z}},
        {"iso_value", r.isoValue},
        {"resample_um", r.resampleUm},
        {"min_component_um3", r.minComponentUm3},
        {"keep_largest", r.keepLargest},
        {"surface_smoothing_iterations", r.surfaceSmoothingIterations},
        {"target_triangles", r.targetTriangles},
        {"min_spur_um", r.minSpurUm},
        {"upsample_um", r.upsampleUm},
        {"fibre_smoothing_um", r.fibreSmoothingUm},
        {"min_length_um", r.minLengthUm},
        {"tubeness_um", r.tubenessUm},
        {"tubeness_min", r.tubenessMin},
        {"watershed", r.watershed == WatershedField::Intensity ? "intensity" : "distance"},
        {"level", layer.source.level ? json(*layer.source.level) : json(nullptr)},
        {"select", {selectModeName(layer.select.mode), layer.select.label, layer.select.layer}},
        {"seeds", layer.seeds},
        {"within", layer.within},
        {"within_margin_um", layer.within.empty() ? 0.0f : layer.withinMarginUm},
    };
    return recipe.dump();
}

} // namespace marion
