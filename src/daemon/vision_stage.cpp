#include "vision_stage.h"

#include <algorithm>
#include <cmath>

#include "snomote/core/log.h"
#include "snomote/features/corner_tracker.h"
#include "snomote/features/level_corners.h"
#include "snomote/hal/camera.h"
#include "snomote/slam/camera_model.h"
#include "snomote/vision/enhance.h"

namespace snomote::daemon {
namespace {
constexpr const char* kLog = "vision";
constexpr double kDegToRad = M_PI / 180.0;
constexpr double kRadToDeg = 180.0 / M_PI;
}  // namespace

bool attitudeFromAccel(const double accel_g[3], double& roll_rad, double& pitch_rad) {
    const double ax = accel_g[0], ay = accel_g[1], az = accel_g[2];
    const double norm = std::sqrt(ax * ax + ay * ay + az * az);
    // Driving accelerations of a snow rover stay well under 0.3 g; beyond that the reading is
    // not gravity and would tilt the predicted horizon wildly.
    if (!std::isfinite(norm) || norm < 0.7 || norm > 1.3) return false;
    // The specific force at rest is the up vector in body axes: y (left) points up when the
    // right side is down, x (forward) points down when the nose is down.
    roll_rad = std::atan2(ay, az);
    pitch_rad = std::asin(std::clamp(-ax / norm, -1.0, 1.0));
    return true;
}

void groundBelowHorizon(const vision::HorizonResult& horizon, double margin_px, cv::Mat& out) {
    const cv::Mat& ground = horizon.terrain_mask;
    for (int y = 0; y < ground.rows; ++y) {
        const uint8_t* g = ground.ptr<uint8_t>(y);
        uint8_t* m = out.ptr<uint8_t>(y);
        const auto row = static_cast<float>(y - margin_px);
        for (int x = 0; x < ground.cols; ++x)
            m[x] = g[x] != 0 && row > horizon.terrain_rows[static_cast<size_t>(x)] ? 255 : 0;
    }
}

std::unique_ptr<VisionStage> VisionStage::create(const core::Config& cfg, hal::Camera* camera,
                                                 std::string& error) {
    std::unique_ptr<VisionStage> v(new VisionStage());
    v->camera_ = camera;
    const int w = static_cast<int>(cfg.slam.camera_width_px);
    const int h = static_cast<int>(cfg.slam.camera_height_px);
    v->fx_ = cfg.slam.camera_fx_px;
    v->fy_ = cfg.slam.camera_fy_px;
    v->cx_ = cfg.slam.camera_cx_px;
    v->cy_ = cfg.slam.camera_cy_px;
    v->tilt_down_rad_ = cfg.slam.camera_pitch_down_deg * kDegToRad;
    v->max_age_ns_ = static_cast<int64_t>(cfg.camera.max_age_s * 1e9);
    if (cfg.slope.rate_hz > 0.0) {
        v->slope_period_ns_ = static_cast<int64_t>(1e9 / cfg.slope.rate_hz);
        v->slope_slack_ns_ = static_cast<int64_t>(0.5e9 / cfg.camera.rate_hz);
    }
    const cv::Size size(w, h);
    v->gray_ = cv::Mat(size, CV_8UC1, cv::Scalar(0));
    v->enhancer_ = std::make_unique<vision::Enhancer>(vision::enhanceParamsFromConfig(cfg), size);
    v->horizon_ =
        std::make_unique<vision::HorizonDetector>(vision::horizonParamsFromConfig(cfg), size);
    if (!cfg.horizon.dem_path.empty()) {
        v->dem_ = std::make_unique<vision::ElevationGrid>();
        std::string dem_error;
        if (!vision::ElevationGrid::loadAsciiGrid(cfg.horizon.dem_path, cfg.horizon.dem_origin_height_m,
                                                  *v->dem_, dem_error)) {
            error = cfg.source_path + ": horizon.dem_path: " + dem_error;
            return nullptr;
        }
        v->terrain_ = std::make_unique<vision::TerrainHorizonPredictor>(
            *v->dem_, vision::terrainHorizonParamsFromConfig(cfg), size);
        v->terrain_rows_.assign(static_cast<size_t>(w), 0.0F);
        const slam::CameraModel cam = slam::CameraModel::mounted(
            v->fx_, v->fy_, v->cx_, v->cy_, w, h, cfg.slam.camera_forward_m, cfg.slam.camera_up_m,
            v->tilt_down_rad_);
        v->r_body_cam_ = cam.r_body_cam;
        v->t_body_cam_ = cam.t_body_m;
        SNOMOTE_INFO(kLog, "horizon over the terrain map %s: %dx%d posts every %.1f m",
                     cfg.horizon.dem_path.c_str(), v->dem_->cols(), v->dem_->rows(),
                     v->dem_->spacing());
    }
    const slope::DenseParams dp = slope::denseParamsFromConfig(cfg);
    if (!v->dense_.init(w, h, dp)) {
        error = cfg.source_path + ": [slope] grid_spacing_px/neighbourhood_px do not fit a " +
                std::to_string(w) + "x" + std::to_string(h) + " frame";
        return nullptr;
    }
    v->grid_.allocate(w, h, dp.spacing_px);
    if (cfg.features.enabled) {
        const features::CornerParams cp = features::cornerParamsFromConfig(cfg);
        features::TrackerParams tp;
        std::string tracker_error;
        if (!features::trackerParamsFromConfig(cfg, tp, tracker_error)) {
            error = cfg.source_path + ": " + tracker_error;
            return nullptr;
        }
        v->corners_ = std::make_unique<features::CornerTracker>(
            cp, tp, size, features::pyramidLevelFromConfig(cfg));
        v->observations_.resize(static_cast<size_t>(cp.capacity));
        v->horizon_margin_px_ = cfg.features.horizon_margin_px;
        if (v->horizon_margin_px_ > 0.0) v->corner_mask_ = cv::Mat(size, CV_8UC1, cv::Scalar(0));
    }
    return v;
}

VisionStage::~VisionStage() = default;

const cv::Mat& VisionStage::enhanced() const { return enhancer_->output(); }

int VisionStage::cornerLevel() const { return corners_ ? corners_->level() : -1; }

uint64_t VisionStage::framesDropped() const { return camera_ ? camera_->framesDropped() : 0; }

bool VisionStage::capture(int64_t now_ns, double roll_rad, double pitch_rad) {
    new_frame_ = false;
    if (!camera_) return false;
    int64_t capture_ns = 0;
    if (!camera_->grab(gray_, capture_ns)) return false;
    if (gray_.type() != CV_8UC1 || gray_.cols != grid_.image_width ||
        gray_.rows != grid_.image_height) {
        SNOMOTE_LOG_EVERY(10.0, Error, kLog, "camera delivered a %dx%d frame of type %d; skipped",
                          gray_.cols, gray_.rows, gray_.type());
        return false;
    }
    ++frames_;
    new_frame_ = true;
    roll_deg_ = roll_rad * kRadToDeg;
    pitch_rad_ = pitch_rad;
    processed_ns_ = now_ns;
    // The slope map's own rate: due once its period has passed since the last map's frame (a
    // frame up to half a camera period early counts), keeping the phase unless a whole period
    // was missed, as the recorder's sample clock.
    slope_due_ = slope_period_ns_ <= 0 || slope_maps_ == 0 || now_ns + slope_slack_ns_ >= next_slope_ns_;
    if (slope_due_ && slope_period_ns_ > 0)
        next_slope_ns_ = slope_maps_ > 0 && now_ns - next_slope_ns_ < slope_period_ns_
                             ? next_slope_ns_ + slope_period_ns_
                             : now_ns + slope_period_ns_;
    return true;
}

void VisionStage::enhance() {
    // CLAHE once per frame, shared by the corners (every frame) and the slope map (its frames).
    if (new_frame_ && (corners_ || slope_due_)) enhancer_->apply(gray_);
}

void VisionStage::horizon(const slam::Pose* pose) {
    if (!new_frame_) return;
    // Camera pitch up = -(mount tilt down + chassis nose-down pitch); its roll is the chassis'.
    const vision::HorizonLine predicted = vision::predictHorizonFlatGround(
        -(tilt_down_rad_ + pitch_rad_), roll_deg_ * kDegToRad, fx_, fy_, cx_, cy_);
    bool over_terrain = false;
    if (terrain_ && pose != nullptr) {
        const Eigen::Matrix3d r_wb = pose->orientation.normalized().toRotationMatrix();
        const Eigen::Matrix3d r_wc = r_wb * r_body_cam_;
        const Eigen::Vector3d c = pose->position_m + r_wb * t_body_cam_;
        const cv::Matx33d r(r_wc(0, 0), r_wc(0, 1), r_wc(0, 2), r_wc(1, 0), r_wc(1, 1), r_wc(1, 2),
                            r_wc(2, 0), r_wc(2, 1), r_wc(2, 2));
        over_terrain = terrain_->predict(r, cv::Vec3d(c.x(), c.y(), c.z()), fx_, fy_, cx_, cy_,
                                         terrain_rows_);
    }
    if (over_terrain) {
        horizon_->detectOverTerrain(gray_, predicted, terrain_rows_);
        ++terrain_frames_;
    } else {
        horizon_->detect(gray_, predicted);
    }
    if (horizon_->result().fallback) ++fallbacks_;
}

void VisionStage::slope() {
    if (!new_frame_ || !slope_due_) return;
    ++slope_maps_;
    grid_.frame_ns = processed_ns_;
    // Slopes from the enhanced texture, on the ground only (thesis 3.2.3).
    // With the accelerometer's roll and pitch of the frame: world slopes.
    // The terrain's mask: a distant range the horizon climbed over is land, not ground.
    grid_valid_ = dense_.estimate(enhancer_->output(), horizon_->result().terrain_mask, roll_deg_,
                                  pitch_rad_ * kRadToDeg, grid_) &&
                  grid_.validCount() > 0;
}

void VisionStage::features() {
    if (!new_frame_) return;
    corner_count_ = 0;
    if (!corners_) return;
    // On the enhanced frame (thesis 4.2.1: the raw snow gives few corners), below the horizon:
    // clouds and distant mountains would give landmarks the ground-plane initialisation
    // places wrongly.
    // features.horizon_margin_px > 0: only that far under HL's horizon (HL's errors lie at
    // the horizon: sky or mountains taken for ground).
    const cv::Mat* mask = &horizon_->result().terrain_mask;
    if (horizon_margin_px_ > 0.0) {
        groundBelowHorizon(horizon_->result(), horizon_margin_px_, corner_mask_);
        mask = &corner_mask_;
    }
    corner_count_ = corners_->track(enhancer_->output(), *mask, observations_);
}

std::span<const slam::Observation> VisionStage::newObservations() const {
    if (!new_frame_) return {};
    return std::span<const slam::Observation>(observations_.data(), corner_count_);
}

void VisionStage::applyReload(const core::Config& cfg) {
    dense_.setTuning(slope::denseParamsFromConfig(cfg));
    max_age_ns_ = static_cast<int64_t>(cfg.camera.max_age_s * 1e9);
}

const slope::SlopeGrid* VisionStage::freshSlopes(int64_t now_ns) const {
    if (!grid_valid_ || slope_maps_ == 0 || now_ns - grid_.frame_ns > max_age_ns_) return nullptr;
    return &grid_;
}

}  // namespace snomote::daemon
