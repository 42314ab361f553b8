#pragma once
// Command line of snomoted.

#include <string>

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
    bool verbose = false;      // -v: debug logging
};

// Parses argv; returns false with a message in `error` for a bad command line.
bool parseOptions(int argc, const char* const* argv, Options& out, std::string& error);
const char* usageText();

}  // namespace snomote::daemon
