#pragma once
// The JSON documents of the web server (server threads only; they allocate freely).

#include <cstdint>
#include <string>

#include "snomote/web/server.h"
#include "snomote/web/snapshot.h"

namespace snomote::web {

struct StatusInfo {
    std::string config_path;
    int64_t config_load_time_ns = 0;
    std::string version;
    bool commands_enabled = false;
    bool have_snapshot = false;  // false until the loop published once
};

// "2026-12-14T20:11:21.123Z" for a CLOCK_REALTIME time in ns.
std::string isoUtc(int64_t wall_ns);

// /status.json: every field of the snapshot but the track and the images, plus the config,
// the server's counters and the camera's summary.
std::string statusJson(const Snapshot& s, const StatusInfo& info, const RequestCounters& counters);
// /track.json: base camp, route and the thinned track in ENU metres, and the current pose.
std::string trackJson(const Snapshot& s);

}  // namespace snomote::web
