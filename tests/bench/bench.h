#pragma once
// The subcommands of snomote-bench. Each parses its own options from args (after the
// subcommand name), prints JSON lines on stdout and progress on stderr, and returns 0 when it
// ran (whatever the figures) or non-zero when it could not run.

#include <string>
#include <vector>

namespace snomote::bench {

using Args = std::vector<std::string>;

int benchScheduler(const Args& args);
int benchMission(const Args& args);
int benchHorizon(const Args& args);
int benchSlope(const Args& args);
int benchControl(const Args& args);
int benchControlTick(const Args& args);
int benchRender(const Args& args);
int benchNmea(const Args& args);
int benchSlam(const Args& args);
int benchFeatures(const Args& args);

}  // namespace snomote::bench
