// snomote-bench control: the thesis' table 3 experiment (3.3.3), closed loop in the simulator
// with ground-truth pose.
//
// Start/goal pairs at least 100 m apart on rolling-hills (config/sim.toml), each driven three
// ways by the real Controller: "direct" (goal pursuit alone), "true" (slope avoidance fed the
// simulator's true slopes, ray-cast at the grid points) and "visual" (fed the dense visual slope
// map of the rendered, CLAHE-enhanced frame, masked by the true terrain mask). The simulated
// Rover moves from the controller's motor duty and ski angle; its roll comes from the terrain
// under its footprint. The camera is rendered at the configured resolution (640x480, what the
// daemon's vision stage runs, so the [slope] calibration is the daemon's; --resolution-div 2
// renders 320x240 with the windows halved, faster for exploring but a different sensor) and the
// slope map is refreshed at 1 Hz while the controller runs at 10 Hz. Then the roll/path-length curve of the roll_free_deg knob with true
// slopes, as CSV and PNG (--curve PREFIX, default ./control_knob).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "bench.h"
#include "json.h"
#include "snomote/control/controller.h"
#include "snomote/core/config.h"
#include "snomote/sim/world.h"
#include "snomote/slope/slope_map.h"

namespace snomote::bench {
namespace {

constexpr double kRadToDeg = 180.0 / std::numbers::pi;
constexpr double kDt = 0.1;
constexpr int kSlopeEvery = 10;  // ticks between slope map refreshes (1 Hz)

enum class Mode { Direct, True, Visual };
const char* modeName(Mode m) { return m == Mode::Direct ? "direct" : m == Mode::True ? "true" : "visual"; }

struct Run {
    double avg_roll_deg = 0.0, max_roll_deg = 0.0, path_m = 0.0, time_s = 0.0, final_dist_m = 0.0;
    bool reached = false;
};

struct Trial {
    double e0, n0, heading_deg, e1, n1;
};

class Experiment {
public:
    // div: the camera's frames rendered at 1/div of the configured resolution (2: 320x240).
    bool init(const core::Config& cfg, int div, std::string& err) {
        cfg_ = cfg;
        world_ = sim::World::create(cfg, err);
        if (!world_) return false;
        k_ = world_->intrinsics();
        k_.width /= div;
        k_.height /= div;
        k_.fx /= div;
        k_.fy /= div;
        k_.cx = (k_.cx + 0.5) / div - 0.5;
        k_.cy = (k_.cy + 0.5) / div - 0.5;
        renderer_ = std::make_unique<sim::Renderer>(world_->terrain(), k_,
                                                    sim::AppearanceParams::fromConfig(cfg), 2);
        cam_.width = k_.width;
        cam_.height = k_.height;
        cam_.fx = k_.fx;
        cam_.fy = k_.fy;
        // control::CameraGeometry puts pixel centres at +0.5, the simulator at integers.
        cam_.cx = k_.cx + 0.5;
        cam_.cy = k_.cy + 0.5;
        cam_.height_m = world_->mount().height_m;
        cam_.forward_m = world_->mount().forward_m;
        cam_.tilt_down_deg = world_->mount().tilt_deg;
        dense_params_ = slope::denseParamsFromConfig(cfg);
        // The window is given in pixels of the camera's frames: half of it at half the size.
        if (div != 1) {
            dense_params_.neighbourhood_px =
                std::max(3, dense_params_.neighbourhood_px * k_.width / static_cast<int>(cfg.slam.camera_width_px)) | 1;
            dense_params_.min_window_px = std::min(dense_params_.neighbourhood_px,
                std::max(3, dense_params_.min_window_px * k_.width / static_cast<int>(cfg.slam.camera_width_px)) | 1);
        }
        if (!dense_.init(k_.width, k_.height, dense_params_)) {
            err = "bad [slope] parameters";
            return false;
        }
        truthGrid_.allocate(k_.width, k_.height, dense_params_.spacing_px);
        clahe_ = cv::createCLAHE(2.0, cv::Size(8, 8));
        return true;
    }

    const sim::Terrain& terrain() const { return world_->terrain(); }
    int width() const { return k_.width; }

    // --calibrate N: the fit of the dense estimator's slopes against the truth at this
    // benchmark's resolution (the thesis fits one linear gain, 3.2.3): N frames at random poses,
    // none on a trial's path (another seed), the least squares line of visual on true over every
    // cell both have within the controller's plane_range_m; then gain /= its slope (applied to
    // the trials that follow: an experiment, the shipped calib_gain is the config's). Returns
    // the fitted slope (0 on failure), its intercept and correlation in offset_deg / corr.
    double calibrate(int frames, double range_m, double& offset_deg, double& corr) {
        std::mt19937_64 rng(0xca1b);
        const sim::Terrain& t = world_->terrain();
        std::uniform_real_distribution<double> ue(t.minEast() + 60.0, t.maxEast() - 60.0);
        std::uniform_real_distribution<double> un(t.minNorth() + 60.0, t.maxNorth() - 60.0);
        std::uniform_real_distribution<double> uh(0.0, 360.0);
        control::Arbiter arb;
        arb.init(3, 0.1);
        control::SlopeAvoidanceParams sp;
        sp.model = control::SlopeModel::Plane;
        sp.plane_range_m = range_m;
        control::SlopeAvoidance sa;  // for its per-cell flat-ground range
        if (!sa.init(cam_, arb, sp)) return 0.0;
        double st = 0.0, sv = 0.0, stt = 0.0, stv = 0.0, svv = 0.0;
        long n = 0;
        for (int f = 0; f < frames; ++f) {
            sim::Rover rover(t, sim::RoverParams::fromConfig(cfg_), ue(rng), un(rng), uh(rng));
            const sim::Pose& pose = rover.pose();
            if (!visualSlopes(pose, 100000 + f)) continue;
            trueSlopes(pose);
            for (int r = 0; r < visualGrid_.rows; ++r) {
                for (int c = 0; c < visualGrid_.cols; ++c) {
                    if (!visualGrid_.valid.at<uint8_t>(r, c) || !truthGrid_.valid.at<uint8_t>(r, c)) continue;
                    if (visualGrid_.confidence.at<float>(r, c) < static_cast<float>(cfg_.control.min_confidence)) continue;
                    const Eigen::Vector3d d = cam_.ray(visualGrid_.centerX(c) + 0.5, visualGrid_.centerY(r) + 0.5);
                    if (d.z() > -1e-3 || cam_.height_m / -d.z() * std::hypot(d.x(), d.y()) > range_m) continue;
                    const double tv = truthGrid_.slope_deg.at<float>(r, c);
                    const double vv = visualGrid_.slope_deg.at<float>(r, c);
                    st += tv;
                    sv += vv;
                    stt += tv * tv;
                    stv += tv * vv;
                    svv += vv * vv;
                    ++n;
                }
            }
        }
        if (n < 100) return 0.0;
        const double ctt = stt - st * st / n, cvv = svv - sv * sv / n, ctv = stv - st * sv / n;
        const double k = ctv / ctt;
        if (!(k > 0.1)) return 0.0;
        offset_deg = (sv - k * st) / n;
        corr = ctv / std::sqrt(ctt * cvv);
        dense_params_.calibration.gain /= k;
        if (!dense_.init(k_.width, k_.height, dense_params_)) return 0.0;
        std::fprintf(stderr, "control: calibration over %d frames (%dx%d), %ld cells: fit slope %.4f, offset %.3f deg, r %.4f, gain %.4f\n",
                     frames, k_.width, k_.height, n, k, offset_deg, corr, dense_params_.calibration.gain);
        return k;
    }

    Run drive(const Trial& t, Mode mode, double roll_free_deg) {
        control::ControllerParams p = control::controllerParamsFromConfig(cfg_);
        p.slope.roll_free_deg = roll_free_deg;
        control::Controller ctl;
        Run run;
        if (!ctl.init(cam_, p)) return run;
        sim::Rover rover(world_->terrain(), sim::RoverParams::fromConfig(cfg_), t.e0, t.n0, t.heading_deg);
        const double dist = std::hypot(t.e1 - t.e0, t.n1 - t.n0);
        const double maxTime = 2.5 * dist / std::max(0.1, p.cruise_speed_mps) + 30.0;
        double rollSum = 0.0;
        int ticks = 0;
        bool haveGrid = false;
        msg::DriveCommand cmd;
        for (double time = 0.0; time < maxTime; time += kDt, ++ticks) {
            const sim::Pose& pose = rover.pose();
            if (mode != Mode::Direct && ticks % kSlopeEvery == 0) {
                haveGrid = mode == Mode::True ? trueSlopes(pose) : visualSlopes(pose, ticks);
                if (diag_ && mode == Mode::Visual && haveGrid) diagnose(pose, p);
            }
            const control::Pose2D p2{pose.position_enu.x(), pose.position_enu.y(), pose.yaw_rad};
            const slope::SlopeGrid* grid =
                mode == Mode::Direct || !haveGrid ? nullptr : (mode == Mode::True ? &truthGrid_ : &visualGrid_);
            // Visual slopes come inverted with the chassis attitude (visualSlopes): world slopes
            // like the true ones, no roll offset.
            const double offset = 0.0;
            // The rover's inclinometer (the same that gives the roll offset above).
            ctl.setChassisPitch(pose.pitch_rad * kRadToDeg, true);
            const bool driving = ctl.step(p2, t.e1, t.n1, grid, offset, cmd);
            if (diag_ && grid && ticks % kSlopeEvery == 0) {
                // --diag: where the rover is and what the votes said (one line per slope frame).
                const control::SlopeAvoidance& sa = ctl.slopeAvoidance();
                const control::Arbiter& arb = ctl.arbiter();
                int goalIdx = 0;
                for (int i = 1; i < arb.candidates(); ++i)
                    if (std::abs(arb.yawRate(i) - ctl.goal().desiredYawRate()) <
                        std::abs(arb.yawRate(goalIdx) - ctl.goal().desiredYawRate()))
                        goalIdx = i;
                std::fprintf(stderr,
                             "diag t %.1f e %.1f n %.1f yaw %.1f dist %.1f err %.1f roll %.1f chosen %d "
                             "roll_chosen %.2f goal_idx %d roll_goal %.2f excess %.1f\n",
                             time, p2.east_m, p2.north_m, p2.yaw_rad * kRadToDeg,
                             std::hypot(t.e1 - p2.east_m, t.n1 - p2.north_m), ctl.goal().errorRad() * kRadToDeg,
                             pose.roll_rad * kRadToDeg, ctl.decision().index, static_cast<double>(sa.avgRollDeg(ctl.decision().index)),
                             goalIdx, static_cast<double>(sa.avgRollDeg(goalIdx)), ctl.excessPathM());
            }
            if (ctl.reached()) {
                run.reached = true;
                break;
            }
            if (!driving) cmd.motor_duty = 0.0;
            rover.setCommand(cmd.motor_duty, cmd.steering_deg);
            rover.step(kDt);
            const double roll = std::abs(rover.pose().roll_rad) * kRadToDeg;
            rollSum += roll;
            run.max_roll_deg = std::max(run.max_roll_deg, roll);
        }
        run.avg_roll_deg = ticks ? rollSum / ticks : 0.0;
        run.path_m = rover.distanceM();
        run.final_dist_m = std::hypot(t.e1 - rover.pose().position_enu.x(), t.n1 - rover.pose().position_enu.y());
        run.time_s = ticks * kDt;
        return run;
    }

    bool diag_ = false;

private:
    // --diag: the plane fitted to the visual and to the true slopes of the same frame.
    void diagnose(const sim::Pose& pose, const control::ControllerParams& p) {
        if (!diagInit_) {
            control::Arbiter arb;
            arb.init(p.candidates, p.max_yaw_rate_rps);
            control::SlopeAvoidanceParams sp = p.slope;
            sp.model = control::SlopeModel::Plane;
            diagSa_.init(cam_, arb, sp);
            diagVotes_.value.assign(static_cast<size_t>(p.candidates), 0.0f);
            diagVotes_.veto.assign(static_cast<size_t>(p.candidates), 0);
            diagInit_ = true;
        }
        diagSa_.vote(visualGrid_, 0.0, diagVotes_);
        const double vx = diagSa_.planeGradX(), vy = diagSa_.planeGradY();
        const int vc = diagSa_.planeCells();
        // The same cells weighed by confidence alone, by the variance term alone, and equally.
        slope::SlopeGrid alt = visualGrid_;
        alt.variance_deg2 = cv::Mat();
        diagSa_.vote(alt, 0.0, diagVotes_);
        const double cy = diagSa_.planeGradY();
        alt.variance_deg2 = visualGrid_.variance_deg2;
        alt.confidence = cv::Mat(visualGrid_.confidence.size(), CV_32F, cv::Scalar(1.0));
        diagSa_.vote(alt, 0.0, diagVotes_);
        const double vyv = diagSa_.planeGradY();
        alt.variance_deg2 = cv::Mat();
        diagSa_.vote(alt, 0.0, diagVotes_);
        const double uy = diagSa_.planeGradY();
        trueSlopes(pose);
        diagSa_.vote(truthGrid_, 0.0, diagVotes_);
        std::fprintf(stderr, "diag gx %.4f %.4f gy %.4f %.4f cells %d %d gy_conf %.4f gy_var %.4f gy_equal %.4f\n", vx,
                     diagSa_.planeGradX(), vy, diagSa_.planeGradY(), vc, diagSa_.planeCells(), cy, vyv, uy);
    }
    bool diagInit_ = false;
    control::SlopeAvoidance diagSa_;
    control::Votes diagVotes_;

    // True slope at every grid point by casting its ray (what the renderer's truth holds there).
    bool trueSlopes(const sim::Pose& pose) {
        const sim::CameraPose cam = sim::cameraPose(pose, world_->mount());
        slope::SlopeGrid& g = truthGrid_;
        g.valid.setTo(0);
        for (int r = 0; r < g.rows; ++r) {
            for (int c = 0; c < g.cols; ++c) {
                const Eigen::Vector3d d = sim::pixelRay(k_, cam, g.centerX(c), g.centerY(r));
                double t = 0.0;
                if (!renderer_->castTerrain(cam.center_enu, d, 0.0, t)) continue;
                const Eigen::Vector3d hit = cam.center_enu + t * d;
                g.slope_deg.at<float>(r, c) = static_cast<float>(sim::trueSlopeDeg(world_->terrain(), hit, d));
                g.confidence.at<float>(r, c) = 1.0f;
                g.valid.at<uint8_t>(r, c) = 1;
            }
        }
        return true;
    }

    bool visualSlopes(const sim::Pose& pose, int tick) {
        const sim::CameraPose cam = sim::cameraPose(pose, world_->mount());
        renderer_->render(cam, static_cast<uint64_t>(tick), gray_, &truth_);
        clahe_->apply(gray_, enhanced_);
        // The inversion with the chassis' roll and pitch (the rover's accelerometer): world slopes.
        return dense_.estimate(enhanced_, truth_.terrain_mask, pose.roll_rad * kRadToDeg,
                               pose.pitch_rad * kRadToDeg, visualGrid_);
    }

    core::Config cfg_;
    std::unique_ptr<sim::World> world_;
    std::unique_ptr<sim::Renderer> renderer_;
    sim::CameraIntrinsics k_;
    control::CameraGeometry cam_;
    slope::DenseParams dense_params_;
    slope::DenseSlopeEstimator dense_;
    slope::SlopeGrid truthGrid_, visualGrid_;
    cv::Ptr<cv::CLAHE> clahe_;
    cv::Mat gray_, enhanced_;
    sim::GroundTruth truth_;
};

std::vector<Trial> makeTrials(const sim::Terrain& terrain, int n, uint64_t seed) {
    std::mt19937_64 rng(seed);
    const double margin = 60.0;
    std::uniform_real_distribution<double> ue(terrain.minEast() + margin, terrain.maxEast() - margin);
    std::uniform_real_distribution<double> un(terrain.minNorth() + margin, terrain.maxNorth() - margin);
    std::uniform_real_distribution<double> uh(0.0, 360.0);
    std::vector<Trial> out;
    while (static_cast<int>(out.size()) < n) {
        Trial t{ue(rng), un(rng), 0.0, ue(rng), un(rng)};
        const double d = std::hypot(t.e1 - t.e0, t.n1 - t.n0);
        if (d < 110.0 || d > 180.0) continue;
        // Start facing the goal (heading clockwise from north), as the thesis' trials did.
        t.heading_deg = std::fmod(90.0 - std::atan2(t.n1 - t.n0, t.e1 - t.e0) * kRadToDeg + 360.0, 360.0);
        (void)uh;
        out.push_back(t);
    }
    return out;
}

void plotCurve(const std::string& path, const std::vector<double>& knob,
               const std::vector<double>& roll, const std::vector<double>& pathInc,
               double directRoll) {
    const int w = 640, h = 480, l = 70, r = 20, t = 30, b = 60;
    cv::Mat img(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
    double xmax = 0.05, ymax = directRoll * 1.1;
    for (double p : pathInc) xmax = std::max(xmax, p * 1.1);
    for (double v : roll) ymax = std::max(ymax, v * 1.1);
    auto px = [&](double x, double y) {
        return cv::Point(l + static_cast<int>((w - l - r) * x / xmax),
                         h - b - static_cast<int>((h - t - b) * y / ymax));
    };
    cv::line(img, px(0, 0), px(xmax, 0), cv::Scalar(0, 0, 0), 1);
    cv::line(img, px(0, 0), px(0, ymax), cv::Scalar(0, 0, 0), 1);
    cv::line(img, px(0, directRoll), px(xmax, directRoll), cv::Scalar(0, 0, 200), 1);
    cv::putText(img, "direct", px(xmax * 0.85, directRoll) + cv::Point(0, -5), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 200));
    for (size_t i = 0; i < knob.size(); ++i) {
        cv::circle(img, px(pathInc[i], roll[i]), 4, cv::Scalar(200, 0, 0), cv::FILLED);
        if (i > 0) cv::line(img, px(pathInc[i - 1], roll[i - 1]), px(pathInc[i], roll[i]), cv::Scalar(200, 0, 0), 1);
        char label[32];
        std::snprintf(label, sizeof label, "%.0f deg", knob[i]);
        cv::putText(img, label, px(pathInc[i], roll[i]) + cv::Point(6, -6), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(60, 60, 60));
    }
    char axis[64];
    std::snprintf(axis, sizeof axis, "path length increase (max %.0f%%)", 100.0 * xmax);
    cv::putText(img, axis, cv::Point(l, h - 20), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0));
    std::snprintf(axis, sizeof axis, "avg roll, deg (max %.1f)", ymax);
    cv::putText(img, axis, cv::Point(5, 20), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0));
    cv::putText(img, "roll_free_deg knob, true slopes", cv::Point(w / 2 - 60, 20), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(200, 0, 0));
    cv::imwrite(path, img);
}

}  // namespace

int benchControl(const Args& args) {
    double trialsArg = 0.0;
    double goalVar = -1.0, pitchW = -1.0, patience = -1.0;
    double slopeWeight = -1.0, horizon = -1.0, range = -1.0, seedOffset = 0.0, knobArg = -1.0;
    double onlyTrial = 0.0, toGoal = -1.0, visualGain = -1.0, patienceFree = -1.0;
    std::string configPath, curve, modes, knobList, model;
    if (!optionDouble(args, "--trials", 5.0, trialsArg) ||
        !optionDouble(args, "--slope-weight", -1.0, slopeWeight) ||
        !optionDouble(args, "--horizon-s", -1.0, horizon) ||
        !optionDouble(args, "--range-m", -1.0, range) ||
        !optionDouble(args, "--knob", -1.0, knobArg) ||
        !optionDouble(args, "--goal-variance", -1.0, goalVar) ||
        !optionDouble(args, "--pitch-weight", -1.0, pitchW) ||
        !optionDouble(args, "--patience-m", -1.0, patience) ||
        !optionDouble(args, "--patience-free", -1.0, patienceFree) ||
        !optionDouble(args, "--trial-seed", 0.0, seedOffset) ||
        !optionDouble(args, "--only-trial", 0.0, onlyTrial) ||
        !optionDouble(args, "--horizon-to-goal", -1.0, toGoal) ||
        !optionDouble(args, "--visual-gain", -1.0, visualGain) ||
        !optionString(args, "--slope-model", "", model) ||
        !optionString(args, "--modes", "direct,true,visual", modes) ||
        !optionString(args, "--knobs", "0,1,3,6,10", knobList) ||
        !optionString(args, "--config", SNOMOTE_SOURCE_DIR "/config/sim.toml", configPath) ||
        !optionString(args, "--curve", "control_knob", curve))
        return 2;
    const int trials = static_cast<int>(trialsArg);
    if (trials < 1) {
        std::fprintf(stderr, "control: need --trials >= 1\n");
        return 2;
    }
    core::Config cfg;
    core::ConfigError cerr;
    if (!core::loadConfig(configPath, cfg, cerr)) {
        std::fprintf(stderr, "control: %s\n", cerr.message.c_str());
        return 2;
    }
    // Overrides of the config's [control] keys for exploring; the figures of record use none.
    if (slopeWeight >= 0.0) cfg.control.slope_weight = slopeWeight;
    if (horizon >= 0.0) cfg.control.heading_horizon_s = horizon;
    if (range >= 0.0) cfg.control.plane_range_m = range;
    if (knobArg >= 0.0) cfg.control.roll_free_deg = knobArg;
    if (goalVar > 0.0) cfg.control.goal_vote_variance = goalVar;
    if (pitchW >= 0.0) cfg.control.pitch_weight = pitchW;
    if (patience >= 0.0) cfg.control.goal_patience_m = patience;
    if (patienceFree >= 0.0) cfg.control.goal_patience_free_frac = patienceFree;
    if (!model.empty()) cfg.control.slope_model = model;
    if (toGoal >= 0.0) cfg.control.horizon_to_goal = toGoal > 0.0;
    // Diagnostic: the visual map's slopes scaled (slope.calib_gain), to test whether its
    // under-reading of cross slopes explains the visual runs' extra roll.
    if (visualGain > 0.0) cfg.slope.calib_gain = visualGain;
    if (cfg.control.slope_weight <= 0.0) {
        std::fprintf(stderr, "control: control.slope_weight is 0 in %s (slope avoidance off): pass --slope-weight\n",
                     configPath.c_str());
    }
    double divArg = 1.0;
    if (!optionDouble(args, "--resolution-div", 1.0, divArg) || divArg < 1.0) return 2;
    Experiment ex;
    ex.diag_ = hasFlag(args, "--diag");
    std::string err;
    if (!ex.init(cfg, static_cast<int>(divArg), err)) {
        std::fprintf(stderr, "control: %s\n", err.c_str());
        return 1;
    }
    double calFrames = 0.0;
    if (!optionDouble(args, "--calibrate", 0.0, calFrames)) return 2;
    if (calFrames >= 1.0) {
        double offset = 0.0, r = 0.0;
        const double k = ex.calibrate(static_cast<int>(calFrames), cfg.control.plane_range_m, offset, r);
        if (k <= 0.0) {
            std::fprintf(stderr, "control: calibration failed\n");
            return 1;
        }
        JsonLine("control").add("calibration", true).add("frames", static_cast<int>(calFrames))
            .add("width_px", ex.width()).add("fit_slope", k).add("fit_offset_deg", offset).add("r", r)
            .add("gain", cfg.slope.calib_gain / k).print();
    }
    const std::vector<Trial> list = makeTrials(ex.terrain(), trials, static_cast<uint64_t>(cfg.sim.seed) + 101u + static_cast<uint64_t>(seedOffset));
    double sumDirect = 0.0, sumTrue = 0.0, sumVisual = 0.0, pathDirect = 0.0, pathVisual = 0.0;
    bool allReached = true;
    const double knobDefault = cfg.control.roll_free_deg;
    for (int i = 0; i < trials; ++i) {
        // --only-trial N: that trial of the set alone (exploring; the summary covers it only).
        if (onlyTrial >= 1.0 && i + 1 != static_cast<int>(onlyTrial)) continue;
        for (Mode m : {Mode::Direct, Mode::True, Mode::Visual}) {
            if (modes.find(modeName(m)) == std::string::npos) continue;
            std::fprintf(stderr, "control: trial %d %s...\n", i + 1, modeName(m));
            const Run r = ex.drive(list[static_cast<size_t>(i)], m, knobDefault);
            JsonLine("control")
                .add("trial", i + 1)
                .add("mode", modeName(m))
                .add("avg_roll_deg", r.avg_roll_deg)
                .add("max_roll_deg", r.max_roll_deg)
                .add("path_m", r.path_m)
                .add("time_s", r.time_s)
                .add("reached", r.reached)
                .add("final_dist_m", r.final_dist_m)
                .add("straight_m", std::hypot(list[static_cast<size_t>(i)].e1 - list[static_cast<size_t>(i)].e0,
                                              list[static_cast<size_t>(i)].n1 - list[static_cast<size_t>(i)].n0))
                .print();
            allReached = allReached && r.reached;
            if (m == Mode::Direct) { sumDirect += r.avg_roll_deg; pathDirect += r.path_m; }
            if (m == Mode::True) sumTrue += r.avg_roll_deg;
            if (m == Mode::Visual) { sumVisual += r.avg_roll_deg; pathVisual += r.path_m; }
        }
    }
    JsonLine("control")
        .add("summary", true)
        .add("trials", trials)
        .add("roll_free_deg", knobDefault)
        .add("avg_roll_direct_deg", sumDirect / trials)
        .add("avg_roll_true_deg", sumTrue / trials)
        .add("avg_roll_visual_deg", sumVisual / trials)
        .add("avg_roll_reduction_visual", sumDirect > 0.0 ? 1.0 - sumVisual / sumDirect : 0.0)
        .add("avg_roll_reduction_true", sumDirect > 0.0 ? 1.0 - sumTrue / sumDirect : 0.0)
        .add("visual_vs_true", sumTrue > 0.0 ? sumVisual / sumTrue : 0.0)
        .add("path_increase_visual", pathDirect > 0.0 ? pathVisual / pathDirect - 1.0 : 0.0)
        .add("all_reached", allReached)
        .print();

    // The knob's curve, true slopes (no rendering), over the same trials.
    std::vector<double> knobs, rolls, incs;
    for (size_t pos = 0; pos < knobList.size();) {
        const size_t comma = knobList.find(',', pos);
        knobs.push_back(std::atof(knobList.substr(pos, comma - pos).c_str()));
        if (comma == std::string::npos) break;
        pos = comma + 1;
    }
    if (knobs.empty() || knobList == "none") return 0;
    FILE* csv = std::fopen((curve + ".csv").c_str(), "w");
    if (csv) std::fprintf(csv, "roll_free_deg,avg_roll_deg,path_m,path_increase,reached_frac\n");
    for (double k : knobs) {
        double roll = 0.0, path = 0.0;
        int reached = 0;
        for (int i = 0; i < trials; ++i) {
            std::fprintf(stderr, "control: knob %.1f trial %d...\n", k, i + 1);
            const Run r = ex.drive(list[static_cast<size_t>(i)], Mode::True, k);
            roll += r.avg_roll_deg / trials;
            path += r.path_m;
            reached += r.reached ? 1 : 0;
        }
        rolls.push_back(roll);
        incs.push_back(pathDirect > 0.0 ? path / pathDirect - 1.0 : 0.0);
        if (csv) std::fprintf(csv, "%.2f,%.4f,%.2f,%.4f,%.3f\n", k, roll, path, incs.back(), static_cast<double>(reached) / trials);
        JsonLine("control").add("knob", true).add("roll_free_deg", k).add("avg_roll_deg", roll)
            .add("path_increase", incs.back()).add("reached_frac", static_cast<double>(reached) / trials).print();
    }
    if (csv) std::fclose(csv);
    plotCurve(curve + ".png", knobs, rolls, incs, sumDirect / trials);
    std::fprintf(stderr, "control: knob curve in %s.csv and %s.png\n", curve.c_str(), curve.c_str());
    return 0;
}

}  // namespace snomote::bench

namespace snomote::bench {

// snomote-bench control-tick [--ticks N] [--config PATH] [--slope-model M]: the control stage
// alone on a synthetic slope map (rolling slopes varying across the image), for time and
// callgrind instruction counts per tick. The shipped config/sim.toml by default (its camera,
// grid spacing and [control] keys: the plane slope model and the pitch input).
int benchControlTick(const Args& args) {
    double ticksArg = 0.0;
    std::string configPath, model;
    if (!optionDouble(args, "--ticks", 1000.0, ticksArg) || ticksArg < 1.0 ||
        !optionString(args, "--config", SNOMOTE_SOURCE_DIR "/config/sim.toml", configPath) ||
        !optionString(args, "--slope-model", "", model)) {
        std::fprintf(stderr, "control-tick: need --ticks N >= 1\n");
        return 2;
    }
    const int ticks = static_cast<int>(ticksArg);
    core::Config cfg;
    core::ConfigError cerr;
    if (!core::loadConfig(configPath, cfg, cerr)) {
        std::fprintf(stderr, "control-tick: %s\n", cerr.message.c_str());
        return 2;
    }
    if (!model.empty()) cfg.control.slope_model = model;
    const control::CameraGeometry cam = control::cameraGeometryFromConfig(cfg);
    control::Controller ctl;
    if (!ctl.init(cam, control::controllerParamsFromConfig(cfg))) return 1;
    slope::SlopeGrid grid;
    grid.allocate(cam.width, cam.height, static_cast<int>(cfg.slope.grid_spacing_px));
    for (int r = 0; r < grid.rows; ++r) {
        for (int c = 0; c < grid.cols; ++c) {
            grid.slope_deg.at<float>(r, c) = static_cast<float>(12.0 * std::sin(0.05 * c + 0.1 * r));
            grid.confidence.at<float>(r, c) = 0.8f;
            grid.variance_deg2.at<float>(r, c) = 4.0f;
            grid.valid.at<uint8_t>(r, c) = r > grid.rows / 3 ? 1 : 0;
        }
    }
    ctl.setChassisPitch(2.0, true);
    int pixels = 0;
    for (int i = 0; i < ctl.slopeAvoidance().arcs(); ++i) pixels += ctl.slopeAvoidance().arcPixelCount(i);
    msg::DriveCommand cmd;
    double sink = 0.0;
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < ticks; ++i) {
        ctl.step({0.01 * i, 0.0, 0.001 * i}, 150.0, 40.0, &grid, 0.0, cmd);
        sink += cmd.yaw_rate_rps;
    }
    const auto t1 = std::chrono::steady_clock::now();
    JsonLine("control-tick")
        .add("ticks", ticks)
        .add("slope_model", cfg.control.slope_model)
        .add("grid_cells", grid.rows * grid.cols)
        .add("candidates", ctl.arbiter().candidates())
        .add("arc_pixels", pixels)
        .add("arc_time_s", ctl.slopeAvoidance().arcTime())
        .add("us_per_tick", 1e6 * std::chrono::duration<double>(t1 - t0).count() / ticks)
        .add("checksum", sink)
        .print();
    return 0;
}

}  // namespace snomote::bench
