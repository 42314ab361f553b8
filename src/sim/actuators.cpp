#include "snomote/sim/actuators.h"

#include <algorithm>

#include "snomote/core/config.h"

namespace snomote::sim {

bool SimPwmChannel::setPeriodNs(uint32_t period_ns) {
    if (failing_) {
        ++errors_;
        return false;
    }
    if (duty_ns_ > period_ns) duty_ns_ = 0;  // as the sysfs driver does before shrinking
    period_ns_ = period_ns;
    return true;
}

bool SimPwmChannel::setDutyNs(uint32_t duty_ns) {
    if (failing_ || duty_ns > period_ns_) {
        ++errors_;
        return false;
    }
    duty_ns_ = duty_ns;
    return true;
}

bool SimPwmChannel::setEnabled(bool enabled) {
    if (failing_) {
        ++errors_;
        return false;
    }
    enabled_ = enabled;
    return true;
}

ActuatorParams ActuatorParams::fromConfig(const core::Config& cfg) {
    ActuatorParams p;
    p.servo_min_us = cfg.sim.servo_min_us;
    p.servo_max_us = cfg.sim.servo_max_us;
    p.max_steering_deg = cfg.sim.max_steering_deg;
    return p;
}

ActuatorState ActuatorDecoder::decode(const hal::PwmChannel& motor,
                                      hal::GpioLine& direction_is_forward,
                                      const hal::PwmChannel& servo) {
    ActuatorState s;
    if (motor.enabled() && motor.periodNs() > 0) {
        bool forward = true;
        direction_is_forward.get(forward);
        const double duty = static_cast<double>(motor.dutyNs()) / motor.periodNs();
        s.motor_duty = (forward ? 1.0 : -1.0) * std::clamp(duty, 0.0, 1.0);
    }
    if (servo.enabled() && servo.periodNs() > 0) {
        const double pulse_us = servo.dutyNs() / 1000.0;
        if (pulse_us >= 500.0 && pulse_us <= 2500.0) {
            const double mid = 0.5 * (p_.servo_min_us + p_.servo_max_us);
            const double half = 0.5 * (p_.servo_max_us - p_.servo_min_us);
            const double x = std::clamp((pulse_us - mid) / half, -1.0, 1.0);
            last_steering_deg_ = x * p_.max_steering_deg;
        }
    }
    s.steering_deg = last_steering_deg_;
    return s;
}

}  // namespace snomote::sim
