// A lockstep run of config/sim.toml is bit-for-bit repeatable for a given seed: the world, a
// driver writing the actuators through the hal fakes, and the camera run on the scheduler
// with a simulated clock, as the daemon wires them.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <opencv2/core.hpp>

#include "snomote/core/clock.h"
#include "snomote/core/config.h"
#include "snomote/core/scheduler.h"
#include "snomote/sim/world.h"

using namespace snomote;

namespace {

struct Fnv {
    uint64_t h = 1469598103934665603ull;
    void add(const void* p, size_t n) {
        const auto* b = static_cast<const uint8_t*>(p);
        for (size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
    }
    void add(double v) { add(&v, sizeof v); }
};

struct RunResult {
    uint64_t pose_hash = 0, frame_hash = 0, gps_hash = 0, adc_hash = 0;
    double distance_m = 0.0;
    uint64_t frames = 0, gps_bytes = 0;
};

RunResult run(const core::Config& cfg) {
    std::string err;
    std::unique_ptr<sim::World> world = sim::World::create(cfg, err);
    EXPECT_TRUE(world) << err;
    if (!world) return {};
    core::SimClock clock;
    Fnv poses, frames, gps, adc;
    RunResult r;
    cv::Mat gray(cfg.sim.camera_height_px, cfg.sim.camera_width_px, CV_8U);
    std::vector<core::StageSpec> stages;
    stages.push_back({"sim", 1, 0, [&](const core::TickInfo& t) { world->step(t.period_ns); }});
    stages.push_back({"drive", 1, 0, [&](const core::TickInfo& t) {
                          // An H-bridge at 20 kHz and a 50 Hz servo, as the actuate stage drives them.
                          hal::PwmChannel& motor = world->motorPwm();
                          hal::PwmChannel& servo = world->servoPwm();
                          motor.setPeriodNs(50000);
                          motor.setDutyNs(t.tick < 5 ? 0 : 35000);
                          motor.setEnabled(true);
                          world->motorForward().set(true);
                          servo.setPeriodNs(20000000);
                          servo.setDutyNs(static_cast<uint32_t>(1500000 + 400000 * std::sin(0.05 * t.tick)));
                          servo.setEnabled(true);
                      }});
    stages.push_back({"sense", 1, 0, [&](const core::TickInfo&) {
                          uint8_t buf[256];
                          long n;
                          while ((n = world->gpsSerial().read(buf, sizeof buf)) > 0) {
                              gps.add(buf, static_cast<size_t>(n));
                              r.gps_bytes += static_cast<uint64_t>(n);
                          }
                          for (int i = 0; i < sim::kAdcSignals; ++i) {
                              double v = 0;
                              EXPECT_TRUE(world->adc(static_cast<sim::AdcSignal>(i)).readVolts(v));
                              adc.add(v);
                          }
                          const sim::Pose& p = world->pose();
                          poses.add(p.position_enu.data(), 3 * sizeof(double));
                          poses.add(p.orientation.coeffs().data(), 4 * sizeof(double));
                      }});
    stages.push_back({"capture", 80, 0, [&](const core::TickInfo&) {
                          int64_t t_ns = 0;
                          if (world->camera().grab(gray, t_ns)) {
                              frames.add(gray.data, gray.total());
                              frames.add(&t_ns, sizeof t_ns);
                              ++r.frames;
                          }
                      }});
    core::Scheduler sched(clock, static_cast<int64_t>(std::llround(1e9 / cfg.loop.rate_hz)), std::move(stages));
    std::atomic<bool> stop{false};
    sched.run(stop, 81);
    r.pose_hash = poses.h;
    r.frame_hash = frames.h;
    r.gps_hash = gps.h;
    r.adc_hash = adc.h;
    r.distance_m = world->rover().distanceM();
    return r;
}

TEST(LockstepTest, SimTomlRunIsBitForBitRepeatable) {
    core::Config cfg;
    core::ConfigError err;
    ASSERT_TRUE(core::loadConfig(std::string(SNOMOTE_SOURCE_DIR) + "/config/sim.toml", cfg, err)) << err.message;
    ASSERT_TRUE(cfg.sim.enabled);
    ASSERT_EQ(cfg.loop.clock, "sim");
    const RunResult a = run(cfg);
    const RunResult b = run(cfg);
    EXPECT_EQ(a.frames, 2u);  // ticks 0 and 80
    EXPECT_GT(a.gps_bytes, 1000u);  // 8 s of 1 Hz NMEA
    EXPECT_GT(a.distance_m, 2.0);   // it drove
    EXPECT_EQ(a.pose_hash, b.pose_hash);
    EXPECT_EQ(a.frame_hash, b.frame_hash);
    EXPECT_EQ(a.gps_hash, b.gps_hash);
    EXPECT_EQ(a.adc_hash, b.adc_hash);
    // Another seed is another world (so the hashes above can fail).
    cfg.sim.seed += 1;
    const RunResult c = run(cfg);
    EXPECT_NE(a.pose_hash, c.pose_hash);
    EXPECT_NE(a.frame_hash, c.frame_hash);
    EXPECT_NE(a.gps_hash, c.gps_hash);
}

}  // namespace
