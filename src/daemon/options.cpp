#include "options.h"

#include <cstdlib>
#include <cstring>
#include <string_view>

#include "snomote/core/config.h"
#include "snomote/sim/scenario.h"

namespace snomote::daemon {

const char* usageText() {
    return "usage: snomoted [--config FILE] [--scenario NAME|FILE] [--duration S] [--replay DIR] [-v]\n"
           "       snomoted --check-config FILE [--scenario NAME|FILE]\n"
           "       snomoted --print-config [--config FILE] [--scenario NAME|FILE]\n"
           "       snomoted --safe-stop [--config FILE]\n"
           "       snomoted --version | --help\n"
           "\n"
           "  --config FILE        configuration (default /etc/snomote/snomoted.toml)\n"
           "  --scenario NAME|FILE the simulator's world (terrain, appearance, base camp, goal, GPS)\n"
           "                       from config/scenarios/NAME.toml or FILE over the config, which\n"
           "                       keeps everything else, its camera included (with config/sim.toml)\n"
           "  --duration S         stop after S seconds of loop time (simulated on the sim clock)\n"
           "  --replay DIR         play a recorded or simulated dataset through the loop (simulated\n"
           "                       clock, nothing driven; not with [sim] enabled)\n"
           "  --check-config FILE  check FILE and exit (0 valid, 2 invalid)\n"
           "  --print-config       print the effective configuration as TOML\n"
           "  --safe-stop          set every actuator of the config to neutral and exit\n"
           "  -v, --verbose        log debug messages\n"
           "\n"
           "exit codes: 0 stopped on request, 1 fatal run-time error, 2 bad command line or\n"
           "config (nothing started), 3 a required device could not be opened\n";
}

bool parseOptions(int argc, const char* const* argv, Options& out, std::string& error) {
    Options o;
    o.config_path = "/etc/snomote/snomoted.toml";
    bool mode_set = false;
    auto setMode = [&](Options::Mode m, std::string_view flag) {
        if (mode_set && o.mode != m) {
            error = "conflicting option " + std::string(flag);
            return false;
        }
        o.mode = m;
        mode_set = true;
        return true;
    };
    for (int i = 1; i < argc; ++i) {
        const std::string_view a = argv[i];
        auto value = [&](std::string& dst) {
            if (i + 1 >= argc) {
                error = "option " + std::string(a) + " needs a value";
                return false;
            }
            dst = argv[++i];
            return true;
        };
        if (a == "--config") {
            if (!value(o.config_path)) return false;
            o.config_given = true;
        } else if (a == "--duration") {
            std::string v;
            if (!value(v)) return false;
            char* end = nullptr;
            o.duration_s = std::strtod(v.c_str(), &end);
            if (end == v.c_str() || *end != '\0' || !(o.duration_s > 0.0)) {
                error = "--duration needs a positive number of seconds, got '" + v + "'";
                return false;
            }
        } else if (a == "--replay") {
            if (!value(o.replay_dir)) return false;
        } else if (a == "--scenario") {
            std::string name;
            if (!value(name)) return false;
            o.scenario_path = sim::scenarioPath(name);
        } else if (a == "--check-config") {
            if (!setMode(Options::Mode::CheckConfig, a) || !value(o.config_path)) return false;
            o.config_given = true;
        } else if (a == "--print-config") {
            if (!setMode(Options::Mode::PrintConfig, a)) return false;
        } else if (a == "--safe-stop") {
            if (!setMode(Options::Mode::SafeStop, a)) return false;
        } else if (a == "--version") {
            if (!setMode(Options::Mode::Version, a)) return false;
        } else if (a == "--help" || a == "-h") {
            if (!setMode(Options::Mode::Help, a)) return false;
        } else if (a == "-v" || a == "--verbose") {
            o.verbose = true;
        } else {
            error = "unknown option '" + std::string(a) + "'";
            return false;
        }
    }
    if (!o.scenario_path.empty() && !o.replay_dir.empty()) {
        error = "--scenario runs the simulator, --replay a dataset: not both";
        return false;
    }
    out = o;
    return true;
}

bool loadConfigFor(const std::string& config_path, const Options& opt, core::Config& cfg,
                   core::ConfigError& error) {
    if (!config_path.empty() && !core::loadConfig(config_path, cfg, error)) return false;
    return opt.scenario_path.empty() || sim::loadScenario(opt.scenario_path, cfg, error);
}

}  // namespace snomote::daemon
