#pragma once
// V4L2 camera (/dev/videoN): mmap streaming with a fixed ring of buffers, YUYV or MJPEG,
// resolution, frame rate and fixed exposure where the device supports them. An absent or
// unplugged camera is (re)opened with back-off from grab(), which never blocks.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "snomote/hal/camera.h"

namespace snomote::core {
class Clock;
}

namespace snomote::v4l2 {

struct V4l2Options {
    std::string device = "/dev/video0";
    cv::Size size{640, 480};    // requested capture size; frames are delivered at this size
    double rate_hz = 10.0;      // requested frame rate
    bool mjpeg = false;         // pixel format: MJPEG, else YUYV
    int exposure_100us = 0;     // fixed exposure (V4L2_CID_EXPOSURE_ABSOLUTE); 0 = automatic
    int buffers = 4;            // mmap ring size
    double reopen_min_s = 0.5;  // back-off after a failure, doubling up to the max
    double reopen_max_s = 10.0;
};

class V4l2Camera final : public hal::Camera {
  public:
    // Validates the options; the device is opened by grab(). nullptr + `error` on bad options.
    static std::unique_ptr<V4l2Camera> open(const V4l2Options& options, core::Clock& clock,
                                            std::string& error);
    ~V4l2Camera() override;
    V4l2Camera(const V4l2Camera&) = delete;
    V4l2Camera& operator=(const V4l2Camera&) = delete;

    // hal::Camera: dequeues every filled buffer, delivers the newest into `gray` (CV_8UC1, the
    // configured size) with the driver's monotonic timestamp, requeues the rest as dropped
    // (plus gaps in the driver's sequence numbers). False when nothing new, the device is
    // absent (retried with back-off) or a frame could not be decoded (counted).
    bool grab(cv::Mat& gray, int64_t& capture_time_ns) override;
    uint64_t framesDropped() const override { return dropped_; }

    bool isOpen() const { return fd_ >= 0; }
    uint64_t openAttempts() const { return attempts_; }
    uint64_t framesCorrupt() const { return corrupt_; }
    const std::string& lastError() const { return last_error_; }

  private:
    V4l2Camera(const V4l2Options& options, core::Clock& clock);
    bool tryOpen();
    void closeDevice(int64_t now_ns, const std::string& why);

    struct Buffer {
        void* start = nullptr;
        size_t length = 0;
    };
    V4l2Options options_;
    core::Clock& clock_;
    int fd_ = -1;
    std::vector<Buffer> buffers_;
    cv::Size native_;  // the size the driver actually delivers
    uint32_t pixfmt_ = 0;
    cv::Mat native_gray_;
    int64_t next_attempt_ns_ = 0;
    double backoff_s_;
    int64_t last_sequence_ = -1;
    uint64_t attempts_ = 0;
    uint64_t dropped_ = 0;
    uint64_t corrupt_ = 0;
    std::string last_error_;
};

}  // namespace snomote::v4l2
