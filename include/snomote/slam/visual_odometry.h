#pragma once
// Frame-to-frame visual odometry with the metric scale of the known camera height
// (src/slam/README.md, branch vo14).
//
// Each frame's features are back-projected onto the ground plane under the rover (the body's
// z = 0 plane: the rover stands on the ground, so on a slope that plane is the slope, not the
// level one, and no attitude is needed), which gives metric 2-D points in the body frame. The
// previous frame's points are paired with the current frame's (by track id when both carry
// one, else the smallest Hamming distance inside a metric gate around the prior's prediction,
// mutual), and the body's motion between the two frames is estimated on the arc model of a
// vehicle that does not move sideways (the chord of a circular arc: distance d, turn yaw, the
// displacement d (cos yaw/2, sin yaw/2); Scaramuzza's 1-point model for wheeled vehicles):
// 1-point RANSAC (each hypothesis the arc through one pair, scored by truncated Mahalanobis
// residuals over all pairs), then Gauss-Newton in (d, yaw) on the inliers with each pair's
// full 2x2 covariance. That covariance is long along the ray (the range of a ground point at
// r from a camera h above the plane moves by (h^2 + r^2) / h per radian of depression angle,
// and more for the terrain's tilt against the rover's plane) and short across it (r times
// the bearing's pixel error), so distant points give the rotation by their bearings and near
// points the distance: the split between far field and near field is made by the weights,
// not by a hand-set range.
//
// Why this estimator: the essential matrix has no scale; a plane homography with an
// estimated normal needs 4 points and is ill-conditioned for a camera 0.45 m above the ground
// looking nearly along it. A free 2-D rigid transform (3 parameters, 2-point RANSAC) was the
// first version: on the simulator's frames it traded a sideways step against a rotation (the
// far points' bearings alone cannot tell them apart) and chose wrong consensus sets on most
// pairs (yaw sd 10 deg, src/slam/README.md, branch vo14); the arc model removes that freedom,
// its minimal set is one pair and every hypothesis costs one pass over the pairs.
//
// The ground model (ground_dof, branch voground15): the rover's plane is not the ground
// under the points where the ground bends, and the error follows the body's pitch change
// between the frames; with kBodyPitch | kCurveFromPitch that change is solved with the motion
// and the ground ahead bent by the curvature it implies (measured, off: src/slam/README.md).
//
// Memory: every buffer is sized by the constructor; update() allocates nothing.

#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "snomote/slam/camera_model.h"
#include "snomote/slam/types.h"

namespace snomote::slam {

struct VisualOdometryParams {
    int capacity = 600;             // features per frame, at most
    double min_range_m = 0.3;       // ground points nearer than this (or farther) are not used
    double max_range_m = 30.0;
    double pixel_sigma_px = 3.0;    // a corner's 1-sigma image error, frame pixels
    double tilt_sigma_rad = 0.02;   // terrain tilted against the rover's plane (common to a pair)
    double plane_sigma_rad = 0.003; // the rover's plane between two frames (independent)
    double gate_m = 0.5;            // pairing gate around the prior's prediction ...
    double gate_range_frac = 0.15;  // ... plus this fraction of the point's range
    int max_descriptor_distance = 80;
    double inlier_sigma = 3.0;      // RANSAC inlier: Mahalanobis radius of the pair's residual
    int ransac_iterations = 64;
    int min_inliers = 8;            // fewer: no fix
    int gauss_newton_iterations = 3;
    double lateral_sigma_m = 0.02;  // side slip off the arc per frame pair (added to dy)
    // A fix (and each RANSAC hypothesis) must lie within this of the prior: distance within
    // prior_gate_frac * prior + prior_gate_m, turn within prior_gate_frac * prior + the angle.
    double prior_gate_frac = 0.3, prior_gate_m = 0.05, prior_gate_yaw_rad = 0.035;
    uint64_t seed = 1;              // RANSAC's own generator (the filter's draws are untouched)
    // The ground model (src/slam/README.md, branch voground15). 0 = every point on its own
    // frame's body z = 0 plane, the two planes one (vo14). Otherwise the arc's solve is refined
    // with more unknowns (bit mask): kGroundPitch / kGroundRoll, the terrain under the points a
    // plane hinged at the previous body's origin and tilted against its z = 0 plane (a tilt
    // scales the far points' ranges more than the near ones'); kBodyPitch / kBodyRoll, the
    // body's pitch and roll change between the frames (the arc's chord dips by half the pitch
    // change; far points see it in their depression angles); kGroundCurve, that terrain bent
    // along x (z += curve x^2, no slope added at the origin); kCurveFromPitch (with kBodyPitch),
    // that curvature not free but the one the body's pitch change implies (-dpitch / 2 d: the
    // rover on ground of constant curvature). Each ray is re-intersected with
    // that plane in both frames; the new unknowns have zero-mean priors (ground_tilt_sigma_rad,
    // body_turn_sigma_rad) and the pair covariance's common term is scaled by ground_rel_scale.
    int ground_dof = 0;
    double ground_tilt_sigma_rad = 0.03;
    double body_turn_sigma_rad = 0.01;
    double ground_curve_sigma_per_m = 0.01;  // kGroundCurve's prior: z += curve x^2
    double ground_rel_scale = 1.0;
    int ground_iterations = 4;
};

// VisualOdometryParams::ground_dof bits.
inline constexpr int kGroundPitch = 1, kGroundRoll = 2, kBodyPitch = 4, kBodyRoll = 8, kGroundCurve = 16,
                     kCurveFromPitch = 32;

// A 2-D point on the ground plane in the body frame with its 2x2 covariance.
struct GroundPoint {
    Eigen::Vector2d p = Eigen::Vector2d::Zero();
    Eigen::Matrix2d cov = Eigen::Matrix2d::Identity();  // independent per frame
    double rel_sigma = 0.0;  // relative range error common to the pair's two frames
    Eigen::Vector2d origin = Eigen::Vector2d::Zero();  // the camera (the ray's origin)
    double height = 0.0;                               // the camera's height over z = 0
    // The unit ray through the pixel in the body frame (the ground model re-intersects it with
    // a tilted plane); zero = a point known in 3-D (no ground model).
    Eigen::Vector3d ray = Eigen::Vector3d::Zero();
};

// The body's motion from the previous frame to this one, in the previous frame's body axes:
// the new origin at (dx, dy), the new x axis turned by dyaw (counter-clockwise).
struct OdometryIncrement {
    bool valid = false;
    double dx_m = 0.0, dy_m = 0.0, dyaw_rad = 0.0;
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();  // (dx, dy, dyaw)
    int pairs = 0;    // paired ground points offered to RANSAC
    int inliers = 0;  // pairs the estimate explains
    // The ground model's other unknowns (zero when ground_dof leaves them out): the terrain's
    // tilt against the previous body's plane (z = ground_pitch x + ground_roll y) and the
    // body's pitch and roll change between the frames.
    double ground_pitch = 0.0, ground_roll = 0.0, dpitch_rad = 0.0, droll_rad = 0.0, ground_curve = 0.0;
};

// Back-projects pixel (u, v) onto the body's z = 0 plane through `camera`; false when the ray
// does not descend to it or the point's range is outside [min_range_m, max_range_m].
bool groundPoint(const CameraModel& camera, const VisualOdometryParams& p, double u_px, double v_px,
                 GroundPoint& out);

// The estimator on given pairs: a[i] in the previous body frame, b[i] in the current one
// (a = R(yaw) b + d (cos yaw/2, sin yaw/2)); prior_* (the commanded motion)
// starts each hypothesis' solve and bounds the plausible ones (prior_gate_*).
// `inlier` (n bytes, may be empty) receives 1 for the pairs kept. Allocation-free; rng_state
// is advanced when there are more pairs than ransac_iterations.
OdometryIncrement estimateIncrement(std::span<const GroundPoint> a, std::span<const GroundPoint> b,
                                    const VisualOdometryParams& p, double prior_d_m, double prior_yaw_rad,
                                    uint64_t& rng_state, std::span<uint8_t> inlier);

class VisualOdometry {
public:
    VisualOdometry(const VisualOdometryParams& params, const CameraModel& camera);

    // The new frame's features; `prior_*` is the expected motion since the last frame (the
    // commanded one) that centres the pairing gate. The first frame (or after reset()) gives
    // no fix. Hot path: allocation-free.
    const OdometryIncrement& update(std::span<const Observation> obs, double prior_dx_m,
                                    double prior_dyaw_rad);
    // Bench-only diagnostic, never the daemon's path: the same with each feature's true point
    // in the body frame (NaN = unknown) in place of its ground-plane intersection (whose
    // covariance it keeps), which isolates the plane model's share of the error.
    const OdometryIncrement& updateWithTruePoints(std::span<const Observation> obs,
                                                  std::span<const Eigen::Vector3f> body_points,
                                                  double prior_dx_m, double prior_dyaw_rad);
    void reset() { prev_n_ = 0; have_prev_ = false; }
    const OdometryIncrement& last() const { return last_; }
    const VisualOdometryParams& params() const { return p_; }

private:
    VisualOdometryParams p_;
    CameraModel camera_;
    uint64_t rng_ = 1;
    bool have_prev_ = false;
    // Ground points of the previous and current frame with their descriptors and track ids.
    struct Item {
        GroundPoint g;
        Descriptor d{};
        uint32_t track = 0;
        double range = 0.0;
    };
    std::vector<Item> prev_, cur_;
    int prev_n_ = 0;
    std::vector<int> best_of_cur_, best_d_prev_, pair_d_;
    std::vector<GroundPoint> pa_, pb_;
    std::vector<uint8_t> inlier_;
    OdometryIncrement last_;
};

}  // namespace snomote::slam
