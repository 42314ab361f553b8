#include "snomote/sim/rover.h"

#include <gtest/gtest.h>

#include <cmath>

#include "snomote/sim/actuators.h"
#include "snomote/sim/terrain.h"

using namespace snomote::sim;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

RoverParams noSlip() {
    RoverParams p;
    p.track_slip = 0.0;
    p.track_slip_sd = 0.0;
    p.speed_time_constant_s = 0.0;
    return p;
}

// The chassis on a plane of known cross slope rolls by exactly that slope.
TEST(RoverTest, RollOnCrossSlopeEqualsSlope) {
    for (double slope_deg : {-15.0, 5.0, 12.0, 25.0}) {
        const double s = std::tan(slope_deg * kDeg);
        const Terrain t = Terrain::plane(-50, -50, 100, 0.5, 0.0, 0.0, s);  // rises to the north
        // Heading east: north is on the left, so the left side is higher: right side down.
        Rover east(t, noSlip(), 0.0, 0.0, 90.0);
        EXPECT_NEAR(east.pose().roll_rad / kDeg, slope_deg, 1e-6);
        EXPECT_NEAR(east.pose().pitch_rad, 0.0, 1e-9);
        // Heading west the same slope falls to the left.
        Rover west(t, noSlip(), 0.0, 0.0, 270.0);
        EXPECT_NEAR(west.pose().roll_rad / kDeg, -slope_deg, 1e-6);
        // Heading north (uphill) it is pitch, nose up (negative), and no roll.
        Rover north(t, noSlip(), 0.0, 0.0, 0.0);
        EXPECT_NEAR(north.pose().pitch_rad / kDeg, -slope_deg, 1e-6);
        EXPECT_NEAR(north.pose().roll_rad, 0.0, 1e-9);
        // The accelerometer at rest reads gravity in body axes: y = -sin(roll)? Left-up roll
        // makes gravity's reaction lean towards the right: +1 g along world z in body axes.
        const Eigen::Vector3d up_body =
            east.pose().orientation.toRotationMatrix().transpose() * Eigen::Vector3d::UnitZ();
        EXPECT_NEAR(up_body.y(), std::sin(slope_deg * kDeg), 1e-6);
    }
}

TEST(RoverTest, BicycleKinematics) {
    const Terrain flat = Terrain::plane(-100, -100, 200, 1.0, 0.0, 0.0, 0.0);
    Rover r(flat, noSlip(), 0.0, 0.0, 90.0);
    r.setCommand(0.5, 0.0);
    r.step(10.0);
    EXPECT_NEAR(r.pose().position_enu.x(), 5.0, 1e-6);
    EXPECT_NEAR(r.pose().position_enu.y(), 0.0, 1e-9);
    // Constant steering: a circle of radius L / tan(delta).
    Rover c(flat, noSlip(), 0.0, 0.0, 90.0);
    const double delta = 20.0;
    c.setCommand(1.0, delta);
    const double radius = noSlip().wheelbase_m / std::tan(delta * kDeg);
    const double period = 2.0 * 3.14159265358979323846 * radius / noSlip().max_speed_mps;
    c.step(period / 2.0);
    // Half a circle to the left from heading east ends 2R north of the start.
    EXPECT_NEAR(c.pose().position_enu.x(), 0.0, 0.01);
    EXPECT_NEAR(c.pose().position_enu.y(), 2.0 * radius, 0.01);
    EXPECT_NEAR(c.pose().headingDeg(), 270.0, 0.1);
    // Steering is clamped at the limit.
    c.setCommand(1.0, 80.0);
    EXPECT_DOUBLE_EQ(c.steeringDeg(), noSlip().max_steering_deg);
}

TEST(RoverTest, SlipSlowsTheRover) {
    const Terrain flat = Terrain::plane(-100, -100, 200, 1.0, 0.0, 0.0, 0.0);
    RoverParams p = noSlip();
    p.track_slip = 0.2;
    Rover r(flat, p, 0.0, 0.0, 90.0);
    r.setCommand(1.0, 0.0);
    r.step(10.0);
    EXPECT_NEAR(r.pose().position_enu.x(), 8.0, 1e-6);
}

TEST(ActuatorTest, MotorAndServoDecoding) {
    SimPwmChannel motor, servo;
    SimGpioLine forward;
    ActuatorDecoder dec(ActuatorParams{});
    ActuatorState s = dec.decode(motor, forward, servo);
    EXPECT_EQ(s.motor_duty, 0.0);  // nothing enabled: coast, centred
    EXPECT_EQ(s.steering_deg, 0.0);
    ASSERT_TRUE(motor.setPeriodNs(50000));
    ASSERT_TRUE(motor.setDutyNs(20000));
    ASSERT_TRUE(motor.setEnabled(true));
    ASSERT_TRUE(forward.set(true));
    ASSERT_TRUE(servo.setPeriodNs(20000000));
    ASSERT_TRUE(servo.setDutyNs(2000000));  // 2000 us: full left
    ASSERT_TRUE(servo.setEnabled(true));
    s = dec.decode(motor, forward, servo);
    EXPECT_DOUBLE_EQ(s.motor_duty, 0.4);
    EXPECT_DOUBLE_EQ(s.steering_deg, 30.0);
    forward.set(false);
    servo.setDutyNs(1250000);  // 1250 us: half right
    s = dec.decode(motor, forward, servo);
    EXPECT_DOUBLE_EQ(s.motor_duty, -0.4);
    EXPECT_DOUBLE_EQ(s.steering_deg, -15.0);
    // Duty above the period is refused like the kernel does.
    EXPECT_FALSE(motor.setDutyNs(60000));
    EXPECT_EQ(motor.writeErrors(), 1u);
    // A disabled servo gets no pulses and holds its angle.
    servo.setEnabled(false);
    EXPECT_DOUBLE_EQ(dec.decode(motor, forward, servo).steering_deg, -15.0);
}

}  // namespace
