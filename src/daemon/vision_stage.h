#pragma once
// The camera stages of the loop (DESIGN.md "The loop": capture, enhance, horizon, slope), run on
// every new frame of the configured camera:
//
//   capture  hal::Camera -> gray frame (V4L2, MJPEG over HTTP, image folder, simulator)
//   enhance  CLAHE (thesis 3.2.1), shared by the slope map and the feature tracker
//   horizon  horizon line and ground mask (thesis 3.1.4), the prediction from the attitude
//   slope    dense visual slope grid over the ground (thesis 3.2.3) for slope avoidance, on
//            the frames due at slope.rate_hz (0 = every frame): the newest frame once 1 /
//            rate_hz has passed since the last map's, so a 5 Hz camera gives 2 Hz maps
//   features Harris corners with BRIEF descriptors on the enhanced ground (thesis 4.2), the
//            localizer's camera measurements (features.enabled), found on pyramid level
//            features.pyramid_level and returned in frame pixels
//
// The attitude (roll, pitch of the chassis) comes from the accelerometer of the sensor package:
// it places the predicted horizon and turns the camera-relative slopes into terrain slopes.
// Everything is allocated by create(); see tests/unit/daemon/no_alloc_test.cpp for what the
// OpenCV calls still allocate inside a frame.

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "snomote/core/config.h"
#include "snomote/slam/types.h"
#include "snomote/slope/slope_map.h"
#include "snomote/vision/horizon.h"
#include "snomote/vision/terrain_horizon.h"

namespace snomote::hal {
class Camera;
}
namespace snomote::vision {
class Enhancer;
}
namespace snomote::features {
class CornerTracker;
}

namespace snomote::daemon {

// Chassis attitude from a 3-axis accelerometer at rest (specific force in g, body axes x
// forward, y left, z up): roll positive = right side down, pitch positive = nose down. False
// when the vector is too far from 1 g to be gravity (the rover is being shaken or it is wrong).
bool attitudeFromAccel(const double accel_g[3], double& roll_rad, double& pitch_rad);

// The localizer's corner mask from HL's result: terrain pixels whose centre lies at least
// `margin_px` (frame pixels) below the terrain row of their column (features.horizon_margin_px;
// 0 = the terrain mask itself; HorizonResult::terrain_rows, the horizon before it climbs over
// distant mountains). `out` must be allocated at the mask's size (CV_8UC1).
void groundBelowHorizon(const vision::HorizonResult& horizon, double margin_px, cv::Mat& out);

class VisionStage {
public:
    // `camera` is borrowed and may be null (no camera: the stage does nothing). nullptr with
    // `error` when the [slam] camera size, the [horizon] or [slope] keys are unusable.
    static std::unique_ptr<VisionStage> create(const core::Config& cfg, hal::Camera* camera,
                                               std::string& error);
    ~VisionStage();
    VisionStage(const VisionStage&) = delete;
    VisionStage& operator=(const VisionStage&) = delete;

    // Hot path, one call per stage of the loop's table; the last four do nothing unless
    // capture() got a new frame on this tick, and slope() nothing unless the frame is due for
    // a slope map (slope.rate_hz). enhance() skips the frames nothing reads it on (no corners,
    // features.enabled = false, and no slope map due).
    // capture: grabs the newest frame; true when there is one. The attitude is the chassis'
    // when it was taken (roll positive = right side down, pitch positive = nose down).
    bool capture(int64_t now_ns, double roll_rad, double pitch_rad);
    void enhance();
    // The horizon predicted over flat ground from the attitude and the mount's tilt, then found.
    // With an elevation model (horizon.dem_path) and `pose` (the localizer's body pose in the
    // base camp's ENU frame, body x forward, y left, z up), eq. 16 also weighs the distance to
    // the horizon predicted over the terrain map from that pose and the camera mount ([slam]
    // camera_*); without a pose, or where the prediction fails, the flat ground alone.
    void horizon(const slam::Pose* pose = nullptr);
    // Whether an elevation model was loaded (horizon.dem_path), and the frames that used it.
    bool hasTerrainMap() const { return terrain_ != nullptr; }
    uint64_t terrainFrames() const { return terrain_frames_; }
    void slope();
    void features();
    void applyReload(const core::Config& cfg);

    // The corners of this tick's frame for the localizer; empty on ticks without a new frame,
    // with features.enabled = false, or when the frame gave none.
    std::span<const slam::Observation> newObservations() const;

    // The last slope grid if its frame (SlopeGrid::frame_ns, slopeFrameNs()) was taken at most
    // camera.max_age_s before now_ns and it holds estimates, else nullptr (control then
    // pursues the goal alone). Between slope ticks this is an older frame's map, marked so.
    const slope::SlopeGrid* freshSlopes(int64_t now_ns) const;
    // Offset from the grid's slopes to terrain slopes (control::SlopeAvoidance::vote): 0, the
    // estimator inverts with the chassis roll and pitch of the frame (world slopes).
    double slopeOffsetDeg() const { return 0.0; }

    bool hasCamera() const { return camera_ != nullptr; }
    // True on the tick whose capture() got a new frame.
    bool newFrame() const { return new_frame_; }
    const cv::Mat& frame() const { return gray_; }
    const cv::Mat& enhanced() const;
    const vision::HorizonResult& horizonResult() const { return horizon_->result(); }
    const slope::SlopeGrid& slopes() const { return grid_; }
    int64_t frameProcessedNs() const { return processed_ns_; }
    // The frame time of the last slope map (0 before the first) and the maps made.
    int64_t slopeFrameNs() const { return grid_.frame_ns; }
    uint64_t slopeMaps() const { return slope_maps_; }
    // True on the tick whose new frame gets a slope map (slope.rate_hz).
    bool slopeDue() const { return new_frame_ && slope_due_; }
    uint64_t frames() const { return frames_; }
    uint64_t horizonFallbacks() const { return fallbacks_; }
    // Corners of the last frame (0 with features.enabled = false).
    size_t lastCorners() const { return corner_count_; }
    // The pyramid level the corners are found on (features.pyramid_level; -1 without features).
    int cornerLevel() const;
    uint64_t framesDropped() const;

private:
    VisionStage() = default;

    hal::Camera* camera_ = nullptr;
    double fx_ = 0.0, fy_ = 0.0, cx_ = 0.0, cy_ = 0.0;
    double tilt_down_rad_ = 0.0;
    int64_t max_age_ns_ = 0;
    // slope.rate_hz as a period (0 = every frame), the slack a frame may come early by (half
    // a camera period: the rover's clock jitters) and when the next map is due.
    int64_t slope_period_ns_ = 0;
    int64_t slope_slack_ns_ = 0;
    int64_t next_slope_ns_ = 0;
    bool slope_due_ = false;
    uint64_t slope_maps_ = 0;
    cv::Mat gray_;
    std::unique_ptr<vision::Enhancer> enhancer_;
    std::unique_ptr<vision::HorizonDetector> horizon_;
    slope::DenseSlopeEstimator dense_;
    slope::SlopeGrid grid_;
    bool grid_valid_ = false;
    // On features.pyramid_level; null: features.enabled = false.
    std::unique_ptr<features::CornerTracker> corners_;  // features.tracker none: re-detected
    std::vector<slam::Observation> observations_;
    double horizon_margin_px_ = 0.0;  // features.horizon_margin_px
    cv::Mat corner_mask_;             // HL's ground under the margin (allocated when > 0)
    size_t corner_count_ = 0;
    bool new_frame_ = false;
    double pitch_rad_ = 0.0;
    double roll_deg_ = 0.0;
    int64_t processed_ns_ = 0;
    uint64_t frames_ = 0;
    uint64_t fallbacks_ = 0;
    // Eq. 16 over the terrain map (horizon.dem_path); null = off.
    std::unique_ptr<vision::ElevationGrid> dem_;
    std::unique_ptr<vision::TerrainHorizonPredictor> terrain_;
    std::vector<float> terrain_rows_;
    Eigen::Matrix3d r_body_cam_ = Eigen::Matrix3d::Identity();
    Eigen::Vector3d t_body_cam_ = Eigen::Vector3d::Zero();
    uint64_t terrain_frames_ = 0;
};

}  // namespace snomote::daemon
