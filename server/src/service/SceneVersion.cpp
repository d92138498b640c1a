#include "SceneVersion.h"

#include <marion/core/ContentHash.h>
#include <marion/core/FileIo.h>
#include <marion/gl/ShaderSource.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <variant>

namespace marion::server {

using nlohmann::json;

std::vector<balancer::CostSetting> costSettingsOf(const ParameterSchema& schema,
                                                  const std::vector<std::string>& layers) {
    std::vector<balancer::CostSetting> settings;
    std::vector<std::string> gates;
    for (const ParameterSpec& spec : schema.specs()) {
        if (spec.cost.samples.empty()) {
            continue;
        }
        balancer::CostSetting setting;
        setting.name = spec.name;
        setting.baseline = std::get<double>(spec.defaultValue);
        setting.samples = spec.cost.samples;
        setting.off = spec.cost.off;
        const auto layer = std::find(layers.begin(), layers.end(), spec.group);
        setting.layer = layer == layers.end() ? -1 : static_cast<int>(layer - layers.begin());
        settings.push_back(std::move(setting));
        gates.push_back(spec.cost.gate);
    }
    for (std::size_t i = 0; i < settings.size(); ++i) {
        for (std::size_t j = 0; j < settings.size() && !gates[i].empty(); ++j) {
            if (settings[j].name == gates[i]) {
                settings[i].gate = static_cast<int>(j);
            }
        }
    }
    return settings;
}

std::string hashScene(const ParameterSchema& schema, const std::string& build,
                      const std::filesystem::path& shaders) {
    std::string text = "build:" + build + "|" + schema.toJson();
    for (const ParameterSpec& spec : schema.specs()) {
        if (!spec.cost.samples.empty()) {
            text += "|" + spec.name + ":" + json(spec.cost.samples).dump() + ":" +
                    (spec.cost.off ? std::to_string(*spec.cost.off) : "-") + ":" + spec.cost.gate;
        }
    }
    std::vector<std::filesystem::path> files;
    std::error_code error;
    for (auto it = std::filesystem::recursive_directory_iterator(shaders, error);
         !error && it != std::filesystem::recursive_directory_iterator(); it.increment(error)) {
        if (it->is_regular_file(error) && ShaderLibrary::isSource(it->path())) {
            files.push_back(it->path());
        }
    }
    std::sort(files.begin(), files.end());
    for (const std::filesystem::path& file : files) {
        text += "|" + file.lexically_relative(shaders).generic_string() + "\n";
        try {
            text += readFileText(file);
        } catch (const std::exception& unreadable) {
            text += unreadable.what();
        }
    }
    char hex[17];
    std::snprintf(hex, sizeof hex, "%016llx",
                  static_cast<unsigned long long>(checksum64(
                      {reinterpret_cast<const std::uint8_t*>(text.data()), text.size()})));
    return hex;
}

} // namespace marion::server
