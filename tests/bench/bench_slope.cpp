// snomote-bench slope: visual slope estimates against the simulator's per-pixel true slope
// (thesis 3.2.2 figure 30, 3.2.3 figure 34).
//
// Frames at random positions and headings in two scenarios (rolling-hills: config/sim.toml;
// crevasse-field: the same with crevasses and another seed), CLAHE-enhanced, masked with the
// true terrain mask. Each dense grid estimate and each sparse block estimate is compared with
// the true slope at its centre pixel. Visual slopes are relative to the camera, so the
// camera's own roll (known here, from the accelerometer on the rover) is added. Per method:
// Pearson r, the fit visual = a truth + b (the thesis' 0.86), error mean and sd, time per frame;
// plus the calibration fit truth - roll = gain * slope + offset for config [slope] (slope = the
// estimator's, after its geometric inversion, before the roll is added; shipped gain 1,
// offset 0); error sd per image band. `--planes`: the controlled experiment (planeExperiment).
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
#include "snomote/core/config.h"
#include "snomote/sim/renderer.h"
#include "snomote/sim/terrain.h"
#include "snomote/sim/world.h"
#include "snomote/slope/slope_map.h"

namespace snomote::bench {
namespace {

struct Samples {
    std::vector<double> visual, truth, orientation, roll, conf, row, truthWindow;
    std::vector<double> col, range, pitch, variance, chassisRoll;
    double seconds = 0.0;
    int frames = 0;
};

struct Stats {
    double mean = 0.0, sd = 0.0;
};
Stats errorStats(const Samples& s) {
    Stats st;
    const size_t n = s.visual.size();
    if (n == 0) return st;
    for (size_t i = 0; i < n; ++i) st.mean += s.visual[i] - s.truth[i];
    st.mean /= static_cast<double>(n);
    for (size_t i = 0; i < n; ++i) {
        const double d = s.visual[i] - s.truth[i] - st.mean;
        st.sd += d * d;
    }
    st.sd = std::sqrt(st.sd / static_cast<double>(n > 1 ? n - 1 : 1));
    return st;
}

bool g_shiftBorder = true;  // --no-shift: clip border windows (before issue 6's second pass)
// --dump-windows FILE --windows LIST: every dense estimate at several window sizes per frame
// (the same frames and cells), plus the cell's pixels below the ground mask's top in its
// column, for offline choices of a window schedule (src/slope/README.md).
std::FILE* g_windowDump = nullptr;
std::vector<int> g_windows;

void windowDump(const std::string& name, int frame, const sim::CameraIntrinsics& k, const slope::DenseParams& dp,
                const cv::Mat& enhanced, const sim::GroundTruth& truth, double rollDeg, double pitchDeg) {
    static std::vector<slope::DenseSlopeEstimator> ests;
    static std::vector<slope::SlopeGrid> grids;
    if (ests.size() != g_windows.size()) {
        ests.resize(g_windows.size());
        grids.resize(g_windows.size());
        for (size_t i = 0; i < g_windows.size(); ++i) {
            slope::DenseParams p = dp;
            p.neighbourhood_px = g_windows[i];
            p.min_depression_deg = 0.0;
            ests[i].init(k.width, k.height, p);
        }
    }
    for (size_t i = 0; i < ests.size(); ++i) ests[i].estimate(enhanced, truth.terrain_mask, rollDeg, pitchDeg, grids[i]);
    // Top ground row per column.
    std::vector<int> top(static_cast<size_t>(k.width), k.height);
    for (int x = 0; x < k.width; ++x)
        for (int y = 0; y < k.height; ++y)
            if (truth.terrain_mask.at<uint8_t>(y, x)) { top[static_cast<size_t>(x)] = y; break; }
    const slope::SlopeGrid& g0 = grids[0];
    for (int r = 0; r < g0.rows; ++r)
        for (int c = 0; c < g0.cols; ++c) {
            const int u = g0.centerX(c), v = g0.centerY(r);
            const float t = truth.slope_deg.at<float>(v, u);
            if (!std::isfinite(t) || !truth.terrain_mask.at<uint8_t>(v, u)) continue;
            // Lowest ground top over the columns +-60 px around the cell.
            int topMax = 0;
            for (int x = std::max(0, u - 60); x <= std::min(k.width - 1, u + 60); ++x) topMax = std::max(topMax, top[static_cast<size_t>(x)]);
            std::fprintf(g_windowDump, "%s,%d,%d,%d,%.3f,%.3f,%.3f,%d,%d", name.c_str(), frame, v, u,
                         static_cast<double>(truth.range_m.at<float>(v, u)), rollDeg, static_cast<double>(t), v - top[static_cast<size_t>(u)], v - topMax);
            for (const slope::SlopeGrid& g : grids) {
                if (g.valid.at<uint8_t>(r, c))
                    std::fprintf(g_windowDump, ",%.3f,%.4f", static_cast<double>(g.slope_deg.at<float>(r, c)),
                                 static_cast<double>(g.confidence.at<float>(r, c)));
                else
                    std::fprintf(g_windowDump, ",nan,nan");
            }
            std::fprintf(g_windowDump, "\n");
        }
}

bool runScenario(const std::string& name, core::Config cfg, int frames, bool attitude, Samples& dense,
                 Samples& sparse) {
    std::string err;
    auto world = sim::World::create(cfg, err);
    if (!world) {
        std::fprintf(stderr, "slope: scenario %s: %s\n", name.c_str(), err.c_str());
        return false;
    }
    const sim::Terrain& terrain = world->terrain();
    const sim::CameraIntrinsics& k = world->intrinsics();
    slope::DenseSlopeEstimator denseEst;
    slope::SparseSlopeEstimator sparseEst;
    slope::DenseParams dp = slope::denseParamsFromConfig(cfg);
    dp.shift_border_windows = g_shiftBorder;
    if (!denseEst.init(k.width, k.height, dp) ||
        !sparseEst.init(k.width, k.height, slope::sparseParamsFromConfig(cfg))) {
        std::fprintf(stderr, "slope: bad [slope] parameters for %dx%d\n", k.width, k.height);
        return false;
    }
    cv::Ptr<cv::CLAHE> clahe = cv::createCLAHE(2.0, cv::Size(8, 8));
    std::mt19937_64 rng(static_cast<uint64_t>(cfg.sim.seed) * 7919u + 17u);
    const double margin = 40.0;
    std::uniform_real_distribution<double> ue(terrain.minEast() + margin, terrain.maxEast() - margin);
    std::uniform_real_distribution<double> un(terrain.minNorth() + margin, terrain.maxNorth() - margin);
    std::uniform_real_distribution<double> uy(-std::numbers::pi, std::numbers::pi);
    cv::Mat gray, enhanced;
    sim::GroundTruth truth;
    slope::SlopeGrid grid;
    std::vector<slope::SparseEstimate> blocks;
    for (int f = 0; f < frames; ++f) {
        const sim::Pose pose = world->rover().settle(0, ue(rng), un(rng), uy(rng));
        const sim::CameraPose cam = sim::cameraPose(pose, world->mount());
        world->renderer().render(cam, static_cast<uint64_t>(f), gray, &truth);
        clahe->apply(gray, enhanced);
        const double rollDeg = pose.roll_rad * 180.0 / std::numbers::pi;
        auto t0 = std::chrono::steady_clock::now();
        const double pitchDeg = pose.pitch_rad * 180.0 / std::numbers::pi;
        if (attitude) {
            denseEst.estimate(enhanced, truth.terrain_mask, rollDeg, pitchDeg, grid);
        } else {
            denseEst.estimate(enhanced, truth.terrain_mask, grid);
        }
        // With the attitude the estimates are world slopes; without, relative to the chassis.
        const double addDeg = attitude ? 0.0 : rollDeg;
        auto t1 = std::chrono::steady_clock::now();
        sparseEst.estimate(enhanced, truth.terrain_mask, blocks);
        auto t2 = std::chrono::steady_clock::now();
        dense.seconds += std::chrono::duration<double>(t1 - t0).count();
        sparse.seconds += std::chrono::duration<double>(t2 - t1).count();
        ++dense.frames;
        ++sparse.frames;
        if (g_windowDump) windowDump(name, f, k, dp, enhanced, truth, rollDeg, pitchDeg);
        // The truth averaged over each estimate's window (NaN-free terrain pixels only).
        cv::Mat finite = truth.terrain_mask / 255;
        finite.convertTo(finite, CV_32F);
        cv::Mat tz = truth.slope_deg.clone();
        cv::patchNaNs(tz, 0.0);
        cv::Mat sumT, sumN;
        const int win = static_cast<int>(cfg.slope.neighbourhood_px);
        cv::boxFilter(tz, sumT, CV_32F, cv::Size(win, win), cv::Point(-1, -1), false);
        cv::boxFilter(finite, sumN, CV_32F, cv::Size(win, win), cv::Point(-1, -1), false);
        for (int r = 0; r < grid.rows; ++r) {
            for (int c = 0; c < grid.cols; ++c) {
                if (!grid.valid.at<uint8_t>(r, c)) continue;
                const float t = truth.slope_deg.at<float>(grid.centerY(r), grid.centerX(c));
                if (!std::isfinite(t)) continue;
                dense.visual.push_back(static_cast<double>(grid.slope_deg.at<float>(r, c)) + addDeg);
                dense.truth.push_back(static_cast<double>(t));
                dense.orientation.push_back(static_cast<double>(grid.orientation_deg.at<float>(r, c)));
                dense.roll.push_back(addDeg);
                dense.chassisRoll.push_back(rollDeg);
                dense.conf.push_back(static_cast<double>(grid.confidence.at<float>(r, c)));
                dense.row.push_back(grid.centerY(r));
                dense.col.push_back(grid.centerX(c));
                dense.range.push_back(static_cast<double>(truth.range_m.at<float>(grid.centerY(r), grid.centerX(c))));
                dense.pitch.push_back(pitchDeg);
                dense.variance.push_back(static_cast<double>(grid.variance_deg2.at<float>(r, c)));
                const float n = sumN.at<float>(grid.centerY(r), grid.centerX(c));
                dense.truthWindow.push_back(
                    n > 0.0f ? static_cast<double>(sumT.at<float>(grid.centerY(r), grid.centerX(c)) / n)
                             : static_cast<double>(t));
            }
        }
        for (const slope::SparseEstimate& b : blocks) {
            const float t = truth.slope_deg.at<float>(b.center_y, b.center_x);
            if (!std::isfinite(t)) continue;
            sparse.visual.push_back(b.slope_deg + rollDeg);
            sparse.truth.push_back(static_cast<double>(t));
            sparse.orientation.push_back(b.orientation_deg);
            sparse.roll.push_back(rollDeg);
        }
        if ((f + 1) % 10 == 0) std::fprintf(stderr, "slope: %s %d/%d frames\n", name.c_str(), f + 1, frames);
    }
    return true;
}

void report(const char* method, const Samples& s, const char* scenario = nullptr) {
    const slope::LinearFit fit = slope::fitLine(s.truth, s.visual);
    std::vector<double> target(s.truth.size());
    for (size_t i = 0; i < s.truth.size(); ++i) target[i] = s.truth[i] - s.roll[i];
    // The calibration fit on the estimator's slope before the roll is added (after the
    // geometric inversion): truth - roll = gain * (visual - roll) + offset.
    std::vector<double> own(s.visual.size());
    for (size_t i = 0; i < s.visual.size(); ++i) own[i] = s.visual[i] - s.roll[i];
    const slope::LinearFit calib = slope::fitLine(own, target);
    const Stats e = errorStats(s);
    const slope::LinearFit fitW = slope::fitLine(s.truthWindow, s.visual);
    JsonLine line("slope");
    line.add("method", method);
    if (scenario) line.add("scenario", scenario);
    // Error sd by image band (rows from the top): where the estimates are good.
    double bandSd[3] = {0, 0, 0};
    int64_t bandN[3] = {0, 0, 0};
    for (size_t i = 0; i < s.row.size() && i < s.visual.size(); ++i) {
        const int b = s.row[i] < 240.0 ? 0 : (s.row[i] < 360.0 ? 1 : 2);
        const double d = s.visual[i] - s.truth[i] - e.mean;
        bandSd[b] += d * d;
        ++bandN[b];
    }
    if (!s.row.empty()) {
        line.add("err_sd_rows_0_240_deg", bandN[0] ? std::sqrt(bandSd[0] / bandN[0]) : 0.0);
        line.add("err_sd_rows_240_360_deg", bandN[1] ? std::sqrt(bandSd[1] / bandN[1]) : 0.0);
        line.add("err_sd_rows_360_480_deg", bandN[2] ? std::sqrt(bandSd[2] / bandN[2]) : 0.0);
    }
    line
        .add("frames", s.frames)
        .add("estimates", static_cast<int64_t>(s.visual.size()))
        .add("r", fit.r)
        .add("r2", fit.r * fit.r)
        .add("fit_slope", fit.slope)
        .add("r_window", fitW.r)
        .add("fit_intercept_deg", fit.intercept)
        .add("err_mean_deg", e.mean)
        .add("err_sd_deg", e.sd)
        .add("ms_per_frame", s.frames ? 1e3 * s.seconds / s.frames : 0.0)
        .add("calib_gain_fit", calib.slope)
        .add("calib_offset_fit_deg", calib.intercept)
        .print();
}


// The controlled experiment (--planes): a plane inclined across the line of sight by a known
// angle, the camera level above it (no roll), random headings, the renderer's snow with its
// directional relief scaled by --directional (0 = isotropic only). Every estimate should read
// the angle. Prints per angle the orientation statistics and the median and sd of the slope
// error in five image bands (rows 80-160 ... 400-480), then the fit over all angles.
int planeExperiment(const core::Config& cfg, int frames, double directional) {
    const sim::CameraIntrinsics k = sim::CameraIntrinsics::fromConfig(cfg);
    const sim::CameraMount mount = sim::CameraMount::fromConfig(cfg);
    sim::AppearanceParams app = sim::AppearanceParams::fromConfig(cfg);
    app.directional_relief = directional;
    slope::DenseSlopeEstimator denseEst;
    slope::DenseParams dp = slope::denseParamsFromConfig(cfg);
    if (!denseEst.init(k.width, k.height, dp)) return 2;
    cv::Ptr<cv::CLAHE> clahe = cv::createCLAHE(2.0, cv::Size(8, 8));
    std::mt19937_64 rng(99);
    std::uniform_real_distribution<double> uy(-std::numbers::pi, std::numbers::pi);
    const double angles[] = {-15.0, -10.0, -5.0, 0.0, 5.0, 10.0, 15.0};
    Samples all;
    cv::Mat gray, enhanced;
    sim::GroundTruth truth;
    slope::SlopeGrid grid;
    for (double a : angles) {
        std::vector<double> o, byRow[6];
        for (int f = 0; f < frames; ++f) {
            const double yaw = uy(rng);
            const double ta = std::tan(a * std::numbers::pi / 180.0);
            // Falls to the right of heading yaw: right = (sin yaw, -cos yaw).
            const sim::Terrain plane = sim::Terrain::plane(-300.0, -300.0, 600.0, 1.0, 0.0,
                                                          -ta * std::sin(yaw), ta * std::cos(yaw));
            sim::Renderer renderer(plane, k, app, 2);
            const sim::Pose pose = sim::makePose(0, Eigen::Vector3d(0.0, 0.0, 0.0), 0.0, 0.0, yaw);
            renderer.render(sim::cameraPose(pose, mount), static_cast<uint64_t>(f), gray, &truth);
            clahe->apply(gray, enhanced);
            denseEst.estimate(enhanced, truth.terrain_mask, grid);
            for (int r = 0; r < grid.rows; ++r)
                for (int c = 0; c < grid.cols; ++c) {
                    if (!grid.valid.at<uint8_t>(r, c)) continue;
                    const float t = truth.slope_deg.at<float>(grid.centerY(r), grid.centerX(c));
                    if (!std::isfinite(t)) continue;
                    const double v = grid.orientation_deg.at<float>(r, c);
                    o.push_back(v);
                    byRow[std::min(5, grid.centerY(r) * 6 / k.height)].push_back(
                        static_cast<double>(grid.slope_deg.at<float>(r, c) - t));
                    all.visual.push_back(grid.slope_deg.at<float>(r, c));
                    all.truth.push_back(t);
                    all.orientation.push_back(v);
                    all.roll.push_back(0.0);
                }
        }
        auto median = [](std::vector<double> v) {
            if (v.empty()) return 0.0;
            std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
            return v[v.size() / 2];
        };
        double mean = 0.0, sd = 0.0;
        for (double x : o) mean += x;
        mean /= std::max<size_t>(1, o.size());
        for (double x : o) sd += (x - mean) * (x - mean);
        sd = std::sqrt(sd / std::max<size_t>(1, o.size()));
        JsonLine line("slope_plane");
        line.add("angle_deg", a).add("estimates", static_cast<int64_t>(o.size()))
            .add("median_orient_deg", median(o)).add("mean_orient_deg", mean).add("sd_orient_deg", sd);
        for (int b = 1; b < 6; ++b) {
            double m = 0.0, q = 0.0;
            for (double x : byRow[b]) m += x;
            m /= std::max<size_t>(1, byRow[b].size());
            for (double x : byRow[b]) q += (x - m) * (x - m);
            line.add(("err_band" + std::to_string(b)).c_str(), median(byRow[b]));
            line.add(("sd_band" + std::to_string(b)).c_str(), std::sqrt(q / std::max<size_t>(1, byRow[b].size())));
        }
        line.print();
    }
    all.frames = frames * 7;
    report("dense-plane", all);
    return 0;
}

}  // namespace

int benchSlope(const Args& args) {
    double framesArg = 0.0;
    std::string configPath;
    if (!optionDouble(args, "--frames", 100.0, framesArg) ||
        !optionString(args, "--config", SNOMOTE_SOURCE_DIR "/config/sim.toml", configPath))
        return 2;
    const int frames = static_cast<int>(framesArg);
    if (frames < 2) {
        std::fprintf(stderr, "slope: need --frames >= 2\n");
        return 2;
    }
    core::Config cfg;
    core::ConfigError cerr;
    if (!core::loadConfig(configPath, cfg, cerr)) {
        std::fprintf(stderr, "slope: %s\n", cerr.message.c_str());
        return 2;
    }
    // Overrides of [slope] keys for exploring; the figures of record use none.
    double window = -1.0, norm = -1.0, depression = -1.0, windowGround = -1.0, minWindow = -1.0, clearance = -1.0;
    if (!optionDouble(args, "--norm", -1.0, norm) || !optionDouble(args, "--window", -1.0, window) ||
        !optionDouble(args, "--min-depression", -1.0, depression) ||
        !optionDouble(args, "--window-ground", -1.0, windowGround) ||
        !optionDouble(args, "--min-window", -1.0, minWindow) ||
        !optionDouble(args, "--clearance", -1.0, clearance))
        return 2;
    if (windowGround >= 0.0) cfg.slope.window_ground_m = windowGround;
    if (minWindow > 0.0) cfg.slope.min_window_px = static_cast<int64_t>(minWindow);
    if (clearance >= 0.0) cfg.slope.horizon_clearance = clearance;
    if (depression >= 0.0) cfg.slope.min_depression_deg = depression;
    if (norm >= 0.0) cfg.slope.gradient_norm = static_cast<int64_t>(norm);
    if (window > 0.0) cfg.slope.neighbourhood_px = static_cast<int64_t>(window);
    if (hasFlag(args, "--planes")) {
        double directional = 1.0;
        if (!optionDouble(args, "--directional", 1.0, directional)) return 2;
        return planeExperiment(cfg, frames, directional);
    }
    Samples denseA, sparseA, denseB, sparseB;
    core::Config crevasse = cfg;
    crevasse.sim.seed = cfg.sim.seed + 2;
    crevasse.sim.crevasses = 8;
    // The estimator inverts with the chassis' roll and pitch (the rover's accelerometer);
    // --no-attitude: level-chassis inversion plus the roll added afterwards (before issue 6's
    // second pass).
    const bool attitude = !hasFlag(args, "--no-attitude");
    std::string windowDumpPath, windowList;
    if (!optionString(args, "--dump-windows", "", windowDumpPath) ||
        !optionString(args, "--windows", "61,81,121,161,201,241", windowList))
        return 2;
    if (!windowDumpPath.empty()) {
        for (size_t pos = 0; pos < windowList.size();) {
            const size_t comma = windowList.find(',', pos);
            g_windows.push_back(std::atoi(windowList.substr(pos, comma - pos).c_str()));
            if (comma == std::string::npos) break;
            pos = comma + 1;
        }
        g_windowDump = std::fopen(windowDumpPath.c_str(), "w");
        if (!g_windowDump || g_windows.empty()) return 2;
        std::fprintf(g_windowDump, "scenario,frame,row,col,range_m,roll_deg,truth_deg,below_top_px,below_top_max_px");
        for (int w : g_windows) std::fprintf(g_windowDump, ",v%d,c%d", w, w);
        std::fprintf(g_windowDump, "\n");
    }
    g_shiftBorder = !hasFlag(args, "--no-shift");
    if (!runScenario("rolling-hills", cfg, (frames + 1) / 2, attitude, denseA, sparseA) ||
        !runScenario("crevasse-field", crevasse, frames / 2, attitude, denseB, sparseB))
        return 1;
    auto merged = [](const Samples& a, const Samples& b) {
        Samples m = a;
        auto cat = [](std::vector<double>& x, const std::vector<double>& y) { x.insert(x.end(), y.begin(), y.end()); };
        cat(m.visual, b.visual);
        cat(m.truth, b.truth);
        cat(m.orientation, b.orientation);
        cat(m.roll, b.roll);
        cat(m.conf, b.conf);
        cat(m.row, b.row);
        cat(m.truthWindow, b.truthWindow);
        cat(m.col, b.col);
        cat(m.range, b.range);
        cat(m.pitch, b.pitch);
        cat(m.variance, b.variance);
        cat(m.chassisRoll, b.chassisRoll);
        m.seconds += b.seconds;
        m.frames += b.frames;
        return m;
    };
    std::string dumpPath;
    if (!optionString(args, "--dump", "", dumpPath)) return 2;
    if (!dumpPath.empty()) {
        // Every dense estimate, for breakdowns of the error (src/slope/README.md).
        FILE* f = std::fopen(dumpPath.c_str(), "w");
        if (!f) {
            std::fprintf(stderr, "slope: cannot write %s\n", dumpPath.c_str());
            return 2;
        }
        std::fprintf(f, "scenario,row,col,range_m,conf,variance_deg2,roll_deg,pitch_deg,visual_deg,truth_deg,truth_window_deg\n");
        int sc = 0;
        for (const Samples* s : {&denseA, &denseB}) {
            for (size_t i = 0; i < s->visual.size(); ++i)
                std::fprintf(f, "%d,%.0f,%.0f,%.3f,%.4f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f\n", sc, s->row[i], s->col[i],
                             s->range[i], s->conf[i], s->variance[i], s->chassisRoll[i], s->pitch[i], s->visual[i],
                             s->truth[i], s->truthWindow[i]);
            ++sc;
        }
        std::fclose(f);
    }
    if (g_windowDump) std::fclose(g_windowDump);
    report("dense", merged(denseA, denseB));
    report("sparse", merged(sparseA, sparseB));
    // Per scenario (the same estimates split), for the README's table.
    report("dense", denseA, "rolling-hills");
    report("dense", denseB, "crevasse-field");
    return 0;
}

}  // namespace snomote::bench
