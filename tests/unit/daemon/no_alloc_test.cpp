// The loop allocates nothing on the heap once warmed up (DESIGN.md "Memory and time"). Every
// stage the daemon wires for the simulator config runs here; a stage that allocates per tick
// fails this test. The one known exception is inside OpenCV: cv::CLAHE::apply (enhance)
// allocates three scratch blocks inside each call, even into a preallocated output
// (tests/unit/vision/horizon_alloc_test.cpp measures it; the horizon line's front end is
// hand-written for this reason). So the loop is checked twice: without a camera it must not
// allocate at all; with the simulator's camera, ticks without a new frame must not allocate
// and frame ticks only CLAHE's scratch.
#include <gtest/gtest.h>

#include <cstdio>

#include "daemon.h"
#include "pipeline.h"
#include "vision_stage.h"
#include "snomote/sim/world.h"
#include "snomote/slam/types.h"
#include "support/alloc_counter.h"

using namespace snomote;

namespace {

TEST(AllocCounterTest, SeesAllocations) {
    test::AllocCounter counter;
    // The empty asm statements keep the compiler from eliding the pairs.
    auto* p = new int(3);
    asm volatile("" : : "g"(p) : "memory");
    delete p;
    void* q = std::malloc(100);
    asm volatile("" : : "g"(q) : "memory");
    std::free(q);
    EXPECT_GE(counter.count(), test::countsMalloc() ? 2u : 1u);
}

core::Config simConfig() {
    core::Config cfg;
    core::ConfigError err;
    EXPECT_TRUE(core::loadConfig(std::string(SNOMOTE_SOURCE_DIR) + "/config/sim.toml", cfg, err))
        << err.message;
    return cfg;
}

TEST(NoAllocTest, SteadyStateTicksDoNotAllocate) {
    core::Config cfg = simConfig();
    cfg.camera.source = "none";
    daemon::SignalFlags flags;
    daemon::Options opt;
    daemon::Daemon d(cfg, opt, flags);
    ASSERT_EQ(d.start(), daemon::kExitOk);
    ASSERT_TRUE(d.runTicks(50));  // warm-up: first frames, first fixes, lazily sized buffers
    uint64_t allocations = 0, largest = 0;
    {
        test::AllocCounter counter;
        d.runTicks(300);
        allocations = counter.count();
        largest = counter.largest();
    }
    EXPECT_EQ(allocations, 0u) << "largest allocation " << largest << " bytes";
    EXPECT_EQ(d.scheduler().totals().ticks_run, 350u);
    d.finish();
}

// With slam.visual_odometry on (branch vo14) the localizer's frame also runs the visual odometry.
void checkCameraTicks(bool visual_odometry, bool vo_bias_states = false) {
    core::Config cfg = simConfig();
    ASSERT_EQ(cfg.camera.source, "sim");
    cfg.sim.camera_width_px = cfg.slam.camera_width_px = 320;  // quicker renders, same code
    cfg.sim.camera_height_px = cfg.slam.camera_height_px = 240;
    cfg.slam.camera_fx_px = cfg.slam.camera_fy_px = cfg.sim.camera_fx_px = cfg.sim.camera_fy_px = 280.0;
    cfg.slam.camera_cx_px = 159.5;
    cfg.slam.camera_cy_px = 119.5;
    cfg.sim.camera_cx_px = cfg.sim.camera_cy_px = -1.0;
    cfg.features.enabled = true;  // the corners and the localizer's landmark updates as well
    cfg.slam.visual_odometry = visual_odometry;
    if (vo_bias_states) {  // the odometry's scale and turn states of each particle (vofuse15)
        cfg.slam.vo_scale_sigma = 0.1;
        cfg.slam.vo_yaw_bias_sigma_deg_per_m = 0.05;
    }
    daemon::SignalFlags flags;
    daemon::Daemon d(cfg, daemon::Options{}, flags);
    ASSERT_EQ(d.start(), daemon::kExitOk);
    ASSERT_TRUE(d.runTicks(50));
    uint64_t idle_allocations = 0, frame_allocations[2] = {0, 0}, frames[2] = {0, 0};
    for (int tick = 0; tick < 200; ++tick) {
        const uint64_t due = d.simWorld()->framesDue();
        uint64_t n = 0;
        {
            test::AllocCounter counter;
            d.runTicks(1);
            n = counter.count();
        }
        // A frame became due in the world's step of this tick: the camera stages ran on it.
        if (d.simWorld()->framesDue() != due) {
            frame_allocations[tick / 100] += n;
            ++frames[tick / 100];
        } else {
            idle_allocations += n;
        }
    }
    EXPECT_EQ(idle_allocations, 0u);
    ASSERT_GT(frames[0], 10u);
    ASSERT_GT(frames[1], 10u);
    const double per_frame[2] = {static_cast<double>(frame_allocations[0]) / frames[0],
                                 static_cast<double>(frame_allocations[1]) / frames[1]};
    std::printf("camera ticks: %.1f then %.1f allocations per frame (cv::CLAHE's scratch)\n",
                per_frame[0], per_frame[1]);
    constexpr double kClaheScratchBlocks = 3.0;
    EXPECT_LE(per_frame[0], kClaheScratchBlocks);
    EXPECT_LE(per_frame[1], kClaheScratchBlocks);
    // The frames went through the localizer: it holds landmarks from the corners.
    slam::Health health;
    d.localizerHealth(health);
    EXPECT_GT(health.frames, 20u);
    EXPECT_GT(health.observations, 20);
    EXPECT_GT(health.active_landmarks, 20);
    if (visual_odometry) EXPECT_GT(health.odometry_updates, 10u);
    else EXPECT_EQ(health.odometry_updates, 0u);
    d.finish();
}

TEST(NoAllocTest, CameraTicksAllocateOnlyInsideOpenCvAndDoNotGrow) { checkCameraTicks(false); }

TEST(NoAllocTest, CameraTicksWithVisualOdometryAllocateOnlyInsideOpenCv) { checkCameraTicks(true); }

TEST(NoAllocTest, CameraTicksWithVisualOdometryBiasStatesAllocateOnlyInsideOpenCv) { checkCameraTicks(true, true); }

// slope.rate_hz = 2 under the 5 Hz camera, corners off: a frame without a slope map due needs
// neither CLAHE nor the slope stage, so its tick allocates nothing at all; the map's frames
// only CLAHE's scratch, as above.
TEST(NoAllocTest, FramesWithoutASlopeMapDueDoNotAllocate) {
    core::Config cfg = simConfig();
    cfg.sim.camera_width_px = cfg.slam.camera_width_px = 320;
    cfg.sim.camera_height_px = cfg.slam.camera_height_px = 240;
    cfg.slam.camera_fx_px = cfg.slam.camera_fy_px = cfg.sim.camera_fx_px = cfg.sim.camera_fy_px = 280.0;
    cfg.slam.camera_cx_px = 159.5;
    cfg.slam.camera_cy_px = 119.5;
    cfg.sim.camera_cx_px = cfg.sim.camera_cy_px = -1.0;
    cfg.sim.camera_rate_hz = cfg.camera.rate_hz = 5.0;
    cfg.slope.rate_hz = 2.0;
    cfg.features.enabled = false;
    daemon::SignalFlags flags;
    daemon::Daemon d(cfg, daemon::Options{}, flags);
    ASSERT_EQ(d.start(), daemon::kExitOk);
    ASSERT_TRUE(d.runTicks(50));
    const daemon::VisionStage& v = d.pipeline().vision();
    uint64_t skipped_allocations = 0, map_allocations = 0, skipped = 0, maps = 0;
    const uint64_t frames_before = v.frames(), maps_before = v.slopeMaps();
    for (int tick = 0; tick < 100; ++tick) {
        const uint64_t frames = v.frames();
        uint64_t n = 0;
        {
            test::AllocCounter counter;
            d.runTicks(1);
            n = counter.count();
        }
        if (v.frames() == frames) continue;
        if (v.slopeDue()) {
            map_allocations += n;
            ++maps;
        } else {
            skipped_allocations += n;
            ++skipped;
        }
    }
    EXPECT_EQ(v.frames() - frames_before, 50u);  // 10 s of a 5 Hz camera
    EXPECT_EQ(v.slopeMaps() - maps_before, maps);
    EXPECT_EQ(maps, 20u);  // 2 Hz
    EXPECT_EQ(skipped, 30u);
    EXPECT_EQ(skipped_allocations, 0u);
    EXPECT_LE(static_cast<double>(map_allocations) / static_cast<double>(maps), 3.0);
    d.finish();
}

}  // namespace
