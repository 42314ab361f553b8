// --set section.key=value: one config key over a loaded config, for every bench that takes it.
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "bench.h"
#include "snomote/core/config.h"

namespace snomote::bench {

bool applySetOptions(const Args& args, const char* bench, core::Config& cfg) {
    std::string overrides;
    std::vector<std::string> keys;  // section.key of every --set
    for (size_t i = 0; i + 1 < args.size(); ++i) {
        if (args[i] != "--set") continue;
        const std::string& kv = args[++i];
        const size_t dot = kv.find('.'), eq = kv.find('=');
        if (dot == std::string::npos || eq == std::string::npos || dot > eq) {
            std::fprintf(stderr, "%s: --set wants section.key=value, got '%s'\n", bench, kv.c_str());
            return false;
        }
        // One table per section (TOML forbids a second [slam] header).
        const std::string section = kv.substr(0, dot);
        const std::string header = "[" + section + "]\n";
        const size_t at = overrides.find(header);
        if (at == std::string::npos) overrides += header + kv.substr(dot + 1) + "\n";
        else overrides.insert(at + header.size(), kv.substr(dot + 1) + "\n");
        keys.push_back(section + "." + kv.substr(dot + 1, eq - dot - 1));
    }
    if (overrides.empty()) return true;
    // parseConfig starts from the defaults: check the overrides in a fresh Config, then copy
    // only the named keys over `cfg`.
    core::Config over;
    core::ConfigError err;
    if (!core::parseConfig(overrides, "--set", over, err)) {
        std::fprintf(stderr, "%s: %s\n", bench, err.message.c_str());
        return false;
    }
    for (const core::KeySpec& k : core::configSchema()) {
        const std::string name = std::string(k.section) + "." + k.key;
        if (std::find(keys.begin(), keys.end(), name) == keys.end()) continue;
        core::copyConfigKey(k, over, cfg);
        std::fprintf(stderr, "%s: --set %s.%s\n", bench, k.section, k.key);
    }
    return true;
}

}  // namespace snomote::bench
