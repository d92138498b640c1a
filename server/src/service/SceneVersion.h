#pragma once
// What the cost table depends on besides the data: the scene's frame-cost
// hints as the balancer's settings, and the scene version.

#include <marion/balancer/CostTable.h>
#include <marion/scene/Parameters.h>

#include <filesystem>
#include <string>
#include <vector>

namespace marion::server {

// The schema's frame-cost hints as the balancer's settings: a setting of a
// layer's group matters only while that layer is visible.
[[nodiscard]] std::vector<balancer::CostSetting>
costSettingsOf(const ParameterSchema& schema, const std::vector<std::string>& layers);

// The parameter schema (defaults and hints) and every GLSL source under the
// shader root, by relative path: what renders the frames besides the data.
// Other files there (an editor's temporary, swap and backup files) are not
// hashed: one written beside a shader changes no version and reloads nothing.
[[nodiscard]] std::string hashScene(const ParameterSchema& schema, const std::string& build,
                                    const std::filesystem::path& shaders);

} // namespace marion::server
