// The daemon's actuate stage on fake devices (backend "sim"): arming, failsafe reactions,
// the e-stop through the watchdog thread, the LED and the heartbeat.
#include "actuate.h"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>
#include <vector>

#include "snomote/drivers/fake_hal.h"

using namespace snomote;
using drivers::FakeGpioLine;
using drivers::FakePwm;

namespace {

constexpr int64_t kTickNs = 100'000'000;

class RecordingBus final : public hal::CanBus {
  public:
    bool send(const hal::CanFrame& f) override {
        frames.push_back(f);
        return true;
    }
    bool receive(hal::CanFrame&) override { return false; }
    std::vector<hal::CanFrame> frames;
};

struct Rig {
    FakePwm* motor = nullptr;
    FakePwm* servo = nullptr;
    FakeGpioLine* estop = nullptr;
    FakeGpioLine* led = nullptr;
    RecordingBus* bus = nullptr;
    std::unique_ptr<daemon::ActuateStage> stage;
    int64_t t = 0;

    explicit Rig(core::Config cfg) {
        cfg.actuators.backend = "sim";
        daemon::ActuateStage::SimIo io;
        io.outputs.motor_pwm = std::make_unique<FakePwm>();
        io.outputs.servo_pwm = std::make_unique<FakePwm>();
        io.estop_line = std::make_unique<FakeGpioLine>();
        io.led_line = std::make_unique<FakeGpioLine>();
        io.can = std::make_unique<RecordingBus>();
        motor = static_cast<FakePwm*>(io.outputs.motor_pwm.get());
        servo = static_cast<FakePwm*>(io.outputs.servo_pwm.get());
        estop = static_cast<FakeGpioLine*>(io.estop_line.get());
        led = static_cast<FakeGpioLine*>(io.led_line.get());
        bus = static_cast<RecordingBus*>(io.can.get());
        std::string err;
        stage = daemon::ActuateStage::create(cfg, kTickNs, err, &io);
        EXPECT_TRUE(stage) << err;
    }
    void tick(const msg::DriveCommand& cmd, const drivers::FailsafeInputs* in = nullptr) {
        stage->tick(t += kTickNs, cmd, in);
    }
};

core::Config armedConfig() {
    core::Config cfg;
    cfg.actuators.arm_at_start = true;
    cfg.failsafe.watchdog_missed_periods = 1000;  // never trips in these tests
    return cfg;
}

drivers::FailsafeInputs healthy() {
    drivers::FailsafeInputs in;
    in.position_valid = true;
    in.position_sigma_m = 3.0;
    in.speed_valid = true;
    in.speed_mps = 1.0;
    in.battery_valid = true;
    in.battery_v = 7.4;
    return in;
}

TEST(ActuateStage, DrivesWhenArmedAndSendsAHeartbeatEachTick) {
    Rig r(armedConfig());
    ASSERT_TRUE(r.stage);
    msg::DriveCommand cmd;
    cmd.motor_duty = 1.0;
    for (int i = 0; i < 20; ++i) r.tick(cmd);
    EXPECT_EQ(r.motor->duty_ns, 40000u) << "0.8 max duty of 50 us";
    ASSERT_EQ(r.bus->frames.size(), 20u);
    drivers::Heartbeat hb;
    ASSERT_TRUE(drivers::decodeHeartbeat(r.bus->frames.back(), hb));
    EXPECT_EQ(hb.state, drivers::Heartbeat::kArmed);
    EXPECT_EQ(hb.counter, 19);
    EXPECT_NEAR(hb.motor_duty, 0.8, 1e-4);
    EXPECT_TRUE(r.led->active) << "armed: steady on";
    r.stage->shutdown();
    EXPECT_EQ(r.motor->duty_ns, 0u);
    EXPECT_FALSE(r.motor->is_enabled);
    EXPECT_FALSE(r.servo->is_enabled);
}

TEST(ActuateStage, FailsafeReactionsHoldSlowAndStop) {
    Rig r(armedConfig());
    ASSERT_TRUE(r.stage);
    msg::DriveCommand cmd;
    cmd.motor_duty = 1.0;
    drivers::FailsafeInputs in = healthy();
    for (int i = 0; i < 20; ++i) r.tick(cmd, &in);
    ASSERT_EQ(r.motor->duty_ns, 40000u);

    in.position_sigma_m = 100.0;  // default reaction: slow
    for (int i = 0; i < 20; ++i) r.tick(cmd, &in);
    EXPECT_EQ(r.motor->duty_ns, 16000u) << "0.4 of max duty";
    in.position_sigma_m = 3.0;

    in.gps_lost = true;  // default reaction: hold
    r.tick(cmd, &in);
    EXPECT_EQ(r.motor->duty_ns, 0u);
    EXPECT_TRUE(r.stage->actuators().armed());
    in.gps_lost = false;
    for (int i = 0; i < 20; ++i) r.tick(cmd, &in);
    EXPECT_EQ(r.motor->duty_ns, 40000u) << "hold ends when the fix returns";

    in.battery_v = 5.0;  // default reaction: stop, after battery_low_time_s = 5 s
    for (int i = 0; i < 60; ++i) r.tick(cmd, &in);
    EXPECT_FALSE(r.stage->actuators().armed());
    EXPECT_EQ(r.motor->duty_ns, 0u);
    EXPECT_EQ(r.stage->failsafe().count(drivers::FailsafeCause::BatteryLow), 1u);
    drivers::Heartbeat hb;
    ASSERT_TRUE(drivers::decodeHeartbeat(r.bus->frames.back(), hb));
    EXPECT_EQ(hb.state, drivers::Heartbeat::kStopped);
    EXPECT_EQ(hb.failsafe_causes, 1u << static_cast<int>(drivers::FailsafeCause::BatteryLow));
}

TEST(ActuateStage, EStopDisarmsFromTheWatchdogThread) {
    Rig r(armedConfig());
    ASSERT_TRUE(r.stage);
    r.stage->start();
    msg::DriveCommand cmd;
    cmd.motor_duty = 1.0;
    for (int i = 0; i < 20; ++i) r.tick(cmd);
    ASSERT_GT(r.motor->duty_ns, 0u);
    // Pressed while the loop is not ticking: the watchdog thread's poll acts on its own.
    r.estop->active = true;
    bool disarmed = false;
    for (int i = 0; i < 5000 && !disarmed; ++i) {
        disarmed = !r.stage->actuators().armed();
        if (!disarmed) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    ASSERT_TRUE(disarmed);
    EXPECT_EQ(r.motor->duty_ns, 0u);
    EXPECT_FALSE(r.motor->is_enabled);
    r.tick(cmd);
    EXPECT_EQ(r.motor->duty_ns, 0u) << "commands ignored after the e-stop";
    drivers::Heartbeat hb;
    ASSERT_TRUE(drivers::decodeHeartbeat(r.bus->frames.back(), hb));
    EXPECT_EQ(hb.state, drivers::Heartbeat::kEStop);
    r.stage->shutdown();
}

TEST(ActuateStage, StaysNeutralUntilArmed) {
    core::Config cfg = armedConfig();
    cfg.actuators.arm_at_start = false;
    Rig r(cfg);
    ASSERT_TRUE(r.stage);
    msg::DriveCommand cmd;
    cmd.motor_duty = 1.0;
    cmd.steering_deg = 20.0;
    for (int i = 0; i < 10; ++i) r.tick(cmd);
    EXPECT_EQ(r.motor->duty_ns, 0u);
    EXPECT_FALSE(r.servo->is_enabled);
    drivers::Heartbeat hb;
    ASSERT_TRUE(drivers::decodeHeartbeat(r.bus->frames.back(), hb));
    EXPECT_EQ(hb.state, drivers::Heartbeat::kDisarmed);
}

}  // namespace
