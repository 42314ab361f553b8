#include "snomote/drivers/estop.h"

#include <gtest/gtest.h>

#include "snomote/drivers/actuators.h"
#include "snomote/drivers/fake_hal.h"

using namespace snomote::drivers;

namespace {

constexpr int64_t kMs = 1'000'000;

TEST(EStop, PressIsImmediateReleaseIsDebounced) {
    FakeGpioLine line;  // active = pressed (the line is requested active-low)
    EStop e(line, 20 * kMs);
    EXPECT_EQ(e.poll(0), EStop::Event::None);
    line.active = true;
    EXPECT_EQ(e.poll(1 * kMs), EStop::Event::Pressed) << "first pressed sample counts";
    EXPECT_TRUE(e.pressed());
    // Contact bounce: released samples shorter than the debounce time do not release.
    line.active = false;
    EXPECT_EQ(e.poll(2 * kMs), EStop::Event::None);
    EXPECT_EQ(e.poll(15 * kMs), EStop::Event::None);
    line.active = true;
    EXPECT_EQ(e.poll(16 * kMs), EStop::Event::None) << "still pressed: no second press";
    line.active = false;
    EXPECT_EQ(e.poll(17 * kMs), EStop::Event::None);
    EXPECT_EQ(e.poll(30 * kMs), EStop::Event::None);
    EXPECT_EQ(e.poll(37 * kMs), EStop::Event::Released);
    EXPECT_FALSE(e.pressed());
    EXPECT_EQ(e.presses(), 1u);
}

TEST(EStop, AReadErrorCountsAsPressed) {
    FakeGpioLine line;
    EStop e(line, 0);
    line.fail = true;
    EXPECT_EQ(e.poll(0), EStop::Event::Pressed);
    EXPECT_EQ(e.readErrors(), 1u);
}

TEST(EStop, PressingDisarmsAndLeavesOutputsNeutral) {
    ActuatorHardware hw;
    auto motor = std::make_unique<FakePwm>();
    auto servo = std::make_unique<FakePwm>();
    FakePwm* m = motor.get();
    FakePwm* s = servo.get();
    hw.motor_pwm = std::move(motor);
    hw.servo_pwm = std::move(servo);
    Actuators act(std::move(hw), MotorParams{}, ServoParams{});
    ASSERT_TRUE(act.arm());
    snomote::msg::DriveCommand cmd;
    cmd.motor_duty = 0.7;
    cmd.steering_deg = -10.0;
    for (int i = 0; i < 10; ++i) act.apply(cmd, i * 100 * kMs);
    ASSERT_GT(m->duty_ns, 0u);

    FakeGpioLine line;
    EStop e(line, 20 * kMs);
    line.active = true;
    // What the daemon's watchdog poll does on a press.
    if (e.poll(0) == EStop::Event::Pressed) act.disarm();
    EXPECT_FALSE(act.armed());
    EXPECT_EQ(m->duty_ns, 0u);
    EXPECT_FALSE(m->is_enabled);
    EXPECT_EQ(s->duty_ns, 1'500'000u);
    EXPECT_FALSE(s->is_enabled) << "disarmed: no servo pulses either";
    // Commands are ignored until re-armed.
    act.apply(cmd, 2000 * kMs);
    act.apply(cmd, 2100 * kMs);
    EXPECT_EQ(m->duty_ns, 0u);
}

TEST(StatusLed, OnePatternPerState) {
    using State = StatusLed::State;
    const State all[] = {State::Disarmed, State::Armed, State::Failsafe, State::EStop,
                         State::Fault};
    for (State a : all)
        for (State b : all)
            if (a != b) {
                EXPECT_NE(StatusLed::pattern(a), StatusLed::pattern(b));
            }
    EXPECT_TRUE(StatusLed::level(State::Armed, 1234 * kMs));
    EXPECT_TRUE(StatusLed::level(State::Disarmed, 0));
    EXPECT_FALSE(StatusLed::level(State::Disarmed, 1500 * kMs));
    EXPECT_TRUE(StatusLed::level(State::Disarmed, 2000 * kMs)) << "2 s cycle";

    FakeGpioLine led;
    StatusLed s(led);
    int changes = 0;
    bool last = false;
    for (int64_t t = 0; t < 2000 * kMs; t += 100 * kMs) {
        ASSERT_TRUE(s.update(State::EStop, t));
        if (led.active != last) ++changes;
        last = led.active;
    }
    EXPECT_EQ(changes, 4) << "double flash: on, off, on, off";
    const uint64_t writes = led.writes;
    s.update(State::EStop, 1950 * kMs);
    EXPECT_EQ(led.writes, writes) << "no write when the level does not change";
}

}  // namespace
