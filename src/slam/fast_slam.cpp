#include "snomote/slam/fast_slam.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <GeographicLib/LocalCartesian.hpp>

#include "snomote/core/config.h"
#include "snomote/msg/gps_fix.h"
#include "snomote/slam/inverse_depth.h"
#include "snomote/slam/resample.h"

namespace snomote::slam {

namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr double kGravityMps2 = 9.80665;
constexpr int kDescriptorBits = 256;
constexpr int kCellPx = 32;  // feature grid cell: a gate a few pixels wide touches 1-4 cells
// Added to the proposal's prior covariance so a particle without pending motion noise (set by
// setParticle, two measurements in one tick) still has an invertible prior: it barely moves.
constexpr double kPriorFloor = 1e-10;

using Mat6 = Eigen::Matrix<double, 6, 6>;
using Vec6 = Eigen::Matrix<double, 6, 1>;

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
    Eigen::Matrix3d s;
    s << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
    return s;
}

// Hamming distance of two 256-bit descriptors, inline (SWAR): without a popcount instruction
// in the target's baseline (x86-64 without -mpopcnt) std::popcount is a libgcc call. The four
// words' per-byte counts (<= 8 each) are summed before the one horizontal add (bytes <= 32),
// which is folded to 16-bit lanes first so a distance of 256 cannot overflow a byte.
int hamming(const Descriptor& a, const Descriptor& b) {
    static_assert(sizeof(Descriptor) == 32);
    uint64_t acc = 0;
    for (size_t i = 0; i < a.size(); i += 8) {
        uint64_t x, y;
        std::memcpy(&x, a.data() + i, 8);
        std::memcpy(&y, b.data() + i, 8);
        x ^= y;
        x -= (x >> 1) & 0x5555555555555555ull;
        x = (x & 0x3333333333333333ull) + ((x >> 2) & 0x3333333333333333ull);
        acc += (x + (x >> 4)) & 0x0f0f0f0f0f0f0f0full;
    }
    acc = (acc & 0x00ff00ff00ff00ffull) + ((acc >> 8) & 0x00ff00ff00ff00ffull);
    return static_cast<int>((acc * 0x0001000100010001ull) >> 48);
}

// Innovation covariance of a landmark's predicted pixel: its own covariance through h, plus
// the pose's pending covariance through hx when `pose_cov` is given (the proposal absorbs it),
// plus the pixel noise. False when it is not positive definite; else s, its determinant and
// inverse.
bool innovationCovariance(const Eigen::Matrix<double, 2, 3>& h, const Eigen::Matrix3d& lm_cov,
                          const Eigen::Matrix<double, 2, 6>& hx, const Mat6* pose_cov,
                          double var_px, Eigen::Matrix2d& s, double& det, Eigen::Matrix2d& s_inv) {
    s = h * lm_cov * h.transpose();
    if (pose_cov) s += hx * *pose_cov * hx.transpose();
    s(0, 0) += var_px;
    s(1, 1) += var_px;
    det = s.determinant();
    if (!(det > 0.0)) return false;
    s_inv = s.inverse();
    return true;
}

// The pose's pending covariance in camera axes, prepared once per particle and frame for the
// association gate (GateView::project): with hc = R_cw (rho (x_a - p) + m) - rho R_cb t_b the
// landmark in camera axes and bc = hc + rho R_cb t_b, the pose Jacobian is
// hx = jp [-rho R_cw, [bc]x R_cb] (R [b]x = [R b]x R), so
// hx P hx^T = jp (rho^2 A - rho (B [bc]x^T + [bc]x B^T) + [bc]x C [bc]x^T) jp^T
// with A = R_cw P_pp R_cw^T, B = R_cw P_pt R_cb^T, C = R_cb P_tt R_cb^T: 3x3 blocks and the
// pinhole jp's four non-zeros instead of the 2x6 hx and its 2x6x6 product per landmark.
struct GateView {
    Eigen::Matrix3d a, b, c;
    Eigen::Vector3d tc;  // R_cb t_b
    bool with_pose = false;
};

GateView gateView(const CameraModel& cam, const PoseView& pv, const Eigen::Matrix<double, 6, 6>* pose_cov) {
    GateView g;
    g.tc = pv.r_cb * cam.t_body_m;
    if (pose_cov) {
        g.with_pose = true;
        g.a = pv.r_cw * pose_cov->topLeftCorner<3, 3>() * pv.r_cw.transpose();
        g.b = pv.r_cw * pose_cov->topRightCorner<3, 3>() * pv.r_cb.transpose();
        g.c = pv.r_cb * pose_cov->bottomRightCorner<3, 3>() * pv.r_cb.transpose();
    }
    return g;
}

// The association pass' projection: the pixel (eq. 39-41) and the innovation covariance of
// innovationCovariance(h, lm_cov, hx, pose_cov, var_px) without forming hx. False when the
// landmark is not in front of the camera, outside the image, or s is not positive definite.
bool projectForGate(const CameraModel& cam, const PoseView& pv, const GateView& gv,
                    const Landmark& lm, double var_px, Eigen::Vector2d& uv, Eigen::Matrix2d& s,
                    double& det, Eigen::Matrix2d& s_inv) {
    const double rho = lm.y[2];
    const Eigen::Vector3d b = pv.r_bw * (rho * (lm.anchor_m - pv.position_m) + lm.ray.col(2));
    const Eigen::Vector3d hc = pv.r_cb * (b - rho * cam.t_body_m);
    if (!(hc.z() > 1e-9 * hc.norm()) || !(hc.z() > 0.0)) return false;
    const double iz = 1.0 / hc.z();
    uv = Eigen::Vector2d(cam.fx_px * hc.x() * iz + cam.cx_px, cam.fy_px * hc.y() * iz + cam.cy_px);
    if (!cam.inImage(uv)) return false;
    // jp = [ja 0 jc; 0 jd je]
    const double ja = cam.fx_px * iz, jc = -cam.fx_px * hc.x() * iz * iz;
    const double jd = cam.fy_px * iz, je = -cam.fy_px * hc.y() * iz * iz;
    Eigen::Matrix<double, 2, 3> jr;
    jr.row(0) = ja * pv.r_cw.row(0) + jc * pv.r_cw.row(2);
    jr.row(1) = jd * pv.r_cw.row(1) + je * pv.r_cw.row(2);
    Eigen::Matrix<double, 2, 3> h;
    h.leftCols<2>().noalias() = jr * lm.ray.leftCols<2>();
    h.col(2).noalias() = jr * (lm.anchor_m - pv.x_c);
    const Eigen::Matrix<double, 2, 3> hp = h * lm.covariance;
    double s00 = hp.row(0).dot(h.row(0)) + var_px;
    double s01 = hp.row(0).dot(h.row(1));
    double s11 = hp.row(1).dot(h.row(1)) + var_px;
    if (gv.with_pose) {
        const Eigen::Vector3d bc = hc + rho * gv.tc;
        // k = [bc]x C [bc]x^T - rho (B [bc]x^T + [bc]x B^T) + rho^2 A; [bc]x^T v = v x bc.
        Eigen::Matrix3d sc;  // [bc]x C
        for (int j = 0; j < 3; ++j) sc.col(j) = bc.cross(gv.c.col(j));
        Eigen::Matrix3d bs;  // B [bc]x^T: row i = B.row(i) x ... ; (B [bc]x^T)^T = [bc]x B^T
        for (int i = 0; i < 3; ++i) bs.col(i) = bc.cross(gv.b.row(i).transpose());  // = ([bc]x B^T).col(i)
        // m = sc [bc]x^T + rho^2 A - rho (bs + bs^T), where (sc [bc]x^T)(i, j) = sc.row(i) . ([bc]x^T).col(j)
        Eigen::Matrix3d m;
        for (int i = 0; i < 3; ++i) m.row(i) = bc.cross(sc.row(i).transpose()).transpose();
        m += rho * rho * gv.a - rho * (bs + bs.transpose());
        s00 += ja * ja * m(0, 0) + 2.0 * ja * jc * m(0, 2) + jc * jc * m(2, 2);
        s01 += ja * jd * m(0, 1) + ja * je * m(0, 2) + jc * jd * m(2, 1) + jc * je * m(2, 2);
        s11 += jd * jd * m(1, 1) + 2.0 * jd * je * m(1, 2) + je * je * m(2, 2);
    }
    s << s00, s01, s01, s11;
    det = s00 * s11 - s01 * s01;
    if (!(det > 0.0)) return false;
    s_inv << s11 / det, -s01 / det, -s01 / det, s00 / det;
    return true;
}

Eigen::Vector2d pixel(const Observation& o) {
    return Eigen::Vector2d(static_cast<double>(o.u_px), static_cast<double>(o.v_px));
}

// Rotation vector of a unit quaternion (angle in [0, pi]).
Eigen::Vector3d rotationVector(Eigen::Quaterniond q) {
    if (q.w() < 0.0) q.coeffs() = -q.coeffs();
    const double n = q.vec().norm();
    if (n < 1e-12) return 2.0 * q.vec();
    return q.vec() * (2.0 * std::atan2(n, q.w()) / n);
}

Eigen::Quaterniond smallRotation(const Eigen::Vector3d& rv) {
    const double a = rv.norm();
    if (a < 1e-12) return Eigen::Quaterniond(1.0, 0.5 * rv.x(), 0.5 * rv.y(), 0.5 * rv.z()).normalized();
    return Eigen::Quaterniond(Eigen::AngleAxisd(a, rv / a));
}

// The pose moved by a (world position, body rotation vector) step.
Pose posePlus(const Pose& start, const Eigen::Matrix<double, 6, 1>& delta) {
    Pose at = start;
    at.position_m += delta.head<3>();
    at.orientation = (start.orientation * smallRotation(delta.tail<3>())).normalized();
    return at;
}

// The row of the ZYX yaw's rate in the body's angular rates: d yaw = e dtheta_body.
Eigen::RowVector3d yawRateRow(const Eigen::Vector3d& rpy) {
    const double cp = std::max(std::cos(std::clamp(rpy[1], -1.5, 1.5)), 1e-3);
    return Eigen::RowVector3d(0.0, std::sin(rpy[0]) / cp, std::cos(rpy[0]) / cp);
}

}  // namespace

Eigen::Vector3d rollPitchYaw(const Eigen::Quaterniond& q) {
    const Eigen::Matrix3d r = q.toRotationMatrix();
    const double pitch = std::asin(std::clamp(-r(2, 0), -1.0, 1.0));
    return Eigen::Vector3d(std::atan2(r(2, 1), r(2, 2)), pitch, std::atan2(r(1, 0), r(0, 0)));
}

FastSlamParams FastSlamParams::fromConfig(const core::Config& cfg) {
    const auto& s = cfg.slam;
    FastSlamParams p;
    p.particles = static_cast<int>(s.particles);
    p.max_active_landmarks = static_cast<int>(s.max_active_landmarks);
    p.max_new_landmarks_per_frame = static_cast<int>(s.max_new_landmarks_per_frame);
    p.max_observations = static_cast<int>(s.max_observations);
    p.seed = static_cast<uint64_t>(s.seed);
    p.resample_ess_frac = s.resample_ess_frac;
    p.max_log_weight_drop = s.max_log_weight_drop;
    p.optimal_proposal = s.optimal_proposal;
    p.proposal_iterations = static_cast<int>(s.proposal_iterations);
    p.proposal_sample_scale = s.proposal_sample_scale;
    p.proposal_min_landmark_updates = static_cast<int>(s.proposal_min_landmark_updates);
    p.huber_sigma = s.huber_sigma;
    p.max_frame_log_weight_drop = s.max_frame_log_weight_drop;
    p.frame_log_likelihood_divisor = s.frame_log_likelihood_divisor;
    p.frame_weight_reference_hz = s.frame_weight_reference_hz;
    p.proposal_min_step_mahalanobis2 = s.proposal_min_step_mahalanobis2;
    p.attitude_sigma_rad = s.accel_attitude_sigma_deg * kDegToRad;
    p.attitude_turn_compensation = s.accel_turn_compensation;
    p.p_new = s.p_new;
    p.p_missing = s.p_missing;
    // Corners found on pyramid level L (features.pyramid_level) come back in frame pixels with
    // 2^L times the error they have in the level's own pixels.
    p.pixel_sigma_px = s.pixel_sigma_px * static_cast<double>(int64_t{1} << cfg.features.pyramid_level);
    p.vo.pixel_sigma_px = p.pixel_sigma_px;
    p.gate_sigma = s.gate_sigma;
    p.max_descriptor_distance = static_cast<int>(s.max_descriptor_distance);
    p.descriptor_ratio = s.descriptor_ratio;
    p.consensus_gate_sigma = s.consensus_gate_sigma;
    p.consensus_rounds = static_cast<int>(s.consensus_rounds);
    p.consensus_reassociate = s.consensus_reassociate;
    p.descriptor_update = s.descriptor_update;
    p.associate_by_track = s.associate_by_track;
    p.track_fallback = s.track_fallback;
    p.consensus_max_descriptor_distance = static_cast<int>(s.consensus_max_descriptor_distance);
    p.speed_sigma_frac = s.speed_sigma_frac;
    p.speed_sigma_min_mps = s.speed_sigma_min_mps;
    p.speed_scale_sigma = s.speed_scale_sigma;
    p.map_offset_sigma_m_per_sqrt_s = s.map_offset_sigma_m_per_sqrt_s;
    p.map_offset_rate_sigma_mps_per_sqrt_s = s.map_offset_rate_sigma_mps_per_sqrt_s;
    p.map_z_rate_sigma_mps_per_sqrt_s = s.map_z_rate_sigma_mps_per_sqrt_s;
    p.speed_scale_sigma_per_sqrt_s = s.speed_scale_sigma_per_sqrt_s;
    p.frame_speed_scale_sigma = s.frame_speed_scale_sigma;
    p.frame_speed_scale_sigma_per_sqrt_s = s.frame_speed_scale_sigma_per_sqrt_s;
    p.map_scale_sigma_per_sqrt_s = s.map_scale_sigma_per_sqrt_s;
    p.map_yaw_sigma_rad_per_sqrt_s = s.map_yaw_sigma_deg_per_sqrt_s * kDegToRad;
    p.turn_rate_from_map_scale = s.turn_rate_from_map_scale;
    p.associate_oldest_first = s.associate_oldest_first;
    p.map_yaw_turn_sigma_rad_per_sqrt_rad = s.map_yaw_turn_sigma_deg_per_sqrt_rad * kDegToRad;
    p.yaw_rate_sigma_rps = s.yaw_rate_sigma_dps * kDegToRad;
    p.visual_odometry = s.visual_odometry;
    p.vo_sigma_scale = s.vo_sigma_scale;
    p.vo_yaw_only = s.vo_yaw_only;
    p.vo_scale_sigma = s.vo_scale_sigma;
    p.vo_yaw_bias_sigma_rad_per_m = s.vo_yaw_bias_sigma_deg_per_m * kDegToRad;
    p.vo_bias_length_m = s.vo_bias_length_m;
    p.vo.capacity = p.max_observations;
    p.vo.max_range_m = s.vo_max_range_m;
    p.vo.tilt_sigma_rad = s.vo_tilt_sigma_deg * kDegToRad;
    p.vo.ground_dof = static_cast<int>(s.vo_ground_dof);
    p.vo.max_descriptor_distance = p.max_descriptor_distance;
    p.vo.seed = p.seed * 0x9E3779B97F4A7C15ull + 1;
    p.position_sigma_m_per_sqrt_s = s.position_sigma_m_per_sqrt_s;
    p.z_sigma_m_per_sqrt_s = s.z_sigma_m_per_sqrt_s;
    p.tilt_sigma_rad_per_sqrt_s = s.tilt_sigma_deg_per_sqrt_s * kDegToRad;
    p.yaw_sigma_rad_per_sqrt_s = s.yaw_sigma_deg_per_sqrt_s * kDegToRad;
    p.camera = CameraModel::mounted(s.camera_fx_px, s.camera_fy_px, s.camera_cx_px,
                                    s.camera_cy_px, static_cast<int>(s.camera_width_px),
                                    static_cast<int>(s.camera_height_px), s.camera_forward_m,
                                    s.camera_up_m, s.camera_pitch_down_deg * kDegToRad);
    p.init_inverse_depth_sigma_frac = s.init_inverse_depth_sigma_frac;
    p.init_ground_tilt_sigma_rad = s.init_ground_tilt_sigma_deg * kDegToRad;
    p.infinity_inverse_depth_sigma_per_m = s.infinity_inverse_depth_sigma_per_m;
    p.max_init_depth_m = s.max_init_depth_m;
    p.cull_behind_m = s.cull_behind_m;
    p.max_missed_frames = static_cast<int>(s.max_missed_frames);
    p.converged_sigma_m = s.converged_sigma_m;
    p.gps_uere_m = s.gps_uere_m;
    p.origin_from_first_fix = s.origin_from_first_fix;
    p.origin_lat_deg = s.origin_lat_deg;
    p.origin_lon_deg = s.origin_lon_deg;
    p.origin_alt_m = s.origin_alt_m;
    return p;
}

FastSlam::FastSlam(const FastSlamParams& params)
    : params_(params),
      // Every live slot is held by some particle's table, so N * M slots always suffice; one
      // more covers the moment a copy-on-write holds both the original and its copy.
      pool_(static_cast<uint32_t>(params.particles) *
                static_cast<uint32_t>(params.max_active_landmarks) +
            1),
      rng_(params.seed) {
    const size_t n = static_cast<size_t>(params_.particles);
    const size_t m = static_cast<size_t>(params_.max_active_landmarks);
    for (int b = 0; b < 2; ++b) {
        particles_[b].resize(n);
        slot_refs_[b].resize(n * m);
    }
    log_w_.assign(n, 0.0);
    increments_.assign(n, 0.0);
    weights_.assign(n, 1.0 / static_cast<double>(n));
    ancestors_.assign(n, 0);
    twin_.assign(n, -1);
    lm_status_.assign(m, 0);
    const size_t k = static_cast<size_t>(params_.max_observations);
    obs_.resize(k);
    diag_range_in_.assign(k, std::numeric_limits<float>::quiet_NaN());
    diag_range_.assign(k, std::numeric_limits<float>::quiet_NaN());
    diag_point_in_.assign(k, Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN()));
    diag_point_.assign(k, Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN()));
    cell_items_.resize(k);
    taken_.assign(k, 0);
    reserved_.assign(k, 0);
    track_obs_.assign(m, -1);
    size_t table = 16;
    while (table < 2 * k) table *= 2;
    track_key_.assign(table, 0);
    track_index_.assign(table, -1);
    track_mask_ = static_cast<uint32_t>(table - 1);
    assoc_lm_.assign(m, 0);
    assoc_obs_.assign(m, 0);
    drop_.assign(m, 0);
    grid_cols_ = (params_.camera.width_px + kCellPx - 1) / kCellPx;
    grid_rows_ = (params_.camera.height_px + kCellPx - 1) / kCellPx;
    cell_start_.assign(static_cast<size_t>(grid_cols_ * grid_rows_) + 1, 0);
    enu_ = std::make_unique<GeographicLib::LocalCartesian>();
    if (!params_.origin_from_first_fix) {
        enu_->Reset(params_.origin_lat_deg, params_.origin_lon_deg, params_.origin_alt_m);
        enu_anchored_ = true;
    }
    last_ess_ = static_cast<double>(n);
    if (params_.visual_odometry) {
        VisualOdometryParams vp = params_.vo;
        vp.capacity = std::max(vp.capacity, params_.max_observations);
        vo_ = std::make_unique<VisualOdometry>(vp, params_.camera);
    }
}

FastSlam::~FastSlam() = default;

void FastSlam::reset(const Pose& pose, const Eigen::Matrix<double, 6, 1>& sigma) {
    // Only the current buffer holds references.
    for (int n = 0; n < params_.particles; ++n) {
        const SlotRef* refs = slots(cur_, n);
        for (int i = 0; i < particles_[cur_][n].count; ++i) pool_.release(refs[i].slot);
        particles_[0][n] = Particle{};
        particles_[1][n] = Particle{};
    }
    // With the map-frame filter on, the start's position uncertainty (and a small heading
    // uncertainty) belongs to the map frame, not to the particle spread: every particle builds
    // its map from the same start, so frames cannot tell the particles' absolute positions
    // apart, and the resampling after each frame would otherwise collapse the spread to a few
    // survivors and lose the uncertainty of a start from one fix (the daemon's case: the
    // estimate's sigma then claimed 1.5 m against 3.3 m of error). The frame's Kalman filter
    // carries it exactly and every later fix refines it.
    const bool in_frame = mapOffsetOn();
    const bool yaw_in_frame = in_frame && params_.map_yaw_sigma_rad_per_sqrt_s > 0.0 &&
                              sigma[5] <= kMaxFrameYawSigmaRad;
    Eigen::Matrix<double, 6, 1> spread = sigma;
    if (in_frame) spread.head<3>().setZero();
    if (yaw_in_frame) spread[5] = 0.0;
    for (int n = 0; n < params_.particles; ++n) {
        Particle& p = particles_[cur_][n];
        p.pose.position_m = pose.position_m;
        for (int a = 0; a < 3; ++a) p.pose.position_m[a] += spread[a] * normal_(rng_);
        // The first particle keeps the given pose exactly, so a perfect prior stays available.
        if (n == 0) p.pose.position_m = pose.position_m;
        Eigen::Vector3d rv(spread[3] * normal_(rng_), spread[4] * normal_(rng_),
                           spread[5] * normal_(rng_));
        if (n == 0) rv.setZero();
        p.pose.orientation = (pose.orientation * smallRotation(rv)).normalized();
        p.pending.setZero();
        p.frame_pose = p.pose;
        p.frame.setZero();
        p.frame_cov.setZero();
        p.z_offset.setZero();
        p.z_offset_cov.setZero();
        if (in_frame) {
            p.frame_cov(0, 0) = sigma[0] * sigma[0];
            p.frame_cov(1, 1) = sigma[1] * sigma[1];
            p.z_offset_cov(0, 0) = sigma[2] * sigma[2];
        }
        if (yaw_in_frame) p.frame_cov(5, 5) = sigma[5] * sigma[5];
        p.speed_scale = n == 0 ? 1.0 : 1.0 + params_.speed_scale_sigma * normal_(rng_);
        p.speed_scale_var = 0.0;
        if (frameSpeedScaleOn()) {
            p.speed_scale = 1.0;
            p.speed_scale_var = params_.frame_speed_scale_sigma * params_.frame_speed_scale_sigma;
        }
        p.vo_bias.setZero();
        if (voBiasOn()) {
            p.vo_bias[0] = params_.vo_scale_sigma * normal_(rng_);
            p.vo_bias[1] = params_.vo_yaw_bias_sigma_rad_per_m * normal_(rng_);
        }
        log_w_[n] = 0.0;
    }
    last_ess_ = params_.particles;
    frame_odometry_m_ = 0.0;
    frame_yaw_rad_ = 0.0;
    frame_interval_s_ = 0.0;
    if (vo_) vo_->reset();
    clearTwins();
    initialised_ = true;
}

void FastSlam::clearTwins() {
    std::fill(twin_.begin(), twin_.end(), -1);
    share_owner_ = -1;
}

bool FastSlam::predict(const Control& u, double dt) {
    if (!initialised_ || !(dt > 0.0) || !std::isfinite(dt) || !std::isfinite(u.speed_mps) ||
        !std::isfinite(u.yaw_rate_rps))
        return false;
    last_control_ = u;
    const double sq = std::sqrt(dt);
    // Per-particle draws: copies stop being copies.
    if (!params_.optimal_proposal || params_.speed_scale_sigma_per_sqrt_s > 0.0) clearTwins();
    const double sv = std::max(params_.speed_sigma_frac * std::abs(u.speed_mps),
                               params_.speed_sigma_min_mps);
    frame_odometry_m_ += u.speed_mps * dt;
    frame_yaw_rad_ += u.yaw_rate_rps * dt;
    frame_interval_s_ += dt;
    if (params_.optimal_proposal) {
        // FastSLAM 2.0: the mean motion now, its noise as the pose covariance the next
        // measurement's proposal starts from. Error state (dp world, dtheta body):
        // dp' = dp - v dt R [e_x]x dtheta + R e_x dt dv + slip, dtheta' = Exp(-rv) dtheta + ...
        const double w = u.yaw_rate_rps;
        const Eigen::Matrix3d r_step =
            Eigen::AngleAxisd(w * dt, Eigen::Vector3d::UnitZ()).toRotationMatrix();
        const double q_pos = params_.position_sigma_m_per_sqrt_s * params_.position_sigma_m_per_sqrt_s * dt;
        const double q_z = params_.z_sigma_m_per_sqrt_s * params_.z_sigma_m_per_sqrt_s * dt;
        const double q_tilt = params_.tilt_sigma_rad_per_sqrt_s * params_.tilt_sigma_rad_per_sqrt_s * dt;
        const double q_yaw = params_.yaw_sigma_rad_per_sqrt_s * params_.yaw_sigma_rad_per_sqrt_s * dt +
                             params_.yaw_rate_sigma_rps * params_.yaw_rate_sigma_rps * dt * dt;
        const double qo = params_.map_offset_sigma_m_per_sqrt_s * params_.map_offset_sigma_m_per_sqrt_s * dt;
        const double qr = params_.map_offset_rate_sigma_mps_per_sqrt_s *
                          params_.map_offset_rate_sigma_mps_per_sqrt_s * dt;
        const double qs = params_.map_scale_sigma_per_sqrt_s * params_.map_scale_sigma_per_sqrt_s * dt;
        const double qw = params_.map_yaw_sigma_rad_per_sqrt_s * params_.map_yaw_sigma_rad_per_sqrt_s * dt +
                          params_.map_yaw_turn_sigma_rad_per_sqrt_rad *
                              params_.map_yaw_turn_sigma_rad_per_sqrt_rad * std::abs(u.yaw_rate_rps * dt);
        const Vec6 frame_q = (Vec6() << qo, qo, qr, qr, qs, qw).finished();
        const double qrz = params_.map_z_rate_sigma_mps_per_sqrt_s < 0.0
                               ? qr
                               : params_.map_z_rate_sigma_mps_per_sqrt_s *
                                     params_.map_z_rate_sigma_mps_per_sqrt_s * dt;
        const bool scale_on = frameSpeedScaleOn();
        const bool turn_from_map = !scale_on && params_.turn_rate_from_map_scale && mapOffsetOn();
        const double qk = params_.frame_speed_scale_sigma_per_sqrt_s *
                          params_.frame_speed_scale_sigma_per_sqrt_s * dt;
        for (int n = 0; n < params_.particles; ++n) {
            Particle& p = particles_[cur_][n];
            const Eigen::Matrix3d r = p.pose.orientation.toRotationMatrix();
            const Eigen::Vector3d fwd = r.col(0);
            if (params_.speed_scale_sigma_per_sqrt_s > 0.0)
                p.speed_scale = std::clamp(
                    p.speed_scale + params_.speed_scale_sigma_per_sqrt_s * sq * normal_(rng_), 0.5, 1.5);
            const double v = u.speed_mps * p.speed_scale;
            // With the estimated speed ratio the turn rate is scaled like the speed.
            double wp = w;
            Eigen::Matrix3d r_step_p = r_step;
            double q_turn = 0.0;  // the ratio's uncertainty times this step's turn, squared
            if (scale_on) {
                p.speed_scale_var += qk;
                wp = w * p.speed_scale;
                r_step_p = Eigen::AngleAxisd(wp * dt, Eigen::Vector3d::UnitZ()).toRotationMatrix();
            } else if (turn_from_map && w != 0.0) {
                // ENU distance / map distance, clamped like the speed ratio.
                const double ratio = std::clamp(std::hypot(1.0 + p.frame[4], p.frame[5]), 0.5, 1.5);
                wp = w * ratio;
                q_turn = p.frame_cov(4, 4) * (w * dt) * (w * dt);
                r_step_p = Eigen::AngleAxisd(wp * dt, Eigen::Vector3d::UnitZ()).toRotationMatrix();
            }
            p.pose.position_m += fwd * (v * dt);
            p.pose.orientation =
                (p.pose.orientation * Eigen::Quaterniond(Eigen::AngleAxisd(wp * dt, Eigen::Vector3d::UnitZ())))
                    .normalized();
            Mat6 f = Mat6::Identity();
            f.topRightCorner<3, 3>() = -(v * dt) * r * skew(Eigen::Vector3d::UnitX());
            f.bottomRightCorner<3, 3>() = r_step_p.transpose();
            Mat6 pn = f * p.pending * f.transpose();
            pn.topLeftCorner<3, 3>() += (sv * sv * dt * dt) * fwd * fwd.transpose();
            pn(0, 0) += q_pos;
            pn(1, 1) += q_pos;
            pn(2, 2) += q_z;
            pn(3, 3) += q_tilt;
            pn(4, 4) += q_tilt;
            pn(5, 5) += q_yaw + q_turn;
            p.pending = 0.5 * (pn + pn.transpose());
            if (mapOffsetOn()) {
                // Horizontal frame (offset, rate, scale, yaw): the offset grows by the rate and
                // by the frame's scale and rotation of this step's map displacement d.
                const Eigen::Vector2d d = fwd.head<2>() * (v * dt);
                Eigen::Matrix<double, 6, 6> ff = Eigen::Matrix<double, 6, 6>::Identity();
                ff(0, 2) = ff(1, 3) = dt;
                ff(0, 4) = d.x();
                ff(1, 4) = d.y();
                ff(0, 5) = -d.y();
                ff(1, 5) = d.x();
                p.frame = ff * p.frame;
                Eigen::Matrix<double, 6, 6> fc = ff * p.frame_cov * ff.transpose();
                fc.diagonal() += frame_q;
                p.frame_cov = 0.5 * (fc + fc.transpose());
                p.z_offset[0] += p.z_offset[1] * dt;
                Eigen::Matrix2d& oc = p.z_offset_cov;
                // F = [1 dt; 0 1]
                const double p00 = oc(0, 0) + dt * (oc(0, 1) + oc(1, 0)) + dt * dt * oc(1, 1);
                const double p01 = oc(0, 1) + dt * oc(1, 1);
                oc << p00 + frame_q[0], p01, p01, oc(1, 1) + qrz;
            }
        }
        return true;
    }
    for (int n = 0; n < params_.particles; ++n) {
        Pose& pose = particles_[cur_][n].pose;
        // Eq. 35-38: the executed (v, omega) are the commanded ones plus Gaussian errors, the
        // pose adds slip and terrain-induced random walks.
        if (params_.speed_scale_sigma_per_sqrt_s > 0.0)
            particles_[cur_][n].speed_scale = std::clamp(
                particles_[cur_][n].speed_scale + params_.speed_scale_sigma_per_sqrt_s * sq * normal_(rng_),
                0.5, 1.5);
        const double v = u.speed_mps * particles_[cur_][n].speed_scale + sv * normal_(rng_);
        const double w = u.yaw_rate_rps + params_.yaw_rate_sigma_rps * normal_(rng_);
        const Eigen::Matrix3d r = pose.orientation.toRotationMatrix();
        pose.position_m += r.col(0) * (v * dt);
        pose.position_m.x() += params_.position_sigma_m_per_sqrt_s * sq * normal_(rng_);
        pose.position_m.y() += params_.position_sigma_m_per_sqrt_s * sq * normal_(rng_);
        pose.position_m.z() += params_.z_sigma_m_per_sqrt_s * sq * normal_(rng_);
        const Eigen::Vector3d rv(params_.tilt_sigma_rad_per_sqrt_s * sq * normal_(rng_),
                                 params_.tilt_sigma_rad_per_sqrt_s * sq * normal_(rng_),
                                 w * dt + params_.yaw_sigma_rad_per_sqrt_s * sq * normal_(rng_));
        pose.orientation = (pose.orientation * smallRotation(rv)).normalized();
    }
    return true;
}

void FastSlam::buildGrid(int count) {
    std::fill(cell_start_.begin(), cell_start_.end(), 0u);
    auto cellOf = [&](const Observation& o) {
        const int cx = std::clamp(static_cast<int>(o.u_px) / kCellPx, 0, grid_cols_ - 1);
        const int cy = std::clamp(static_cast<int>(o.v_px) / kCellPx, 0, grid_rows_ - 1);
        return static_cast<size_t>(cy * grid_cols_ + cx);
    };
    for (int k = 0; k < count; ++k) ++cell_start_[cellOf(obs_[k]) + 1];
    for (size_t c = 1; c < cell_start_.size(); ++c) cell_start_[c] += cell_start_[c - 1];
    // Fill using taken_ as a temporary cursor per cell would alias; walk cells instead.
    for (int k = 0; k < count; ++k) {
        const size_t c = cellOf(obs_[k]);
        cell_items_[cell_start_[c]++] = static_cast<uint32_t>(k);
    }
    // cell_start_[c] now holds the end of cell c; shift back to starts.
    for (size_t c = cell_start_.size() - 1; c > 0; --c) cell_start_[c] = cell_start_[c - 1];
    cell_start_[0] = 0;
}

bool FastSlam::observe(std::span<const Observation> features) {
    if (!initialised_) return false;
    int count = static_cast<int>(features.size());
    if (count > params_.max_observations) {
        counters_.observations_dropped += static_cast<uint64_t>(count - params_.max_observations);
        count = params_.max_observations;
    }
    int valid = 0;
    for (int k = 0; k < count; ++k) {
        const Observation& o = features[static_cast<size_t>(k)];
        if (!std::isfinite(o.u_px) || !std::isfinite(o.v_px)) {
            ++counters_.observations_dropped;
            continue;
        }
        if (diag_ranges_set_) diag_range_[static_cast<size_t>(valid)] = diag_range_in_[static_cast<size_t>(k)];
        if (diag_points_set_) diag_point_[static_cast<size_t>(valid)] = diag_point_in_[static_cast<size_t>(k)];
        obs_[valid++] = o;
    }
    count = valid;
    last_observations_ = count;
    // The visual odometry's bias states walk over the distance of this frame interval.
    if (voBiasOn()) propagateVoBias(std::abs(frame_odometry_m_));
    if (vo_) {
        // Visual odometry on the frame's features, the commanded motion as the gate's prior;
        // a fix moves and weights every particle's pending pose before the landmarks do.
        const OdometryIncrement& inc =
            vo_->update(std::span<const Observation>(obs_.data(), static_cast<size_t>(count)),
                        frame_odometry_m_, frame_yaw_rad_);
        if (inc.valid) {
            OdometryIncrement scaled = inc;
            scaled.cov *= params_.vo_sigma_scale * params_.vo_sigma_scale;
            if (params_.vo_yaw_only) {
                const double yaw_var = scaled.cov(2, 2);
                scaled.cov = Eigen::Vector3d(1e6, 1e6, yaw_var).asDiagonal();
            }
            observeOdometry(scaled);
        }
        frame_yaw_rad_ = 0.0;
    }
    buildGrid(count);
    if (params_.associate_by_track) {
        std::fill(track_key_.begin(), track_key_.end(), 0u);
        for (int k = 0; k < count; ++k) {
            const uint32_t id = obs_[static_cast<size_t>(k)].track_id;
            if (id == 0) continue;
            uint32_t h = (id * 0x9E3779B1u) & track_mask_;
            while (track_key_[h] != 0 && track_key_[h] != id) h = (h + 1) & track_mask_;
            track_key_[h] = id;
            track_index_[h] = k;
        }
    }
    share_owner_ = -1;
    for (int n = 0; n < params_.particles; ++n) observeParticle(n, count);
    diag_ranges_set_ = false;
    diag_points_set_ = false;
    frame_odometry_m_ = 0.0;
    for (int n = 0; n < params_.particles; ++n) particles_[cur_][n].frame_pose = particles_[cur_][n].pose;
    // Every particle drew its own pose sample.
    clearTwins();
    // Tempering: the frame's ~50 associations share the pose and map errors, so their joint
    // likelihood counts far fewer independent measurements than terms; dividing its log by
    // that number keeps one frame from selecting like a sure measurement.
    // And a frame soon after the last repeats most of its corners from nearly the same pose:
    // with frame_weight_reference_hz it counts as the fraction of a frame at that rate.
    double divisor = params_.frame_log_likelihood_divisor;
    if (params_.frame_weight_reference_hz > 0.0 && frame_interval_s_ > 0.0)
        divisor *= std::max(1.0, 1.0 / (frame_interval_s_ * params_.frame_weight_reference_hz));
    frame_interval_s_ = 0.0;
    if (divisor > 1.0) {
        const double inv = 1.0 / divisor;
        for (int n = 0; n < params_.particles; ++n) increments_[n] *= inv;
    }
    ++counters_.frames;
    const uint64_t resamples = counters_.resamples;
    finishUpdate(params_.max_frame_log_weight_drop);
    counters_.frame_resamples += counters_.resamples - resamples;
    return true;
}

void FastSlam::setDiagnosticTrueRanges(std::span<const float> range_m) {
    const size_t n = std::min(range_m.size(), diag_range_in_.size());
    std::copy_n(range_m.begin(), n, diag_range_in_.begin());
    std::fill(diag_range_in_.begin() + static_cast<std::ptrdiff_t>(n), diag_range_in_.end(),
              std::numeric_limits<float>::quiet_NaN());
    diag_ranges_set_ = true;
}

void FastSlam::setDiagnosticTruePoints(std::span<const Eigen::Vector3f> world_m, const Eigen::Vector3d& camera_m,
                                       double max_angle_rad) {
    diag_camera_m_ = camera_m;
    diag_cos_max_ = std::cos(max_angle_rad);
    const size_t n = std::min(world_m.size(), diag_point_in_.size());
    std::copy_n(world_m.begin(), n, diag_point_in_.begin());
    std::fill(diag_point_in_.begin() + static_cast<std::ptrdiff_t>(n), diag_point_in_.end(),
              Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN()));
    diag_points_set_ = true;
}

int FastSlam::findTrack(uint32_t id) const {
    uint32_t h = (id * 0x9E3779B1u) & track_mask_;
    while (track_key_[h] != 0) {
        if (track_key_[h] == id) return track_index_[h];
        h = (h + 1) & track_mask_;
    }
    return -1;
}

void FastSlam::reserveTracks(int n, uint32_t stamp) {
    const Particle& p = particles_[cur_][n];
    const SlotRef* refs = slots(cur_, n);
    for (int i = 0; i < p.count; ++i) {
        const uint32_t id = pool_[refs[i].slot].track_id;
        const int k = id != 0 ? findTrack(id) : -1;
        track_obs_[static_cast<size_t>(i)] = k;
        if (k >= 0) reserved_[static_cast<size_t>(k)] = stamp;
    }
}

FastSlam::GateMatch FastSlam::trackMatch(int k, const Eigen::Vector2d& uv, const Eigen::Matrix2d& s_inv,
                                         double g, uint32_t stamp) {
    GateMatch m;
    if (k < 0 || taken_[static_cast<size_t>(k)] == stamp) {
        ++counters_.track_lost;
        return m;
    }
    const Eigen::Vector2d nu = pixel(obs_[static_cast<size_t>(k)]) - uv;
    const double d2 = nu.dot(s_inv * nu);
    if (d2 > g * g) {  // the track slid off the landmark: missed, not re-matched
        ++counters_.track_gate_rejections;
        return m;
    }
    m.best = k;
    m.best_d2 = d2;
    ++counters_.track_associations;
    return m;
}

void FastSlam::removeLandmark(int n, int index) {
    Particle& p = particles_[cur_][n];
    SlotRef* refs = slots(cur_, n);
    pool_.release(refs[index].slot);
    refs[index] = refs[p.count - 1];
    --p.count;
}

FastSlam::GateMatch FastSlam::scanGate(const Eigen::Vector2d& uv, const Eigen::Matrix2d& s,
                                       const Eigen::Matrix2d& s_inv, double g,
                                       const Descriptor& descriptor, int max_distance,
                                       uint32_t stamp, const Eigen::Vector3f* oracle_tag) const {
    // Scan the grid cells the ellipse's bounding box touches, keep the candidate with the
    // smallest descriptor distance (ties: the nearer one) and the next best distance.
    const double g2 = g * g;
    const double hw = g * std::sqrt(s(0, 0)), hh = g * std::sqrt(s(1, 1));
    const int c0 = std::clamp(static_cast<int>((uv.x() - hw) / kCellPx), 0, grid_cols_ - 1);
    const int c1 = std::clamp(static_cast<int>((uv.x() + hw) / kCellPx), 0, grid_cols_ - 1);
    const int r0 = std::clamp(static_cast<int>((uv.y() - hh) / kCellPx), 0, grid_rows_ - 1);
    const int r1 = std::clamp(static_cast<int>((uv.y() + hh) / kCellPx), 0, grid_rows_ - 1);
    GateMatch m;
    m.best_dist = max_distance + 1;
    m.second_dist = kDescriptorBits + 1;
    for (int r = r0; r <= r1; ++r) {
        for (int c = c0; c <= c1; ++c) {
            const size_t cell = static_cast<size_t>(r * grid_cols_ + c);
            for (uint32_t it = cell_start_[cell]; it < cell_start_[cell + 1]; ++it) {
                const uint32_t k = cell_items_[it];
                if (taken_[k] == stamp || reserved_[k] == stamp) continue;
                const Eigen::Vector2d nu = pixel(obs_[k]) - uv;
                const double d2 = nu.dot(s_inv * nu);
                if (d2 > g2) continue;
                if (oracle_tag && !diagnosticSamePoint(*oracle_tag, k)) continue;  // bench oracle
                const int dist = hamming(obs_[k].descriptor, descriptor);
                if (dist < m.best_dist || (dist == m.best_dist && d2 < m.best_d2)) {
                    if (m.best >= 0) m.second_dist = std::min(m.second_dist, m.best_dist);
                    m.best = static_cast<int>(k);
                    m.best_dist = dist;
                    m.best_d2 = d2;
                } else {
                    m.second_dist = std::min(m.second_dist, dist);
                }
            }
        }
    }
    return m;
}

int FastSlam::associate(int n, const PoseView& pv, const Eigen::Vector3d& view,
                        const Eigen::Vector3d& cull_point, uint32_t stamp, double& logl) {
    Particle& p = particles_[cur_][n];
    SlotRef* refs = slots(cur_, n);
    const CameraModel& cam = params_.camera;
    const bool proposal = params_.optimal_proposal;
    const double var_px = params_.pixel_sigma_px * params_.pixel_sigma_px;
    const double g = params_.gate_sigma;
    const double log_missing = std::log(params_.p_missing);
    const double log_2pi = std::log(2.0 * std::numbers::pi);
    const GateView gv = gateView(cam, pv, proposal ? &p.pending : nullptr);
    int assoc = 0;
    // Association at the predicted pose. Removals are marked and done afterwards, so the
    // indices of the association list stay valid through the pose step.
    const bool oldest_first = params_.associate_oldest_first;
    const bool by_track = params_.associate_by_track;
    for (int pass = 0; pass < p.count; ++pass) {
        const int i = oldest_first ? pass : p.count - 1 - pass;
        drop_[i] = 0;
        lm_status_[i] = 0;
        const Landmark& lm = pool_[refs[i].slot];
        // Algorithm 2: a plane cull_behind_m behind the camera; points at infinity by their
        // direction alone.
        const Eigen::Vector3d m = lm.ray.col(2);
        const double ahead = lm.y[2] > 1e-9
                                 ? (lm.anchor_m + m / lm.y[2] - cull_point).dot(view)
                                 : m.dot(view);
        if (ahead < 0.0) {
            drop_[i] = 1;
            lm_status_[i] = 1;
            continue;
        }
        // Pixel and innovation covariance: landmark + pixel, and the pose's pending uncertainty
        // when the proposal will absorb it (the gate must hold the truth wherever the pose is).
        // Outside the image: not expected in this frame, neither observed nor missed.
        Eigen::Vector2d uv;
        Eigen::Matrix2d s, s_inv;
        double det = 0.0;
        if (!projectForGate(cam, pv, gv, lm, var_px, uv, s, det, s_inv)) continue;
        // 3-sigma gate (4.3.6): the candidate with the smallest descriptor distance; with
        // associate_by_track the feature of the landmark's own track if it lies in the gate.
        const bool own_track = by_track && lm.track_id != 0;
        const int track_k = own_track ? track_obs_[static_cast<size_t>(i)] : -1;
        GateMatch gm;
        if (own_track && (track_k >= 0 || !params_.track_fallback)) {
            gm = trackMatch(track_k, uv, s_inv, g, stamp);
        } else {
            if (own_track) ++counters_.track_lost;  // its track is gone: search by descriptor
            gm = scanGate(uv, s, s_inv, g, lm.descriptor, params_.max_descriptor_distance, stamp,
                          diagnosticOracleTag(lm));
        }
        const int best = gm.best, best_dist = gm.best_dist, second_dist = gm.second_dist;
        const double best_d2 = gm.best_d2;
        if (best >= 0 && params_.descriptor_ratio > 0.0 && second_dist <= kDescriptorBits &&
            best_dist > params_.descriptor_ratio * second_dist) {
            ++counters_.ambiguous_associations;
            continue;  // ambiguous: neither observed nor missed (status 0), the feature free
        }
        if (best < 0) {
            lm_status_[i] = 2;
            logl += log_missing;
            if (++refs[i].missed >= static_cast<uint32_t>(params_.max_missed_frames)) drop_[i] = 1;
            continue;
        }
        taken_[static_cast<size_t>(best)] = stamp;
        lm_status_[i] = 3;  // its missed counter is reset once the frame's consensus kept it
        assoc_lm_[assoc] = i;
        assoc_obs_[assoc] = best;
        ++assoc;
        if (!proposal) logl += -0.5 * best_d2 - log_2pi - 0.5 * std::log(det);  // eq. 47
    }
    return assoc;
}

int FastSlam::frameConsensus(int n, int assoc, uint32_t stamp, double& logl, PoseSolution& sol) {
    const Particle& p = particles_[cur_][n];
    SlotRef* refs = slots(cur_, n);
    const CameraModel& cam = params_.camera;
    const double var_px = params_.pixel_sigma_px * params_.pixel_sigma_px;
    const double g2 = params_.consensus_gate_sigma * params_.consensus_gate_sigma;
    const double log_missing = std::log(params_.p_missing);
    const uint32_t min_updates = static_cast<uint32_t>(std::max(params_.proposal_min_landmark_updates, 0));
    for (int round = 0; round < params_.consensus_rounds && assoc > 0; ++round) {
        // Every association's innovation at the frame's pose correction (the mode), in its own
        // ellipse without the pose's prior uncertainty: the associations that the common
        // correction does not explain are rejected, and the pose is solved again without them.
        const Pose at = posePlus(p.pose, sol.delta);
        const PoseView pv = poseView(cam, at.orientation.toRotationMatrix(), at.position_m);
        int kept = 0;
        for (int j = 0; j < assoc; ++j) {
            const int i = assoc_lm_[j];
            const int k = assoc_obs_[j];
            const Landmark& lm = pool_[refs[i].slot];
            bool keep = true;
            Eigen::Vector2d uv;
            Eigen::Matrix<double, 2, 3> h;
            Eigen::Matrix<double, 2, 6> hx;
            Eigen::Matrix2d s, s_inv;
            double det = 0.0;
            // Landmarks the pose step does not use (too young) are left to the EKF's own gate.
            if (lm.updates >= min_updates && predictInverseDepthFromView(cam, pv, lm.anchor_m, lm.y, lm.ray, uv, h, hx) &&
                innovationCovariance(h, lm.covariance, hx, nullptr, var_px, s, det, s_inv)) {
                const Eigen::Vector2d nu = pixel(obs_[static_cast<size_t>(k)]) - uv;
                keep = nu.dot(s_inv * nu) <= g2;
            }
            if (keep) {
                assoc_lm_[kept] = i;
                assoc_obs_[kept] = k;
                ++kept;
                continue;
            }
            // Rejected: the landmark counts as missed, its feature is free again (new landmark).
            taken_[static_cast<size_t>(k)] = stamp - 1u;
            lm_status_[i] = 2;
            logl += log_missing;
            if (++refs[i].missed >= static_cast<uint32_t>(params_.max_missed_frames)) drop_[i] = 1;
            ++counters_.consensus_rejections;
        }
        if (kept == assoc) break;
        assoc = kept;
        solvePose(n, assoc, sol);
    }
    if (!params_.consensus_reassociate) return assoc;
    // Landmarks in view without an association (missed in the gate or just rejected) look again
    // at the corrected pose, in their own ellipse at the consensus radius: the feature whose
    // descriptor lost to a wrong neighbour in the prior's wide gate can now be taken.
    const Pose at = posePlus(p.pose, sol.delta);
    const PoseView pv = poseView(cam, at.orientation.toRotationMatrix(), at.position_m);
    const GateView gv = gateView(cam, pv, nullptr);
    const int before = assoc;
    const int max_distance = params_.consensus_max_descriptor_distance > 0
                                 ? params_.consensus_max_descriptor_distance
                                 : params_.max_descriptor_distance;
    for (int i = p.count - 1; i >= 0; --i) {
        if (lm_status_[i] != 2) continue;
        const Landmark& lm = pool_[refs[i].slot];
        Eigen::Vector2d uv;
        Eigen::Matrix2d s, s_inv;
        double det = 0.0;
        if (!projectForGate(cam, pv, gv, lm, var_px, uv, s, det, s_inv)) continue;
        const GateMatch gm = scanGate(uv, s, s_inv, params_.consensus_gate_sigma, lm.descriptor, max_distance, stamp,
                                      diagnosticOracleTag(lm));
        if (gm.best < 0) continue;
        taken_[static_cast<size_t>(gm.best)] = stamp;
        lm_status_[i] = 3;
        drop_[i] = 0;
        logl -= log_missing;
        assoc_lm_[assoc] = i;
        assoc_obs_[assoc] = gm.best;
        ++assoc;
        ++counters_.consensus_reassociations;
    }
    if (assoc > before) solvePose(n, assoc, sol);
    return assoc;
}

bool FastSlam::diagnosticSamePoint(const Eigen::Vector3f& tag, size_t k) const {
    if (!diag_point_[k].allFinite()) return false;
    const Eigen::Vector3d a = tag.cast<double>() - diag_camera_m_;
    const Eigen::Vector3d b = diag_point_[k].cast<double>() - diag_camera_m_;
    return a.dot(b) >= diag_cos_max_ * a.norm() * b.norm();
}

void FastSlam::countDiagnosticAssociations(int n, int assoc) {
    const SlotRef* refs = slots(cur_, n);
    for (int j = 0; j < assoc; ++j) {
        const Landmark& lm = pool_[refs[assoc_lm_[j]].slot];
        const size_t k = static_cast<size_t>(assoc_obs_[j]);
        if (!lm.diag_point.allFinite() || !diag_point_[k].allFinite()) continue;
        ++counters_.diag_associations_checked;
        const bool wrong = !diagnosticSamePoint(lm.diag_point, k);
        if (wrong) ++counters_.diag_associations_wrong;
        if (lm.track_id != 0 && obs_[k].track_id == lm.track_id) {
            ++counters_.diag_track_associations_checked;
            if (wrong) ++counters_.diag_track_associations_wrong;
        }
    }
}

void FastSlam::observeParticle(int n, int count) {
    Particle& p = particles_[cur_][n];
    SlotRef* refs = slots(cur_, n);
    const CameraModel& cam = params_.camera;
    const bool proposal = params_.optimal_proposal;
    Eigen::Matrix3d r_wb = p.pose.orientation.toRotationMatrix();
    Eigen::Matrix3d r_wc = r_wb * cam.r_body_cam;
    Eigen::Vector3d x_c = p.pose.position_m + r_wb * cam.t_body_m;
    const Eigen::Vector3d view = r_wc.col(2);
    const Eigen::Vector3d cull_point = x_c - params_.cull_behind_m * view;  // algorithm 2
    PoseView pv = poseView(cam, r_wb, p.pose.position_m);

    if (++taken_stamp_ == 0) {  // wrapped: clear the marks once every 2^32 particle updates
        std::fill(taken_.begin(), taken_.end(), 0u);
        std::fill(reserved_.begin(), reserved_.end(), 0u);
        taken_stamp_ = 1;
    }
    const uint32_t stamp = taken_stamp_;
    if (params_.associate_by_track) reserveTracks(n, stamp);
    const double var_px = params_.pixel_sigma_px * params_.pixel_sigma_px;
    const double g2 = params_.gate_sigma * params_.gate_sigma;
    const double log_new = std::log(params_.p_new);
    double logl = 0.0;
    int assoc = 0;
    // An exact copy of the particle processed just before: same pose, pending covariance and
    // landmark slots (unchanged: the owner's updates copied them first), so the same
    // associations and the same pose solution; replay them.
    const bool twin = params_.share_duplicate_work && share_owner_ >= 0 && twin_[n] == share_owner_;
    if (twin) {
        ++counters_.shared_particle_updates;
        assoc = share_assoc_;
        logl = share_logl_;
        for (int i = p.count - 1; i >= 0; --i) {
            drop_[i] = 0;
            switch (lm_status_[i]) {
                case 1: drop_[i] = 1; break;
                case 2:
                    if (++refs[i].missed >= static_cast<uint32_t>(params_.max_missed_frames))
                        drop_[i] = 1;
                    break;
                case 3: refs[i].missed = 0; break;
                default: break;
            }
        }
        for (int j = 0; j < assoc; ++j) taken_[static_cast<size_t>(assoc_obs_[j])] = stamp;
    } else {
        assoc = associate(n, pv, view, cull_point, stamp, logl);
        if (proposal) {
            solvePose(n, assoc, share_solution_);
            if (params_.consensus_gate_sigma > 0.0)
                assoc = frameConsensus(n, assoc, stamp, logl, share_solution_);
        }
        for (int j = 0; j < assoc; ++j) refs[assoc_lm_[j]].missed = 0;
        if (diag_points_set_) countDiagnosticAssociations(n, assoc);
        share_owner_ = n;
        share_assoc_ = assoc;
        share_logl_ = logl;
    }

    if (proposal) {
        if (frameSpeedScaleOn()) updateSpeedScale(n, share_solution_);
        logl += samplePose(n, share_solution_);
        r_wb = p.pose.orientation.toRotationMatrix();
        r_wc = r_wb * cam.r_body_cam;
        x_c = p.pose.position_m + r_wb * cam.t_body_m;
        pv = poseView(cam, r_wb, p.pose.position_m);
    }

    // Landmark EKF updates (algorithm 1) at the particle's (sampled) pose.
    for (int j = 0; j < assoc; ++j) {
        const int i = assoc_lm_[j];
        const Landmark& lm = pool_[refs[i].slot];
        Eigen::Vector2d uv;
        Eigen::Matrix<double, 2, 3> h;
        Eigen::Matrix<double, 2, 6> hx;
        if (!predictInverseDepthFromView(cam, pv, lm.anchor_m, lm.y, lm.ray, uv, h, hx))
            continue;
        Eigen::Matrix2d s, s_inv;
        double det = 0.0;
        if (!innovationCovariance(h, lm.covariance, hx, nullptr, var_px, s, det, s_inv)) continue;
        const Eigen::Vector2d nu = pixel(obs_[static_cast<size_t>(assoc_obs_[j])]) - uv;
        // A match the pose step left far outside its ellipse is likely wrong: the landmark
        // keeps its estimate rather than being dragged onto it.
        if (proposal && nu.dot(s_inv * nu) > g2) continue;
        const uint32_t slot = pool_.makeUnique(refs[i].slot);
        if (slot == LandmarkPool::kNone) {
            ++counters_.pool_exhausted;
            continue;
        }
        refs[i].slot = slot;
        Landmark& w = pool_[slot];
        // P - K S K^T keeps P symmetric.
        const Eigen::Matrix<double, 3, 2> k = w.covariance * h.transpose() * s_inv;
        w.y += k * nu;
        if (w.y[2] < 0.0) w.y[2] = 0.0;  // a negative inverse depth is behind the anchor
        w.ray = rayBasis(w.y[0], w.y[1]);
        w.covariance -= k * s * k.transpose();
        w.covariance = 0.5 * (w.covariance + w.covariance.transpose()).eval();
        ++w.updates;
        if (params_.descriptor_update) w.descriptor = obs_[static_cast<size_t>(assoc_obs_[j])].descriptor;
        // A landmark matched by descriptor (its track gone) follows the matched feature's track.
        if (params_.associate_by_track) w.track_id = obs_[static_cast<size_t>(assoc_obs_[j])].track_id;
    }
    // Culled and long-missed landmarks leave. Oldest first: compacted in order, so the table
    // stays in creation order. Otherwise from the top, so the landmark swapped into a removed
    // index is one already kept.
    if (params_.associate_oldest_first) {
        int kept = 0;
        for (int i = 0; i < p.count; ++i) {
            if (drop_[i]) pool_.release(refs[i].slot);
            else refs[kept++] = refs[i];
        }
        p.count = kept;
    } else {
        for (int i = p.count - 1; i >= 0; --i)
            if (drop_[i]) removeLandmark(n, i);
    }

    // Unassociated features: p_new each; the first few become landmarks (eq. 42-46).
    LandmarkInitParams ip;
    ip.pixel_sigma_px = params_.pixel_sigma_px;
    ip.inverse_depth_sigma_frac = params_.init_inverse_depth_sigma_frac;
    ip.ground_tilt_sigma_rad = params_.init_ground_tilt_sigma_rad;
    ip.infinity_inverse_depth_sigma_per_m = params_.infinity_inverse_depth_sigma_per_m;
    ip.max_depth_m = params_.max_init_depth_m;
    int created = 0;
    for (int k = 0; k < count; ++k) {
        if (taken_[static_cast<size_t>(k)] == stamp) continue;
        // A feature a landmark's track holds (that landmark missed it: the track slid) is
        // neither new nor a second landmark of the same track.
        if (reserved_[static_cast<size_t>(k)] == stamp) continue;
        logl += log_new;
        if (created >= params_.max_new_landmarks_per_frame || p.count >= params_.max_active_landmarks)
            continue;
        const uint32_t slot = pool_.allocate();
        if (slot == LandmarkPool::kNone) {
            ++counters_.pool_exhausted;
            continue;
        }
        const LandmarkInit init = initialiseInverseDepth(
            cam, r_wc, x_c, pixel(obs_[static_cast<size_t>(k)]), p.pose.position_m,
            r_wb.col(2), ip);
        Landmark& lm = pool_[slot];
        lm.anchor_m = x_c;
        lm.y = init.y;
        lm.ray = init.ray;
        lm.covariance = init.covariance;
        if (diag_ranges_set_ && std::isfinite(diag_range_[static_cast<size_t>(k)]) &&
            diag_range_[static_cast<size_t>(k)] > 0.0f) {
            // Bench-only diagnostic (setDiagnosticTrueRanges): the true range, 2 % sigma.
            lm.y[2] = 1.0 / static_cast<double>(diag_range_[static_cast<size_t>(k)]);
            lm.covariance.row(2).setZero();
            lm.covariance.col(2).setZero();
            lm.covariance(2, 2) = std::pow(0.02 * lm.y[2], 2);
        }
        lm.descriptor = obs_[k].descriptor;
        lm.diag_point.setConstant(std::numeric_limits<float>::quiet_NaN());
        if (diag_points_set_) lm.diag_point = diag_point_[static_cast<size_t>(k)];
        lm.id = next_id_++;
        lm.updates = 0;
        lm.track_id = obs_[static_cast<size_t>(k)].track_id;
        refs[p.count].slot = slot;
        refs[p.count].missed = 0;
        ++p.count;
        ++created;
    }
    p.associations = assoc;
    p.created = created;
    increments_[n] = logl;
}

void FastSlam::solvePose(int n, int assoc, PoseSolution& out) {
    const Particle& p = particles_[cur_][n];
    const SlotRef* refs = slots(cur_, n);
    const CameraModel& cam = params_.camera;
    const double var_px = params_.pixel_sigma_px * params_.pixel_sigma_px;
    const double k_h = params_.huber_sigma;
    const double log_2pi = std::log(2.0 * std::numbers::pi);
    const uint32_t min_updates = static_cast<uint32_t>(std::max(params_.proposal_min_landmark_updates, 0));
    Mat6 prior = p.pending;
    prior.diagonal().array() += kPriorFloor;
    const Eigen::LDLT<Mat6> prior_ldlt(prior);
    const Mat6 prior_inv = prior_ldlt.solve(Mat6::Identity());
    const Pose& start = p.pose;
    Vec6 delta = Vec6::Zero();
    Mat6 a = prior_inv;
    double cost = 0.0, log_det_s = 0.0;
    // No pending noise (the pose was set, e.g. the bench's oracle): the pose is known, the
    // measurements only weight it.
    out.fixed = !(p.pending.trace() > 0.0);
    const int iterations = assoc > 0 ? (out.fixed ? 1 : std::max(params_.proposal_iterations, 1)) : 0;
    out.iterations = 0;
    for (int it = 0; it < iterations; ++it) {
        // Gauss-Newton (an iterated EKF in information form) on the pose error: prior
        // N(0, pending), each association a 2-D measurement with the landmark's covariance
        // in S, Huber-weighted.
        const Pose at = posePlus(start, delta);
        const PoseView pv = poseView(cam, at.orientation.toRotationMatrix(), at.position_m);
        a = prior_inv;
        Vec6 grad = -prior_inv * delta;
        cost = 0.5 * delta.dot(prior_inv * delta);
        log_det_s = 0.0;
        ++out.iterations;
        for (int j = 0; j < assoc; ++j) {
            const Landmark& lm = pool_[refs[assoc_lm_[j]].slot];
            if (lm.updates < min_updates) continue;
            Eigen::Vector2d uv;
            Eigen::Matrix<double, 2, 3> h;
            Eigen::Matrix<double, 2, 6> hx;
            if (!predictInverseDepthFromView(cam, pv, lm.anchor_m, lm.y, lm.ray, uv, h, hx))
                continue;
            // S = h P h^T + var I = C C^T (2x2 Cholesky): the whitened Jacobian u = C^-1 hx
            // and residual w = C^-1 r give hx^T S^-1 hx = u^T u, a rank-2 update of the lower
            // triangle (the only one LDLT / LLT read), and hx^T S^-1 r = u^T w.
            const Eigen::Matrix<double, 2, 3> hp = h * lm.covariance;
            const double s00 = hp.row(0).dot(h.row(0)) + var_px;
            const double s01 = hp.row(0).dot(h.row(1));
            const double s11 = hp.row(1).dot(h.row(1)) + var_px;
            if (!(s00 > 0.0)) continue;
            const double c00 = std::sqrt(s00), c10 = s01 / c00;
            const double c11sq = s11 - c10 * c10;
            if (!(c11sq > 0.0)) continue;
            const double c11 = std::sqrt(c11sq);
            const Eigen::Vector2d r = pixel(obs_[static_cast<size_t>(assoc_obs_[j])]) - uv;
            const double w0 = r.x() / c00, w1 = (r.y() - c10 * w0) / c11;
            Vec6 u0 = hx.row(0).transpose() / c00;
            Vec6 u1 = (hx.row(1).transpose() - c10 * u0) / c11;
            const double d2 = w0 * w0 + w1 * w1;
            double wgt = 1.0;
            if (d2 <= k_h * k_h) {
                cost += 0.5 * d2;
            } else {
                const double d = std::sqrt(d2);
                wgt = k_h / d;
                cost += k_h * d - 0.5 * k_h * k_h;
                const double sw = std::sqrt(wgt);
                u0 *= sw;
                u1 *= sw;
            }
            for (int c = 0; c < 6; ++c)
                for (int rr = c; rr < 6; ++rr) a(rr, c) += u0[rr] * u0[c] + u1[rr] * u1[c];
            const double sw2 = d2 <= k_h * k_h ? 1.0 : std::sqrt(wgt);
            grad.noalias() += sw2 * (u0 * w0 + u1 * w1);
            log_det_s += log_2pi + std::log(c00 * c11);
        }
        if (out.fixed) break;
        const Vec6 step = a.ldlt().solve(grad);
        if (!step.allFinite()) break;
        delta += step;
        // The quadratic model's value at the new point: the cost at the mode, without
        // another projection pass.
        const double decrease = grad.dot(step);  // = step^T A step
        cost -= 0.5 * decrease;
        if (decrease < params_.proposal_min_step_mahalanobis2) break;
    }
    counters_.proposal_iterations += static_cast<uint64_t>(out.iterations);
    out.delta = delta;
    out.cost = cost;
    out.log_det_s = log_det_s;
    out.log_det_pa = 0.0;
    out.factor_ok = false;
    if (out.fixed) return;
    const Eigen::LLT<Mat6> llt(a);
    if (llt.info() == Eigen::Success) {
        out.factor_ok = true;
        out.upper = llt.matrixU();
        // log det(P A) = log det P + log det A (Laplace approximation of the normaliser).
        const Eigen::Matrix<double, 6, 1> d = prior_ldlt.vectorD();
        for (int i = 0; i < 6; ++i) out.log_det_pa += std::log(std::max(d[i], 1e-300));
        for (int i = 0; i < 6; ++i) out.log_det_pa += 2.0 * std::log(out.upper(i, i));
    }
}

void FastSlam::updateSpeedScale(int n, const PoseSolution& sol) {
    Particle& p = particles_[cur_][n];
    // The pose step's along-track part is (k_true - k) D plus the prior's own along-track
    // noise (speed noise, slip walk, the last sample's error): H = D, R = that variance.
    const double d = frame_odometry_m_;
    if (sol.fixed || !sol.factor_ok || sol.iterations == 0 || !(std::abs(d) > 1e-3) ||
        !sol.delta.allFinite())
        return;
    const Eigen::Vector3d fwd = p.pose.orientation * Eigen::Vector3d::UnitX();
    const double along = fwd.dot(sol.delta.head<3>());
    constexpr double kAlongFloorM2 = 1e-4;  // (1 cm)^2: the last sample's own error
    const double r = fwd.dot(p.pending.topLeftCorner<3, 3>() * fwd) + kAlongFloorM2;
    const double s = d * d * p.speed_scale_var + r;
    const double k = p.speed_scale_var * d / s;
    p.speed_scale = std::clamp(p.speed_scale + k * along, 0.5, 1.5);
    p.speed_scale_var *= 1.0 - k * d;
}

double FastSlam::samplePose(int n, const PoseSolution& sol) {
    if (sol.fixed) return -sol.cost - sol.log_det_s;
    Particle& p = particles_[cur_][n];
    // Sample the pose from N(delta, A^-1): with A = U^T U, x = delta + U^-1 xi.
    Vec6 xi;
    for (int i = 0; i < 6; ++i) xi[i] = params_.proposal_sample_scale * normal_(rng_);
    Vec6 sample = sol.delta;
    if (sol.factor_ok) sample += sol.upper.triangularView<Eigen::Upper>().solve(xi);
    if (!sample.allFinite()) sample.setZero();
    const Pose start = p.pose;
    p.pose.position_m = start.position_m + sample.head<3>();
    p.pose.orientation = (start.orientation * smallRotation(sample.tail<3>())).normalized();
    p.pending.setZero();
    // Marginal likelihood of the frame's associations (the proposal's normaliser): the cost
    // at the mode (measurements + prior), the Gaussians' normalisers, the volume ratio.
    return -sol.cost - sol.log_det_s - 0.5 * sol.log_det_pa;
}

void FastSlam::finishUpdate(double max_log_weight_drop) {
    const int raised = addLogLikelihoods(log_w_, increments_, max_log_weight_drop);
    if (raised != 0) ++counters_.guarded_updates;
    last_ess_ = normaliseLogWeights(log_w_, weights_);
    if (last_ess_ < params_.resample_ess_frac * params_.particles) resample();
}

void FastSlam::resample() {
    normaliseLogWeights(log_w_, weights_);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    systematicResample(weights_, uniform(rng_), ancestors_);
    const int nxt = 1 - cur_;
    for (int j = 0; j < params_.particles; ++j) {
        const int a = static_cast<int>(ancestors_[j]);
        const Particle& src = particles_[cur_][a];
        particles_[nxt][j] = src;
        const SlotRef* from = slots(cur_, a);
        SlotRef* to = slots(nxt, j);
        std::copy(from, from + src.count, to);
        // The copy shares the ancestor's landmarks (copy on write), it does not clone them.
        for (int i = 0; i < src.count; ++i) pool_.retain(to[i].slot);
    }
    for (int n = 0; n < params_.particles; ++n) {
        const SlotRef* refs = slots(cur_, n);
        for (int i = 0; i < particles_[cur_][n].count; ++i) pool_.release(refs[i].slot);
        particles_[cur_][n].count = 0;
    }
    cur_ = nxt;
    // Copies of one ancestor are adjacent (the ancestors come out sorted): each points at the
    // first, whose frame work it can reuse until something is drawn for it.
    for (int j = 0; j < params_.particles; ++j)
        twin_[j] = j > 0 && ancestors_[j] == ancestors_[j - 1] ? (twin_[j - 1] >= 0 ? twin_[j - 1] : j - 1) : -1;
    share_owner_ = -1;
    std::fill(log_w_.begin(), log_w_.end(), 0.0);
    std::fill(weights_.begin(), weights_.end(), 1.0 / params_.particles);
    ++counters_.resamples;
}

bool FastSlam::fixToEnu(const msg::GpsFix& fix, Eigen::Vector3d& enu, Eigen::Vector3d& sigma) {
    if (fix.mode < 2 || !std::isfinite(fix.lat_deg) || !std::isfinite(fix.lon_deg) ||
        std::abs(fix.lat_deg) > 90.0 || std::abs(fix.lon_deg) > 180.0)
        return false;
    const bool has_h = fix.mode >= 3 && fix.has_alt && std::isfinite(fix.alt_m);
    // LocalCartesian wants height above the ellipsoid: MSL altitude plus geoid separation.
    const double h = has_h ? fix.alt_m + fix.geoid_sep_m : 0.0;
    if (!enu_anchored_) {
        enu_->Reset(fix.lat_deg, fix.lon_deg, h);
        enu_anchored_ = true;
    }
    enu_->Forward(fix.lat_deg, fix.lon_deg, h, enu.x(), enu.y(), enu.z());
    // Eq. 50: the driver's sigmas (GST), else DOP times the rated error.
    const double uere = params_.gps_uere_m;
    const double horiz = (fix.hdop > 0.0 ? fix.hdop : 1.0) * uere;
    sigma.x() = fix.sigma_east_m > 0.0 ? fix.sigma_east_m : horiz;
    sigma.y() = fix.sigma_north_m > 0.0 ? fix.sigma_north_m : horiz;
    // Without VDOP a vertical error 1.5 times the horizontal one is typical of GPS geometry.
    sigma.z() = fix.sigma_up_m > 0.0 ? fix.sigma_up_m
                                     : (fix.vdop > 0.0 ? fix.vdop * uere : 1.5 * horiz);
    if (!has_h) sigma.z() = 0.0;
    return true;
}

bool FastSlam::observeGps(const msg::GpsFix& fix) {
    Eigen::Vector3d enu, sigma;
    if (!fixToEnu(fix, enu, sigma)) {
        ++counters_.gps_rejected;
        return false;
    }
    return observeGpsEnu(enu, sigma);
}

bool FastSlam::observeGpsEnu(const Eigen::Vector3d& z, const Eigen::Vector3d& sigma) {
    if (!initialised_ || !z.allFinite() || !(sigma.x() > 0.0) || !(sigma.y() > 0.0)) {
        ++counters_.gps_rejected;
        return false;
    }
    const bool use_up = sigma.z() > 0.0;
    if (mapOffsetOn()) {
        // The fix measures pose + map offset. The pose's pending position noise (what no frame
        // has resolved since) moves into the offset's covariance, then one Kalman update per
        // axis of (offset, rate); the particle is weighted by the innovation's likelihood.
        const Eigen::Vector3d r2(sigma.x() * sigma.x(), sigma.y() * sigma.y(), sigma.z() * sigma.z());
        for (int n = 0; n < params_.particles; ++n) {
            Particle& p = particles_[cur_][n];
            double logl = 0.0;
            // Horizontal: a 2-D measurement of the frame's offset (the scale and yaw follow
            // through their covariance with it, built up by the displacements).
            Eigen::Matrix<double, 6, 6>& c = p.frame_cov;
            c.topLeftCorner<2, 2>() += p.pending.topLeftCorner<2, 2>();
            const Eigen::Vector2d nu = z.head<2>() - p.pose.position_m.head<2>() - p.frame.head<2>();
            Eigen::Matrix2d s = c.topLeftCorner<2, 2>();
            s(0, 0) += r2.x();
            s(1, 1) += r2.y();
            const Eigen::Matrix2d s_inv = s.inverse();
            const Eigen::Matrix<double, 6, 2> k = c.leftCols<2>() * s_inv;
            p.frame += k * nu;
            Eigen::Matrix<double, 6, 6> post = c - k * c.topRows<2>();
            c = 0.5 * (post + post.transpose());
            logl += -0.5 * nu.dot(s_inv * nu) - 0.5 * std::log(s.determinant());
            Eigen::Matrix2d& oc = p.z_offset_cov;
            oc(0, 0) += p.pending(2, 2);
            if (use_up) {
                const double nz = z.z() - p.pose.position_m.z() - p.z_offset[0];
                const double sz = oc(0, 0) + r2.z();
                const Eigen::Vector2d kz = oc.col(0) / sz;
                p.z_offset += kz * nz;
                oc -= kz * kz.transpose() * sz;
                oc = 0.5 * (oc + oc.transpose()).eval();
                logl += -0.5 * nz * nz / sz - 0.5 * std::log(sz);
            }
            p.pending.topRows<3>().setZero();
            p.pending.leftCols<3>().setZero();
            increments_[n] = logl;
        }
        ++counters_.gps_updates;
        finishUpdate(params_.max_log_weight_drop);
        return true;
    }
    if (params_.optimal_proposal) {
        // FastSLAM 2.0 with a linear measurement: the exact proposal. Each particle's pending
        // motion covariance P and the fix give S = P_pp + R, the pose moves by K nu, is
        // sampled from P - K S K^T and weighted by N(nu; 0, S) (eq. 48-49 with the pose
        // uncertainty added). Without a height the vertical variance is so large that the
        // fix says nothing about it; log det S then carries a constant every particle shares.
        Eigen::Matrix3d r = Eigen::Vector3d(sigma.x() * sigma.x(), sigma.y() * sigma.y(),
                                            use_up ? sigma.z() * sigma.z() : 1e12)
                                .asDiagonal();
        clearTwins();  // each particle draws its own sample
        for (int n = 0; n < params_.particles; ++n) {
            Particle& p = particles_[cur_][n];
            const Eigen::Vector3d nu = z - p.pose.position_m;
            const Eigen::Matrix3d s = p.pending.topLeftCorner<3, 3>() + r;
            const Eigen::LDLT<Eigen::Matrix3d> s_ldlt(s);
            const Eigen::Matrix<double, 6, 3> k =
                s_ldlt.solve(p.pending.topRows<3>()).transpose();  // P H^T S^-1
            Mat6 post = p.pending - k * s * k.transpose();
            post = 0.5 * (post + post.transpose()).eval();
            Vec6 d = k * nu;
            const Eigen::LDLT<Mat6> post_ldlt(post);
            Vec6 xi;
            for (int i = 0; i < 6; ++i)
                xi[i] = std::sqrt(std::max(post_ldlt.vectorD()[i], 0.0)) * normal_(rng_);
            const Vec6 lxi = post_ldlt.matrixL() * xi;
            const Vec6 pxi = post_ldlt.transpositionsP().transpose() * lxi;
            d += pxi;
            if (d.allFinite()) {
                p.pose = posePlus(p.pose, d);
            }
            p.pending.setZero();
            double log_det = 0.0;
            for (int i = 0; i < 3; ++i) log_det += std::log(std::max(s_ldlt.vectorD()[i], 1e-300));
            increments_[n] = -0.5 * nu.dot(s_ldlt.solve(nu)) - 0.5 * log_det;
        }
        ++counters_.gps_updates;
        finishUpdate(params_.max_log_weight_drop);
        return true;
    }
    for (int n = 0; n < params_.particles; ++n) {
        // Eq. 48-49: Gaussian of the particle position against the fix; the normaliser is the
        // same for every particle and drops out.
        const Eigen::Vector3d dx = particles_[cur_][n].pose.position_m - z;
        double q = dx.x() * dx.x() / (sigma.x() * sigma.x()) +
                   dx.y() * dx.y() / (sigma.y() * sigma.y());
        if (use_up) q += dx.z() * dx.z() / (sigma.z() * sigma.z());
        increments_[n] = -0.5 * q;
    }
    ++counters_.gps_updates;
    finishUpdate(params_.max_log_weight_drop);
    return true;
}

bool FastSlam::observeAttitude(double roll, double pitch, double sigma) {
    if (!initialised_ || !std::isfinite(roll) || !std::isfinite(pitch) || !(sigma > 0.0) ||
        !std::isfinite(sigma))
        return false;
    if (params_.attitude_turn_compensation) {
        // The specific force's direction from (roll, pitch) as attitudeFromAccel measured it,
        // scaled to its norm with a lateral acceleration c (in g), minus that acceleration:
        // f = up_body + (0, c, 0), |f|^2 ~ 1 + c^2 (the longitudinal part is small at steady
        // speed and not known here).
        const double c = last_control_.speed_mps * last_control_.yaw_rate_rps / kGravityMps2;
        if (std::isfinite(c) && c != 0.0) {
            const double norm = std::sqrt(1.0 + c * c);
            const double fx = -std::sin(pitch) * norm;
            const double fy = std::cos(pitch) * std::sin(roll) * norm - c;
            const double fz = std::cos(pitch) * std::cos(roll) * norm;
            roll = std::atan2(fy, fz);
            pitch = std::asin(std::clamp(-fx / std::sqrt(fx * fx + fy * fy + fz * fz), -1.0, 1.0));
        }
    }
    const double var = sigma * sigma;
    for (int n = 0; n < params_.particles; ++n) {
        Particle& p = particles_[cur_][n];
        const Eigen::Vector3d rpy = rollPitchYaw(p.pose.orientation);
        const Eigen::Vector2d nu(std::remainder(roll - rpy[0], 2.0 * std::numbers::pi),
                                 std::remainder(pitch - rpy[1], 2.0 * std::numbers::pi));
        // ZYX Euler rates from body angular rates: d(roll, pitch) = E dtheta_body, its rows
        // for roll and pitch (yaw, a rotation about the vertical, is the null space).
        const double sr = std::sin(rpy[0]), cr = std::cos(rpy[0]);
        const double tp = std::tan(std::clamp(rpy[1], -1.5, 1.5));
        Eigen::Matrix<double, 2, 3> e;
        e << 1.0, sr * tp, cr * tp, 0.0, cr, -sr;
        if (!params_.optimal_proposal) {
            // The pose was sampled by the motion model: weight only (eq. 48-49's analogue).
            increments_[n] = -0.5 * nu.squaredNorm() / var;
            continue;
        }
        const Mat6& pc = p.pending;
        Eigen::Matrix2d s = e * pc.bottomRightCorner<3, 3>() * e.transpose();
        s(0, 0) += var;
        s(1, 1) += var;
        const Eigen::Matrix2d s_inv = s.inverse();
        const Eigen::Matrix<double, 6, 2> pht = pc.rightCols<3>() * e.transpose();  // P H^T
        Eigen::Matrix<double, 6, 2> k = pht * s_inv;
        // Gravity says nothing about the heading: the rotation part of the correction is
        // projected off the vertical (u, in body axes), else the motion model's large body-z
        // (yaw-rate) variance would let the accelerometer's noise turn the heading whenever
        // the rover is tilted. Posterior for this gain in the Joseph form.
        const Eigen::Vector3d up = p.pose.orientation.conjugate() * Eigen::Vector3d::UnitZ();
        k.bottomRows<3>() -= up * (up.transpose() * k.bottomRows<3>());
        const Vec6 d = k * nu;
        if (d.allFinite()) {
            p.pose = posePlus(p.pose, d);
            const Mat6 khp = k * pht.transpose();
            Mat6 post = pc - khp - khp.transpose() + k * s * k.transpose();
            p.pending = 0.5 * (post + post.transpose());
        }
        increments_[n] = -0.5 * nu.dot(s_inv * nu) - 0.5 * std::log(s.determinant());
    }
    ++counters_.attitude_updates;
    finishUpdate(params_.max_log_weight_drop);
    return true;
}

bool FastSlam::observeHeading(double yaw, double sigma) {
    if (!initialised_ || !std::isfinite(yaw) || !(sigma > 0.0) || !std::isfinite(sigma)) return false;
    const double var = sigma * sigma;
    const bool in_frame = mapOffsetOn();
    for (int n = 0; n < params_.particles; ++n) {
        Particle& p = particles_[cur_][n];
        const Eigen::Vector3d rpy = rollPitchYaw(p.pose.orientation);
        const Eigen::RowVector3d e = yawRateRow(rpy);
        const Mat6& pc = p.pending;
        const double pose_var = params_.optimal_proposal ? (e * pc.bottomRightCorner<3, 3>() * e.transpose())(0, 0) : 0.0;
        if (in_frame) {
            // ENU yaw = map yaw + atan2(f5, 1 + f4).
            const double a = 1.0 + p.frame[4], b = p.frame[5];
            const double n2 = a * a + b * b;
            const double nu = std::remainder(yaw - rpy[2] - std::atan2(b, a), 2.0 * std::numbers::pi);
            Eigen::Matrix<double, 6, 6>& c = p.frame_cov;
            Eigen::Matrix<double, 1, 6> h = Eigen::Matrix<double, 1, 6>::Zero();
            h[4] = -b / n2;
            h[5] = a / n2;
            const Eigen::Matrix<double, 6, 1> ch = c * h.transpose();
            const double s = (h * ch)(0, 0) + pose_var + var;
            const Eigen::Matrix<double, 6, 1> k = ch / s;
            p.frame += k * nu;
            const Eigen::Matrix<double, 6, 6> post = c - k * ch.transpose();
            c = 0.5 * (post + post.transpose());
            increments_[n] = -0.5 * nu * nu / s - 0.5 * std::log(s);
            continue;
        }
        const double nu = std::remainder(yaw - rpy[2], 2.0 * std::numbers::pi);
        if (!params_.optimal_proposal) {
            increments_[n] = -0.5 * nu * nu / var;
            continue;
        }
        const double s = pose_var + var;
        const Vec6 pht = pc.rightCols<3>() * e.transpose();  // P H^T
        const Vec6 k = pht / s;
        const Vec6 d = k * nu;
        if (d.allFinite()) {
            p.pose = posePlus(p.pose, d);
            const Mat6 post = pc - k * pht.transpose();
            p.pending = 0.5 * (post + post.transpose());
        }
        increments_[n] = -0.5 * nu * nu / s - 0.5 * std::log(s);
    }
    ++counters_.heading_updates;
    finishUpdate(params_.max_log_weight_drop);
    return true;
}

void FastSlam::propagateVoBias(double distance_m) {
    // First-order Gauss-Markov over the distance: b' = a b + sqrt(1 - a^2) sigma N(0, 1).
    const double a = std::exp(-distance_m / std::max(1e-6, params_.vo_bias_length_m));
    const double w = std::sqrt(std::max(0.0, 1.0 - a * a));
    for (int n = 0; n < params_.particles; ++n) {
        Eigen::Vector2d& b = particles_[cur_][n].vo_bias;
        b[0] = std::clamp(a * b[0] + w * params_.vo_scale_sigma * normal_(rng_), -0.5, 0.5);
        b[1] = a * b[1] + w * params_.vo_yaw_bias_sigma_rad_per_m * normal_(rng_);
    }
    clearTwins();  // each particle drew its own
}

bool FastSlam::observeOdometry(const OdometryIncrement& inc) {
    if (!initialised_ || !inc.valid || !std::isfinite(inc.dx_m) || !std::isfinite(inc.dy_m) ||
        !std::isfinite(inc.dyaw_rad) || !inc.cov.allFinite())
        return false;
    const Eigen::Matrix3d r_cov = 0.5 * (inc.cov + inc.cov.transpose());
    if (Eigen::LLT<Eigen::Matrix3d>(r_cov).info() != Eigen::Success) return false;
    for (int n = 0; n < params_.particles; ++n) {
        Particle& p = particles_[cur_][n];
        const Eigen::Matrix3d r1t = p.frame_pose.orientation.toRotationMatrix().transpose();
        const Eigen::Vector3d rel = r1t * (p.pose.position_m - p.frame_pose.position_m);
        const Eigen::Vector3d rpy = rollPitchYaw(p.frame_pose.orientation.conjugate() * p.pose.orientation);
        // The pair measures ((1 + s) rel_xy, rel_yaw + b |rel_xy|) with this particle's
        // visual-odometry bias (s, b); both are exactly 0 unless vo_scale_sigma or
        // vo_yaw_bias_sigma_rad_per_m is set, which leaves the plain measurement to the bit.
        const double scale = 1.0 + p.vo_bias[0];
        const Eigen::Vector3d nu(
            inc.dx_m - scale * rel.x(), inc.dy_m - scale * rel.y(),
            std::remainder(inc.dyaw_rad - rpy[2] - p.vo_bias[1] * std::hypot(rel.x(), rel.y()),
                           2.0 * std::numbers::pi));
        // H: the position rows in the last frame's body axes (dp world), the relative yaw's
        // ZYX rate from the current body's angular error.
        Eigen::Matrix<double, 3, 6> h = Eigen::Matrix<double, 3, 6>::Zero();
        h.block<2, 3>(0, 0) = scale * r1t.topRows<2>();
        h.block<1, 3>(2, 3) = yawRateRow(rpy);
        if (!params_.optimal_proposal) {
            increments_[n] = -0.5 * nu.dot(r_cov.ldlt().solve(nu));
            continue;
        }
        const Mat6& pc = p.pending;
        const Eigen::Matrix<double, 6, 3> pht = pc * h.transpose();
        const Eigen::Matrix3d s = h * pht + r_cov;
        const Eigen::Matrix3d s_inv = s.inverse();
        const Eigen::Matrix<double, 6, 3> k = pht * s_inv;
        const Vec6 d = k * nu;
        if (d.allFinite()) {
            p.pose = posePlus(p.pose, d);
            const Mat6 post = pc - k * pht.transpose();
            p.pending = 0.5 * (post + post.transpose());
        }
        increments_[n] = -0.5 * nu.dot(s_inv * nu) - 0.5 * std::log(s.determinant());
    }
    ++counters_.odometry_updates;
    finishUpdate(params_.max_log_weight_drop);
    return true;
}

int FastSlam::bestParticle() const {
    int best = 0;
    for (int n = 1; n < params_.particles; ++n)
        if (log_w_[n] > log_w_[best]) best = n;
    return best;
}

Pose FastSlam::enuPose(const Particle& p) {
    Pose e;
    e.position_m = p.pose.position_m + enuOffset(p);
    e.orientation = p.pose.orientation;
    const double yaw = frameYaw(p);
    if (yaw != 0.0)
        e.orientation = (Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ())) *
                         p.pose.orientation)
                            .normalized();
    return e;
}

Estimate FastSlam::estimate() const {
    Estimate e;
    const int best = bestParticle();
    e.best = enuPose(particles_[cur_][best]);
    double top = log_w_[best], sum = 0.0;
    for (int n = 0; n < params_.particles; ++n) sum += std::exp(log_w_[n] - top);
    Eigen::Vector3d mean_p = Eigen::Vector3d::Zero();
    Eigen::Vector4d mean_q = Eigen::Vector4d::Zero();
    const Eigen::Vector4d ref = e.best.orientation.coeffs();
    for (int n = 0; n < params_.particles; ++n) {
        const double w = std::exp(log_w_[n] - top) / sum;
        const Pose pose = enuPose(particles_[cur_][n]);
        mean_p += w * pose.position_m;
        const Eigen::Vector4d q = pose.orientation.coeffs();
        mean_q += (q.dot(ref) < 0.0 ? -w : w) * q;
    }
    e.mean.position_m = mean_p;
    e.mean.orientation = Eigen::Quaterniond(mean_q[3], mean_q[0], mean_q[1], mean_q[2]).normalized();
    const Eigen::Quaterniond inv = e.mean.orientation.conjugate();
    for (int n = 0; n < params_.particles; ++n) {
        const double w = std::exp(log_w_[n] - top) / sum;
        const Particle& pp = particles_[cur_][n];
        const Pose pose = enuPose(pp);
        Eigen::Matrix<double, 6, 1> d;
        d.head<3>() = pose.position_m - mean_p;
        d.tail<3>() = rotationVector(inv * pose.orientation);
        // The spread of the particles and, with the proposal, the motion noise each has
        // accumulated since its last measurement (not yet drawn into the spread), and the
        // map frame's own uncertainty (its yaw about the vertical: about body z on a rover).
        e.covariance += w * (d * d.transpose() + pp.pending);
        e.covariance.topLeftCorner<2, 2>() += w * pp.frame_cov.topLeftCorner<2, 2>();
        e.covariance(2, 2) += w * pp.z_offset_cov(0, 0);
        e.covariance(5, 5) += w * pp.frame_cov(5, 5);
    }
    return e;
}

Health FastSlam::health() const {
    Health h = counters_;
    const int best = bestParticle();
    const Particle& p = particles_[cur_][best];
    h.ess = last_ess_;
    h.particles = params_.particles;
    h.active_landmarks = p.count;
    h.associations = p.associations;
    h.new_landmarks = p.created;
    h.observations = last_observations_;
    h.pool_used = static_cast<int>(pool_.used());
    h.pool_capacity = static_cast<int>(pool_.capacity());
    return h;
}

size_t FastSlam::exportConverged(std::span<ExportedLandmark> out) const {
    const int best = bestParticle();
    const Particle& p = particles_[cur_][best];
    const SlotRef* refs = slots(cur_, best);
    size_t written = 0;
    const double limit2 = params_.converged_sigma_m * params_.converged_sigma_m;
    for (int i = 0; i < p.count && written < out.size(); ++i) {
        const Landmark& lm = pool_[refs[i].slot];
        if (!(lm.y[2] > 1e-6)) continue;
        const Eigen::Matrix3d j = inverseDepthPointJacobian(lm.y);
        const Eigen::Matrix3d c = j * lm.covariance * j.transpose();
        const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(c, Eigen::EigenvaluesOnly);
        const double largest = es.eigenvalues()[2];
        if (!(largest < limit2)) continue;
        ExportedLandmark& x = out[written++];
        // Through the map frame: the offset holds at the rover, the frame's scale and yaw
        // act on the landmark's distance from it.
        const Eigen::Vector3d rel = inverseDepthToPoint(lm.anchor_m, lm.y) - p.pose.position_m;
        x.position_m = p.pose.position_m + enuOffset(p) + rel;
        x.position_m.x() += p.frame[4] * rel.x() - p.frame[5] * rel.y();
        x.position_m.y() += p.frame[4] * rel.y() + p.frame[5] * rel.x();
        x.sigma_m = std::sqrt(std::max(largest, 0.0));
        x.id = lm.id;
        x.descriptor = lm.descriptor;
    }
    return written;
}

void FastSlam::setParticle(int n, const Pose& pose, double log_weight) {
    clearTwins();
    particles_[cur_][n].pose = pose;
    particles_[cur_][n].frame_pose = pose;
    particles_[cur_][n].pending.setZero();
    particles_[cur_][n].frame.setZero();
    particles_[cur_][n].frame_cov.setZero();
    particles_[cur_][n].z_offset.setZero();
    particles_[cur_][n].z_offset_cov.setZero();
    log_w_[n] = log_weight;
    initialised_ = true;
}

bool FastSlam::addLandmark(int n, const Landmark& landmark) {
    clearTwins();
    Particle& p = particles_[cur_][n];
    if (p.count >= params_.max_active_landmarks) return false;
    const uint32_t slot = pool_.allocate();
    if (slot == LandmarkPool::kNone) return false;
    pool_[slot] = landmark;
    pool_[slot].ray = rayBasis(landmark.y[0], landmark.y[1]);
    pool_[slot].refs = 1;
    if (pool_[slot].id == 0) pool_[slot].id = next_id_++;
    SlotRef* refs = slots(cur_, n);
    refs[p.count].slot = slot;
    refs[p.count].missed = 0;
    ++p.count;
    return true;
}

}  // namespace snomote::slam
