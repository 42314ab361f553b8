#pragma once
// The rover's camera for the capture stage, chosen by [camera] source: none, V4L2, MJPEG over
// HTTP (the Axis network camera) or a folder of images. (The simulator's camera and a replayed
// dataset's frames come from sources.cpp.)

#include <memory>
#include <string>

#include "snomote/core/config.h"
#include "snomote/hal/camera.h"

namespace snomote::core {
class Clock;
}

namespace snomote::daemon {

// Sets `camera` to null for source = none. False with a message naming the key when the source
// cannot be set up (source = sim without [sim] enabled, a bad URL, an empty folder); devices and streams are
// opened lazily by grab(), so an absent camera is retried with back-off, not a start-up failure.
bool openCamera(const core::Config& cfg, core::Clock& clock, std::unique_ptr<hal::Camera>& camera,
                std::string& error);

}  // namespace snomote::daemon
