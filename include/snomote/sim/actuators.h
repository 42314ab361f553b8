#pragma once
// The rover's actuators as the daemon sees them: hal::PwmChannel and hal::GpioLine fakes that
// record what the daemon's real motor and servo code writes, and a decoder that turns those
// outputs into rover commands, as the rover's H-bridge and servo do.
//   motor: H-bridge, speed = PWM duty / period (0..1), direction line active = forward.
//   servo: pulse width (duty) servo_min_us .. servo_max_us maps linearly to full right ..
//          full left steering (1000..2000 us by default, 1500 us centred). A disabled channel
//          or a pulse outside 500..2500 us sends no pulses: the servo holds its last angle.

#include <cstdint>

#include "snomote/hal/gpio.h"
#include "snomote/hal/pwm.h"

namespace snomote::core {
struct Config;
}

namespace snomote::sim {

class Rover;

class SimPwmChannel final : public hal::PwmChannel {
public:
    bool setPeriodNs(uint32_t period_ns) override;
    // Like the kernel, a duty above the period is refused (counted as a write error).
    bool setDutyNs(uint32_t duty_ns) override;
    bool setEnabled(bool enabled) override;
    uint32_t periodNs() const override { return period_ns_; }
    uint32_t dutyNs() const override { return duty_ns_; }
    bool enabled() const override { return enabled_; }
    uint64_t writeErrors() const override { return errors_; }
    // Tests: make every later write fail (a lost sysfs file).
    void setFailing(bool failing) { failing_ = failing; }

private:
    uint32_t period_ns_ = 0, duty_ns_ = 0;
    bool enabled_ = false, failing_ = false;
    uint64_t errors_ = 0;
};

class SimGpioLine final : public hal::GpioLine {
public:
    bool set(bool active) override {
        level_ = active;
        return true;
    }
    bool get(bool& active) override {
        active = level_;
        return true;
    }
    bool level() const { return level_; }

private:
    bool level_ = false;
};

struct ActuatorParams {
    double servo_min_us = 1000.0;
    double servo_max_us = 2000.0;
    double max_steering_deg = 30.0;
    static ActuatorParams fromConfig(const core::Config& cfg);
};

// What the actuator outputs currently command.
struct ActuatorState {
    double motor_duty = 0.0;    // -1..1
    double steering_deg = 0.0;  // left positive
};

class ActuatorDecoder {
public:
    explicit ActuatorDecoder(const ActuatorParams& p) : p_(p) {}
    // Reads the channels and returns the command they encode (servo holds its last angle
    // when it gets no valid pulses).
    ActuatorState decode(const hal::PwmChannel& motor, hal::GpioLine& direction_is_forward,
                         const hal::PwmChannel& servo);

private:
    ActuatorParams p_;
    double last_steering_deg_ = 0.0;
};

}  // namespace snomote::sim
