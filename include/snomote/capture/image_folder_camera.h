#pragma once
// Replay of a plain folder of images (JPEG or PNG, sorted by name) as a camera: frame i is
// "captured" at start + i / rate_hz on the injected clock, so the loop sees the same timing a
// real camera gives, in real time or in lockstep with a simulated clock.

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

namespace snomote::capture {

struct ImageFolderOptions {
    std::string dir;          // folder of *.jpg / *.jpeg / *.png
    cv::Size size{640, 480};  // delivered frame size; other sizes are resized (INTER_AREA)
    double rate_hz = 10.0;    // replay rate
    bool loop = false;        // start again after the last image
};

class ImageFolderCamera final : public hal::Camera {
  public:
    // Lists the folder. Returns nullptr with `error` set when it is missing, holds no image,
    // or the options are invalid. Not for the hot path.
    static std::unique_ptr<ImageFolderCamera> open(const ImageFolderOptions& options,
                                                   core::Clock& clock, std::string& error);

    // hal::Camera. The first call starts the replay. Frames whose time passed since the last
    // call but were never delivered count as dropped (stale), as do unreadable or corrupt
    // images (also counted in framesCorrupt()); capture_time_ns is the frame's nominal time.
    // Returns false when no new frame is due, at the end of a non-looping replay, on a corrupt
    // file, or when `gray` is not CV_8UC1 of the configured size.
    bool grab(cv::Mat& gray, int64_t& capture_time_ns) override;
    uint64_t framesDropped() const override { return dropped_; }

    uint64_t framesDelivered() const { return delivered_; }
    uint64_t framesCorrupt() const { return corrupt_; }
    bool finished() const { return finished_; }
    size_t frameCount() const { return files_.size(); }

  private:
    ImageFolderCamera(const ImageFolderOptions& options, core::Clock& clock,
                      std::vector<std::string> files);

    ImageFolderOptions options_;
    core::Clock& clock_;
    std::vector<std::string> files_;
    int64_t period_ns_;
    int64_t start_ns_ = 0;
    bool started_ = false;
    bool finished_ = false;
    int64_t last_index_ = -1;
    uint64_t delivered_ = 0;
    uint64_t dropped_ = 0;
    uint64_t corrupt_ = 0;
    cv::Mat decoded_;  // reused between frames where the decoder allows
};

}  // namespace snomote::capture
