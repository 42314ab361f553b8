#pragma once
// A PWM output channel (thesis 2.1: H-bridge drive motor and steering servo).
// Implemented by drivers/pwm (Linux sysfs) and src/sim (the simulated rover).

#include <cstdint>

namespace snomote::hal {

class PwmChannel {
public:
    virtual ~PwmChannel() = default;
    // Sets the period; returns false on a write error (counted by the implementation).
    // Implementations lower the duty to 0 first when needed (the kernel rejects duty > period).
    virtual bool setPeriodNs(uint32_t period_ns) = 0;
    // Hot path: sets the high time; never logs. Returns false on a write error.
    virtual bool setDutyNs(uint32_t duty_ns) = 0;
    virtual bool setEnabled(bool enabled) = 0;
    virtual uint32_t periodNs() const = 0;
    virtual uint32_t dutyNs() const = 0;
    virtual bool enabled() const = 0;
    virtual uint64_t writeErrors() const = 0;
};

}  // namespace snomote::hal
