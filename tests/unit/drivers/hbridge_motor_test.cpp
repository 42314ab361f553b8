#include "snomote/drivers/hbridge_motor.h"

#include <gtest/gtest.h>

#include <cmath>

#include "snomote/drivers/fake_hal.h"

using snomote::drivers::FakeGpioLine;
using snomote::drivers::FakePwm;
using snomote::drivers::HBridgeMotor;
using snomote::drivers::MotorParams;

namespace {

constexpr int64_t kTickNs = 100'000'000;  // 10 Hz loop

MotorParams params() {
    MotorParams p;
    p.period_ns = 50000;
    p.max_duty = 0.8;
    p.min_duty = 0.1;
    p.deadband = 0.05;
    p.slew_per_s = 1.0;  // 0.1 per tick
    p.brake_delay_ns = 300'000'000;
    return p;
}

struct Rig {
    FakePwm pwm;
    FakeGpioLine dir, en;
    HBridgeMotor motor{pwm, &dir, &en, params()};
    int64_t t = 0;
    bool step(double cmd, bool brake = false) {
        t += kTickNs;
        return motor.update(cmd, brake, t);
    }
};

TEST(HBridgeMotor, ShapesCommandsThroughDeadbandMinimumAndMaximum) {
    FakePwm pwm;
    HBridgeMotor m(pwm, nullptr, nullptr, params());
    EXPECT_EQ(m.shape(0.0), 0.0);
    EXPECT_EQ(m.shape(0.049), 0.0);
    EXPECT_EQ(m.shape(-0.049), 0.0);
    EXPECT_NEAR(m.shape(0.05), 0.1, 1e-12) << "just above the deadband: the minimum duty";
    EXPECT_NEAR(m.shape(1.0), 0.8, 1e-12);
    EXPECT_NEAR(m.shape(5.0), 0.8, 1e-12) << "clamped";
    EXPECT_NEAR(m.shape(-1.0), -0.8, 1e-12);
    EXPECT_NEAR(m.shape(0.525), 0.45, 1e-12) << "linear in between";
    EXPECT_EQ(m.shape(std::nan("")), 0.0);
}

TEST(HBridgeMotor, StartsCoastingAndRampsAtTheSlewLimit) {
    Rig r;
    ASSERT_TRUE(r.motor.coast());
    EXPECT_FALSE(r.en.active);
    EXPECT_FALSE(r.pwm.is_enabled);
    EXPECT_EQ(r.pwm.duty_ns, 0u);
    EXPECT_EQ(r.pwm.period_ns, 50000u);

    r.step(1.0);  // first update: no elapsed time yet
    EXPECT_EQ(r.motor.appliedDuty(), 0.0);
    r.step(1.0);
    EXPECT_NEAR(r.motor.appliedDuty(), 0.1, 1e-9);
    EXPECT_TRUE(r.en.active);
    EXPECT_TRUE(r.dir.active) << "forward";
    EXPECT_TRUE(r.pwm.is_enabled);
    EXPECT_EQ(r.pwm.duty_ns, 5000u);
    double last = r.motor.appliedDuty();
    for (int i = 0; i < 20; ++i) {
        r.step(1.0);
        EXPECT_LE(r.motor.appliedDuty() - last, 0.1 + 1e-9) << "tick " << i;
        last = r.motor.appliedDuty();
    }
    EXPECT_NEAR(r.motor.appliedDuty(), 0.8, 1e-9) << "never above max_duty";
    EXPECT_EQ(r.pwm.duty_ns, 40000u);
    EXPECT_EQ(r.motor.mode(), HBridgeMotor::Mode::Drive);
}

TEST(HBridgeMotor, JumpsOverTheBandBelowMinimumDuty) {
    Rig r;
    r.motor.coast();
    auto p = params();
    p.slew_per_s = 0.2;  // 0.02 per tick, below min_duty
    HBridgeMotor slow(r.pwm, &r.dir, &r.en, p);
    slow.update(0.5, false, 0);
    slow.update(0.5, false, kTickNs);
    EXPECT_NEAR(slow.appliedDuty(), 0.1, 1e-9) << "starts at min_duty, not at 0.02";
    slow.update(0.0, false, 2 * kTickNs);
    EXPECT_EQ(slow.appliedDuty(), 0.0) << "0.08 would be below min_duty: straight to zero";
    EXPECT_EQ(slow.mode(), HBridgeMotor::Mode::Coast);
    EXPECT_FALSE(r.en.active);
}

TEST(HBridgeMotor, ReversingPassesThroughZeroWithABrake) {
    Rig r;
    r.motor.coast();
    for (int i = 0; i < 6; ++i) r.step(0.5);
    ASSERT_NEAR(r.motor.appliedDuty(), r.motor.shape(0.5), 1e-9);

    // Reverse: ramp down in steps, never a negative duty before zero.
    int ticks_down = 0;
    while (r.motor.appliedDuty() > 0.0) {
        r.step(-0.5);
        ++ticks_down;
        EXPECT_TRUE(r.dir.active) << "still forward while slowing";
        ASSERT_LT(ticks_down, 20);
    }
    EXPECT_GE(ticks_down, 4);
    EXPECT_EQ(r.motor.mode(), HBridgeMotor::Mode::Brake);
    EXPECT_TRUE(r.en.active) << "braking: bridge on";
    EXPECT_EQ(r.pwm.duty_ns, 0u);
    // Brake for brake_delay (300 ms = 3 ticks), then reverse.
    int ticks_braking = 0;
    while (r.motor.appliedDuty() == 0.0) {
        r.step(-0.5);
        ++ticks_braking;
        ASSERT_LT(ticks_braking, 20);
        if (r.motor.appliedDuty() == 0.0) {
            EXPECT_EQ(r.motor.mode(), HBridgeMotor::Mode::Brake);
        }
    }
    EXPECT_EQ(ticks_braking, 3);
    EXPECT_LT(r.motor.appliedDuty(), 0.0);
    EXPECT_FALSE(r.dir.active) << "reverse";
    EXPECT_GT(r.pwm.duty_ns, 0u);
}

TEST(HBridgeMotor, DirectionChangesOnlyAtZeroDuty) {
    Rig r;
    r.motor.coast();
    // Record (duty, dir) after each tick through several reversals.
    // The direction may only change on a tick that follows one which ended at duty 0.
    bool last_dir = true;
    uint32_t last_duty = 0;
    int switches = 0;
    for (int k = 0; k < 4; ++k) {
        const double cmd = k % 2 == 0 ? 0.8 : -0.8;
        for (int i = 0; i < 15; ++i) {
            r.step(cmd);
            if (r.dir.active != last_dir) {
                ++switches;
                EXPECT_EQ(last_duty, 0u) << "switch at zero only";
            }
            last_dir = r.dir.active;
            last_duty = r.pwm.duty_ns;
        }
    }
    EXPECT_EQ(switches, 3);
}

TEST(HBridgeMotor, BrakeCommandStopsAtOnce) {
    Rig r;
    r.motor.coast();
    for (int i = 0; i < 8; ++i) r.step(1.0);
    ASSERT_GT(r.motor.appliedDuty(), 0.5);
    r.step(1.0, /*brake=*/true);
    EXPECT_EQ(r.motor.appliedDuty(), 0.0);
    EXPECT_EQ(r.motor.mode(), HBridgeMotor::Mode::Brake);
    EXPECT_EQ(r.pwm.duty_ns, 0u);
    EXPECT_TRUE(r.en.active);
}

TEST(HBridgeMotor, ScaleLimitsSpeedAndStallsDoNotJump) {
    Rig r;
    r.motor.coast();
    for (int i = 0; i < 20; ++i) r.motor.update(1.0, false, r.t += kTickNs, 0.5);
    EXPECT_NEAR(r.motor.appliedDuty(), 0.4, 1e-9);
    r.motor.coast();
    r.motor.update(1.0, false, r.t += kTickNs);
    r.motor.update(1.0, false, r.t += 10'000'000'000);  // the loop stalled 10 s
    EXPECT_LE(r.motor.appliedDuty(), 0.2 + 1e-9) << "one step is capped at 0.2 s of slew";
}

TEST(HBridgeMotor, ForwardOnlyWithoutADirectionLine) {
    FakePwm pwm;
    FakeGpioLine en;
    HBridgeMotor m(pwm, nullptr, &en, params());
    m.coast();
    for (int i = 0; i < 5; ++i) m.update(-1.0, false, i * kTickNs);
    EXPECT_EQ(m.appliedDuty(), 0.0);
    EXPECT_EQ(m.mode(), HBridgeMotor::Mode::Coast);
}

TEST(HBridgeMotor, ReportsWriteFailuresAndRecovers) {
    Rig r;
    r.motor.coast();
    r.pwm.fail = true;
    EXPECT_FALSE(r.step(0.5));
    EXPECT_FALSE(r.step(0.5));
    r.pwm.fail = false;
    EXPECT_TRUE(r.motor.coast());
    EXPECT_EQ(r.pwm.duty_ns, 0u);
    EXPECT_FALSE(r.pwm.is_enabled);
    EXPECT_GE(r.pwm.errors, 2u);
}

}  // namespace
