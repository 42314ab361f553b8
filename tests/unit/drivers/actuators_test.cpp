#include "snomote/drivers/actuators.h"

#include <gtest/gtest.h>

#include "snomote/core/config.h"
#include "snomote/drivers/fake_hal.h"
#include "temp_tree.h"

using namespace snomote::drivers;
using snomote::test::TempTree;

namespace {

constexpr int64_t kTickNs = 100'000'000;

struct Rig {
    FakePwm* motor;
    FakePwm* servo;
    FakeGpioLine* dir;
    FakeGpioLine* en;
    std::unique_ptr<Actuators> act;
    Rig() {
        ActuatorHardware hw;
        hw.motor_pwm = std::make_unique<FakePwm>();
        hw.servo_pwm = std::make_unique<FakePwm>();
        hw.motor_direction = std::make_unique<FakeGpioLine>();
        hw.motor_enable = std::make_unique<FakeGpioLine>();
        motor = static_cast<FakePwm*>(hw.motor_pwm.get());
        servo = static_cast<FakePwm*>(hw.servo_pwm.get());
        dir = static_cast<FakeGpioLine*>(hw.motor_direction.get());
        en = static_cast<FakeGpioLine*>(hw.motor_enable.get());
        act = std::make_unique<Actuators>(std::move(hw), MotorParams{}, ServoParams{});
    }
};

TEST(Actuators, NeutralAndIgnoringCommandsUntilArmed) {
    Rig r;
    EXPECT_FALSE(r.act->armed());
    EXPECT_EQ(r.motor->duty_ns, 0u);
    EXPECT_FALSE(r.motor->is_enabled);
    EXPECT_FALSE(r.en->active);
    EXPECT_EQ(r.servo->period_ns, 20'000'000u);
    EXPECT_EQ(r.servo->duty_ns, 1'500'000u);
    EXPECT_FALSE(r.servo->is_enabled) << "no twitch at boot";
    snomote::msg::DriveCommand cmd;
    cmd.motor_duty = 1.0;
    cmd.steering_deg = 25.0;
    for (int i = 0; i < 10; ++i) EXPECT_TRUE(r.act->apply(cmd, i * kTickNs));
    EXPECT_EQ(r.motor->duty_ns, 0u);
    EXPECT_FALSE(r.servo->is_enabled);

    ASSERT_TRUE(r.act->arm());
    EXPECT_TRUE(r.servo->is_enabled) << "armed: servo holds centre";
    EXPECT_EQ(r.servo->duty_ns, 1'500'000u);
    for (int i = 10; i < 30; ++i) EXPECT_TRUE(r.act->apply(cmd, i * kTickNs));
    EXPECT_NEAR(r.act->appliedDuty(), 0.8, 1e-9);
    EXPECT_TRUE(r.en->active);
    EXPECT_NEAR(r.act->steeringDeg(), 25.0, 1e-9);

    // Hold brakes, slow scales, neutral coasts but stays armed.
    ASSERT_TRUE(r.act->hold(31 * kTickNs));
    EXPECT_EQ(r.motor->duty_ns, 0u);
    EXPECT_TRUE(r.en->active) << "braking";
    for (int i = 32; i < 60; ++i) r.act->apply(cmd, i * kTickNs, 0.5);
    EXPECT_NEAR(r.act->appliedDuty(), 0.4, 1e-9);
    ASSERT_TRUE(r.act->neutral());
    EXPECT_TRUE(r.act->armed());
    EXPECT_EQ(r.motor->duty_ns, 0u);
    EXPECT_FALSE(r.en->active);
    EXPECT_EQ(r.servo->duty_ns, 1'500'000u);
    EXPECT_TRUE(r.servo->is_enabled);
    ASSERT_TRUE(r.act->disarm());
    EXPECT_FALSE(r.servo->is_enabled);
}

TEST(Actuators, CountsWriteFailures) {
    Rig r;
    ASSERT_TRUE(r.act->arm());
    r.motor->fail = true;
    snomote::msg::DriveCommand cmd;
    cmd.motor_duty = 0.5;
    EXPECT_FALSE(r.act->apply(cmd, kTickNs));
    EXPECT_EQ(r.act->writeFailures(), 1u);
    EXPECT_GE(r.act->pwmWriteErrors(), 1u);
}

TEST(Actuators, BackendNoneHasNoOutputs) {
    snomote::core::Config cfg;
    cfg.actuators.backend = "none";
    cfg.actuators.arm_at_start = true;
    std::string err;
    auto a = Actuators::create(cfg, err);
    ASSERT_TRUE(a) << err;
    EXPECT_FALSE(a->hasMotor());
    EXPECT_FALSE(a->hasServo());
    EXPECT_TRUE(a->armed());
    EXPECT_TRUE(a->apply({}, 0));
    cfg.actuators.backend = "sim";
    EXPECT_FALSE(Actuators::create(cfg, err));
    EXPECT_NE(err.find("simulator"), std::string::npos) << err;
}

TEST(Actuators, SysfsBackendOpensBothChannelsNeutral) {
    TempTree t;
    t.makePwmChip(0);
    t.makePwmChannel(0, 0, "50000\n", "30000\n", "1\n");  // left running by a crashed run
    t.makePwmChannel(0, 1, "20000000\n", "1900000\n", "1\n");
    snomote::core::Config cfg;
    cfg.actuators.backend = "sysfs";
    cfg.pwm.sysfs_dir = t.root();
    cfg.pwm.export_timeout_ms = 100;
    std::string err;
    auto a = Actuators::create(cfg, err);
    ASSERT_TRUE(a) << err;
    EXPECT_EQ(t.read("pwmchip0/pwm0/duty_cycle"), "0\n");
    EXPECT_EQ(t.read("pwmchip0/pwm0/enable"), "0\n");
    EXPECT_EQ(t.read("pwmchip0/pwm1/duty_cycle"), "1500000\n");
    EXPECT_EQ(t.read("pwmchip0/pwm1/period"), "20000000\n");
    EXPECT_EQ(t.read("pwmchip0/pwm1/enable"), "0\n");

    ASSERT_TRUE(a->arm());
    EXPECT_EQ(t.read("pwmchip0/pwm1/enable"), "1\n");
    snomote::msg::DriveCommand cmd;
    cmd.motor_duty = 1.0;
    for (int i = 0; i < 20; ++i) a->apply(cmd, i * kTickNs);
    EXPECT_EQ(t.read("pwmchip0/pwm0/duty_cycle"), "40000\n") << "0.8 of 50 us";
    EXPECT_EQ(t.read("pwmchip0/pwm0/enable"), "1\n");
    a.reset();  // destruction ends neutral too
    EXPECT_EQ(t.read("pwmchip0/pwm0/duty_cycle"), "0\n");
    EXPECT_EQ(t.read("pwmchip0/pwm0/enable"), "0\n");
    EXPECT_EQ(t.read("pwmchip0/pwm1/enable"), "0\n");

    cfg.pwm.servo_channel = 0;
    EXPECT_FALSE(Actuators::create(cfg, err));
    EXPECT_NE(err.find("same channel"), std::string::npos) << err;
    cfg.pwm.servo_channel = 5;  // never appears
    EXPECT_FALSE(Actuators::create(cfg, err));
    EXPECT_NE(err.find("servo"), std::string::npos) << err;
}

}  // namespace
