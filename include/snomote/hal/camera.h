#pragma once
// A camera source: V4L2, MJPEG over HTTP, dataset replay or the simulator's renderer.

#include <cstdint>

namespace cv {
class Mat;
}

namespace snomote::hal {

class Camera {
public:
    virtual ~Camera() = default;
    // Copies the newest frame, if one arrived since the last call, into `gray` (8-bit, one
    // channel, preallocated at the configured size) and sets its capture time on the
    // monotonic clock. Returns false when no new frame is available; never blocks.
    virtual bool grab(cv::Mat& gray, int64_t& capture_time_ns) = 0;
    virtual uint64_t framesDropped() const = 0;
};

}  // namespace snomote::hal
