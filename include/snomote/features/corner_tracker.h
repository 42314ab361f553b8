#pragma once
// The localizer's corners followed from frame to frame (features.tracker = "klt"; src/slam/README.md,
// branch track12): instead of re-detecting every frame and leaving the filter to match by
// descriptor, each corner of the last frame is followed into the new one by pyramidal
// Lucas-Kanade optical flow (OpenCV's SparsePyrLKOpticalFlow on pyramids built with
// cv::buildOpticalFlowPyramid into buffers kept from frame to frame), and keeps its track id.
// A track is dropped when LK fails (status), when the backward flow from its new position
// lands more than fb_threshold_px from where it started, when it leaves the mask (the ground)
// or the image's border. The frame is then topped up with corners from LevelCornerExtractor
// (the same Harris + BRIEF on features.pyramid_level) only in the bucketing cells that hold
// fewer live tracks than their share of the capacity, and only min_distance_px or more from a
// live track; each new corner starts a track with a fresh non-zero id. A track's descriptor is
// the one computed at its birth. With tracker = "none" track() is LevelCornerExtractor::extract
// (track ids 0), bit-identical to the untracked path.
//
// Buffers are allocated by the constructor; OpenCV's LK itself allocates a few small buffers
// per call (counted in corner_tracker_test: the allocation figure is in src/features/README.md).

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/video/tracking.hpp>

#include "snomote/core/config.h"
#include "snomote/features/level_corners.h"
#include "snomote/slam/types.h"

namespace snomote::features {

struct TrackerParams {
    bool enabled = false;          // false: every frame re-detected (features.tracker = "none")
    int window_px = 13;            // LK window (odd)
    int levels = 3;                // pyramid levels above the frame
    double fb_threshold_px = 1.0;  // forward-backward check (0 = none)
    double min_distance_px = 8.0;  // new corners this far from live tracks
    int max_iterations = 30;
    double epsilon_px = 0.01;
};

// [features] tracker keys; false in `error` for an unknown features.tracker.
bool trackerParamsFromConfig(const core::Config& cfg, TrackerParams& out, std::string& error);

class CornerTracker {
public:
    CornerTracker(const CornerParams& corners, const TrackerParams& params, cv::Size frame_size,
                  int level);

    // Hot path: the frame's corners (tracks first, then new ones) into `out` (at most
    // min(capacity, out.size())), each with its track id (0 when tracking is off). `image`
    // CV_8UC1 of the frame size, `mask` the same or empty (= everywhere). Returns how many.
    size_t track(const cv::Mat& image, const cv::Mat& mask, std::span<slam::Observation> out);
    // Forgets every track (the next frame starts afresh).
    void reset();

    bool tracking() const { return p_.enabled; }
    const LevelCornerExtractor& corners() const { return corners_; }
    LevelCornerExtractor& corners() { return corners_; }
    int level() const { return corners_.level(); }
    const TrackerParams& params() const { return p_; }

    // Last frame: tracks offered from the frame before, how many survived, how many were lost
    // to LK's status, to the forward-backward check and to the mask/border; new corners.
    struct Stats {
        size_t offered = 0, survived = 0, lost_status = 0, lost_fb = 0, lost_mask = 0, born = 0;
    };
    const Stats& lastStats() const { return stats_; }

private:
    bool inside(const cv::Point2f& p, const cv::Mat& mask) const;

    TrackerParams p_;
    cv::Size size_;
    LevelCornerExtractor corners_;
    size_t capacity_;
    cv::Ptr<cv::SparsePyrLKOpticalFlow> forward_, backward_;
    std::vector<cv::Mat> pyr_prev_, pyr_cur_;
    bool has_prev_ = false;
    // Live tracks of the last frame: position, id, birth descriptor.
    std::vector<cv::Point2f> pts_, next_, back_;
    std::vector<uint8_t> status_, back_status_;
    std::vector<float> err_, back_err_;
    std::vector<uint32_t> ids_;
    std::vector<slam::Descriptor> desc_;
    std::vector<slam::Observation> candidates_;
    // Occupancy for the top-up: min-distance cells and the extractor's bucketing cells.
    int occ_cols_ = 0, occ_rows_ = 0;
    float occ_cell_ = 1.0f;
    std::vector<uint8_t> occupied_;
    std::vector<int> bucket_count_;
    uint32_t next_id_ = 1;
    Stats stats_;
};

}  // namespace snomote::features
