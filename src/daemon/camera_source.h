#pragma once
// The camera of the capture stage, chosen by [camera] source: none, the simulator's renderer,
// V4L2, MJPEG over HTTP (the rover's Axis camera) or a folder of images.

#include <memory>
#include <string>

#include "snomote/core/config.h"
#include "snomote/hal/camera.h"

namespace snomote::core {
class Clock;
}
namespace snomote::sim {
class World;
}

namespace snomote::daemon {

// `world` (may be null) is the simulator, required by source = sim. Sets `camera` to null for
// source = none. False with a message naming the key when the source cannot be set up; devices
// and streams are opened lazily by grab() (an absent camera is retried with back-off).
bool openCamera(const core::Config& cfg, core::Clock& clock, sim::World* world,
                std::unique_ptr<hal::Camera>& camera, std::string& error);

}  // namespace snomote::daemon
