// snomote-bench slam [--scenario NAME] [--particles N] [--frames-hz F] [--width W]: the thesis'
// experiment (4.4) in the simulator: a switchback traverse of about 550 m over the procedural
// rolling-hills terrain, driven by a waypoint follower through the rover's direct command;
// frames rendered at F Hz and W px wide (default: the daemon's slam.camera_width_px, 640; the
// same camera scaled), the daemon's corners (vision::Enhancer + features::LevelCornerExtractor on
// features.pyramid_level, harris-brief; --detector NAME: an OpenCV detector instead) inside the terrain mask, FastSLAM
// fed with the commanded (v, omega) at 10 Hz and the simulated GPS fixes (1 Hz). Figures
// against ground truth and against the GPS fixes alone (BENCH.md keys). --no-vision: motion +
// GPS only; --oracle-pose: every particle set to the true pose before each frame (isolates
// feature association from pose errors); --set section.key=value overrides config/sim.toml;
// --frame-weight-cap X bounds one frame's log-weight spread (src/slam/README.md, diagnosis);
// --legs N drives only to the first N of the 5 waypoints (a shorter run for tuning), --max-s S
// stops after S simulated seconds (for callgrind); --seed N sets slam.seed (the filter's draws;
// the terrain and the GPS errors are the scenario's, fixed by sim.seed). The accelerometer's
// roll/pitch (as the daemon computes it from the ADC volts, quantised and noisy, driving
// accelerations included) goes to FastSlam::observeAttitude at adc.rate_hz when
// slam.accel_attitude_sigma_deg > 0. --diag FILE: the error time series as CSV (every 0.5 s),
// with the truth, the best particle's map pose and map frame (the map's drift). --no-gps: no
// fixes reach the filter (vision + odometry + accelerometer dead reckoning: the map's drift).
// --oracle-odometry: the executed speed and yaw rate instead of the command (error budget).
// --diag-true-init-depth: new landmarks start at the simulator's true range of their feature
// (FastSlam::setDiagnosticTrueRanges; isolates the ground-plane initialisation, never a result).
// --diag-association: each corner's true surface point (the renderer's world_enu under its
// pixel) tags the landmark made from it; the filter counts associations whose tag lies more
// than --diag-association-px (3) off the feature's true ray (FastSlam::setDiagnosticTruePoints:
// counts only, the filter's results are unchanged; diag_wrong_assoc_* in the bench line, also
// split by turning |omega| > 2 deg/s or not), and the bench the corners' own repeatability from
// frame to frame (diag_corner_repeat_*). --diag-repeat: that repeatability at sub-pixel
// positions, split by range and response rank (diag_repeat_*; with --no-vision a quick corners-
// only run), with the controls --diag-repeat-same-pose, --diag-repeat-shift-px P and
// --diag-supersample K (src/features/README.md, branch feat10).
// --diag-oracle-association (implies --diag-association): the filter's gates only offer a tagged
// landmark the features that count as right (FastSlam::setDiagnosticOracleAssociation), chosen
// among them by descriptor as usual: the filter with correct associations (an upper bound for
// association work, never a result of record; src/slam/README.md, branch oracle12).
// --diag-vo [--diag-vo-true-points] [--diag-vo-csv FILE] [--vo-max-range-m R] [--vo-min-range-m R] [--vo-tilt-sigma-deg T]:
// slam::VisualOdometry on each frame pair of the features the filter gets, its increments and
// the commanded ones against the truth (vo_*, cmd_*; src/slam/README.md, branch vo14). --scenario
// NAME other than rolling-hills: that scenario's world, a zigzag from base camp to its goal.
// [--vo-ground MASK] [--vo-ground-tilt-deg T] [--vo-body-turn-deg T] [--vo-ground-rel K]: the
// estimator's ground model (VisualOdometryParams::ground_dof and its priors; branch voground15).
// --diag-compass-sigma-deg S [--diag-compass-hz R (1)]: the true yaw plus Gaussian noise of
// S deg fed to FastSlam::observeHeading at R Hz, right after a frame (an oracle compass: what a heading reference of
// that quality is worth; never a result of record; src/slam/README.md, branch compass13).
// --skyline-compass measure|fuse: vision::SkylineCompass on each raw frame (the filter's attitude
// and position as its prior); "measure" only scores its fixes against the truth (skyline_*),
// "fuse" also feeds them to FastSlam::observeHeading. --skyline-max-baseline-m B (0),
// --skyline-min-step-gray G (10), --skyline-sigma-scale K (3): its parallax bound and keys.
#include <time.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <numeric>
#include <random>
#include <span>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "bench.h"
#include "json.h"
#include "snomote/core/config.h"
#include "snomote/features/corner_extractor.h"
#include "snomote/features/extractor.h"
#include "snomote/features/corner_tracker.h"
#include "snomote/features/level_corners.h"
#include "snomote/msg/gps_fix.h"
#include "snomote/sim/world.h"
#include "snomote/sim/scenario.h"
#include "snomote/slam/fast_slam.h"
#include "snomote/slam/visual_odometry.h"
#include "snomote/vision/enhance.h"
#include "snomote/vision/horizon.h"
#include "snomote/vision/skyline_compass.h"
#include "snomote/weather/transfer.h"
#include "vision_stage.h"  // attitudeFromAccel: the daemon's own conversion

namespace snomote::bench {

namespace {

constexpr double kPi = std::numbers::pi;

double wrapDeg(double rad) { return std::remainder(rad, 2 * kPi) * 180.0 / kPi; }

// --diag-repeat: the corners' repeatability on the surface, split by range and response rank.
// Each corner's true surface point is the renderer's world_enu interpolated bilinearly at its
// sub-pixel position (invalid across a depth edge or off terrain); it is projected with the
// next frame's true camera and scored by the distance to the nearest corner of that frame, when
// it lands inside the corners' border and is not hidden (the next frame's range there agrees).
struct RepeatCorner {
    Eigen::Vector3d p;
    double range_m = 0.0;
    int rank = 0;  // by Harris response, 0 = strongest of the frame
    slam::Descriptor descriptor{};
};

int hamming(const slam::Descriptor& a, const slam::Descriptor& b) {
    int d = 0;
    for (size_t i = 0; i < a.size(); ++i) d += std::popcount(static_cast<unsigned>(a[i] ^ b[i]));
    return d;
}

struct RepeatStats {
    static constexpr int kRanges = 5, kRanks = 3;
    static constexpr double kRangeTop[kRanges] = {2.0, 4.0, 8.0, 16.0, 1e9};
    static constexpr int kRankTop[kRanks] = {100, 200, 1 << 30};
    long n[kRanges][kRanks] = {}, in1[kRanges][kRanks] = {}, in3[kRanges][kRanks] = {};
    double offset3 = 0.0;  // sum of the distances under 3 px
    // Of those under 3 px: the descriptor distance to that corner, and how many are within the
    // filter's slam.max_descriptor_distance of it.
    double hamming3 = 0.0;
    long match3 = 0;

    void add(double range_m, int rank, double d, int hamming_d, int max_hamming) {
        if (d < 3.0) {
            hamming3 += hamming_d;
            if (hamming_d <= max_hamming) ++match3;
        }
        int r = 0, k = 0;
        while (r + 1 < kRanges && range_m >= kRangeTop[r]) ++r;
        while (k + 1 < kRanks && rank >= kRankTop[k]) ++k;
        ++n[r][k];
        if (d < 1.0) ++in1[r][k];
        if (d < 3.0) {
            ++in3[r][k];
            offset3 += d;
        }
    }
    void print(JsonLine& line, const std::string& prefix) const {
        long tn = 0, t1 = 0, t3 = 0;
        long rn[kRanges] = {}, r1[kRanges] = {}, r3[kRanges] = {}, kn[kRanks] = {}, k1[kRanks] = {}, k3[kRanks] = {};
        for (int r = 0; r < kRanges; ++r)
            for (int k = 0; k < kRanks; ++k) {
                tn += n[r][k], t1 += in1[r][k], t3 += in3[r][k];
                rn[r] += n[r][k], r1[r] += in1[r][k], r3[r] += in3[r][k];
                kn[k] += n[r][k], k1[k] += in1[r][k], k3[k] += in3[r][k];
            }
        auto frac = [](long a, long b) { return b ? static_cast<double>(a) / static_cast<double>(b) : 0.0; };
        line.add(prefix + "_n", static_cast<double>(tn))
            .add(prefix + "_1px", frac(t1, tn))
            .add(prefix + "_3px", frac(t3, tn))
            .add(prefix + "_mean_offset_3px", t3 ? offset3 / static_cast<double>(t3) : 0.0)
            .add(prefix + "_mean_hamming_3px", t3 ? hamming3 / static_cast<double>(t3) : 0.0)
            .add(prefix + "_3px_descriptor_match", frac(match3, tn));
        const char* range_names[kRanges] = {"0_2m", "2_4m", "4_8m", "8_16m", "16m_"};
        for (int r = 0; r < kRanges; ++r)
            line.add(prefix + "_" + range_names[r] + "_n", static_cast<double>(rn[r]))
                .add(prefix + "_" + range_names[r] + "_1px", frac(r1[r], rn[r]))
                .add(prefix + "_" + range_names[r] + "_3px", frac(r3[r], rn[r]));
        const char* rank_names[kRanks] = {"rank0_99", "rank100_199", "rank200_"};
        for (int k = 0; k < kRanks; ++k)
            line.add(prefix + "_" + rank_names[k] + "_n", static_cast<double>(kn[k]))
                .add(prefix + "_" + rank_names[k] + "_1px", frac(k1[k], kn[k]))
                .add(prefix + "_" + rank_names[k] + "_3px", frac(k3[k], kn[k]));
    }
};

// The true surface point under the sub-pixel position (u, v).
bool surfacePoint(const sim::GroundTruth& t, double u, double v, Eigen::Vector3d& p, double& range_m) {
    const int x0 = static_cast<int>(std::floor(u)), y0 = static_cast<int>(std::floor(v));
    if (x0 < 0 || y0 < 0 || x0 + 1 >= t.world_enu.cols || y0 + 1 >= t.world_enu.rows) return false;
    const double ax = u - x0, ay = v - y0;
    p.setZero();
    range_m = 0.0;
    double lo = 1e30, hi = 0.0;
    for (int j = 0; j < 2; ++j)
        for (int i = 0; i < 2; ++i) {
            const cv::Vec3f w = t.world_enu.at<cv::Vec3f>(y0 + j, x0 + i);
            const float r = t.range_m.at<float>(y0 + j, x0 + i);
            if (!std::isfinite(w[0]) || !std::isfinite(r)) return false;
            const double wt = (i ? ax : 1.0 - ax) * (j ? ay : 1.0 - ay);
            p += wt * Eigen::Vector3d(w[0], w[1], w[2]);
            range_m += wt * static_cast<double>(r);
            lo = std::min(lo, static_cast<double>(r));
            hi = std::max(hi, static_cast<double>(r));
        }
    return hi < 1.05 * lo;  // no depth edge inside the four pixels
}

void collectRepeat(const sim::GroundTruth& t, std::span<const slam::Observation> obs,
                   std::span<const float> response, std::vector<RepeatCorner>& out) {
    std::vector<int> order(obs.size());
    std::iota(order.begin(), order.end(), 0);
    if (response.size() == obs.size())
        std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
            return response[static_cast<size_t>(a)] > response[static_cast<size_t>(b)];
        });
    out.clear();
    for (size_t r = 0; r < order.size(); ++r) {
        const slam::Observation& o = obs[static_cast<size_t>(order[r])];
        RepeatCorner c;
        c.rank = static_cast<int>(r);
        c.descriptor = o.descriptor;
        if (surfacePoint(t, o.u_px, o.v_px, c.p, c.range_m)) out.push_back(c);
    }
}

// Scores `prev` against the corners `obs` of a frame seen from `cam` (`range` that frame's
// true range image, for the occlusion test).
void scoreRepeat(const std::vector<RepeatCorner>& prev, const sim::CameraIntrinsics& k,
                 const sim::CameraPose& cam, const cv::Mat& range, std::span<const slam::Observation> obs,
                 int max_hamming, RepeatStats& stats) {
    const double border = features::CornerExtractor::kBorderPx;
    for (const RepeatCorner& c : prev) {
        Eigen::Vector2d px;
        if (!sim::project(k, cam, c.p, px)) continue;
        if (px.x() < border || px.y() < border || px.x() > k.width - 1 - border || px.y() > k.height - 1 - border)
            continue;
        const float r = range.at<float>(static_cast<int>(std::lround(px.y())), static_cast<int>(std::lround(px.x())));
        const double dist = (c.p - cam.center_enu).norm();
        if (!std::isfinite(r) || std::abs(static_cast<double>(r) - dist) > 0.03 * dist + 0.02) continue;
        double best = 1e9;
        const slam::Observation* nearest = nullptr;
        for (const slam::Observation& o : obs) {
            const double dist_px = std::hypot(static_cast<double>(o.u_px) - px.x(), static_cast<double>(o.v_px) - px.y());
            if (dist_px < best) {
                best = dist_px;
                nearest = &o;
            }
        }
        stats.add(c.range_m, c.rank, best, nearest ? hamming(c.descriptor, nearest->descriptor) : 256, max_hamming);
    }
}

}  // namespace

// --diag-vo: per frame pair, an increment's error against the truth (bias and spread).
struct IncrementStats {
    long n = 0;
    double sd = 0, sd2 = 0, sy = 0, sy2 = 0, sl = 0, sl2 = 0, true_d = 0, chi2 = 0;
    void add(double ed, double ey_deg, double el, double td) {
        ++n;
        sd += ed;
        sd2 += ed * ed;
        sy += ey_deg;
        sy2 += ey_deg * ey_deg;
        sl += el;
        sl2 += el * el;
        true_d += td;
    }
    static double sdev(double s, double s2, long k) {
        return k > 1 ? std::sqrt(std::max(0.0, (s2 - s * s / static_cast<double>(k)) / static_cast<double>(k - 1))) : 0.0;
    }
    void print(JsonLine& line, const std::string& key) const {
        const double k = std::max(1.0, static_cast<double>(n));
        line.add(key + "_pairs", static_cast<double>(n))
            .add(key + "_dist_bias_m", sd / k).add(key + "_dist_sd_m", sdev(sd, sd2, n))
            .add(key + "_dist_bias_frac", true_d > 0 ? sd / true_d : 0.0)
            .add(key + "_yaw_bias_deg", sy / k).add(key + "_yaw_sd_deg", sdev(sy, sy2, n))
            .add(key + "_lat_bias_m", sl / k).add(key + "_lat_sd_m", sdev(sl, sl2, n));
    }
};

int benchSlam(const Args& args) {
    std::string scenario = "rolling-hills", gps_model = "thesis";
    int particles = 100, width = 0;  // 0: the daemon's camera (config/sim.toml slam.camera_width_px)
    double frames_hz = 2.0;
    bool vision = true, oracle = false;  // oracle: particles set to the frame's true pose
    bool gps_on = true;  // --no-gps: dead reckoning on vision + odometry (+ accelerometer)
    // --oracle-odometry: the filter gets the executed speed and yaw rate (slip included)
    // instead of the command: the error budget's "perfect odometry" term, never a result.
    bool oracle_odometry = false;
    bool true_init_depth = false;  // --diag-true-init-depth (error budget only)
    bool diag_association = false;  // --diag-association (error budget only, changes nothing)
    bool diag_oracle_association = false;  // --diag-oracle-association (an oracle, error budget only)
    double diag_association_px = 3.0;  // --diag-association-px: its "wrong" radius
    double diag_compass_sigma_deg = 0.0, diag_compass_hz = 1.0;  // --diag-compass-*: 0 = off
    std::string skyline_mode;  // --skyline-compass measure|fuse ("" = off)
    std::string skyline_png;   // --skyline-png FILE: the 20th frame it saw (a look at the skyline)
    vision::SkylineCompassParams skyline_params;
    // --diag-repeat: the corners' repeatability split by range and rank (diag_repeat_*);
    // --diag-repeat-same-pose: also each frame against a second rendering of the same pose
    // (new sensor noise only: diag_same_pose_*); --diag-repeat-shift-px P: that second
    // rendering with the camera turned by P pixels (the sampling phase, diag_shift_*);
    // --diag-supersample K: frames rendered at K x K the resolution with K times the noise and
    // averaged down (a camera integrating over the pixel instead of point sampling).
    bool diag_repeat = false, diag_repeat_same_pose = false;
    double diag_repeat_shift_px = 0.0;
    int diag_supersample = 1;
    double frame_cap = 0.0;  // FastSlamParams::max_frame_log_weight_drop; 0 = its default
    int legs = 5;            // waypoints driven to, of the 5 (fewer: a shorter run to iterate)
    double max_s = 2000.0;   // simulated seconds at most (a short run for callgrind)
    long seed = -1;          // slam.seed; -1 = the config's
    // "harris-brief" (default): the daemon's own vision::Enhancer + features::CornerExtractor
    // with the [enhance] and [features] keys; any other detectorName() goes through
    // features::FeatureExtractor (OpenCV; the earlier rows of src/slam/README.md used "harris").
    std::string detector_name = "harris-brief";
    std::string diag_path;   // --diag FILE: one CSV row per frame (error time series)
    // --diag-vo: slam::VisualOdometry on every frame pair of the filter's features, its
    // increments and the commanded ones against the truth (vo_*, cmd_*); --vo-* its knobs;
    // --diag-vo-csv FILE: one row per pair.
    bool diag_vo = false;
    bool vo_true_points = false;  // --diag-vo-true-points: the renderer's surface points, not the plane
    double vo_max_range_m = -1.0, vo_min_range_m = -1.0, vo_tilt_sigma_deg = -1.0;  // -1: the config's
    // --vo-ground MASK (VisualOdometryParams::ground_dof), --vo-ground-tilt-deg, --vo-body-turn-deg,
    // --vo-ground-rel: the ground model's knobs (branch voground15); -1: the config's.
    int vo_ground_dof = -1;
    double vo_ground_tilt_deg = -1.0, vo_body_turn_deg = -1.0, vo_ground_rel = -1.0;
    std::string vo_csv_path;
    // --mask terrain: the renderer's terrain mask (ground truth) limits the corners; --mask
    // horizon: HL's ground mask as the daemon's VisionStage computes it (the [horizon] keys, the
    // raw frame, the flat-ground horizon predicted from the accelerometer's held roll/pitch).
    std::string mask_name = "terrain";
    for (size_t i = 0; i < args.size(); ++i) {
        const bool has = i + 1 < args.size();
        if (args[i] == "--scenario" && has) scenario = args[++i];
        else if (args[i] == "--particles" && has) particles = std::atoi(args[++i].c_str());
        else if (args[i] == "--frames-hz" && has) frames_hz = std::atof(args[++i].c_str());
        else if (args[i] == "--width" && has) width = std::atoi(args[++i].c_str());
        else if (args[i] == "--gps" && has) gps_model = args[++i];
        else if (args[i] == "--no-vision") vision = false;
        else if (args[i] == "--no-gps") gps_on = false;
        else if (args[i] == "--oracle-odometry") oracle_odometry = true;
        else if (args[i] == "--diag-true-init-depth") true_init_depth = true;
        else if (args[i] == "--diag-association") diag_association = true;
        else if (args[i] == "--diag-oracle-association") diag_oracle_association = diag_association = true;
        else if (args[i] == "--diag-association-px" && has) diag_association_px = std::atof(args[++i].c_str());
        else if (args[i] == "--diag-compass-sigma-deg" && has) diag_compass_sigma_deg = std::atof(args[++i].c_str());
        else if (args[i] == "--diag-compass-hz" && has) diag_compass_hz = std::atof(args[++i].c_str());
        else if (args[i] == "--skyline-compass" && has) skyline_mode = args[++i];
        else if (args[i] == "--skyline-png" && has) skyline_png = args[++i];
        else if (args[i] == "--skyline-max-baseline-m" && has) skyline_params.max_baseline_m = std::atof(args[++i].c_str());
        else if (args[i] == "--skyline-min-step-gray" && has) skyline_params.min_step_gray = std::atof(args[++i].c_str());
        else if (args[i] == "--skyline-sigma-scale" && has) skyline_params.sigma_scale = std::atof(args[++i].c_str());
        else if (args[i] == "--diag-repeat") diag_repeat = true;
        else if (args[i] == "--diag-repeat-same-pose") diag_repeat_same_pose = true;
        else if (args[i] == "--diag-repeat-shift-px" && has) diag_repeat_shift_px = std::atof(args[++i].c_str());
        else if (args[i] == "--diag-supersample" && has) diag_supersample = std::atoi(args[++i].c_str());
        else if (args[i] == "--oracle-pose") oracle = true;
        else if (args[i] == "--frame-weight-cap" && has) frame_cap = std::atof(args[++i].c_str());
        else if (args[i] == "--legs" && has) legs = std::atoi(args[++i].c_str());
        else if (args[i] == "--max-s" && has) max_s = std::atof(args[++i].c_str());
        else if (args[i] == "--seed" && has) seed = std::atol(args[++i].c_str());
        else if (args[i] == "--detector" && has) detector_name = args[++i];
        else if (args[i] == "--diag" && has) diag_path = args[++i];
        else if (args[i] == "--diag-vo") diag_vo = true;
        else if (args[i] == "--diag-vo-true-points") diag_vo = vo_true_points = true;
        else if (args[i] == "--diag-vo-csv" && has) vo_csv_path = args[++i], diag_vo = true;
        else if (args[i] == "--vo-max-range-m" && has) vo_max_range_m = std::atof(args[++i].c_str());
        else if (args[i] == "--vo-min-range-m" && has) vo_min_range_m = std::atof(args[++i].c_str());
        else if (args[i] == "--vo-tilt-sigma-deg" && has) vo_tilt_sigma_deg = std::atof(args[++i].c_str());
        else if (args[i] == "--vo-ground" && has) vo_ground_dof = std::atoi(args[++i].c_str());
        else if (args[i] == "--vo-ground-tilt-deg" && has) vo_ground_tilt_deg = std::atof(args[++i].c_str());
        else if (args[i] == "--vo-body-turn-deg" && has) vo_body_turn_deg = std::atof(args[++i].c_str());
        else if (args[i] == "--vo-ground-rel" && has) vo_ground_rel = std::atof(args[++i].c_str());
        else if (args[i] == "--mask" && has) mask_name = args[++i];
        else if (args[i] == "--set" && has) ++i;  // applySetOptions below
        else {
            std::fprintf(stderr, "slam: unknown option '%s'\n", args[i].c_str());
            return 2;
        }
    }
    features::Detector detector = features::Detector::HarrisBrief;
    if (!features::detectorFromName(detector_name, detector) || !features::binaryDescriptor(detector)) {
        std::fprintf(stderr, "slam: unknown or non-binary detector '%s'\n", detector_name.c_str());
        return 2;
    }
    if (mask_name != "terrain" && mask_name != "horizon") {
        std::fprintf(stderr, "slam: --mask takes terrain or horizon, not '%s'\n", mask_name.c_str());
        return 2;
    }
    core::Config cfg;
    core::ConfigError cerr;
    const std::string path = std::string(SNOMOTE_SOURCE_DIR) + "/config/sim.toml";
    if (!core::loadConfig(path, cfg, cerr)) {
        std::fprintf(stderr, "slam: %s\n", cerr.message.c_str());
        return 1;
    }
    // rolling-hills: config/sim.toml's own world and the switchbacks below (the figures of
    // record). Another scenario (its config/scenarios/NAME.toml world over it): a zigzag
    // from base camp to its goal, for diagnostics such as --diag-vo.
    if (scenario != "rolling-hills" &&
        !sim::loadScenario(std::string(SNOMOTE_SOURCE_DIR) + "/config/scenarios/" + scenario + ".toml", cfg, cerr)) {
        std::fprintf(stderr, "slam: %s\n", cerr.message.c_str());
        return 2;
    }
    // --set section.key=value over config/sim.toml, e.g. --set slam.pixel_sigma_px=3
    if (!applySetOptions(args, "slam", cfg)) return 2;
    if (seed >= 0) cfg.slam.seed = seed;
    if (width == 0) width = static_cast<int>(cfg.slam.camera_width_px);
    if (particles < 1 || particles > 2000 || legs < 1 || legs > 5 || !(frames_hz > 0.0) || width < 80 ||
        diag_compass_sigma_deg < 0.0 || !(diag_compass_hz > 0.0) ||
        (!skyline_mode.empty() && skyline_mode != "measure" && skyline_mode != "fuse") ||
        (gps_model != "thesis" && gps_model != "realistic")) {
        std::fprintf(stderr, "slam: bad option value\n");
        return 2;
    }
    const double scale = width / 640.0;
    cfg.sim.enabled = true;
    cfg.sim.gps_model = gps_model;
    cfg.sim.camera_rate_hz = frames_hz;
    cfg.sim.camera_width_px = width;
    cfg.sim.camera_height_px = static_cast<int64_t>(std::lround(480 * scale));
    cfg.sim.camera_fx_px = cfg.sim.camera_fy_px = 560.0 * scale;
    cfg.slam.particles = particles;
    cfg.slam.camera_width_px = cfg.sim.camera_width_px;
    cfg.slam.camera_height_px = cfg.sim.camera_height_px;
    cfg.slam.camera_fx_px = cfg.slam.camera_fy_px = cfg.sim.camera_fx_px;
    cfg.slam.camera_cx_px = (cfg.sim.camera_width_px - 1) / 2.0;
    cfg.slam.camera_cy_px = (cfg.sim.camera_height_px - 1) / 2.0;
    std::string err;
    std::unique_ptr<sim::World> world = sim::World::create(cfg, err);
    if (!world) {
        std::fprintf(stderr, "slam: %s\n", err.c_str());
        return 1;
    }
    world->setDirectDrive(true);
    slam::FastSlamParams slam_params = slam::FastSlamParams::fromConfig(cfg);
    if (frame_cap > 0.0) slam_params.max_frame_log_weight_drop = frame_cap;
    slam::FastSlam filter(slam_params);
    filter.setDiagnosticOracleAssociation(diag_oracle_association);
    const cv::Size frame_size(static_cast<int>(cfg.sim.camera_width_px),
                              static_cast<int>(cfg.sim.camera_height_px));
    const bool daemon_path = detector == features::Detector::HarrisBrief;
    features::ExtractorParams xp;
    xp.detector = detector;
    features::FeatureExtractor extractor(xp);  // the OpenCV comparison path only
    vision::Enhancer enhancer(vision::enhanceParamsFromConfig(cfg), frame_size);
    // The daemon's VisionStage: corners on features.pyramid_level, in frame pixels.
    // features.tracker = "klt": the corners followed by CornerTracker, as VisionStage does.
    features::TrackerParams tracker_params;
    std::string tracker_error;
    if (!features::trackerParamsFromConfig(cfg, tracker_params, tracker_error)) {
        std::fprintf(stderr, "slam: %s\n", tracker_error.c_str());
        return 2;
    }
    features::CornerTracker tracker(features::cornerParamsFromConfig(cfg), tracker_params, frame_size,
                                    features::pyramidLevelFromConfig(cfg));
    features::LevelCornerExtractor& corners = tracker.corners();
    // The tracks' survival (features.tracker = "klt"): offered from the last frame, kept, born.
    long track_offered = 0, track_survived = 0, track_born = 0, track_lost_fb = 0, track_lost_mask = 0;
    std::vector<slam::Observation> obs(static_cast<size_t>(cfg.slam.max_observations));
    std::vector<slam::Observation> obs2(obs.size());
    std::vector<float> responses(obs.size());
    std::vector<RepeatCorner> repeat_prev, repeat_now;
    RepeatStats repeat_stats, same_pose_stats;
    const int max_hamming = static_cast<int>(cfg.slam.max_descriptor_distance);
    const sim::CameraIntrinsics intrinsics = world->intrinsics();
    // --mask horizon: the daemon's HL on the raw frame, told the accelerometer's attitude.
    std::unique_ptr<vision::HorizonDetector> horizon;
    if (mask_name == "horizon")
        horizon = std::make_unique<vision::HorizonDetector>(vision::horizonParamsFromConfig(cfg), frame_size);
    double held_roll = 0.0, held_pitch = 0.0;  // the last plausible accelerometer attitude
    cv::Mat margin_mask;  // features.horizon_margin_px > 0: HL's ground under the margin
    // HL's mask against the terrain mask: ground pixels that are not terrain (sky, mountains),
    // terrain pixels HL missed, and the corners that lie off the terrain.
    double hl_ground_px = 0.0, hl_false_px = 0.0, terrain_px = 0.0, hl_missed_px = 0.0;
    long corners_off_terrain = 0;
    std::unique_ptr<sim::Renderer> hires;
    cv::Mat big, gray2;
    sim::CameraIntrinsics k_hi = intrinsics;
    if (diag_supersample > 1) {
        const int ss = diag_supersample;
        k_hi.width *= ss;
        k_hi.height *= ss;
        k_hi.fx *= ss;
        k_hi.fy *= ss;
        k_hi.cx = ss * (intrinsics.cx + 0.5) - 0.5;
        k_hi.cy = ss * (intrinsics.cy + 0.5) - 0.5;
        sim::AppearanceParams ap = sim::AppearanceParams::fromConfig(cfg);
        ap.noise_gray *= ss;
        hires = std::make_unique<sim::Renderer>(world->terrain(), k_hi, ap, 2);
    }
    // A frame of `cam` as the bench sees it (supersampled or not), into `out`.
    auto renderAt = [&](const sim::CameraPose& cam, uint64_t index, cv::Mat& out) {
        if (hires) {
            hires->render(cam, index, big, nullptr);
            cv::resize(big, out, cv::Size(intrinsics.width, intrinsics.height), 0, 0, cv::INTER_AREA);
        } else {
            world->renderer().render(cam, index, out, nullptr);
        }
    };
    std::vector<float> true_range(obs.size());
    std::vector<Eigen::Vector3f> true_point(obs.size()), prev_point;
    // The corners' own repeatability (--diag-association, no filter involved): for each corner of
    // the previous frame, the angle from the current true camera between its surface point and the
    // nearest current corner's, counted when under 50 px (in view); under 1 px and under 3 px.
    long repeat_n = 0, repeat_1px = 0, repeat_3px = 0;
    // Associations checked / wrong, on turns and straights (--diag-association).
    uint64_t diag_checked[2] = {0, 0}, diag_wrong[2] = {0, 0};
    std::FILE* diag = nullptr;
    if (!diag_path.empty()) {
        diag = std::fopen(diag_path.c_str(), "w");
        if (!diag) {
            std::fprintf(stderr, "slam: cannot write %s\n", diag_path.c_str());
            return 1;
        }
        std::fprintf(diag, "t_s,wp,ex,ey,ez,sx,sy,sz,droll,dpitch,dyaw,syaw,yaw_rate_dps,ess,"
                           "assoc,new,active,features,resamples,gps_ex,gps_ey,gps_ez,tx,ty,tz,mx,my,mz,ox,oy,oz,"
                           "map_scale,map_yaw_deg,true_pitch,true_yaw,accel_droll,accel_dpitch,speed_scale,true_slip\n");
    }
    Eigen::Vector3d last_gps_err(0, 0, 0);
    // The accelerometer's own roll/pitch error against the truth (the error budget).
    double accel_sr = 0.0, accel_sp = 0.0, last_accel_dr = 0.0, last_accel_dp = 0.0;
    const weather::TransferParams transfer = weather::transferParamsFromConfig(cfg);
    const double accel_period_s = 1.0 / cfg.adc.rate_hz;
    double next_accel_s = 0.0;
    // --diag-compass-*: its own generator, so the filter's draws are those of a run without it.
    std::mt19937_64 compass_rng(static_cast<uint64_t>(cfg.slam.seed) * 7919u + 13u);
    std::normal_distribution<double> compass_noise(0.0, 1.0);
    double next_compass_s = 0.0, compass_se = 0.0;
    long compass_updates = 0;
    // --skyline-compass: the camera of the frames, its fixes' error against the truth.
    skyline_params.fx_px = cfg.slam.camera_fx_px;
    skyline_params.fy_px = cfg.slam.camera_fy_px;
    skyline_params.cx_px = cfg.slam.camera_cx_px;
    skyline_params.cy_px = cfg.slam.camera_cy_px;
    skyline_params.width_px = static_cast<int>(cfg.slam.camera_width_px);
    skyline_params.height_px = static_cast<int>(cfg.slam.camera_height_px);
    skyline_params.tilt_down_rad = cfg.slam.camera_pitch_down_deg * kPi / 180.0;
    vision::SkylineCompass skyline(skyline_params);
    vision::CompassFix skyline_fix;
    long skyline_frames = 0, skyline_fixes = 0, skyline_columns = 0, skyline_reasons[vision::CompassFix::kReasonCount] = {};
    double skyline_se = 0.0, skyline_chi2 = 0.0, skyline_prior_se = 0.0, skyline_sigma_sum = 0.0;
    long accel_updates = 0;

    // The rover starts at base camp with a known pose (thesis: known start).
    {
        const sim::Pose& t = world->pose();
        slam::Pose p0;
        p0.position_m = t.position_enu;
        p0.orientation = t.orientation;
        filter.reset(p0, (Eigen::Matrix<double, 6, 1>() << 0.2, 0.2, 0.1, 0.01, 0.01, 0.02).finished());
    }
    // Switchbacks up the valley (about 550 m).
    Eigen::Vector2d waypoints[] = {{80, 60}, {-40, 120}, {80, 180}, {-40, 240}, {0, 270}};
    if (scenario != "rolling-hills") {
        // Four legs zigzagging 25 m either side of the line from the start to the goal.
        const Eigen::Vector2d s0 = world->pose().position_enu.head<2>();
        const Eigen::Vector2d g(cfg.sim.goal_east_m, cfg.sim.goal_north_m);
        const Eigen::Vector2d along = g - s0, side = Eigen::Vector2d(-along.y(), along.x()).normalized() * 25.0;
        for (int k = 0; k < 4; ++k) waypoints[k] = s0 + along * (0.2 * (k + 1)) + (k % 2 ? -side : side);
        waypoints[4] = g;
    }
    // --diag-vo: the pairs' increments (commanded, visual, true).
    // The filter's own visual odometry parameters ([slam] vo_*), the bench's --vo-* over them.
    slam::VisualOdometryParams vo_params = slam_params.vo;
    if (vo_max_range_m > 0.0) vo_params.max_range_m = vo_max_range_m;
    if (vo_min_range_m >= 0.0) vo_params.min_range_m = vo_min_range_m;
    if (vo_tilt_sigma_deg >= 0.0) vo_params.tilt_sigma_rad = vo_tilt_sigma_deg * kPi / 180.0;
    if (vo_ground_dof >= 0) vo_params.ground_dof = vo_ground_dof;
    if (vo_ground_tilt_deg >= 0.0) vo_params.ground_tilt_sigma_rad = vo_ground_tilt_deg * kPi / 180.0;
    if (vo_body_turn_deg >= 0.0) vo_params.body_turn_sigma_rad = vo_body_turn_deg * kPi / 180.0;
    if (vo_ground_rel >= 0.0) vo_params.ground_rel_scale = vo_ground_rel;
    vo_params.capacity = static_cast<int>(obs.size());
    slam::VisualOdometry vo(vo_params, slam_params.camera);
    std::vector<Eigen::Vector3f> vo_body_point(obs.size());
    IncrementStats vo_stats, cmd_stats, vo_cmd_on_fix;
    long vo_pairs = 0, vo_fixes = 0, vo_inliers = 0, vo_matches = 0;
    double vo_chi2 = 0.0, cmd_d = 0.0, cmd_yaw = 0.0;
    bool vo_have_prev = false;
    sim::Pose vo_prev_pose;
    std::FILE* vo_csv = nullptr;
    if (!vo_csv_path.empty()) {
        vo_csv = std::fopen(vo_csv_path.c_str(), "w");
        if (!vo_csv) {
            std::fprintf(stderr, "slam: cannot write %s\n", vo_csv_path.c_str());
            return 1;
        }
        std::fprintf(vo_csv, "t_s,valid,pairs,inliers,true_dx,true_dy,true_dyaw_deg,vo_dx,vo_dy,vo_dyaw_deg,sd_dx,sd_dy,sd_dyaw_deg,"
                             "cmd_d,cmd_dyaw_deg,true_dpitch_deg,true_pitch_deg,vo_dpitch_deg,vo_droll_deg,vo_ground_pitch_deg,"
                             "vo_ground_roll_deg,true_droll_deg\n");
    }
    size_t wp = 0;
    const double dt = 0.1, max_speed = cfg.sim.max_speed_mps, wheelbase = cfg.sim.wheelbase_m;
    cv::Mat gray, enhanced;
    sim::GroundTruth truth;
    uint64_t frames_seen = 0;
    double se = 0, ae[3] = {0, 0, 0}, sr = 0, sp = 0, sy = 0;
    long samples = 0, inside95 = 0;
    double gps_se = 0;
    long gps_n = 0;
    double slam_s = 0, feat_s = 0;
    long updates = 0, assoc_sum = 0, feat_sum = 0;
    double frame_ess_sum = 0.0;
    int max_active = 0;
    const double start_distance = world->rover().distanceM();
    int steps = 0;
    const size_t wp_end = static_cast<size_t>(legs);
    const int max_steps = static_cast<int>(std::min(max_s / 0.1, 20000.0));
    while (wp < wp_end && steps < max_steps) {
        ++steps;
        const sim::Pose& t = world->pose();
        const Eigen::Vector2d d = waypoints[wp] - t.position_enu.head<2>();
        if (d.norm() < 3.0) {
            ++wp;
            continue;
        }
        // Waypoint follower on the true pose (the control stage is another engineer's work).
        const double bearing = std::atan2(d.y(), d.x());
        const double err_rad = std::remainder(bearing - t.yaw_rad, 2 * kPi);
        const double steer_deg = std::clamp(0.5 * err_rad * 180.0 / kPi, -8.0, 8.0);
        const double duty = 1.0;
        world->setCommand(duty, steer_deg);
        world->step(static_cast<int64_t>(dt * 1e9));
        const double v_cmd = duty * max_speed;
        const slam::Control u =
            oracle_odometry ? slam::Control{world->rover().speedMps(), world->rover().yawRateRps()}
                            : slam::Control{v_cmd, v_cmd * std::tan(steer_deg * kPi / 180.0) / wheelbase};
        auto t0 = std::chrono::steady_clock::now();
        filter.predict(u, dt);
        cmd_d += u.speed_mps * dt;
        cmd_yaw += u.yaw_rate_rps * dt;
        const double now_s = steps * dt;
        if ((slam_params.attitude_sigma_rad > 0.0 || horizon) && now_s >= next_accel_s) {
            // The daemon's sense(): ADC volts -> g -> roll/pitch (driving accelerations and
            // all), skipped like the daemon skips implausible readings.
            next_accel_s += accel_period_s;
            const double a[3] = {
                weather::accelG(world->adc(sim::AdcSignal::AccelX).volts(), transfer),
                weather::accelG(world->adc(sim::AdcSignal::AccelY).volts(), transfer),
                weather::accelG(world->adc(sim::AdcSignal::AccelZ).volts(), transfer)};
            double roll = 0.0, pitch = 0.0;
            const bool plausible = daemon::attitudeFromAccel(a, roll, pitch);
            if (plausible) {
                held_roll = roll;
                held_pitch = pitch;
            }
            if (plausible && slam_params.attitude_sigma_rad > 0.0) {
                filter.observeAttitude(roll, pitch, slam_params.attitude_sigma_rad);
                ++accel_updates;
                last_accel_dr = wrapDeg(roll - world->pose().roll_rad);
                last_accel_dp = wrapDeg(pitch - world->pose().pitch_rad);
                accel_sr += last_accel_dr * last_accel_dr;
                accel_sp += last_accel_dp * last_accel_dp;
            }
        }
        slam_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (world->framesDue() != frames_seen) {
            frames_seen = world->framesDue();
            world->renderDueFrame(gray, &truth);
            if (hires) renderAt(truth.camera, world->framesDue(), gray);
            if (!skyline_mode.empty()) {
                // The raw frame, the filter's estimate as the prior (before this frame's update).
                const slam::Estimate pe0 = filter.estimate();
                const Eigen::Vector3d rpy0 = slam::rollPitchYaw(pe0.mean.orientation);
                const auto c0 = std::chrono::steady_clock::now();
                skyline_fix = skyline.update(gray, rpy0[0], rpy0[1], rpy0[2], pe0.mean.position_m.head<2>());
                const vision::CompassFix& fx = skyline_fix;
                slam_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - c0).count();
                ++skyline_frames;
                skyline_columns += fx.columns;
                ++skyline_reasons[fx.reason];
                if (!skyline_png.empty() && skyline_frames == 20) cv::imwrite(skyline_png, gray);
                if (fx.valid) {
                    const double e_deg = wrapDeg(fx.yaw_rad - world->pose().yaw_rad);
                    ++skyline_fixes;
                    skyline_se += e_deg * e_deg;
                    skyline_chi2 += std::pow(e_deg / (fx.sigma_rad * 180.0 / kPi), 2);
                    skyline_sigma_sum += fx.sigma_rad * 180.0 / kPi;
                    const double p_deg = wrapDeg(rpy0[2] - world->pose().yaw_rad);
                    skyline_prior_se += p_deg * p_deg;
                }
            }
            auto f0 = std::chrono::steady_clock::now();
            size_t n = 0;
            const cv::Mat* mask = &truth.terrain_mask;
            if (horizon) {
                // VisionStage::horizon(): camera pitch up = -(mount tilt down + nose-down pitch).
                const vision::HorizonLine predicted = vision::predictHorizonFlatGround(
                    -(cfg.slam.camera_pitch_down_deg * kPi / 180.0 + held_pitch), held_roll,
                    cfg.slam.camera_fx_px, cfg.slam.camera_fy_px, cfg.slam.camera_cx_px, cfg.slam.camera_cy_px);
                horizon->detect(gray, predicted);
                mask = &horizon->result().ground_mask;
                if (cfg.features.horizon_margin_px > 0.0) {  // as VisionStage::features()
                    margin_mask.create(frame_size, CV_8UC1);
                    daemon::groundBelowHorizon(horizon->result(), cfg.features.horizon_margin_px, margin_mask);
                    mask = &margin_mask;
                }
                for (int y = 0; y < mask->rows; ++y)
                    for (int x = 0; x < mask->cols; ++x) {
                        const bool g = mask->at<uint8_t>(y, x) != 0, on = truth.terrain_mask.at<uint8_t>(y, x) != 0;
                        hl_ground_px += g ? 1.0 : 0.0;
                        hl_false_px += g && !on ? 1.0 : 0.0;
                        terrain_px += on ? 1.0 : 0.0;
                        hl_missed_px += on && !g ? 1.0 : 0.0;
                    }
            }
            if (daemon_path) {
                enhancer.apply(gray);
                n = tracker.track(enhancer.output(), *mask, obs);
                const features::CornerTracker::Stats& ts = tracker.lastStats();
                track_offered += static_cast<long>(ts.offered);
                track_survived += static_cast<long>(ts.survived);
                track_born += static_cast<long>(ts.born);
                track_lost_fb += static_cast<long>(ts.lost_fb);
                track_lost_mask += static_cast<long>(ts.lost_mask);
            } else {
                extractor.enhance(gray, enhanced);
                n = extractor.extract(enhanced, *mask, obs);
            }
            feat_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - f0).count();
            for (size_t k = 0; k < n; ++k) {
                const int col = std::clamp(static_cast<int>(std::lround(obs[k].u_px)), 0, truth.terrain_mask.cols - 1);
                const int row = std::clamp(static_cast<int>(std::lround(obs[k].v_px)), 0, truth.terrain_mask.rows - 1);
                if (truth.terrain_mask.at<uint8_t>(row, col) == 0) ++corners_off_terrain;
            }
            if (diag_repeat) {
                for (size_t k = 0; k < n; ++k) responses[k] = daemon_path ? corners.extractor().lastResponse(k) : 0.0f;
                const std::span<const slam::Observation> now(obs.data(), n);
                scoreRepeat(repeat_prev, intrinsics, truth.camera, truth.range_m, now, max_hamming, repeat_stats);
                collectRepeat(truth, now, std::span<const float>(responses.data(), daemon_path ? n : 0), repeat_now);
                std::swap(repeat_prev, repeat_now);
                if (diag_repeat_same_pose && daemon_path) {
                    // The same pose again with new sensor noise (and turned by the shift).
                    sim::CameraPose cam2 = truth.camera;
                    const double a = diag_repeat_shift_px / intrinsics.fx;
                    cam2.r_world_cam = cam2.r_world_cam * Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
                    renderAt(cam2, world->framesDue() + (1ull << 40), gray2);
                    enhancer.apply(gray2);
                    const size_t n2 = corners.extract(enhancer.output(), *mask, obs2);
                    scoreRepeat(repeat_prev, intrinsics, cam2, truth.range_m,
                                std::span<const slam::Observation>(obs2.data(), n2), max_hamming, same_pose_stats);
                }
            }
            if (diag_vo) {
                const sim::Pose& fp = world->framePose();
                if (vo_true_points) {
                    // The renderer's surface point under each corner, in the true body frame.
                    const Eigen::Matrix3d rbw = fp.orientation.conjugate().toRotationMatrix();
                    for (size_t k = 0; k < n; ++k) {
                        const int col = std::clamp(static_cast<int>(std::lround(obs[k].u_px)), 0, truth.world_enu.cols - 1);
                        const int row = std::clamp(static_cast<int>(std::lround(obs[k].v_px)), 0, truth.world_enu.rows - 1);
                        const cv::Vec3f w = truth.world_enu.at<cv::Vec3f>(row, col);
                        const Eigen::Vector3d pw(w[0], w[1], w[2]);
                        vo_body_point[k] = (rbw * (pw - fp.position_enu)).cast<float>();
                    }
                }
                const slam::OdometryIncrement& inc =
                    vo_true_points ? vo.updateWithTruePoints(std::span<const slam::Observation>(obs.data(), n),
                                                             std::span<const Eigen::Vector3f>(vo_body_point.data(), n),
                                                             cmd_d, cmd_yaw)
                                   : vo.update(std::span<const slam::Observation>(obs.data(), n), cmd_d, cmd_yaw);
                if (vo_have_prev) {
                    // The truth in the previous frame's body axes (its ground plane).
                    const Eigen::Vector3d dt3 = vo_prev_pose.orientation.conjugate() * (fp.position_enu - vo_prev_pose.position_enu);
                    const Eigen::Matrix3d rr = (vo_prev_pose.orientation.conjugate() * fp.orientation).toRotationMatrix();
                    const double true_dyaw = std::atan2(rr(1, 0), rr(0, 0));
                    ++vo_pairs;
                    // The command as an increment: the chord of the commanded arc.
                    const double cmd_dx = cmd_d * std::cos(0.5 * cmd_yaw), cmd_dy = cmd_d * std::sin(0.5 * cmd_yaw);
                    cmd_stats.add(cmd_dx - dt3.x(), wrapDeg(cmd_yaw - true_dyaw), cmd_dy - dt3.y(), dt3.x());
                    if (inc.valid) {
                        ++vo_fixes;
                        vo_inliers += inc.inliers;
                        vo_matches += inc.pairs;
                        vo_stats.add(inc.dx_m - dt3.x(), wrapDeg(inc.dyaw_rad - true_dyaw), inc.dy_m - dt3.y(), dt3.x());
                        vo_cmd_on_fix.add(cmd_dx - dt3.x(), wrapDeg(cmd_yaw - true_dyaw), cmd_dy - dt3.y(), dt3.x());
                        const Eigen::Vector3d e(inc.dx_m - dt3.x(), inc.dy_m - dt3.y(), std::remainder(inc.dyaw_rad - true_dyaw, 2 * kPi));
                        vo_chi2 += e.dot(inc.cov.ldlt().solve(e));
                    }
                    if (vo_csv)
                        std::fprintf(vo_csv, "%.1f,%d,%d,%d,%.4f,%.4f,%.3f,%.4f,%.4f,%.3f,%.4f,%.4f,%.3f,%.4f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f\n", now_s,
                                     inc.valid ? 1 : 0, inc.pairs, inc.inliers, dt3.x(), dt3.y(), true_dyaw * 180.0 / kPi,
                                     inc.dx_m, inc.dy_m, inc.dyaw_rad * 180.0 / kPi, std::sqrt(inc.cov(0, 0)),
                                     std::sqrt(inc.cov(1, 1)), std::sqrt(inc.cov(2, 2)) * 180.0 / kPi, cmd_d,
                                     cmd_yaw * 180.0 / kPi, wrapDeg(fp.pitch_rad - vo_prev_pose.pitch_rad),
                                     fp.pitch_rad * 180.0 / kPi, inc.dpitch_rad * 180.0 / kPi, inc.droll_rad * 180.0 / kPi,
                                     std::atan(inc.ground_pitch) * 180.0 / kPi, std::atan(inc.ground_roll) * 180.0 / kPi,
                                     wrapDeg(fp.roll_rad - vo_prev_pose.roll_rad));
                }
                vo_prev_pose = fp;
                vo_have_prev = true;
                cmd_d = cmd_yaw = 0.0;
            }
            t0 = std::chrono::steady_clock::now();
            if (oracle) {
                slam::Pose tp;
                tp.position_m = world->framePose().position_enu;
                tp.orientation = world->framePose().orientation;
                for (int k = 0; k < filter.particleCount(); ++k) filter.setParticle(k, tp, 0.0);
            }
            if (true_init_depth) {
                for (size_t k = 0; k < n; ++k) {
                    const int col = std::clamp(static_cast<int>(std::lround(obs[k].u_px)), 0, truth.range_m.cols - 1);
                    const int row = std::clamp(static_cast<int>(std::lround(obs[k].v_px)), 0, truth.range_m.rows - 1);
                    true_range[k] = truth.range_m.at<float>(row, col);
                }
                filter.setDiagnosticTrueRanges(std::span<const float>(true_range.data(), n));
            }
            if (diag_association) {
                // The renderer's own ENU point under the corner's pixel (its centre: at most 0.7
                // px off the corner's ray) and its camera centre.
                for (size_t k = 0; k < n; ++k) {
                    const int col = std::clamp(static_cast<int>(std::lround(obs[k].u_px)), 0, truth.world_enu.cols - 1);
                    const int row = std::clamp(static_cast<int>(std::lround(obs[k].v_px)), 0, truth.world_enu.rows - 1);
                    const cv::Vec3f w = truth.world_enu.at<cv::Vec3f>(row, col);
                    true_point[k] = Eigen::Vector3f(w[0], w[1], w[2]);
                }
                const Eigen::Vector3d c_now = truth.camera.center_enu;
                const double px = 1.0 / slam_params.camera.fx_px;
                for (const Eigen::Vector3f& p : prev_point) {
                    if (!p.allFinite()) continue;
                    const Eigen::Vector3d a = (p.cast<double>() - c_now).normalized();
                    double best = 1e9;
                    for (size_t k = 0; k < n; ++k) {
                        if (!true_point[k].allFinite()) continue;
                        const Eigen::Vector3d q = (true_point[k].cast<double>() - c_now).normalized();
                        best = std::min(best, std::acos(std::clamp(a.dot(q), -1.0, 1.0)) / px);
                    }
                    if (best < 50.0) {
                        ++repeat_n;
                        if (best < 1.0) ++repeat_1px;
                        if (best < 3.0) ++repeat_3px;
                    }
                }
                prev_point.assign(true_point.begin(), true_point.begin() + static_cast<std::ptrdiff_t>(n));
                // Wrong: the landmark's tag more than diag_association_px off the feature's ray.
                filter.setDiagnosticTruePoints(std::span<const Eigen::Vector3f>(true_point.data(), n),
                                               truth.camera.center_enu,
                                               diag_association_px / slam_params.camera.fx_px);
            }
            slam::Health before;
            if (diag_association) before = filter.health();
            if (vision) filter.observe(std::span<const slam::Observation>(obs.data(), n));
            // The headings right after the frame (whose pose sample leaves no pending motion
            // noise: the heading's innovation is then the map frame's alone): the oracle
            // compass at the first frame of each of its periods, the skyline compass' own fix.
            if (diag_compass_sigma_deg > 0.0 && now_s >= next_compass_s) {
                next_compass_s += 1.0 / diag_compass_hz;
                const double err_deg = diag_compass_sigma_deg * compass_noise(compass_rng);
                filter.observeHeading(world->pose().yaw_rad + err_deg * kPi / 180.0, diag_compass_sigma_deg * kPi / 180.0);
                compass_se += err_deg * err_deg;
                ++compass_updates;
            }
            if (skyline_mode == "fuse" && skyline_fix.valid) filter.observeHeading(skyline_fix.yaw_rad, skyline_fix.sigma_rad);
            if (diag_association) {
                const slam::Health after = filter.health();
                const int turning = std::abs(u.yaw_rate_rps) > 2.0 * kPi / 180 ? 1 : 0;
                diag_checked[turning] += after.diag_associations_checked - before.diag_associations_checked;
                diag_wrong[turning] += after.diag_associations_wrong - before.diag_associations_wrong;
            }
            slam_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            ++updates;
            feat_sum += static_cast<long>(n);
            const slam::Health h = filter.health();
            assoc_sum += h.associations;
            frame_ess_sum += h.ess;
            max_active = std::max(max_active, h.active_landmarks);
        }
        if (gps_on && world->gpsEmitted()) {
            const sim::GpsRecord& r = world->lastGps();
            if (r.valid) {
                msg::GpsFix fix;
                fix.mode = 3;
                fix.lat_deg = r.lat_deg;
                fix.lon_deg = r.lon_deg;
                fix.has_alt = true;
                fix.geoid_sep_m = sim::kSimGeoidSeparationM;
                // The antenna is 0.5 m above the ground contact point the filter estimates.
                fix.alt_m = r.h_ellipsoid_m - sim::kSimGeoidSeparationM - 0.5;
                fix.hdop = r.hdop;
                fix.vdop = r.vdop;
                fix.sigma_east_m = r.sigma_east_m;
                fix.sigma_north_m = r.sigma_north_m;
                fix.sigma_up_m = r.sigma_up_m;
                t0 = std::chrono::steady_clock::now();
                filter.observeGps(fix);
                slam_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
                gps_se += r.error_enu.squaredNorm();
                last_gps_err = r.error_enu;
                ++gps_n;
            }
        }
        const slam::Estimate e = filter.estimate();
        const Eigen::Vector3d pe = e.mean.position_m - world->pose().position_enu;
        se += pe.squaredNorm();
        for (int a = 0; a < 3; ++a) ae[a] += std::abs(pe[a]);
        const Eigen::Vector3d rpy = slam::rollPitchYaw(e.mean.orientation);
        const sim::Pose& tp = world->pose();
        sr += std::pow(wrapDeg(rpy[0] - tp.roll_rad), 2);
        sp += std::pow(wrapDeg(rpy[1] - tp.pitch_rad), 2);
        sy += std::pow(wrapDeg(rpy[2] - tp.yaw_rad), 2);
        const Eigen::Matrix3d c = e.covariance.topLeftCorner<3, 3>() + 1e-9 * Eigen::Matrix3d::Identity();
        if (pe.dot(c.ldlt().solve(pe)) < 7.815) ++inside95;  // chi-square 3 dof, 95%
        ++samples;
        if (diag && steps % 5 == 0) {
            const slam::Health hd = filter.health();
            std::fprintf(diag, "%.1f,%zu,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.2f,%.2f,%.2f,%.2f,%.2f,%.1f,%d,%d,%d,%ld,%ld,%.2f,%.2f",
                         now_s, wp, pe.x(), pe.y(), pe.z(), std::sqrt(c(0, 0)), std::sqrt(c(1, 1)),
                         std::sqrt(c(2, 2)), wrapDeg(rpy[0] - tp.roll_rad), wrapDeg(rpy[1] - tp.pitch_rad),
                         wrapDeg(rpy[2] - tp.yaw_rad), std::sqrt(std::max(0.0, e.covariance(5, 5))) * 180.0 / kPi,
                         u.yaw_rate_rps * 180.0 / kPi, hd.ess, hd.associations, hd.new_landmarks,
                         hd.active_landmarks, static_cast<long>(hd.observations), static_cast<long>(hd.resamples),
                         last_gps_err.x(), last_gps_err.y());
            // The best particle's pose in its own map and its map frame against ENU (ENU =
            // map + offset): truth - map is the map's true drift the frame filter follows.
            int best = 0;
            for (int k = 1; k < filter.particleCount(); ++k)
                if (filter.logWeight(k) > filter.logWeight(best)) best = k;
            const Eigen::Vector3d mp = filter.particlePose(best).position_m;
            const Eigen::Vector3d off = filter.particleOffset(best);
            std::fprintf(diag, ",%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.5f,%.3f,%.3f,%.3f,%.2f,%.2f,%.4f,%.4f\n",
                         last_gps_err.z(), tp.position_enu.x(), tp.position_enu.y(), tp.position_enu.z(),
                         mp.x(), mp.y(), mp.z(), off.x(), off.y(), off.z(), filter.particleMapScale(best),
                         filter.particleMapYaw(best) * 180.0 / kPi, tp.pitch_rad * 180.0 / kPi,
                         tp.yaw_rad * 180.0 / kPi, last_accel_dr, last_accel_dp,
                         filter.particleSpeedScale(best), world->rover().slip());
        }
        if (steps % 200 == 0)
            std::fprintf(stderr, "slam t=%.0f s wp %zu err %.2f %.2f %.2f m yaw %.1f deg active %d ess %.0f assoc %d new %d\n",
                         steps * dt, wp, pe.x(), pe.y(), pe.z(), wrapDeg(rpy[2] - tp.yaw_rad),
                         filter.health().active_landmarks, filter.health().ess,
                         filter.health().associations, filter.health().new_landmarks);
    }
    std::fprintf(stderr, "\n");
    if (diag) std::fclose(diag);
    if (vo_csv) std::fclose(vo_csv);
    const slam::Health h = filter.health();
    JsonLine line("slam");
    line.add("scenario", scenario).add("gps_model", gps_model)
        .add("distance_m", world->rover().distanceM() - start_distance)
        .add("position_rmse_m", std::sqrt(se / samples))
        .add("mae_x_m", ae[0] / samples).add("mae_y_m", ae[1] / samples).add("mae_z_m", ae[2] / samples)
        .add("roll_rms_deg", std::sqrt(sr / samples)).add("pitch_rms_deg", std::sqrt(sp / samples))
        .add("yaw_rms_deg", std::sqrt(sy / samples))
        .add("in95_frac", static_cast<double>(inside95) / samples)
        .add("gps_only_rmse_m", gps_n ? std::sqrt(gps_se / gps_n) : 0.0)
        .add("particles", particles)
        .add("frame_weight_cap", slam_params.max_frame_log_weight_drop)
        .add("ms_per_update", updates ? 1e3 * slam_s / updates : 0.0)
        .add("features_ms_per_frame", updates ? 1e3 * feat_s / updates : 0.0)
        .add("frames", static_cast<double>(updates))
        .add("features_per_frame", updates ? static_cast<double>(feat_sum) / updates : 0.0)
        .add("associations_per_frame", updates ? static_cast<double>(assoc_sum) / updates : 0.0)
        .add("max_active_landmarks", max_active)
        .add("resamples", static_cast<double>(h.resamples))
        .add("frame_resamples", static_cast<double>(h.frame_resamples))
        .add("mean_frame_ess", updates ? frame_ess_sum / updates : 0.0)
        .add("shared_frac", h.frames ? static_cast<double>(h.shared_particle_updates) /
                                           (static_cast<double>(h.frames) * particles)
                                     : 0.0)
        .add("gn_iterations_per_solve",
             h.frames ? static_cast<double>(h.proposal_iterations) /
                            std::max(1.0, static_cast<double>(h.frames) * particles -
                                              static_cast<double>(h.shared_particle_updates))
                      : 0.0)
        .add("descriptor_ratio", slam_params.descriptor_ratio)
        .add("ambiguous_per_frame", updates ? static_cast<double>(h.ambiguous_associations) / updates : 0.0)
        .add("consensus_gate_sigma", slam_params.consensus_gate_sigma)
        .add("consensus_reassociate", slam_params.consensus_reassociate)
        .add("consensus_max_descriptor_distance", slam_params.consensus_max_descriptor_distance)
        .add("descriptor_update", slam_params.descriptor_update)
        .add("consensus_rejected_per_frame", updates ? static_cast<double>(h.consensus_rejections) / updates : 0.0)
        .add("consensus_reassociated_per_frame", updates ? static_cast<double>(h.consensus_reassociations) / updates : 0.0)
        .add("frame_log_likelihood_divisor", slam_params.frame_log_likelihood_divisor)
        .add("proposal_min_step_mahalanobis2", slam_params.proposal_min_step_mahalanobis2)
        .add("attitude_updates", static_cast<double>(accel_updates))
        .add("accel_roll_rms_deg", accel_updates ? std::sqrt(accel_sr / accel_updates) : 0.0)
        .add("accel_pitch_rms_deg", accel_updates ? std::sqrt(accel_sp / accel_updates) : 0.0)
        .add("gps", gps_on)
        .add("oracle_odometry", oracle_odometry)
        .add("true_init_depth", true_init_depth)
        .add("diag_association", diag_association)
        .add("diag_association_px", diag_association_px)
        .add("diag_oracle_association", diag_oracle_association)
        .add("diag_compass_sigma_deg", diag_compass_sigma_deg)
        .add("diag_compass_hz", diag_compass_hz)
        .add("diag_compass_updates", static_cast<double>(compass_updates))
        .add("diag_compass_rms_deg", compass_updates ? std::sqrt(compass_se / static_cast<double>(compass_updates)) : 0.0)
        .add("skyline_compass", skyline_mode.empty() ? std::string("off") : skyline_mode)
        .add("skyline_max_baseline_m", skyline_params.max_baseline_m)
        .add("skyline_min_step_gray", skyline_params.min_step_gray)
        .add("skyline_sigma_scale", skyline_params.sigma_scale)
        .add("skyline_fix_frac", skyline_frames ? static_cast<double>(skyline_fixes) / static_cast<double>(skyline_frames) : 0.0)
        .add("skyline_columns_per_frame", skyline_frames ? static_cast<double>(skyline_columns) / static_cast<double>(skyline_frames) : 0.0)
        .add("skyline_yaw_rms_deg", skyline_fixes ? std::sqrt(skyline_se / static_cast<double>(skyline_fixes)) : 0.0)
        .add("skyline_prior_yaw_rms_deg", skyline_fixes ? std::sqrt(skyline_prior_se / static_cast<double>(skyline_fixes)) : 0.0)
        .add("skyline_mean_sigma_deg", skyline_fixes ? skyline_sigma_sum / static_cast<double>(skyline_fixes) : 0.0)
        .add("skyline_chi2_per_fix", skyline_fixes ? skyline_chi2 / static_cast<double>(skyline_fixes) : 0.0)
        .add("skyline_no_columns_frac", skyline_frames ? static_cast<double>(skyline_reasons[vision::CompassFix::kFewColumns]) / static_cast<double>(skyline_frames) : 0.0)
        .add("skyline_no_overlap_frac", skyline_frames ? static_cast<double>(skyline_reasons[vision::CompassFix::kNoOverlap]) / static_cast<double>(skyline_frames) : 0.0)
        .add("skyline_edge_frac", skyline_frames ? static_cast<double>(skyline_reasons[vision::CompassFix::kWindowEdge]) / static_cast<double>(skyline_frames) : 0.0)
        .add("skyline_ambiguous_frac", skyline_frames ? static_cast<double>(skyline_reasons[vision::CompassFix::kAmbiguous]) / static_cast<double>(skyline_frames) : 0.0)
        .add("skyline_few_inliers_frac", skyline_frames ? static_cast<double>(skyline_reasons[vision::CompassFix::kFewInliers]) / static_cast<double>(skyline_frames) : 0.0)
        .add("skyline_panorama_filled_frac", static_cast<double>(skyline.filledBins()) / skyline.panoramaBins())
        .add("diag_wrong_assoc_frac", static_cast<double>(diag_wrong[0] + diag_wrong[1]) /
                                          std::max<double>(1.0, static_cast<double>(diag_checked[0] + diag_checked[1])))
        .add("diag_wrong_assoc_frac_straight",
             static_cast<double>(diag_wrong[0]) / std::max<double>(1.0, static_cast<double>(diag_checked[0])))
        .add("diag_wrong_assoc_frac_turning",
             static_cast<double>(diag_wrong[1]) / std::max<double>(1.0, static_cast<double>(diag_checked[1])))
        .add("diag_corner_repeat_1px", repeat_n ? static_cast<double>(repeat_1px) / static_cast<double>(repeat_n) : 0.0)
        .add("diag_corner_repeat_3px", repeat_n ? static_cast<double>(repeat_3px) / static_cast<double>(repeat_n) : 0.0)
        .add("diag_checked_assoc_per_frame",
             updates ? static_cast<double>(diag_checked[0] + diag_checked[1]) / static_cast<double>(updates) : 0.0)
        .add("frames_hz", frames_hz)
        .add("diag_supersample", diag_supersample)
        .add("diag_repeat_shift_px", diag_repeat_shift_px)
        .add("width_px", width)
        .add("pyramid_level", corners.level())
        .add("tracker", cfg.features.tracker)
        .add("associate_by_track", slam_params.associate_by_track)
        .add("track_fallback", slam_params.track_fallback)
        .add("track_survival_frac", track_offered ? static_cast<double>(track_survived) / static_cast<double>(track_offered) : 0.0)
        .add("track_lost_fb_frac", track_offered ? static_cast<double>(track_lost_fb) / static_cast<double>(track_offered) : 0.0)
        .add("track_lost_mask_frac", track_offered ? static_cast<double>(track_lost_mask) / static_cast<double>(track_offered) : 0.0)
        .add("tracks_born_per_frame", updates ? static_cast<double>(track_born) / static_cast<double>(updates) : 0.0)
        .add("track_assoc_per_frame", updates ? static_cast<double>(h.track_associations) / static_cast<double>(updates) : 0.0)
        .add("track_gate_rejections_per_frame", updates ? static_cast<double>(h.track_gate_rejections) / static_cast<double>(updates) : 0.0)
        .add("track_lost_per_frame", updates ? static_cast<double>(h.track_lost) / static_cast<double>(updates) : 0.0)
        .add("diag_wrong_assoc_frac_by_track",
             static_cast<double>(h.diag_track_associations_wrong) /
                 std::max<double>(1.0, static_cast<double>(h.diag_track_associations_checked)))
        .add("diag_wrong_assoc_frac_by_descriptor",
             static_cast<double>(h.diag_associations_wrong - h.diag_track_associations_wrong) /
                 std::max<double>(1.0, static_cast<double>(h.diag_associations_checked - h.diag_track_associations_checked)))
        .add("pixel_sigma_frame_px", slam_params.pixel_sigma_px)
        .add("frame_speed_scale_sigma", slam_params.frame_speed_scale_sigma)
        .add("frame_speed_scale_sigma_per_sqrt_s", slam_params.frame_speed_scale_sigma_per_sqrt_s)
        .add("visual_odometry", slam_params.visual_odometry)
        .add("vo_sigma_scale", slam_params.vo_sigma_scale)
        .add("odometry_fix_frac", updates ? static_cast<double>(h.odometry_updates) / static_cast<double>(updates) : 0.0)
        .add("seed", static_cast<double>(cfg.slam.seed))
        .add("legs", legs)
        .add("detector", detector_name)
        .add("optimal_proposal", slam_params.optimal_proposal)
        .add("reached", wp >= wp_end);
    if (horizon)
        line.add("mask", mask_name)
            .add("horizon_margin_px", cfg.features.horizon_margin_px)
            .add("hl_false_ground_frac", hl_ground_px > 0.0 ? hl_false_px / hl_ground_px : 0.0)
            .add("hl_missed_terrain_frac", terrain_px > 0.0 ? hl_missed_px / terrain_px : 0.0)
            .add("corners_off_terrain_frac",
                 feat_sum ? static_cast<double>(corners_off_terrain) / static_cast<double>(feat_sum) : 0.0);
    if (diag_repeat) repeat_stats.print(line, "diag_repeat");
    if (diag_vo) {
        line.add("vo_fix_frac", vo_pairs ? static_cast<double>(vo_fixes) / static_cast<double>(vo_pairs) : 0.0)
            .add("vo_pairs_per_fix", vo_fixes ? static_cast<double>(vo_matches) / static_cast<double>(vo_fixes) : 0.0)
            .add("vo_inliers_per_fix", vo_fixes ? static_cast<double>(vo_inliers) / static_cast<double>(vo_fixes) : 0.0)
            .add("vo_chi2_per_fix", vo_fixes ? vo_chi2 / static_cast<double>(vo_fixes) : 0.0)
            .add("vo_max_range_m", vo_params.max_range_m).add("vo_min_range_m", vo_params.min_range_m)
            .add("vo_tilt_sigma_deg", vo_params.tilt_sigma_rad * 180.0 / kPi)
            .add("vo_ground_dof", vo_params.ground_dof)
            .add("vo_ground_tilt_deg", vo_params.ground_tilt_sigma_rad * 180.0 / kPi)
            .add("vo_body_turn_deg", vo_params.body_turn_sigma_rad * 180.0 / kPi)
            .add("vo_ground_rel", vo_params.ground_rel_scale)
            .add("vo_true_points", vo_true_points);
        vo_stats.print(line, "vo");
        vo_cmd_on_fix.print(line, "cmd_on_fix");
        cmd_stats.print(line, "cmd");
    }
    if (diag_repeat_same_pose) same_pose_stats.print(line, diag_repeat_shift_px != 0.0 ? "diag_shift" : "diag_same_pose");
    line.print();
    return 0;
}

}  // namespace snomote::bench
