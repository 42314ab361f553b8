#pragma once
// The brushed DC drive motor on an H-bridge (thesis 2.1, table 1: Solarbotics H-bridge, PWM
// input, 4 A): a PWM speed input plus a direction line and an enable line.
//
//   drive   enable high, direction high (forward) or low (reverse), duty = |d| * period
//   brake   enable high, duty 0: the bridge's low-side switches short the motor windings
//   coast   enable low, duty 0, PWM disabled: the bridge outputs float, the motor free-wheels
//
// Either line may be absent (nullptr): without a direction line only forward is possible
// (reverse commands coast); without an enable line coast and brake look alike.

#include <cstdint>

#include "snomote/hal/gpio.h"
#include "snomote/hal/pwm.h"

namespace snomote::core {
struct Config;
}

namespace snomote::drivers {

struct MotorParams {
    uint32_t period_ns = 50000;
    double max_duty = 0.8;
    double min_duty = 0.08;
    double deadband = 0.03;
    double slew_per_s = 2.0;
    int64_t brake_delay_ns = 200'000'000;
};
// The [motor] keys, and pwm.motor_period_ns.
MotorParams motorParamsFromConfig(const core::Config& cfg);

class HBridgeMotor {
  public:
    enum class Mode { Coast, Brake, Drive };

    // Borrows the hardware; it must outlive the motor.
    HBridgeMotor(hal::PwmChannel& pwm, hal::GpioLine* direction, hal::GpioLine* enable,
                 const MotorParams& params);

    // The duty fraction a command maps to, before slew limiting: |cmd| below the deadband is
    // 0; above it the range (deadband, 1] maps linearly onto [min_duty, max_duty] (so the
    // weakest command still turns the motor and the strongest never exceeds the limit).
    // `cmd` is clamped to -1..1; NaN is 0.
    double shape(double cmd) const;

    // Hot path, once per tick: moves the applied duty toward shape(cmd * scale) by at most
    // slew_per_s * dt. A direction change ramps down to zero, brakes for brake_delay, then
    // ramps up the other way. `brake` brakes at once (duty 0, no slew). `scale` (0..1) limits
    // speed for a "slow" failsafe. Returns false when a write failed (the next tick retries).
    bool update(double cmd, bool brake, int64_t now_ns, double scale = 1.0);

    // Coasts at once: duty 0, PWM disabled, bridge off. Resets the slew state.
    bool coast();
    // Brakes at once (hold): duty 0, PWM enabled, bridge on.
    bool brake(int64_t now_ns);

    double appliedDuty() const { return applied_; }
    Mode mode() const { return mode_; }
    const MotorParams& params() const { return params_; }

  private:
    bool write(Mode mode, double duty);

    hal::PwmChannel& pwm_;
    hal::GpioLine* dir_;
    hal::GpioLine* enable_;
    MotorParams params_;
    double applied_ = 0.0;
    Mode mode_ = Mode::Coast;
    int64_t last_ns_ = -1;
    int64_t brake_until_ns_ = -1;
    bool line_known_ = false;  // false: the lines' state is unknown, write them next time
    bool dir_forward_ = true;
    bool enable_on_ = false;
};

}  // namespace snomote::drivers
