#pragma once
// Skyline compass (src/slam/README.md, branch compass13): a heading reference from the distant
// mountains' skyline, seen only in the image. Per sampled column the sky/mountain boundary (the
// first sharp sky-to-darker step from the top, inside an elevation band above the level
// horizon) becomes a point of elevation against azimuth through the filter's roll and pitch; the
// frame's profile is matched, over a window of heading offsets around the filter's yaw, against a
// panorama of the same profile recorded earlier (elevation per azimuth bin, each bin frozen when
// first written, with the position it was written from). The best offset, refined by
// Gauss-Newton on the profile's slope, is the heading fix; its sigma comes from the residuals and
// the profile's slope. The bins of the frame the panorama does not yet hold are written with the
// corrected heading (so a turn extends the panorama from what it already holds).
//
// Parallax: a ridge D metres away moves by up to b / D rad in azimuth when the rover moves b
// metres, and the compass does not know D. Bins written more than max_baseline_m from the
// current position are not matched and are rewritten (0 = never): the heading then chains from
// panorama to panorama every max_baseline_m, with a parallax error up to max_baseline_m / D.
// (The simulator draws its mountain ring at infinity: no parallax there.)
//
// No fix ("no fix", valid = false) when fewer than min_columns_frac of the columns find a
// skyline that matches the panorama (whiteout: no contrast), when the best offset lies on the
// window's edge, or when a second minimum more than ambiguity_deg away is nearly as good.
// All buffers are sized at construction: update() does not allocate.

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

namespace snomote::vision {

struct SkylineCompassParams {
    // The camera: pinhole intrinsics, optical axis tilted down from the body's forward axis.
    double fx_px = 560.0, fy_px = 560.0, cx_px = 319.5, cy_px = 239.5;
    int width_px = 640, height_px = 480;
    double tilt_down_rad = 0.0;
    int column_step_px = 2;         // every n-th column is searched
    double min_elevation_deg = -0.5;  // the band the skyline is searched in (level elevation)
    double max_elevation_deg = 8.0;
    double min_step_gray = 10.0;    // sky-to-mountain step over 2 px, gray levels
    double bin_deg = 0.1;           // panorama azimuth bin
    double search_deg = 4.0;        // heading offsets tried around the filter's yaw, +-
    double min_columns_frac = 0.25;  // columns with a matching skyline for a fix
    double inlier_deg = 0.3;        // residual beyond which a column is an outlier
    double ambiguity_deg = 0.5;     // a second minimum farther than this and ...
    double ambiguity_ratio = 1.3;   // ... with a cost under this times the best: no fix
    double sigma_floor_deg = 0.02;  // the fix's sigma at least this
    double sigma_scale = 3.0;       // residual-based sigma times this (neighbouring columns correlate)
    double max_baseline_m = 0.0;    // parallax bound: bins written farther away are rewritten (0 = never)
};

struct CompassFix {
    bool valid = false;
    double yaw_rad = 0.0;    // the body's ENU yaw (ZYX, counter-clockwise from east)
    double sigma_rad = 0.0;
    int columns = 0;         // columns with a skyline in the band
    int matched = 0;         // of those, matched inliers at the fix
    double rms_deg = 0.0;    // inliers' residual RMS
    double offset_deg = 0.0;  // the fix less the prior yaw
    int written = 0;         // panorama bins written this frame
    // Why not valid (kFix when valid). kNoOverlap: the frame starts a new stretch of panorama.
    enum Reason : int {
        kFix = 0,
        kFewColumns,   // too few skyline columns (whiteout)
        kNoOverlap,    // too little overlap with the panorama
        kWindowEdge,   // the best offset on the search window's edge
        kAmbiguous,    // a second local minimum nearly as good
        kFewInliers,   // too few inliers after the refinement
        kReasonCount
    };
    Reason reason = kFix;
};

class SkylineCompass {
public:
    explicit SkylineCompass(const SkylineCompassParams& params);
    // `gray`: the raw frame (CV_8UC1, the params' size). roll/pitch/yaw: the filter's ENU body
    // attitude (ZYX); position: its ENU position (m). Returns this frame's result.
    const CompassFix& update(const cv::Mat& gray, double roll_rad, double pitch_rad, double yaw_rad,
                             const Eigen::Vector2d& position_m);
    void reset();
    const SkylineCompassParams& params() const { return p_; }
    int panoramaBins() const { return static_cast<int>(pano_el_.size()); }
    int filledBins() const;
    // The panorama's elevation (rad) of bin b (azimuth b * bin_deg), NaN = empty.
    float panoramaElevation(int b) const { return pano_el_[static_cast<size_t>(b)]; }
    // The profile of the last update: per searched column the skyline's azimuth relative to the
    // body heading and its elevation (rad; NaN = none in the band).
    const std::vector<float>& profileAzimuth() const { return az_; }
    const std::vector<float>& profileElevation() const { return el_; }

private:
    double panoAt(double az_rad, double& slope) const;  // NaN when not held (or too far)
    bool tooFar(size_t bin) const;  // written more than max_baseline_m from here
    double cost(double offset_rad, int& inliers) const;

    SkylineCompassParams p_;
    Eigen::Matrix3d r_body_cam_;
    std::vector<float> az_, el_;          // per searched column
    std::vector<float> pano_el_;          // per bin, rad (NaN = empty)
    std::vector<float> pano_x_, pano_y_;  // where each bin was written
    std::vector<double> costs_;           // per heading offset tried
    Eigen::Vector2d position_ = Eigen::Vector2d::Zero();  // this frame's
    double prior_yaw_ = 0.0;
    CompassFix fix_;
};

}  // namespace snomote::vision
