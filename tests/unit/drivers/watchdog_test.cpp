#include "snomote/drivers/watchdog.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "snomote/drivers/actuators.h"
#include "snomote/drivers/fake_hal.h"

using namespace snomote::drivers;

namespace {

// Waits (bounded) until `cond` holds; the bound is generous so a loaded machine passes, and
// the test never asserts on how long it took.
template <typename F>
bool eventually(F cond, int max_ms = 5000) {
    for (int i = 0; i < max_ms; ++i) {
        if (cond()) return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return cond();
}

TEST(Watchdog, StaysQuietWhileKicked) {
    std::atomic<int> stalls{0};
    Watchdog::Options o;
    o.loop_period_ns = 20'000'000;
    o.missed_periods = 50;  // 1 s: generous, kicks come every 2 ms
    o.poll_ns = 1'000'000;
    Watchdog w(o, [&] { ++stalls; });
    w.start();
    for (int i = 0; i < 100; ++i) {
        w.kick();
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    w.stop();
    EXPECT_EQ(stalls.load(), 0);
    EXPECT_EQ(w.trips(), 0u);
}

TEST(Watchdog, AStalledLoopGetsNeutralWrittenThroughTheDrivers) {
    auto motor = std::make_unique<FakePwm>();
    auto servo = std::make_unique<FakePwm>();
    auto en = std::make_unique<FakeGpioLine>();
    FakePwm* motor_pwm = motor.get();
    FakePwm* servo_pwm = servo.get();
    FakeGpioLine* enable = en.get();
    ActuatorHardware hw;
    hw.motor_pwm = std::move(motor);
    hw.servo_pwm = std::move(servo);
    hw.motor_enable = std::move(en);
    Actuators act(std::move(hw), MotorParams{}, ServoParams{});
    ASSERT_TRUE(act.arm());

    // The loop drives for a while, kicking each tick...
    Watchdog::Options o;
    o.loop_period_ns = 50'000'000;  // 4 x 50 ms: generous, so a loaded host does not trip early
    o.missed_periods = 4;
    o.poll_ns = 2'000'000;
    Watchdog w(o, [&] { act.neutral(); });
    w.start();
    snomote::msg::DriveCommand cmd;
    cmd.motor_duty = 1.0;
    cmd.steering_deg = 20.0;
    int64_t t = 0;
    int64_t last_kick_ns = 0;  // taken just before the kick, so a lower bound of its stamp
    for (int i = 0; i < 30; ++i) {
        last_kick_ns = Watchdog::nowNs();
        w.kick();
        act.apply(cmd, t += 100'000'000);
    }
    ASSERT_GT(motor_pwm->duty_ns, 0u);
    ASSERT_TRUE(enable->active);
    ASSERT_NE(servo_pwm->duty_ns, 1'500'000u);
    EXPECT_FALSE(w.stalled());
    // ...then stalls: no more kicks. The watchdog writes neutral on its own.
    ASSERT_TRUE(eventually([&] { return w.trips() == 1; }));
    EXPECT_GE(Watchdog::nowNs() - last_kick_ns, w.timeoutNs()) << "not before the configured time";
    EXPECT_TRUE(w.stalled());
    EXPECT_EQ(motor_pwm->duty_ns, 0u);
    EXPECT_FALSE(motor_pwm->is_enabled);
    EXPECT_FALSE(enable->active) << "bridge off: coasting";
    EXPECT_EQ(servo_pwm->duty_ns, 1'500'000u) << "servo centred";
    // One trip per stall, and a kick ends it.
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    EXPECT_EQ(w.trips(), 1u);
    w.kick();
    ASSERT_TRUE(eventually([&] { return !w.stalled(); }));
    w.stop();
}

TEST(Watchdog, PollsEvenWhileTheLoopIsStuck) {
    std::atomic<int> polls{0};
    Watchdog::Options o;
    o.missed_periods = 0;  // no stall detection, polling only
    o.poll_ns = 1'000'000;
    Watchdog w(o, {}, [&](int64_t) { ++polls; });
    w.start();
    ASSERT_TRUE(eventually([&] { return polls.load() >= 5; }));
    w.stop();
    EXPECT_EQ(w.trips(), 0u);
}

}  // namespace
