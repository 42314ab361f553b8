// Bicycle model limits and motor calibration.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "snomote/control/vehicle.h"

namespace snomote::control {
namespace {

TEST(BicycleModel, SteeringForYawRate) {
    VehicleParams p;
    p.wheelbase_m = 0.5;
    p.max_steering_deg = 30.0;
    // yaw 0.2 rad/s at 1 m/s: delta = atan(0.1)
    SteeringResult r = steeringForYawRate(1.0, 0.2, p);
    EXPECT_NEAR(r.steering_deg, std::atan(0.1) * 180.0 / std::numbers::pi, 1e-9);
    EXPECT_NEAR(r.yaw_rate_rps, 0.2, 1e-12);
    EXPECT_FALSE(r.saturated);
    r = steeringForYawRate(1.0, -0.2, p);
    EXPECT_LT(r.steering_deg, 0.0);
}

TEST(BicycleModel, Limits) {
    VehicleParams p;
    p.wheelbase_m = 0.5;
    p.max_steering_deg = 30.0;
    const double maxRate = std::tan(30.0 * std::numbers::pi / 180.0) / 0.5 * 2.0;
    EXPECT_NEAR(maxYawRate(2.0, p), maxRate, 1e-12);
    SteeringResult r = steeringForYawRate(2.0, 10.0, p);
    EXPECT_TRUE(r.saturated);
    EXPECT_NEAR(r.steering_deg, 30.0, 1e-9);
    EXPECT_NEAR(r.yaw_rate_rps, maxRate, 1e-9);
    r = steeringForYawRate(2.0, -10.0, p);
    EXPECT_NEAR(r.steering_deg, -30.0, 1e-9);
    // Standstill: skis centred, no yaw.
    r = steeringForYawRate(0.0, 0.5, p);
    EXPECT_EQ(r.steering_deg, 0.0);
    EXPECT_EQ(r.yaw_rate_rps, 0.0);
    // Reverse: turning left backwards needs the skis to the right.
    r = steeringForYawRate(-1.0, 0.2, p);
    EXPECT_LT(r.steering_deg, 0.0);
    EXPECT_NEAR(r.yaw_rate_rps, 0.2, 1e-12);
}

TEST(MotorCalibration, DutyForSpeed) {
    VehicleParams p;
    p.speed_at_full_duty_mps = 2.0;
    p.duty_deadband = 0.1;
    p.max_duty = 0.8;
    EXPECT_EQ(dutyForSpeed(0.0, p), 0.0);
    EXPECT_NEAR(dutyForSpeed(1.0, p), 0.1 + 0.9 * 0.5, 1e-12);
    EXPECT_NEAR(dutyForSpeed(-1.0, p), -(0.1 + 0.9 * 0.5), 1e-12);
    EXPECT_NEAR(dutyForSpeed(5.0, p), 0.8, 1e-12);
    EXPECT_NEAR(dutyForSpeed(-5.0, p), -0.8, 1e-12);
}

}  // namespace
}  // namespace snomote::control
