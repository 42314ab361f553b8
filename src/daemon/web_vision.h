#pragma once
// The camera part of the operator's view: the one place that fills web::VisionSnapshot from
// the loop (called by WebLink::publish on the loop thread; no allocation after warm-up).
//
// The frame, the horizon row of every column and the slope grid are the camera stages'
// (vision_stage.h), copied when a new frame has been processed; the DAMN votes, the chosen
// yaw rate and the chosen arc come from the control stage. Without a camera the page says
// "no camera".

#include <cstdint>

namespace snomote::control {
class Controller;
}
namespace snomote::web {
struct VisionSnapshot;
}

namespace snomote::daemon {

class VisionStage;

struct VisionFeed {
    const VisionStage* vision = nullptr;  // the loop's camera stages
    const control::Controller* controller = nullptr;
    bool controlling = false;  // the control stage ran this tick (driving)
};

// State kept between calls.
struct VisionScratch {
    uint64_t frames_copied = 0;  // VisionStage::frames() of the frame in the snapshot
};

void fillVisionSnapshot(const VisionFeed& feed, VisionScratch& scratch, web::VisionSnapshot& out);

}  // namespace snomote::daemon
