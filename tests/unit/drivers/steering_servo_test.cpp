#include "snomote/drivers/steering_servo.h"

#include <gtest/gtest.h>

#include <cmath>

#include "snomote/core/config.h"
#include "snomote/drivers/fake_hal.h"

using snomote::drivers::FakePwm;
using snomote::drivers::ServoParams;
using snomote::drivers::ServoPoint;
using snomote::drivers::SteeringServo;

namespace {

constexpr int64_t kTickNs = 100'000'000;

TEST(SteeringServo, LinearCalibrationTrimAndClamping) {
    FakePwm pwm;
    ServoParams p;  // 1000..2000 us, +-30 deg
    SteeringServo s(pwm, p);
    EXPECT_EQ(s.periodNs(), 20'000'000u) << "50 Hz";
    EXPECT_DOUBLE_EQ(s.pulseUs(0.0), 1500.0);
    EXPECT_DOUBLE_EQ(s.pulseUs(30.0), 2000.0) << "left positive: longer pulse";
    EXPECT_DOUBLE_EQ(s.pulseUs(-30.0), 1000.0);
    EXPECT_DOUBLE_EQ(s.pulseUs(15.0), 1750.0);
    EXPECT_DOUBLE_EQ(s.pulseUs(90.0), 2000.0) << "angle clamped";
    p.trim_us = 40.0;
    SteeringServo trimmed(pwm, p);
    EXPECT_DOUBLE_EQ(trimmed.pulseUs(0.0), 1540.0);
    EXPECT_DOUBLE_EQ(trimmed.pulseUs(30.0), 2000.0) << "trim never pushes past the endpoint";
    EXPECT_DOUBLE_EQ(trimmed.pulseUs(-30.0), 1040.0);
}

TEST(SteeringServo, PiecewiseCalibration) {
    FakePwm pwm;
    ServoParams p;
    std::string err;
    ASSERT_TRUE(
        snomote::drivers::parseServoCalibration("-30:1100, 0:1480,30:1900", p.calibration, err))
        << err;
    SteeringServo s(pwm, p);
    EXPECT_DOUBLE_EQ(s.pulseUs(0.0), 1480.0);
    EXPECT_DOUBLE_EQ(s.pulseUs(15.0), 1690.0);
    EXPECT_DOUBLE_EQ(s.pulseUs(-15.0), 1290.0);
    EXPECT_DOUBLE_EQ(s.pulseUs(-40.0), 1100.0);
}

TEST(SteeringServo, RejectsBadCalibrations) {
    std::vector<ServoPoint> c;
    std::string err;
    EXPECT_TRUE(snomote::drivers::parseServoCalibration("", c, err));
    EXPECT_TRUE(c.empty());
    EXPECT_FALSE(snomote::drivers::parseServoCalibration("0:1500", c, err));
    EXPECT_NE(err.find("two"), std::string::npos) << err;
    EXPECT_FALSE(snomote::drivers::parseServoCalibration("10:1500,0:1400", c, err));
    EXPECT_NE(err.find("increase"), std::string::npos) << err;
    EXPECT_FALSE(snomote::drivers::parseServoCalibration("0:1500,10:3000", c, err));
    EXPECT_FALSE(snomote::drivers::parseServoCalibration("0-1500", c, err));
    EXPECT_FALSE(snomote::drivers::parseServoCalibration("0:15x0,1:1600", c, err));

    snomote::core::Config cfg;
    ServoParams p;
    EXPECT_TRUE(snomote::drivers::servoParamsFromConfig(cfg, p, err)) << err;
    cfg.servo.min_pulse_us = 2100.0;
    EXPECT_FALSE(snomote::drivers::servoParamsFromConfig(cfg, p, err));
    cfg.servo.min_pulse_us = 1000.0;
    cfg.servo.rate_hz = 400.0;  // 2.5 ms period: a 2 ms pulse still fits
    EXPECT_TRUE(snomote::drivers::servoParamsFromConfig(cfg, p, err)) << err;
    cfg.servo.max_pulse_us = 2500.0;
    EXPECT_FALSE(snomote::drivers::servoParamsFromConfig(cfg, p, err));
}

TEST(SteeringServo, CentresDisabledThenSlewsWhenDriven) {
    FakePwm pwm;
    ServoParams p;
    p.slew_deg_per_s = 50.0;  // 5 deg per tick
    SteeringServo s(pwm, p);
    ASSERT_TRUE(s.centre(false));
    EXPECT_EQ(pwm.period_ns, 20'000'000u);
    EXPECT_EQ(pwm.duty_ns, 1'500'000u);
    EXPECT_FALSE(pwm.is_enabled) << "no pulses until armed";

    int64_t t = 0;
    s.update(30.0, t);
    EXPECT_TRUE(pwm.is_enabled);
    EXPECT_EQ(s.angleDeg(), 0.0);
    for (int i = 1; i <= 3; ++i) {
        s.update(30.0, t += kTickNs);
        EXPECT_NEAR(s.angleDeg(), 5.0 * i, 1e-9);
    }
    EXPECT_EQ(pwm.duty_ns, 1'750'000u);
    for (int i = 0; i < 10; ++i) s.update(100.0, t += kTickNs);
    EXPECT_NEAR(s.angleDeg(), 30.0, 1e-9) << "clamped to max_angle_deg";
    EXPECT_EQ(pwm.duty_ns, 2'000'000u);
    s.update(std::nan(""), t += kTickNs);
    EXPECT_NEAR(s.angleDeg(), 30.0, 1e-9) << "NaN holds";
    for (uint32_t d : pwm.duty_history) {
        EXPECT_GE(d, 1'000'000u);
        EXPECT_LE(d, 2'000'000u);
    }
    ASSERT_TRUE(s.centre(true));
    EXPECT_EQ(pwm.duty_ns, 1'500'000u);
    EXPECT_TRUE(pwm.is_enabled);
}

}  // namespace
