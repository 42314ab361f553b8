#pragma once
// Command line of snomoted.

#include <string>

namespace snomote::core {
struct Config;
struct ConfigError;
}  // namespace snomote::core

namespace snomote::daemon {

// Documented exit codes (README "Exit codes", snomoted --help).
enum ExitCode : int {
    kExitOk = 0,          // ran and stopped on request (SIGTERM/SIGINT, --duration, mission end)
    kExitFailure = 1,     // a fatal error at run time (logged)
    kExitConfig = 2,      // bad command line or config file: nothing was started
    kExitHardware = 3,    // a required device could not be opened at start-up
};

struct Options {
    enum class Mode { Run, CheckConfig, PrintConfig, SafeStop, Version, Help };
    Mode mode = Mode::Run;
    std::string config_path;   // --config FILE (or the file of --check-config)
    bool config_given = false; // false: config_path is the default /etc/snomote/snomoted.toml
    double duration_s = 0.0;   // --duration S; 0 = until stopped (simulated seconds on the sim clock)
    std::string replay_dir;    // --replay DIR
    std::string scenario_path; // --scenario NAME|FILE: the simulator's world over the config
    bool verbose = false;      // -v: debug logging
};

// Parses argv; returns false with a message in `error` for a bad command line.
bool parseOptions(int argc, const char* const* argv, Options& out, std::string& error);
// The config the options name: `config_path` ("" = the built-in defaults), then the world of
// `opt.scenario_path` over it (sim::loadScenario). Used at start-up and by every reload, so a SIGHUP keeps the scenario.
bool loadConfigFor(const std::string& config_path, const Options& opt, core::Config& cfg,
                   core::ConfigError& error);
const char* usageText();

}  // namespace snomote::daemon
