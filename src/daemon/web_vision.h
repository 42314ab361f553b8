#pragma once
// The camera part of the operator's view: the one place that fills web::VisionSnapshot from
// the loop (called by WebLink::publish, on the loop thread; no allocation after warm-up).
//
// Until the camera stages are in the loop, the frame comes from the simulator: while someone
// watches (framesWanted), it renders the newest due frame at most kSimViewRateHz; on the
// rover there is no frame and the page says "no camera". The DAMN votes, the chosen yaw rate
// and the chosen arc come from the control stage already. When the vision stage lands, its
// outputs (gray frame, horizon row per column, slope grid) replace the simulator render here.

#include <cstdint>

#include <opencv2/core/mat.hpp>

namespace snomote::sim {
class World;
}
namespace snomote::control {
class Controller;
}
namespace snomote::web {
struct VisionSnapshot;
}

namespace snomote::daemon {

struct VisionFeed {
    int64_t now_ns = 0;
    bool frames_wanted = false;                   // a client looks at frames (Server::framesWanted)
    sim::World* world = nullptr;                  // the simulator, or null on the rover
    const control::Controller* controller = nullptr;
    bool controlling = false;                     // the control stage ran this tick (driving)
};

// State kept between calls (the next simulator render time).
struct VisionScratch {
    static constexpr double kSimViewRateHz = 2.0;
    int64_t next_render_ns = 0;
    uint64_t rendered_index = 0;
};

void fillVisionSnapshot(const VisionFeed& feed, VisionScratch& scratch, web::VisionSnapshot& out);

}  // namespace snomote::daemon
