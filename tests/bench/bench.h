#pragma once
// The subcommands of snomote-bench. Each parses its own options from args (after the
// subcommand name), prints JSON lines on stdout and progress on stderr, and returns 0 when it
// ran (whatever the figures) or non-zero when it could not run.

#include <string>
#include <vector>

namespace snomote::core {
struct Config;
struct KeySpec;
}

namespace snomote::bench {

using Args = std::vector<std::string>;

// Every `--set section.key=value` of args over `cfg` (repeatable; the other keys of `cfg`
// stay): the values are checked by the config parser, then only the named keys are copied.
// False, with a message prefixed by `bench` on stderr, on a malformed or invalid one.
bool applySetOptions(const Args& args, const char* bench, core::Config& cfg);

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
