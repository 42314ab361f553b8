// snomote-bench render [--width W --height H] [--frames N]: time per rendered frame of the
// simulator (default: 640x480 and 320x240), and the SIFT raw/CLAHE feature counts of thesis
// table 4 on the 640x480 frames.
#include <time.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>

#include "bench.h"
#include "json.h"
#include "snomote/core/config.h"
#include "snomote/sim/features.h"
#include "snomote/sim/world.h"

namespace snomote::bench {

namespace {

double cpuSeconds() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

int runSize(int width, int height, int frames) {
    core::Config cfg;
    cfg.sim.enabled = true;
    cfg.sim.camera_width_px = width;
    cfg.sim.camera_height_px = height;
    cfg.sim.camera_fx_px = cfg.sim.camera_fy_px = 560.0 * width / 640.0;
    std::string err;
    std::unique_ptr<sim::World> world = sim::World::create(cfg, err);
    if (!world) {
        std::fprintf(stderr, "render: %s\n", err.c_str());
        return 1;
    }
    world->setDirectDrive(true);
    world->setCommand(1.0, 4.0);
    cv::Mat gray(height, width, CV_8U);
    sim::GroundTruth truth;
    const int sift_frames = std::min(frames, 5);
    double sift_raw = 0, sift_clahe = 0;
    double wall_s = 0.0, cpu_s = 0.0;
    for (int i = 0; i < frames; ++i) {
        world->step(500'000'000);  // half a second of driving between frames
        const auto w0 = std::chrono::steady_clock::now();
        const double c0 = cpuSeconds();
        world->renderDueFrame(gray, nullptr);
        cpu_s += cpuSeconds() - c0;
        wall_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
        if (width == 640 && height == 480 && i < sift_frames) {
            world->renderDueFrame(gray, &truth);
            const sim::FeatureCounts c = sim::countSiftFeatures(gray, truth.terrain_mask);
            sift_raw += c.raw;
            sift_clahe += c.clahe;
        }
        std::fprintf(stderr, "\rrender %dx%d frame %d/%d", width, height, i + 1, frames);
    }
    std::fprintf(stderr, "\n");
    JsonLine line("render");
    line.add("width", width).add("height", height).add("frames", frames)
        .add("ms_per_frame", 1e3 * wall_s / frames)
        .add("cpu_ms_per_frame", 1e3 * cpu_s / frames)
        .add("threads", static_cast<int>(cfg.sim.render_threads));
    if (width == 640 && height == 480 && sift_frames > 0) {
        line.add("sift_frames", sift_frames)
            .add("sift_raw_mean", sift_raw / sift_frames)
            .add("sift_clahe_mean", sift_clahe / sift_frames)
            .add("sift_clahe_ratio", sift_raw > 0 ? sift_clahe / sift_raw : 0.0);
    }
    line.print();
    return 0;
}

}  // namespace

int benchRender(const Args& args) {
    double w = 0, h = 0, frames = 20;
    if (!optionDouble(args, "--width", 0, w) || !optionDouble(args, "--height", 0, h) ||
        !optionDouble(args, "--frames", 20, frames))
        return 2;
    if (frames < 1 || w < 0 || h < 0 || (w > 0) != (h > 0)) {
        std::fprintf(stderr, "render: need --width and --height together, --frames >= 1\n");
        return 2;
    }
    if (w > 0) return runSize(static_cast<int>(w), static_cast<int>(h), static_cast<int>(frames));
    if (int rc = runSize(640, 480, static_cast<int>(frames))) return rc;
    return runSize(320, 240, static_cast<int>(frames));
}

}  // namespace snomote::bench
