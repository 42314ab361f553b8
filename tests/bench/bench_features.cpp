// snomote-bench features [--scenario NAME] [--frames N] [--detectors a,b] [--width W]
//     [--frames-hz F] [--capacity C]: thesis tables 4 and 5 on simulator sequences.
//   Exploring (figures of record use none of them): [--quality Q] (Harris/GFTT/harris-brief
//   relative threshold), [--noise-gray S] [--false-alarm A] [--noise-from-frame]
//   (harris-brief's absolute noise floor, CornerParams), [--sim-noise-gray S]
//   [--sim-texture-contrast C] [--sim-exposure E] [--sim-knee G] [--sim-pixel-samples K] (the simulator's image
//   formation over the scenario's); --image-stats [--images DIR --masks DIR] prints
//   ground-region statistics of the frames (or of a folder of real frames) instead.
//
// Per scenario (default: every config/scenarios/*.toml, with config/sim.toml for the rest),
// the rover drives toward the scenario's goal with a gentle weave (so consecutive frames hold
// rotation as well as translation) and N consecutive frames are rendered with ground truth.
// Every detector of features::Detector runs through the project's FeatureExtractor (capacity
// and 8x6 bucketing as the localizer gets them) on the raw frame and on the project's CLAHE
// frame (vision::Enhancer, the [enhance] keys), inside the simulator's true terrain mask
// (standing in for the horizon stage's ground mask). Consecutive frames are matched (ratio test
// and cross-check) and the matches checked by a five-point RANSAC essential matrix with the
// simulator's intrinsics (features::matchPair). One line per scenario, detector and input
// (BENCH.md keys), one pooled line per detector and input, then the choice of default: the
// binary-descriptor detector (the filter associates 256-bit descriptors) with the most
// enhanced inliers per millisecond among those that meet the bars (every enhanced pair
// >= 100 inliers, enhanced / raw inliers >= 5 in every scenario).
//
// Time: ms_per_frame is the calling thread's CPU time for detection, bucketing and
// description with OpenCV on one thread (the localizer runs on the loop thread; CPU time is
// what a shared machine does not disturb); CLAHE is not included (the slope stage computes it
// anyway, thesis 4.2.1) and is reported as clahe_ms_per_frame.
#include <dirent.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "bench.h"
#include "json.h"
#include "snomote/core/config.h"
#include "snomote/features/extractor.h"
#include "snomote/features/matching.h"
#include "snomote/sim/world.h"
#include "snomote/vision/enhance.h"

namespace snomote::bench {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kMinInliersBar = 100;    // issue 7: every enhanced frame
constexpr double kEnhanceRatioBar = 5.0;  // issue 7: enhanced / raw inliers
constexpr int64_t kDriveInNs = 3'000'000'000;  // frames from 3 s on, at cruise speed

double threadCpuS() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

struct Sequence {
    std::string scenario;
    std::vector<cv::Mat> raw, enhanced, mask;
    cv::Matx33d k;
    double clahe_ms = 0.0;  // per frame
    double path_m = 0.0;
    // The loop's corner settings ([features] of config/sim.toml), so harris-brief is measured
    // as the daemon runs it (ExtractorParams' GFTT minimum distance is OpenCV GFTT's).
    double loop_quality = 0.001, loop_min_distance_px = 3.0;
};

// Sums over frames and pairs for one detector and input.
struct Tally {
    long frames = 0, pairs = 0;
    double features = 0, matches = 0, inliers = 0;
    int min_inliers = std::numeric_limits<int>::max();
    double cpu_s = 0, wall_s = 0, match_s = 0;
    double floor = 0, noise = 0;  // harris-brief: sums of the absolute floor and its sigma
    double unit_floor = 0, noise_maxima_per_px = 0;
    double meanInliers() const { return pairs ? inliers / static_cast<double>(pairs) : 0.0; }
    double msPerFrame() const { return frames ? 1e3 * cpu_s / static_cast<double>(frames) : 0.0; }
    void add(const Tally& o) {
        frames += o.frames;
        pairs += o.pairs;
        features += o.features;
        matches += o.matches;
        inliers += o.inliers;
        min_inliers = std::min(min_inliers, o.min_inliers);
        cpu_s += o.cpu_s;
        wall_s += o.wall_s;
        match_s += o.match_s;
        floor += o.floor;
        noise += o.noise;
        unit_floor = o.unit_floor;
        noise_maxima_per_px = o.noise_maxima_per_px;
    }
};

std::vector<std::string> listScenarios(const std::string& dir) {
    std::vector<std::string> names;
    if (DIR* d = opendir(dir.c_str())) {
        while (dirent* e = readdir(d)) {
            const std::string n = e->d_name;
            if (n.size() > 5 && n.compare(n.size() - 5, 5, ".toml") == 0)
                names.push_back(n.substr(0, n.size() - 5));
        }
        closedir(d);
    }
    std::sort(names.begin(), names.end());
    return names;
}

// Renders `frames` consecutive frames of `scenario` while the rover drives.
// --sim-noise-gray, --sim-texture-contrast, --sim-exposure, --sim-knee, --sim-pixel-samples: the simulator's image formation
// over the scenario's (< 0 = the scenario's), for src/features/README.md's realism figures; the
// figures of record use the scenarios as they are.
struct SimOverrides {
    double noise_gray = -1.0, texture_contrast = -1.0, exposure = -1.0, knee = -1.0, pixel_samples = -1.0;
};
SimOverrides g_sim;

bool renderSequence(const std::string& scenario, int frames, int width, double frames_hz,
                    Sequence& seq) {
    const std::string src = SNOMOTE_SOURCE_DIR;
    core::Config cfg, scen;
    core::ConfigError err;
    if (!core::loadConfig(src + "/config/sim.toml", cfg, err) ||
        !core::loadConfig(src + "/config/scenarios/" + scenario + ".toml", scen, err)) {
        std::fprintf(stderr, "features: %s\n", err.message.c_str());
        return false;
    }
    cfg.sim = scen.sim;
    cfg.sim.enabled = true;
    if (g_sim.noise_gray >= 0) cfg.sim.noise_gray = g_sim.noise_gray;
    if (g_sim.texture_contrast >= 0) cfg.sim.texture_contrast = g_sim.texture_contrast;
    if (g_sim.exposure >= 0) cfg.sim.exposure = g_sim.exposure;
    if (g_sim.knee >= 0) cfg.sim.highlight_knee_gray = g_sim.knee;
    if (g_sim.pixel_samples >= 1) cfg.sim.pixel_samples = std::lround(g_sim.pixel_samples);
    if (frames_hz > 0) cfg.sim.camera_rate_hz = frames_hz;
    if (width > 0 && width != cfg.sim.camera_width_px) {
        const double s = static_cast<double>(width) / static_cast<double>(cfg.sim.camera_width_px);
        cfg.sim.camera_width_px = width;
        cfg.sim.camera_height_px = std::lround(static_cast<double>(cfg.sim.camera_height_px) * s);
        cfg.sim.camera_fx_px *= s;
        cfg.sim.camera_fy_px *= s;
        cfg.sim.camera_cx_px = cfg.sim.camera_cy_px = -1.0;  // image centre
    }
    std::string e;
    std::unique_ptr<sim::World> world = sim::World::create(cfg, e);
    if (!world) {
        std::fprintf(stderr, "features: %s: %s\n", scenario.c_str(), e.c_str());
        return false;
    }
    world->setDirectDrive(true);
    const sim::CameraIntrinsics& in = world->intrinsics();
    seq.scenario = scenario;
    seq.k = cv::Matx33d(in.fx, 0, in.cx, 0, in.fy, in.cy, 0, 0, 1);
    seq.loop_quality = cfg.features.quality;
    seq.loop_min_distance_px = cfg.features.min_distance_px;
    vision::Enhancer enhancer(vision::enhanceParamsFromConfig(cfg), cv::Size(in.width, in.height));
    sim::GroundTruth truth;
    cv::Mat gray;
    uint64_t seen = world->framesDue();
    const double d0 = world->rover().distanceM();
    double clahe_s = 0.0;
    const int64_t dt_ns = 50'000'000;
    for (int step = 0; static_cast<int>(seq.raw.size()) < frames && step < 100000; ++step) {
        const sim::Pose& p = world->pose();
        const Eigen::Vector2d d = world->goalEnu() - p.position_enu.head<2>();
        const double err_rad = std::remainder(std::atan2(d.y(), d.x()) - p.yaw_rad, 2 * kPi);
        const double t_s = static_cast<double>(world->timeNs()) * 1e-9;
        const double steer_deg =
            std::clamp(0.5 * err_rad * 180.0 / kPi + 5.0 * std::sin(2 * kPi * t_s / 12.0), -8.0, 8.0);
        world->setCommand(1.0, steer_deg);
        world->step(dt_ns);
        if (world->framesDue() == seen) continue;
        seen = world->framesDue();
        if (world->timeNs() < kDriveInNs) continue;  // up to cruise speed first
        world->renderDueFrame(gray, &truth);
        const double c0 = threadCpuS();
        enhancer.apply(gray);
        clahe_s += threadCpuS() - c0;
        seq.raw.push_back(gray.clone());
        seq.enhanced.push_back(enhancer.output().clone());
        seq.mask.push_back(truth.terrain_mask.clone());
        std::fprintf(stderr, "\rfeatures %s: frame %zu/%d", scenario.c_str(), seq.raw.size(), frames);
    }
    std::fprintf(stderr, "\n");
    seq.path_m = world->rover().distanceM() - d0;
    seq.clahe_ms = seq.raw.empty() ? 0.0 : 1e3 * clahe_s / static_cast<double>(seq.raw.size());
    return static_cast<int>(seq.raw.size()) == frames;
}

// harris-brief's absolute noise floor (--noise-gray, --false-alarm, --noise-from-frame).
struct FloorOptions {
    double quality = 0.0;  // --quality: harris/gftt/harris-brief relative threshold (0 = default)
    double noise_gray = 0.0;
    double false_alarm = 1e-3;
    bool from_frame = false;
    bool on() const { return noise_gray > 0.0 || from_frame; }
};

Tally runDetector(const Sequence& seq, features::Detector det, bool enhanced, int capacity,
                  const FloorOptions& floor) {
    features::ExtractorParams p;
    p.detector = det;
    if (capacity > 0) p.capacity = capacity;
    if (det == features::Detector::HarrisBrief) {
        p.gftt_quality = seq.loop_quality;
        p.gftt_min_distance_px = seq.loop_min_distance_px;
    }
    if (floor.quality > 0.0) p.gftt_quality = floor.quality;
    p.noise_gray = floor.noise_gray;
    p.noise_false_alarm = floor.false_alarm;
    p.noise_from_frame = floor.from_frame;
    features::FeatureExtractor fx(p);
    const std::vector<cv::Mat>& images = enhanced ? seq.enhanced : seq.raw;
    std::vector<cv::KeyPoint> kp[2];
    cv::Mat desc[2];
    // Warm-up (OpenCV's first call allocates its buffers), not timed.
    fx.detectAndDescribe(images[0], seq.mask[0], kp[0], desc[0]);
    Tally t;
    for (size_t i = 0; i < images.size(); ++i) {
        const size_t cur = i % 2, prev = 1 - cur;
        const auto w0 = std::chrono::steady_clock::now();
        const double c0 = threadCpuS();
        const size_t n = fx.detectAndDescribe(images[i], seq.mask[i], kp[cur], desc[cur]);
        t.cpu_s += threadCpuS() - c0;
        t.wall_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
        ++t.frames;
        t.features += static_cast<double>(n);
        if (const features::CornerExtractor* ce = fx.corners()) {
            t.floor += static_cast<double>(ce->lastFloor());
            t.noise += ce->lastNoiseGray();
            t.unit_floor = ce->unitFloor();
            t.noise_maxima_per_px = ce->noiseMaximaPerPixel();
        }
        if (i == 0) continue;
        const double m0 = threadCpuS();
        const features::PairResult r = features::matchPair(kp[prev], desc[prev], kp[cur], desc[cur], seq.k);
        t.match_s += threadCpuS() - m0;
        ++t.pairs;
        t.matches += r.matches;
        t.inliers += r.essential.inliers;
        t.min_inliers = std::min(t.min_inliers, r.essential.inliers);
    }
    if (t.pairs == 0) t.min_inliers = 0;
    return t;
}

void printTally(const std::string& scenario, features::Detector det, bool enhanced,
                const Tally& t, double clahe_ms, double ratio, bool summary,
                int scenarios_meeting = -1) {
    JsonLine line("features");
    line.add("scenario", scenario)
        .add("detector", features::detectorName(det))
        .add("descriptor", det == features::Detector::Sift    ? "sift128f"
                           : det == features::Detector::Akaze ? "mldb256"
                           : det == features::Detector::Orb   ? "orb256"
                           : det == features::Detector::HarrisBrief ? "brief256-upright"
                                                              : "orb256-upright")
        .add("enhanced", enhanced)
        .add("frames", static_cast<int64_t>(t.frames))
        .add("pairs", static_cast<int64_t>(t.pairs))
        .add("features", t.frames ? t.features / static_cast<double>(t.frames) : 0.0)
        .add("matches", t.pairs ? t.matches / static_cast<double>(t.pairs) : 0.0)
        .add("inliers", t.meanInliers())
        .add("min_inliers", t.min_inliers)
        .add("ms_per_frame", t.msPerFrame())
        .add("wall_ms_per_frame", t.frames ? 1e3 * t.wall_s / static_cast<double>(t.frames) : 0.0)
        .add("match_ms_per_pair", t.pairs ? 1e3 * t.match_s / static_cast<double>(t.pairs) : 0.0)
        .add("inliers_per_ms", t.msPerFrame() > 0 ? t.meanInliers() / t.msPerFrame() : 0.0)
        .add("inlier_frac", t.matches > 0 ? t.inliers / t.matches : 0.0);
    if (t.unit_floor > 0.0 && t.frames > 0) {
        const double n = static_cast<double>(t.frames);
        line.add("noise_floor_gray", t.noise / n)  // sigma behind the floor (given or measured)
            .add("noise_floor_response", t.floor / n)
            .add("noise_unit_floor", t.unit_floor)
            .add("noise_maxima_per_px", t.noise_maxima_per_px);
    }
    if (enhanced) {
        line.add("clahe_ms_per_frame", clahe_ms)
            .add("enhancement_ratio", ratio)  // null when raw gave no inliers (ratio infinite)
            .add("meets_min_inliers", t.min_inliers >= kMinInliersBar)
            .add("meets_enhancement_ratio", ratio >= kEnhanceRatioBar);
    }
    if (scenarios_meeting >= 0) line.add("scenarios_meeting_min_inliers", scenarios_meeting);
    if (summary) line.add("summary", true);
    line.print();
}

bool parseDetectors(const std::string& list, std::vector<features::Detector>& out) {
    out.clear();
    size_t start = 0;
    while (start <= list.size()) {
        const size_t comma = std::min(list.find(',', start), list.size());
        features::Detector d;
        if (!features::detectorFromName(list.substr(start, comma - start), d)) {
            std::fprintf(stderr, "features: unknown detector '%s' (orb, gftt, harris, sift, akaze, mser, harris-brief)\n",
                         list.substr(start, comma - start).c_str());
            return false;
        }
        out.push_back(d);
        start = comma + 1;
    }
    return !out.empty();
}

// --image-stats: what the detectors are given, in the ground region (mask eroded by 3 px,
// 18 px from the edges): gray-level spread, near-saturation, the noise (noiseSigmaGray), the
// gradient (3x3 Sobel / 8, gray levels per pixel) against what that noise alone gives (its
// magnitude is Rayleigh with scale 0.433 sigma: median 0.51 sigma, 1e-3 tail 1.61 sigma), and
// the 9x9 local standard deviation. Means over frames.
struct FrameStats {
    double n = 0, mean = 0, sd = 0, p1 = 0, p50 = 0, p99 = 0, ge250 = 0, sat = 0, noise = 0;
    double g50 = 0, g90 = 0, g99 = 0, g_above_noise = 0, lsd50 = 0, lsd90 = 0, pixels = 0;
    void add(const FrameStats& o) {
        n += 1;
        mean += o.mean; sd += o.sd; p1 += o.p1; p50 += o.p50; p99 += o.p99; ge250 += o.ge250;
        sat += o.sat; noise += o.noise; g50 += o.g50; g90 += o.g90; g99 += o.g99;
        g_above_noise += o.g_above_noise; lsd50 += o.lsd50; lsd90 += o.lsd90; pixels += o.pixels;
    }
};

double quantileOf(std::vector<float>& v, double q) {
    if (v.empty()) return 0.0;
    const size_t i = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
    std::nth_element(v.begin(), v.begin() + static_cast<long>(i), v.end());
    return static_cast<double>(v[i]);
}

bool frameStats(const cv::Mat& gray, const cv::Mat& mask_in, FrameStats& st) {
    cv::Mat mask;
    cv::erode(mask_in, mask, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(7, 7)));
    const int b = features::CornerExtractor::kBorderPx;
    cv::Mat inner = cv::Mat::zeros(mask.size(), CV_8U);
    if (mask.cols <= 2 * b || mask.rows <= 2 * b) return false;
    mask(cv::Rect(b, b, mask.cols - 2 * b, mask.rows - 2 * b)).copyTo(inner(cv::Rect(b, b, mask.cols - 2 * b, mask.rows - 2 * b)));
    cv::Mat gx, gy, f, f2, mu, mu2;
    cv::Sobel(gray, gx, CV_32F, 1, 0, 3, 1.0 / 8.0);
    cv::Sobel(gray, gy, CV_32F, 0, 1, 3, 1.0 / 8.0);
    gray.convertTo(f, CV_32F);
    cv::boxFilter(f, mu, CV_32F, cv::Size(9, 9));
    cv::boxFilter(f.mul(f), mu2, CV_32F, cv::Size(9, 9));
    std::vector<float> g, gm, lsd;
    for (int y = 0; y < gray.rows; ++y) {
        const uint8_t* m = inner.ptr<uint8_t>(y);
        const uint8_t* p = gray.ptr<uint8_t>(y);
        for (int x = 0; x < gray.cols; ++x) {
            if (!m[x]) continue;
            g.push_back(p[x]);
            gm.push_back(std::hypot(gx.at<float>(y, x), gy.at<float>(y, x)));
            const float var = mu2.at<float>(y, x) - mu.at<float>(y, x) * mu.at<float>(y, x);
            lsd.push_back(std::sqrt(std::max(0.0f, var)));
        }
    }
    if (g.size() < 100) return false;
    st.pixels = static_cast<double>(g.size());
    double s1 = 0, s2 = 0, ge = 0, sat = 0;
    for (float v : g) {
        const double d = static_cast<double>(v);
        s1 += d;
        s2 += d * d;
        ge += v >= 250.0f;
        sat += v >= 255.0f;
    }
    st.mean = s1 / st.pixels;
    st.sd = std::sqrt(std::max(0.0, s2 / st.pixels - st.mean * st.mean));
    st.ge250 = ge / st.pixels;
    st.sat = sat / st.pixels;
    st.noise = features::noiseSigmaGray(gray, inner);
    const double tail = 1.61 * st.noise;
    double above = 0;
    for (float v : gm) above += static_cast<double>(v) > tail;
    st.g_above_noise = above / st.pixels;
    st.p1 = quantileOf(g, 0.01);
    st.p50 = quantileOf(g, 0.5);
    st.p99 = quantileOf(g, 0.99);
    st.g50 = quantileOf(gm, 0.5);
    st.g90 = quantileOf(gm, 0.9);
    st.g99 = quantileOf(gm, 0.99);
    st.lsd50 = quantileOf(lsd, 0.5);
    st.lsd90 = quantileOf(lsd, 0.9);
    return true;
}

void printStats(const std::string& source, const std::string& input, const FrameStats& a) {
    const double n = a.n > 0 ? a.n : 1.0;
    JsonLine line("features");
    line.add("image_stats", true)
        .add("scenario", source)
        .add("input", input)
        .add("frames", static_cast<int64_t>(a.n))
        .add("ground_px", a.pixels / n)
        .add("gray_mean", a.mean / n)
        .add("gray_sd", a.sd / n)
        .add("gray_p1", a.p1 / n)
        .add("gray_p50", a.p50 / n)
        .add("gray_p99", a.p99 / n)
        .add("frac_ge250", a.ge250 / n)
        .add("frac_255", a.sat / n)
        .add("noise_gray", a.noise / n)
        .add("grad_p50", a.g50 / n)
        .add("grad_p90", a.g90 / n)
        .add("grad_p99", a.g99 / n)
        .add("grad_p50_over_noise", a.noise > 0 ? (a.g50 / n) / (0.51 * a.noise / n) : 0.0)
        .add("frac_grad_above_noise", a.g_above_noise / n)
        .add("local_sd9_p50", a.lsd50 / n)
        .add("local_sd9_p90", a.lsd90 / n);
    line.print();
}

int imageStats(const Args& args, int frames) {
    std::string scenario, images, masks;
    double max_images = 0;
    if (!optionString(args, "--scenario", "", scenario) || !optionString(args, "--images", "", images) ||
        !optionString(args, "--masks", "", masks) || !optionDouble(args, "--max-images", 0, max_images))
        return 2;
    if (!images.empty()) {
        // A directory of real frames (JPEG/PNG) with same-named land masks (white = ground).
        std::vector<std::string> names;
        if (DIR* d = opendir(images.c_str())) {
            while (dirent* e = readdir(d)) {
                const std::string n = e->d_name;
                if (n.size() > 4 && (n.ends_with(".jpg") || n.ends_with(".png"))) names.push_back(n);
            }
            closedir(d);
        }
        std::sort(names.begin(), names.end());
        if (max_images > 0 && names.size() > static_cast<size_t>(max_images)) names.resize(static_cast<size_t>(max_images));
        FrameStats raw, enh;
        cv::Mat out;
        for (const std::string& n : names) {
            const cv::Mat gray = cv::imread(images + "/" + n, cv::IMREAD_GRAYSCALE);
            const std::string stem = n.substr(0, n.size() - 4);
            cv::Mat mask = masks.empty() ? cv::Mat(gray.size(), CV_8U, cv::Scalar(255))
                                         : cv::imread(masks + "/" + stem + ".png", cv::IMREAD_GRAYSCALE);
            if (gray.empty() || mask.size() != gray.size()) continue;
            mask = mask > 127;
            core::Config cfg;
            vision::Enhancer enhancer(vision::enhanceParamsFromConfig(cfg), gray.size());
            enhancer.apply(gray);
            FrameStats a, e;
            if (frameStats(gray, mask, a)) raw.add(a);
            if (frameStats(enhancer.output(), mask, e)) enh.add(e);
        }
        if (raw.n == 0) {
            std::fprintf(stderr, "features: no usable image in %s\n", images.c_str());
            return 1;
        }
        printStats(images, "raw", raw);
        printStats(images, "enhanced", enh);
        return 0;
    }
    const std::vector<std::string> all = listScenarios(std::string(SNOMOTE_SOURCE_DIR) + "/config/scenarios");
    for (const std::string& name : all) {
        if (!scenario.empty() && name != scenario) continue;
        Sequence seq;
        if (!renderSequence(name, frames, 0, 0, seq)) return 1;
        FrameStats raw, enh;
        for (size_t i = 0; i < seq.raw.size(); ++i) {
            FrameStats a, e;
            if (frameStats(seq.raw[i], seq.mask[i], a)) raw.add(a);
            if (frameStats(seq.enhanced[i], seq.mask[i], e)) enh.add(e);
        }
        printStats(name, "raw", raw);
        printStats(name, "enhanced", enh);
    }
    return 0;
}

}  // namespace

int benchFeatures(const Args& args) {
    std::string scenario, detectors;
    double frames = 20, width = 0, frames_hz = 0, capacity = 0, threads = 1;
    if (!optionString(args, "--scenario", "", scenario) ||
        !optionString(args, "--detectors", "orb,gftt,harris,sift,akaze,mser,harris-brief", detectors) ||
        !optionDouble(args, "--frames", 20, frames) || !optionDouble(args, "--width", 0, width) ||
        !optionDouble(args, "--frames-hz", 0, frames_hz) ||
        !optionDouble(args, "--capacity", 0, capacity) ||
        !optionDouble(args, "--threads", 1, threads))
        return 2;
    FloorOptions floor;
    if (!optionDouble(args, "--noise-gray", 0.0, floor.noise_gray) ||
        !optionDouble(args, "--false-alarm", 1e-3, floor.false_alarm) ||
        !optionDouble(args, "--quality", 0.0, floor.quality) || floor.noise_gray < 0.0 ||
        floor.quality < 0.0 || floor.quality > 1.0 ||
        !(floor.false_alarm > 0.0 && floor.false_alarm < 1.0)) {
        std::fprintf(stderr, "features: need --noise-gray >= 0, 0 < --false-alarm < 1, 0 <= --quality <= 1\n");
        return 2;
    }
    floor.from_frame = hasFlag(args, "--noise-from-frame");
    if (!optionDouble(args, "--sim-noise-gray", -1.0, g_sim.noise_gray) ||
        !optionDouble(args, "--sim-texture-contrast", -1.0, g_sim.texture_contrast) ||
        !optionDouble(args, "--sim-exposure", -1.0, g_sim.exposure) ||
        !optionDouble(args, "--sim-knee", -1.0, g_sim.knee) ||
        !optionDouble(args, "--sim-pixel-samples", -1.0, g_sim.pixel_samples))
        return 2;
    if (hasFlag(args, "--image-stats")) return imageStats(args, static_cast<int>(frames));
    std::vector<features::Detector> dets;
    if (!parseDetectors(detectors, dets)) return 2;
    if (frames < 2 || frames > 10000 || width < 0 || (width > 0 && width < 64) || frames_hz < 0 ||
        capacity < 0 || threads < 1) {
        std::fprintf(stderr, "features: need --frames >= 2, --width >= 64, --capacity >= 1, --threads >= 1\n");
        return 2;
    }
    const std::vector<std::string> all = listScenarios(std::string(SNOMOTE_SOURCE_DIR) + "/config/scenarios");
    std::vector<std::string> scenarios;
    if (scenario.empty()) scenarios = all;
    else if (std::find(all.begin(), all.end(), scenario) != all.end()) scenarios = {scenario};
    if (scenarios.empty()) {
        std::fprintf(stderr, "features: unknown scenario '%s'\n", scenario.c_str());
        return 2;
    }
    cv::setNumThreads(static_cast<int>(threads));

    struct Pooled {
        Tally raw, enh;
        double min_ratio = std::numeric_limits<double>::infinity();
        double clahe_ms = 0.0;
        int scenarios_meeting = 0;  // scenarios whose every enhanced pair reached the bar
    };
    std::vector<Pooled> pooled(dets.size());
    for (const std::string& name : scenarios) {
        Sequence seq;
        if (!renderSequence(name, static_cast<int>(frames), static_cast<int>(width), frames_hz, seq))
            return 1;
        std::fprintf(stderr, "features %s: %zu frames, %.1f m driven\n", name.c_str(), seq.raw.size(), seq.path_m);
        for (size_t di = 0; di < dets.size(); ++di) {
            const Tally raw = runDetector(seq, dets[di], false, static_cast<int>(capacity), floor);
            const Tally enh = runDetector(seq, dets[di], true, static_cast<int>(capacity), floor);
            const double ratio = raw.meanInliers() > 0
                                     ? enh.meanInliers() / raw.meanInliers()
                                     : (enh.meanInliers() > 0 ? std::numeric_limits<double>::infinity() : 0.0);
            printTally(name, dets[di], false, raw, 0.0, 0.0, false);
            printTally(name, dets[di], true, enh, seq.clahe_ms, ratio, false);
            pooled[di].raw.add(raw);
            pooled[di].enh.add(enh);
            pooled[di].min_ratio = std::min(pooled[di].min_ratio, ratio);
            if (enh.min_inliers >= kMinInliersBar) ++pooled[di].scenarios_meeting;
            pooled[di].clahe_ms += seq.clahe_ms / static_cast<double>(scenarios.size());
        }
    }
    // Pooled over scenarios, and the choice. `detector`: among the binary-descriptor detectors
    // (the filter associates 256-bit descriptors), those whose every enhanced pair reached the
    // inlier bar in the most scenarios, then the most enhanced inliers per ms;
    // `strict_detector`: the most inliers per ms among those meeting both bars in every
    // scenario, if any (src/features/README.md says why the default follows the first).
    int best = -1, strict = -1;
    double best_ipm = -1.0, strict_ipm = -1.0;
    int best_meeting = 0;
    const std::string pool_name = scenarios.size() == 1 ? scenarios[0] : "all";
    for (size_t di = 0; di < dets.size(); ++di) {
        const Pooled& p = pooled[di];
        printTally(pool_name, dets[di], false, p.raw, 0.0, 0.0, true);
        printTally(pool_name, dets[di], true, p.enh, p.clahe_ms, p.min_ratio, true,
                   p.scenarios_meeting);
        if (!features::binaryDescriptor(dets[di]) || p.scenarios_meeting == 0) continue;
        const double ipm = p.enh.msPerFrame() > 0 ? p.enh.meanInliers() / p.enh.msPerFrame() : 0.0;
        if (p.scenarios_meeting > best_meeting || (p.scenarios_meeting == best_meeting && ipm > best_ipm)) {
            best_meeting = p.scenarios_meeting;
            best_ipm = ipm;
            best = static_cast<int>(di);
        }
        if (p.scenarios_meeting == static_cast<int>(scenarios.size()) &&
            p.min_ratio >= kEnhanceRatioBar && ipm > strict_ipm) {
            strict_ipm = ipm;
            strict = static_cast<int>(di);
        }
    }
    auto nameOf = [&](int i) {
        return i >= 0 ? features::detectorName(dets[static_cast<size_t>(i)]) : std::string_view("none");
    };
    const features::Detector current = features::ExtractorParams{}.detector;
    JsonLine choice("features");
    choice.add("choice", true)
        .add("scenario", pool_name)
        .add("detector", nameOf(best))
        .add("inliers_per_ms", best_ipm > 0 ? best_ipm : 0.0)
        .add("scenarios", static_cast<int>(scenarios.size()))
        .add("scenarios_meeting_min_inliers", best_meeting)
        .add("meets_enhancement_ratio", best >= 0 && pooled[static_cast<size_t>(best)].min_ratio >= kEnhanceRatioBar)
        .add("strict_detector", nameOf(strict))
        .add("strict_inliers_per_ms", strict_ipm > 0 ? strict_ipm : 0.0)
        .add("extractor_default", features::detectorName(current))
        .add("default_agrees", best >= 0 && dets[static_cast<size_t>(best)] == current)
        .add("min_inliers_bar", kMinInliersBar)
        .add("enhancement_ratio_bar", kEnhanceRatioBar);
    choice.print();
    return 0;
}

}  // namespace snomote::bench
