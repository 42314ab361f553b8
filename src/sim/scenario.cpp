#include "snomote/sim/scenario.h"

#include <string_view>

#include "snomote/core/config.h"

namespace snomote::sim {

std::string scenarioPath(const std::string& name_or_file) {
    const bool is_path = name_or_file.find('/') != std::string::npos ||
                         std::string_view(name_or_file).ends_with(".toml");
    return is_path ? name_or_file : "config/scenarios/" + name_or_file + ".toml";
}

void adoptScenarioWorld(const core::Config& scenario, core::Config& cfg) {
    for (const core::KeySpec& k : core::configSchema())
        if (std::string_view(k.section) == "sim" && !std::string_view(k.key).starts_with("camera_"))
            core::copyConfigKey(k, scenario, cfg);
}

bool loadScenario(const std::string& path, core::Config& cfg, core::ConfigError& error) {
    core::Config scenario;
    if (!core::loadConfig(path, scenario, error)) return false;
    adoptScenarioWorld(scenario, cfg);
    return true;
}

}  // namespace snomote::sim
