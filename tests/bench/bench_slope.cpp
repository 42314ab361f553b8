// snomote-bench slope: visual slope estimates against the simulator's per-pixel true slope
// (thesis 3.2.2 figure 30, 3.2.3 figure 34).
//
// Frames at random positions and headings in two scenarios (rolling-hills: config/sim.toml;
// crevasse-field: the same with crevasses and another seed), CLAHE-enhanced, masked with the
// true terrain mask. Each dense grid estimate and each sparse block estimate is compared with
// the true slope at its centre pixel. Visual slopes are relative to the camera, so the
// camera's own roll (known here, from the accelerometer on the rover) is added. Per method:
// Pearson r, the fit visual = a truth + b (the thesis' 0.86), error mean and sd, time per frame;
// plus the calibration fit truth - roll = gain * orientation + offset for config [slope].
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
#include "snomote/sim/world.h"
#include "snomote/slope/slope_map.h"

namespace snomote::bench {
namespace {

struct Samples {
    std::vector<double> visual, truth, orientation, roll, conf, row, truthWindow;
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

bool runScenario(const std::string& name, core::Config cfg, int frames, Samples& dense,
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
    if (!denseEst.init(k.width, k.height, slope::denseParamsFromConfig(cfg)) ||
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
        denseEst.estimate(enhanced, truth.terrain_mask, grid);
        auto t1 = std::chrono::steady_clock::now();
        sparseEst.estimate(enhanced, truth.terrain_mask, blocks);
        auto t2 = std::chrono::steady_clock::now();
        dense.seconds += std::chrono::duration<double>(t1 - t0).count();
        sparse.seconds += std::chrono::duration<double>(t2 - t1).count();
        ++dense.frames;
        ++sparse.frames;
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
                dense.visual.push_back(static_cast<double>(grid.slope_deg.at<float>(r, c)) + rollDeg);
                dense.truth.push_back(static_cast<double>(t));
                dense.orientation.push_back(static_cast<double>(grid.orientation_deg.at<float>(r, c)));
                dense.roll.push_back(rollDeg);
                dense.conf.push_back(static_cast<double>(grid.confidence.at<float>(r, c)));
                dense.row.push_back(grid.centerY(r));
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

void report(const char* method, const Samples& s) {
    const slope::LinearFit fit = slope::fitLine(s.truth, s.visual);
    std::vector<double> target(s.truth.size());
    for (size_t i = 0; i < s.truth.size(); ++i) target[i] = s.truth[i] - s.roll[i];
    const slope::LinearFit calib = slope::fitLine(s.orientation, target);
    const Stats e = errorStats(s);
    const slope::LinearFit fitW = slope::fitLine(s.truthWindow, s.visual);
    JsonLine("slope")
        .add("method", method)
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
    Samples dense, sparse;
    core::Config crevasse = cfg;
    crevasse.sim.seed = cfg.sim.seed + 2;
    crevasse.sim.crevasses = 8;
    if (!runScenario("rolling-hills", cfg, (frames + 1) / 2, dense, sparse) ||
        !runScenario("crevasse-field", crevasse, frames / 2, dense, sparse))
        return 1;
    report("dense", dense);
    report("sparse", sparse);
    return 0;
}

}  // namespace snomote::bench
