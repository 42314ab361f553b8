// snomoted: the navigation daemon of the snomote glacier rover.
#include <cstdio>
#include <exception>
#include <string>

#include "daemon.h"
#include "options.h"
#include "signals.h"
#include "snomote/core/config.h"
#include "snomote/core/log.h"
#include "snomote/version.h"

using namespace snomote;

namespace {

// Loads the config (`path`, "" = the built-in defaults) and the options' scenario over it;
// prints the error and returns false when either is bad.
bool loadFor(const std::string& path, const daemon::Options& opt, core::Config& cfg) {
    core::ConfigError err;
    if (daemon::loadConfigFor(path, opt, cfg, err)) return true;
    std::fprintf(stderr, "snomoted: %s\n", err.message.c_str());
    return false;
}

int runMain(int argc, char** argv) {
    daemon::Options opt;
    std::string error;
    if (!daemon::parseOptions(argc, argv, opt, error)) {
        std::fprintf(stderr, "snomoted: %s\n%s", error.c_str(), daemon::usageText());
        return daemon::kExitConfig;
    }
    switch (opt.mode) {
        case daemon::Options::Mode::Help: std::fputs(daemon::usageText(), stdout); return 0;
        case daemon::Options::Mode::Version:
            std::printf("snomoted %s (%s)\n", SNOMOTE_VERSION, SNOMOTE_GIT_DESCRIBE);
            return 0;
        case daemon::Options::Mode::CheckConfig: {
            core::Config cfg;
            if (!loadFor(opt.config_path, opt, cfg)) return daemon::kExitConfig;
            if (opt.scenario_path.empty()) std::printf("%s: ok\n", opt.config_path.c_str());
            else std::printf("%s with scenario %s: ok\n", opt.config_path.c_str(), opt.scenario_path.c_str());
            return 0;
        }
        case daemon::Options::Mode::PrintConfig: {
            core::Config cfg;
            // Without --config: the built-in defaults (under the scenario's world, if named).
            if (!loadFor(opt.config_given ? opt.config_path : "", opt, cfg)) return daemon::kExitConfig;
            std::fputs(core::formatConfig(cfg).c_str(), stdout);
            return 0;
        }
        case daemon::Options::Mode::SafeStop:
        case daemon::Options::Mode::Run: break;
    }
    core::Config cfg;
    if (!loadFor(opt.config_path, opt, cfg)) return daemon::kExitConfig;
    core::Severity sev = core::Severity::Info;
    core::parseSeverity(cfg.log.level.c_str(), sev);
    core::setLogLevel(opt.verbose ? core::Severity::Debug : sev);
    if (opt.mode == daemon::Options::Mode::SafeStop) return daemon::safeStop(cfg);

    static daemon::SignalFlags flags;  // outlives the handlers
    daemon::installSignalHandlers(flags);
    daemon::Daemon d(std::move(cfg), opt, flags);
    return d.run();
}

}  // namespace

int main(int argc, char** argv) {
    // Exceptions are for start-up errors only (STYLE.md 5); anything escaping is fatal.
    try {
        return runMain(argc, argv);
    } catch (const std::exception& e) {
        SNOMOTE_ERROR("daemon", "fatal: %s", e.what());
        return daemon::kExitFailure;
    }
}
