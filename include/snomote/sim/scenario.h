#pragma once
// A simulator scenario (config/scenarios/NAME.toml) over a daemon config: the scenario gives
// the world, the daemon config everything else. `snomoted --scenario` and
// `snomote-bench mission` load scenarios through here, so both run the same daemon.

#include <string>

namespace snomote::core {
struct Config;
struct ConfigError;
}  // namespace snomote::core

namespace snomote::sim {

// NAME or FILE: a name without '/' and without ".toml" means config/scenarios/NAME.toml
// (relative to the working directory); anything else is a path as given.
std::string scenarioPath(const std::string& name_or_file);

// Copies the scenario's [sim] keys (terrain, appearance, base camp, goal, GPS model, seed,
// sim.enabled) over `cfg`, except the simulated camera (sim.camera_*): that is the daemon's
// camera and stays `cfg`'s, so the vision stages run at the rate and resolution they were
// tuned for. A scenario file names no camera key, so its [sim] holds the schema's camera
// defaults (10 Hz), which are not the daemon's (config/sim.toml: 5 Hz).
void adoptScenarioWorld(const core::Config& scenario, core::Config& cfg);

// Loads the scenario file and adopts its world into `cfg`. False, with `error` naming the
// scenario file, line and key, when the file is missing or invalid; `cfg` is then unchanged.
bool loadScenario(const std::string& path, core::Config& cfg, core::ConfigError& error);

}  // namespace snomote::sim
