#pragma once
// FastSLAM localizer fused with GPS (thesis 4.3, algorithm 1).
//
// Each particle holds a rover pose and its own map of inverse-depth landmarks, one small EKF
// each. Per frame: project every active landmark, associate features inside its 3-sigma gate
// by descriptor distance, update the landmark EKFs, weight the particle by the association
// probabilities (eq. 47) and fixed new/missing probabilities, cull landmarks behind the
// camera (algorithm 2), create landmarks from unassociated features on a ground plane under
// the rover (eq. 42-46). GPS fixes weight particles by a Gaussian in local ENU (eq. 48-50).
// Systematic resampling when the effective sample size falls under a fraction of N.
//
// Memory: particles, their landmark slot tables, the landmark pool and every scratch buffer
// are allocated by the constructor; predict/observe/observeGps/estimate/health perform no heap
// allocation (they are on the hot path). Not thread-safe: one loop thread calls it.

#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "snomote/slam/camera_model.h"
#include "snomote/slam/landmark_pool.h"
#include "snomote/slam/types.h"
#include "snomote/slam/visual_odometry.h"

namespace snomote::core {
struct Config;
}
namespace snomote::msg {
struct GpsFix;
}
namespace GeographicLib {
class LocalCartesian;
}

namespace snomote::slam {

struct PoseView;

// The [slam] keys in the units the filter uses (radians, variances per second).
struct FastSlamParams {
    int particles = 100;
    int max_active_landmarks = 500;
    int max_new_landmarks_per_frame = 40;
    int max_observations = 600;
    uint64_t seed = 1;
    double resample_ess_frac = 0.5;
    double max_log_weight_drop = 40.0;
    // The same bound for a camera frame alone. A frame's ~40 associations are scored as
    // independent, but on the simulator their errors share the pose error, so its likelihood
    // is overconfident: with 40 the set collapses onto one particle almost every frame (ESS ~1)
    // and the GPS cannot correct a cloud without spread (src/slam/README.md). 3 (what one fix
    // does to a particle 2.5 sigma off) fixes that on the simulator but costs accuracy where
    // associations are exact (fast_slam_test), so the default stays 40 until tempering is
    // done properly. Not a config key yet (snomote-bench slam --frame-weight-cap sets it).
    double max_frame_log_weight_drop = 40.0;
    // A frame's log likelihood (every particle's) is divided by this: the effective number of
    // independent measurements its associations are worth (they share the pose and map
    // errors). 1 = the plain product of the terms.
    double frame_log_likelihood_divisor = 1.0;
    // Rate-independent frame weight (0 = off): a frame that follows the last one after less
    // than 1 / this (s of predict() time) repeats most of it, so its log likelihood is also
    // divided by max(1, frame rate / this), the frame rate being 1 / the predict() time since
    // the last frame (or the reset). At this rate or slower the frame counts fully.
    double frame_weight_reference_hz = 0.0;
    // FastSLAM 2.0 proposal (Montemerlo et al.): predict() moves particles by the commanded
    // motion only and accumulates the motion noise as each particle's pose covariance; a frame
    // or fix first updates the pose with its measurements (Gauss-Newton on the associated
    // landmarks, prior = that covariance), samples the pose from the result and weights the
    // particle by the measurements' marginal likelihood, then updates the landmarks. false:
    // the thesis' FastSLAM 1.0 (pose sampled from the motion model, weighted by eq. 47).
    bool optimal_proposal = true;
    int proposal_iterations = 2;
    // The frame's pose sample is drawn from N(mode, (this)^2 A^-1): 1 = the proposal itself
    // (FastSLAM 2.0). Each sample's error is written into the map (the landmarks are updated
    // and new ones anchored at the sampled pose), and resampling after nearly every frame keeps
    // one lineage, so the draws add up to a random walk of the map's heading; smaller values
    // draw closer to the mode. The weights are unchanged.
    double proposal_sample_scale = 1.0;
    // Delayed use of new landmarks: an association with a landmark updated fewer times than
    // this is left out of the proposal's pose solve (and so of the frame's weight) and only
    // updates the landmark, so depths still on the ground-plane guess of eq. 42-46 do not
    // steer the pose. 0 = every association moves the pose.
    int proposal_min_landmark_updates = 0;
    // Gauss-Newton stops after a step whose squared length in the posterior's own metric
    // (step^T A step, free from the solve) is under this: the relinearisation at the new
    // point would move the mode by a small fraction of the posterior's sigma (the pixel
    // residuals are nearly linear in the pose over such a step), at the cost of another
    // projection pass over the associations. 0 = always proposal_iterations.
    double proposal_min_step_mahalanobis2 = 0.0;
    // Particles that are exact copies (the same ancestor at the last resampling, nothing drawn
    // since) share one association pass and one Gauss-Newton solve per frame; each still
    // samples its own pose and updates its own landmarks. Results are identical either way;
    // false is for tests that check exactly that.
    bool share_duplicate_work = true;
    // Mahalanobis radius beyond which an association's cost grows linearly (Huber), so a
    // wrong match inside the gate pulls the pose and the weight less than a Gaussian would.
    double huber_sigma = 2.0;
    // Map-frame offset (with the proposal): vision fixes a particle's pose to its own map, so
    // the cloud stays far tighter than that map's drift from the true frame and a fix could
    // only select among particles that all drifted alike. Each particle therefore carries the
    // offset of its map frame from ENU (and its rate, per axis) as a small Kalman filter the
    // fixes update: position = pose + offset. Random walks of the offset and of its rate per
    // square root of a second; both 0 = off (fixes then move and weight the pose directly).
    double map_offset_sigma_m_per_sqrt_s = 0.0, map_offset_rate_sigma_mps_per_sqrt_s = 0.0;
    // The vertical offset's rate walk on its own (negative = the horizontal one): the
    // vertical drift is the pitch error times the distance, and with the accelerometer's
    // attitude the pitch is held far better than vision holds scale and heading, so the
    // vertical may average the fixes (6.2 m, the noisiest axis) longer.
    double map_z_rate_sigma_mps_per_sqrt_s = -1.0;
    // The same map frame's scale error and rotation about the vertical against ENU (random
    // walks per square root of a second; 0 = not estimated). Vision's translation scale and
    // heading drift together with the map, so the pose's yaw in its own map cannot be
    // corrected by a translation; a yaw of the map makes the map's displacements and the
    // fixes' disagree across track, a scale error along track: the horizontal frame filter
    // (offset, rate, scale, yaw) learns both from the GPS track, weighted by the fixes'
    // sigmas over the whole baseline, and the particle's ENU heading is its map yaw plus the
    // frame's.
    double map_scale_sigma_per_sqrt_s = 0.0, map_yaw_sigma_rad_per_sqrt_s = 0.0;
    // The commanded yaw rate times the particle's map-frame ENU/map distance ratio (1 + scale,
    // with the map frame on). The executed turn rate is the executed speed over the turn's
    // radius, so track slip shortens turns like it shortens distances; the frames do not
    // correct that (the simulator's 5 % slip left 180-degree switchbacks 4-9 degrees over-
    // turned, src/slam/README.md, branch slam9), while the fixes measure the distance ratio
    // the map frame's scale holds. Deterministic, so resampled copies stay copies. Off in both
    // configs: the frame's scale holds only half the slip (the map is shorter than the command)
    // and the bench was better on one seed of three.
    bool turn_rate_from_map_scale = false;
    // The map frame's rotation also walks with the rover's own rotation: variance per radian
    // turned (rad^2 / rad). A switchback replaces the whole map (every landmark ends behind the
    // camera) with few associations per frame, and the new map's heading jumps by several
    // degrees against the old one (seed 1: +8.4, -1.2, +7.2, -4.3 deg over its four 180-degree
    // turns, src/slam/README.md, branch slam9); the time walk alone must be fast enough for
    // those jumps and lets the fixes' noise through on the straights. 0 = off.
    double map_yaw_turn_sigma_rad_per_sqrt_rad = 0.0;
    // Association order: false = the newest landmark first (the slot table's end), true = the
    // oldest first, with removals that keep the table in creation order. Two landmarks whose
    // gates hold the same best feature (a duplicate made when the old one missed a frame, or a
    // neighbour) give it to the first: oldest first keeps the landmark with the longest
    // baseline, so the map's heading is tied to what it has seen longest. Off: worse on the
    // bench (src/slam/README.md, branch slam9).
    bool associate_oldest_first = false;
    // Roll/pitch measured from the accelerometer's gravity direction (observeAttitude): the
    // 1-sigma error per angle the caller passes, from [slam] accel_attitude_sigma_deg (0 = off,
    // the caller then does not call it). Driving accelerations (turns: v omega / g, up to
    // 1.5 deg here) and the ADC's quantisation (10 bits: ~0.9 deg steps) are inside it.
    double attitude_sigma_rad = 0.0;
    // observeAttitude's roll/pitch come from the specific force, which in a turn holds the
    // centripetal acceleration v omega (body y): up to 1.5 deg of roll on the simulator's
    // turns, biased to one side for a whole turn. true: the filter removes it with the last
    // predict's commanded speed and yaw rate (the daemon's attitudeFromAccel does not).
    bool attitude_turn_compensation = false;
    double p_new = 0.05, p_missing = 0.05;
    double pixel_sigma_px = 1.5;
    double gate_sigma = 3.0;
    int max_descriptor_distance = 80;
    // Ratio test (Lowe) in the gate: a landmark takes its best feature only if that one's
    // Hamming distance is at most this fraction of the next best feature's in the gate (any
    // distance); otherwise the landmark is ambiguous this frame: neither observed nor missed,
    // and the feature stays free. 0 = off.
    double descriptor_ratio = 0.0;
    // Frame consensus (with the proposal): after the pose step, every association's innovation
    // at the frame's pose correction (the mode) is tested in its own ellipse (landmark + pixel,
    // without the pose prior) at this Mahalanobis radius; the ones the common correction does
    // not explain are rejected (the landmark missed, the feature free) and the pose is solved
    // again without them, up to consensus_rounds times. 0 = off.
    double consensus_gate_sigma = 0.0;
    int consensus_rounds = 1;
    // With the consensus: landmarks in view left without an association look again at the
    // corrected pose, in their own ellipse at consensus_gate_sigma, and the pose is re-solved.
    bool consensus_reassociate = false;
    // The re-association's largest Hamming distance (0 = max_descriptor_distance): the ellipse
    // at the corrected pose is small, so a worse descriptor may be accepted there.
    int consensus_max_descriptor_distance = 0;
    // A landmark updated by a match takes that feature's descriptor (the texture under a corner
    // changes with range and view; the newest look is the one the next frame resembles).
    bool descriptor_update = false;
    // Association by track identity (features::CornerTracker, src/slam/README.md, branch
    // track12): a landmark made from a tracked feature keeps its track id; when this frame has
    // a feature of that id, the landmark takes it if it lies inside the landmark's gate (else
    // the landmark is missed: the track slid off it) and nothing else; a feature whose id a
    // landmark of the particle holds is not offered to the descriptor search nor made a new
    // landmark. A landmark whose track is gone searches its gate by descriptor
    // (track_fallback; false: it is missed) and, matched, follows the matched feature's
    // track from then on. Off: untouched (bit-identical).
    bool associate_by_track = false;
    bool track_fallback = true;
    double speed_sigma_frac = 0.1, speed_sigma_min_mps = 0.01;
    // Each particle's executed/commanded speed ratio (track slip, a slowly varying bias the
    // per-step speed noise cannot represent): drawn around 1 at reset with the first sigma,
    // random walk with the second (per square root of a second). GPS selects the right one;
    // without it the cloud is far tighter than the drift of a wrong speed (0 = off).
    double speed_scale_sigma = 0.0, speed_scale_sigma_per_sqrt_s = 0.0;
    // The same ratio estimated from the frames (with the proposal): each frame's pose step
    // along the track is the executed distance minus the predicted one, i.e. (k_true - k) D
    // for the frame interval's commanded distance D, a scalar Kalman measurement of each
    // particle's k (prior 1 +- the first sigma at reset, random walk with the second per
    // square root of a second, noise = the prior's along-track variance). The estimated k
    // scales the commanded speed and the commanded yaw rate (the turn rate is the executed
    // speed over the turn radius: with 5 % slip a commanded 180 degree turn is 9 degrees
    // short). Deterministic given the shared pose solution, so copies stay copies. 0 = off.
    // Only where the frames observe the translation scale: on the simulator's rolling terrain
    // their along-track step is biased short at every ratio and the estimate runs to its 0.5
    // clamp (src/slam/README.md, branch slam7), so both shipped configs keep it off.
    double frame_speed_scale_sigma = 0.0, frame_speed_scale_sigma_per_sqrt_s = 0.0;
    double yaw_rate_sigma_rps = 0.035;
    // Frame-to-frame visual odometry (slam::VisualOdometry; src/slam/README.md, branch vo14):
    // observe() first runs it on the frame's features with the commanded motion since the
    // last frame as its gate's prior, and a fix is a measurement of each particle's motion
    // since its pose at the last frame (observeOdometry), before the landmark update. Its
    // covariance times vo_sigma_scale^2. Off: untouched (bit-identical).
    bool visual_odometry = false;
    double vo_sigma_scale = 1.0;
    // Only the increment's turn is a measurement (its distance and side step get a variance
    // that leaves them to the command): the ground-plane distance follows the terrain's shape.
    bool vo_yaw_only = false;
    // The visual odometry's correlated error as two states of each particle, sampled like the
    // speed ratio (src/slam/README.md, branch vofuse15): a distance scale error s (the pair
    // measures (1 + s) times the particle's motion: the terrain under the ground points, the
    // same for seconds) and a turn error b per metre (the pair's turn is the motion's plus b
    // times its distance), each drawn at reset with these stationary sigmas and walking as a
    // first-order Gauss-Markov process over the distance driven with the correlation length.
    // The particles' spread in (s, b) spreads their poses as far as the pairs' common error
    // moves them, and GPS and the landmarks select among them. Both 0 = off: each pair is
    // fused as independent (bit-identical to before).
    double vo_scale_sigma = 0.0, vo_yaw_bias_sigma_rad_per_m = 0.0;
    double vo_bias_length_m = 5.0;
    VisualOdometryParams vo;
    double position_sigma_m_per_sqrt_s = 0.03, z_sigma_m_per_sqrt_s = 0.05;
    double tilt_sigma_rad_per_sqrt_s = 0.0052, yaw_sigma_rad_per_sqrt_s = 0.0052;
    CameraModel camera;
    double init_inverse_depth_sigma_frac = 0.5;
    // Terrain ahead tilted against the plane under the rover (rolling ground): a shallow ray's
    // intersection moves far for a small tilt, so its inverse-depth sigma gets
    // |d rho / d tilt| * this (LandmarkInitParams::ground_tilt_sigma_rad).
    double init_ground_tilt_sigma_rad = 0.0;
    double infinity_inverse_depth_sigma_per_m = 0.02;
    double max_init_depth_m = 200.0;
    double cull_behind_m = 3.0;
    int max_missed_frames = 8;
    double converged_sigma_m = 0.5;
    double gps_uere_m = 5.0;
    bool origin_from_first_fix = true;
    double origin_lat_deg = 0.0, origin_lon_deg = 0.0, origin_alt_m = 0.0;

    static FastSlamParams fromConfig(const core::Config& cfg);
};

class FastSlam {
public:
    explicit FastSlam(const FastSlamParams& params);
    ~FastSlam();
    FastSlam(const FastSlam&) = delete;
    FastSlam& operator=(const FastSlam&) = delete;

    // Draws every particle around `pose` (position sigmas in m, then roll/pitch/yaw sigmas in
    // rad, body axes), clears all maps and weights. Until then the filter is not initialised
    // and the update calls do nothing but return false.
    void reset(const Pose& pose, const Eigen::Matrix<double, 6, 1>& sigma);
    bool initialised() const { return initialised_; }

    // Motion model (eq. 35-38): samples each particle's next pose from the commanded speed and
    // yaw rate over dt_s. Returns false when not initialised or dt_s is not positive/finite.
    bool predict(const Control& u, double dt_s);

    // One camera frame of features (thesis algorithm 1 body). Features beyond
    // max_observations are ignored and counted. Returns false when not initialised.
    bool observe(std::span<const Observation> features);

    // A GPS fix: converted to local ENU (the frame's origin is the configured base camp, or
    // the first fix), covariance from the fix's sigmas, else DOP times gps_uere_m (eq. 50).
    // Returns false (counted in health) for fixes without a position.
    bool observeGps(const msg::GpsFix& fix);
    // Same with a position already in local ENU and its 1-sigma errors (up <= 0: horizontal
    // only).
    bool observeGpsEnu(const Eigen::Vector3d& enu_m, const Eigen::Vector3d& sigma_m);
    // Roll and pitch of the body (ZYX convention, as rollPitchYaw) from the gravity direction
    // the accelerometer measures, each with 1-sigma error sigma_rad. A Kalman-type proposal
    // on each particle's pending pose covariance (like a fix's): the pose moves by K nu, its
    // pending covariance becomes the posterior (yaw about the vertical is not observed and
    // moves only through correlations) and the particle is weighted by N(nu; 0, S). Without
    // the proposal (FastSLAM 1.0) it only weights. Returns false when not initialised or the
    // inputs are not finite / sigma_rad is not positive.
    bool observeAttitude(double roll_rad, double pitch_rad, double sigma_rad);
    // An absolute heading: the body's ENU yaw (ZYX convention, as rollPitchYaw) with 1-sigma
    // error sigma_rad (a compass). With the map frame on (map_* keys) the map's rotation
    // against ENU is the state it corrects: each particle's ENU yaw is its map yaw plus the
    // frame's, and one Kalman update of the frame filter (the yaw, and through their
    // covariance the scale and offsets) takes the innovation; the pose's own pending yaw
    // variance enters the innovation's variance only. Without the map frame, a Kalman-type
    // proposal on the pose's pending covariance like observeAttitude's (FastSLAM 1.0: weight
    // only). Each particle is weighted by N(nu; 0, S). Deterministic: resampled copies stay
    // copies. Returns false when not initialised or the inputs are not finite / sigma_rad is
    // not positive.
    bool observeHeading(double yaw_rad, double sigma_rad);
    // The body's motion since the last observe() call (or reset), measured in the body axes
    // of that frame (visual odometry: forward, left, yaw; inc.cov its covariance). A Kalman-
    // type proposal on each particle's pending pose covariance like observeAttitude's: the
    // particle's own increment since its pose at the last frame is compared with it, the pose
    // moves by K nu, the pending covariance becomes the posterior, the particle is weighted by
    // N(nu; 0, S). Without the proposal it only weights. Deterministic. Returns false (nothing
    // changed) when not initialised, inc is not valid, or its values or covariance are not
    // finite / positive definite. observe() calls it itself with visual_odometry on.
    bool observeOdometry(const OdometryIncrement& inc);
    // Particle n's visual-odometry scale error and turn error (rad per metre); 0 unless
    // vo_scale_sigma or vo_yaw_bias_sigma_rad_per_m is set.
    Eigen::Vector2d particleVoBias(int n) const { return particles_[cur_][n].vo_bias; }
    // WGS84 -> local ENU with the filter's origin (anchoring it on the first call when so
    // configured). Returns false for fixes without a position.
    bool fixToEnu(const msg::GpsFix& fix, Eigen::Vector3d& enu_m, Eigen::Vector3d& sigma_m);

    // Bench-only diagnostic, never the daemon's path: the true range (m, camera centre to the
    // surface point; NaN = unknown) of each feature of the next observe() call, in its order.
    // New landmarks from those features start at that range with a small inverse-depth sigma
    // instead of on the ground plane (eq. 42-46), which isolates the initialisation's share of
    // the map's drift. Consumed by the next observe(); at most max_observations are kept.
    void setDiagnosticTrueRanges(std::span<const float> range_m);
    // Bench-only diagnostic, never the daemon's path, and it changes nothing the filter
    // computes: the true world point (m; NaN = unknown) of each feature of the next observe()
    // call, in its order, and the true camera centre of that frame. New landmarks keep their
    // feature's point as a tag; an association of a tagged landmark with a tagged feature is
    // counted in Health (diag_associations_*) as wrong when, seen from the true camera, the
    // landmark's tag lies more than max_angle_rad off the feature's ray (an angle, not a
    // distance: on the grazing rays of distant ground one pixel is metres of range).
    void setDiagnosticTruePoints(std::span<const Eigen::Vector3f> world_m, const Eigen::Vector3d& camera_m,
                                 double max_angle_rad);
    // Bench-only diagnostic, never the daemon's path and never a result of record (an oracle:
    // the truth decides). While on, in the frames that carry setDiagnosticTruePoints, a tagged
    // landmark may only take a tagged feature that the count above would call right (its true
    // point within max_angle_rad of the tag's ray from the true camera): wrong candidates are
    // left out of its gate, the right ones still compete by descriptor distance. Untagged
    // landmarks are unrestricted. Off (the default) changes nothing.
    void setDiagnosticOracleAssociation(bool on) { diag_oracle_ = on; }

    Estimate estimate() const;
    Health health() const;
    // Copies the best particle's converged landmarks (largest 1-sigma axis under
    // converged_sigma_m, finite depth) into `out`; returns how many were written.
    size_t exportConverged(std::span<ExportedLandmark> out) const;

    // Inspection and test access.
    const FastSlamParams& params() const { return params_; }
    int particleCount() const { return params_.particles; }
    const Pose& particlePose(int n) const { return particles_[cur_][n].pose; }
    // Particle n's map-frame offset from ENU (zero unless map_offset_* are set): its position
    // in ENU is particlePose(n).position_m + particleOffset(n).
    Eigen::Vector3d particleOffset(int n) const { return enuOffset(particles_[cur_][n]); }
    // Particle n's map frame against ENU: scale error (ENU / map distance - 1) and rotation
    // about the vertical (rad), zero unless map_scale_* / map_yaw_* are set. Its ENU heading
    // is its map heading plus this yaw.
    double particleMapScale(int n) const {
        return std::hypot(1.0 + particles_[cur_][n].frame[4], particles_[cur_][n].frame[5]) - 1.0;
    }
    double particleMapYaw(int n) const { return frameYaw(particles_[cur_][n]); }
    // Particle n's executed/commanded speed ratio (1 unless speed_scale_sigma or
    // frame_speed_scale_sigma is set).
    double particleSpeedScale(int n) const { return particles_[cur_][n].speed_scale; }
    double logWeight(int n) const { return log_w_[n]; }
    // Sets particle n's pose (its pending motion covariance cleared) and log weight.
    void setParticle(int n, const Pose& pose, double log_weight);
    // Motion covariance particle n accumulated since its last measurement update (zero with
    // optimal_proposal off): (dp world, dtheta body), m^2 and rad^2.
    const Eigen::Matrix<double, 6, 6>& pendingCovariance(int n) const {
        return particles_[cur_][n].pending;
    }
    // Size of particle n's active landmark set, and the pool slot of its i-th landmark.
    int landmarkCount(int n) const { return particles_[cur_][n].count; }
    uint32_t landmarkSlot(int n, int i) const { return slots(cur_, n)[i].slot; }
    uint32_t landmarkMissed(int n, int i) const { return slots(cur_, n)[i].missed; }
    const LandmarkPool& pool() const { return pool_; }
    // Resamples now (systematic, ESS ignored); normally called from the update functions.
    void resample();
    // Adds a landmark to particle n's map (for tests and map seeding); false when full.
    bool addLandmark(int n, const Landmark& landmark);

private:
    struct Particle {
        Pose pose;
        Pose frame_pose;  // the pose at the last frame (observeOdometry's reference)
        // Motion noise since the last measurement (optimal_proposal): the proposal's prior.
        Eigen::Matrix<double, 6, 6> pending = Eigen::Matrix<double, 6, 6>::Zero();
        double speed_scale = 1.0;  // executed / commanded speed (speed_scale_sigma)
        double speed_scale_var = 0.0;  // its variance when estimated from the frames
        // The visual odometry's scale error and turn error per metre (vo_scale_sigma, ...).
        Eigen::Vector2d vo_bias = Eigen::Vector2d::Zero();
        // Horizontal map frame against ENU (east, north offset, their rates, scale error s,
        // rotation psi: ENU displacement = ((1 + s) R(psi)) map displacement, linearised as
        // (I + s I + psi J)) and its covariance; the vertical offset and rate in z_offset.
        Eigen::Matrix<double, 6, 1> frame = Eigen::Matrix<double, 6, 1>::Zero();
        Eigen::Matrix<double, 6, 6> frame_cov = Eigen::Matrix<double, 6, 6>::Zero();
        Eigen::Vector2d z_offset = Eigen::Vector2d::Zero();
        Eigen::Matrix2d z_offset_cov = Eigen::Matrix2d::Zero();
        int count = 0;         // active landmarks
        int associations = 0;  // last frame
        int created = 0;       // last frame
    };
    struct SlotRef {
        uint32_t slot = LandmarkPool::kNone;
        uint32_t missed = 0;  // consecutive frames predicted in view but not associated
    };

    SlotRef* slots(int buffer, int n) {
        return &slot_refs_[buffer][static_cast<size_t>(n) * params_.max_active_landmarks];
    }
    const SlotRef* slots(int buffer, int n) const {
        return &slot_refs_[buffer][static_cast<size_t>(n) * params_.max_active_landmarks];
    }
    void observeParticle(int n, int count);
    // Association pass of particle n at its predicted pose (4.3.6): fills assoc_lm_,
    // assoc_obs_, drop_, lm_status_ and the missed counters, marks the taken features, adds
    // the missing (and without the proposal, eq. 47) terms to logl; returns the count.
    int associate(int n, const PoseView& pv, const Eigen::Vector3d& view,
                  const Eigen::Vector3d& cull_point, uint32_t stamp, double& logl);
    // FastSLAM 2.0 pose step of particle n over its `assoc` associations (assoc_lm_,
    // assoc_obs_), in two parts: solvePose is the deterministic one (the Gauss-Newton mode,
    // the posterior's information factor, the marginal likelihood's terms: what duplicates
    // share), samplePose moves particle n to a sample of it and returns the log marginal
    // likelihood.
    struct PoseSolution {
        Eigen::Matrix<double, 6, 1> delta = Eigen::Matrix<double, 6, 1>::Zero();
        Eigen::Matrix<double, 6, 6> upper = Eigen::Matrix<double, 6, 6>::Zero();  // A = U^T U
        bool factor_ok = false;
        bool fixed = false;     // no pending noise: the measurements only weight the pose
        double cost = 0.0, log_det_s = 0.0, log_det_pa = 0.0;
        int iterations = 0;
    };
    void solvePose(int n, int assoc, PoseSolution& out);
    // Frame consensus (consensus_gate_sigma) of particle n over its associations and pose
    // solution `sol`: compacts assoc_lm_ / assoc_obs_ to the kept ones, marks the rejected as
    // missed (logl, counters, drop_) with their features free, re-solves `sol`; returns the count.
    int frameConsensus(int n, int assoc, uint32_t stamp, double& logl, PoseSolution& sol);
    // The gate's scan of the feature grid: the free feature with the smallest descriptor
    // distance (<= max_distance) inside the ellipse (uv, s) at radius g.
    struct GateMatch {
        int best = -1, best_dist = 0, second_dist = 0;
        double best_d2 = 0.0;
    };
    GateMatch scanGate(const Eigen::Vector2d& uv, const Eigen::Matrix2d& s, const Eigen::Matrix2d& s_inv,
                       double g, const Descriptor& descriptor, int max_distance, uint32_t stamp,
                       const Eigen::Vector3f* oracle_tag = nullptr) const;
    // associate_by_track: the feature k of the landmark's own track (-1: gone this frame) if it
    // lies inside the gate; counts the track's fate.
    GateMatch trackMatch(int k, const Eigen::Vector2d& uv, const Eigen::Matrix2d& s_inv, double g,
                         uint32_t stamp);
    // Bench diagnostic (setDiagnosticTruePoints) over particle n's final associations.
    void countDiagnosticAssociations(int n, int assoc);
    // The diagnostics' test: feature k's true point lies within the angle of the tag's ray.
    bool diagnosticSamePoint(const Eigen::Vector3f& tag, size_t k) const;
    // setDiagnosticOracleAssociation: the tag scanGate restricts landmark lm's gate to.
    const Eigen::Vector3f* diagnosticOracleTag(const Landmark& lm) const {
        return diag_oracle_ && diag_points_set_ && lm.diag_point.allFinite() ? &lm.diag_point : nullptr;
    }
    double samplePose(int n, const PoseSolution& sol);
    void clearTwins();
    void removeLandmark(int n, int index);
    void finishUpdate(double max_log_weight_drop);
    // The map frame's yaw is a small-angle state (offset += psi J d): a start heading less
    // certain than this stays in the particles' spread.
    static constexpr double kMaxFrameYawSigmaRad = 0.35;
    bool frameSpeedScaleOn() const {
        return params_.optimal_proposal && params_.frame_speed_scale_sigma > 0.0;
    }
    // Particle n's speed ratio measured by this frame's pose solution (frame_speed_scale_*).
    void updateSpeedScale(int n, const PoseSolution& sol);
    bool voBiasOn() const {
        return params_.vo_scale_sigma > 0.0 || params_.vo_yaw_bias_sigma_rad_per_m > 0.0;
    }
    // The Gauss-Markov step of every particle's visual-odometry bias over a distance driven
    // (each particle its own draw).
    void propagateVoBias(double distance_m);
    bool mapOffsetOn() const {
        return params_.optimal_proposal && (params_.map_offset_sigma_m_per_sqrt_s > 0.0 ||
                                            params_.map_offset_rate_sigma_mps_per_sqrt_s > 0.0 ||
                                            params_.map_scale_sigma_per_sqrt_s > 0.0 ||
                                            params_.map_yaw_sigma_rad_per_sqrt_s > 0.0 ||
                                            params_.map_yaw_turn_sigma_rad_per_sqrt_rad > 0.0);
    }
    static Eigen::Vector3d enuOffset(const Particle& p) {
        return Eigen::Vector3d(p.frame[0], p.frame[1], p.z_offset[0]);
    }
    static double frameYaw(const Particle& p) { return std::atan2(p.frame[5], 1.0 + p.frame[4]); }
    // Particle p's pose in ENU: map pose through its map frame.
    static Pose enuPose(const Particle& p);
    int bestParticle() const;
    void buildGrid(int count);

    FastSlamParams params_;
    bool initialised_ = false;
    int cur_ = 0;
    std::vector<Particle> particles_[2];
    std::vector<SlotRef> slot_refs_[2];
    LandmarkPool pool_;
    std::vector<double> log_w_, increments_, weights_;
    std::vector<uint32_t> ancestors_;
    // twin_[n] = m < n when particle n is an exact copy of particle m (resampled from the same
    // ancestor, nothing drawn since), else -1; cleared by every draw (a frame's pose sample, a
    // fix's without the map frame, a random-walk speed scale) and by setParticle/addLandmark.
    std::vector<int> twin_;
    // What the last fully processed particle (share_owner_) found this frame, for its twins:
    // per landmark index 0 in view not expected, 1 culled, 2 missed, 3 associated; the
    // association pass' log likelihood and count (assoc_lm_, assoc_obs_ keep its lists) and
    // its pose solution.
    std::vector<uint8_t> lm_status_;
    int share_owner_ = -1, share_assoc_ = 0;
    double share_logl_ = 0.0;
    PoseSolution share_solution_;
    // Per-frame feature grid (counting sort of features into cells) and per-particle marks.
    std::vector<Observation> obs_;
    // setDiagnosticTrueRanges: per input feature, then per kept feature (obs_ order).
    std::vector<float> diag_range_in_, diag_range_;
    bool diag_ranges_set_ = false;
    // setDiagnosticTruePoints: the same two stages.
    std::vector<Eigen::Vector3f> diag_point_in_, diag_point_;
    bool diag_points_set_ = false;
    Eigen::Vector3d diag_camera_m_ = Eigen::Vector3d::Zero();
    double diag_cos_max_ = 1.0;
    bool diag_oracle_ = false;  // setDiagnosticOracleAssociation
    std::vector<uint32_t> cell_start_, cell_items_, taken_;
    // associate_by_track: this frame's track id -> feature index (open addressing, power-of-two
    // size, id 0 = empty), per feature the stamp of the particle pass in which a landmark holds
    // its id, per landmark index its track's feature (-1 = none).
    std::vector<uint32_t> track_key_;
    std::vector<int> track_index_;
    uint32_t track_mask_ = 0;
    std::vector<uint32_t> reserved_;
    std::vector<int> track_obs_;
    int findTrack(uint32_t id) const;
    void reserveTracks(int n, uint32_t stamp);
    // Per-particle frame scratch: associated (landmark index, feature) pairs, removal marks.
    std::vector<int> assoc_lm_, assoc_obs_;
    std::vector<uint8_t> drop_;
    uint32_t taken_stamp_ = 0;
    int grid_cols_ = 0, grid_rows_ = 0;
    std::mt19937_64 rng_;
    std::normal_distribution<double> normal_{0.0, 1.0};
    std::unique_ptr<GeographicLib::LocalCartesian> enu_;
    bool enu_anchored_ = false;
    uint32_t next_id_ = 1;
    double last_ess_ = 0.0;
    Control last_control_;  // the last predict's command (observeAttitude's turn compensation)
    double frame_odometry_m_ = 0.0;  // commanded distance since the last frame
    double frame_yaw_rad_ = 0.0;     // commanded turn since the last frame (visual_odometry)
    std::unique_ptr<VisualOdometry> vo_;
    double frame_interval_s_ = 0.0;  // predict() time since the last frame (or the reset)
    int last_observations_ = 0;
    Health counters_;
};

}  // namespace snomote::slam
