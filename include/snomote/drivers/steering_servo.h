#pragma once
// The steering servo on a PWM channel (thesis 2.1, table 1: Hitec, 45 oz-in): a pulse every
// 1/rate_hz, its width set by the ski angle through a calibration, with trim, slew limit and
// clamping to the pulse endpoints.

#include <cstdint>
#include <string>
#include <vector>

#include "snomote/hal/pwm.h"

namespace snomote::core {
struct Config;
}

namespace snomote::drivers {

struct ServoPoint {
    double angle_deg;
    double pulse_us;
};

struct ServoParams {
    double rate_hz = 50.0;
    double min_pulse_us = 1000.0;
    double max_pulse_us = 2000.0;
    double trim_us = 0.0;
    double max_angle_deg = 30.0;
    double slew_deg_per_s = 120.0;
    // Measured points, angle strictly increasing; empty = linear: -max_angle -> min_pulse,
    // +max_angle -> max_pulse (left positive gives the longer pulse).
    std::vector<ServoPoint> calibration;
};

// Parses "deg:us,deg:us,..." (at least two points, angles strictly increasing, pulses within
// 500..2500 us). "" gives an empty table. Returns false with a message in `error`.
bool parseServoCalibration(const std::string& text, std::vector<ServoPoint>& out,
                           std::string& error);
// The [servo] keys; false with a message when the calibration or endpoints are inconsistent.
bool servoParamsFromConfig(const core::Config& cfg, ServoParams& out, std::string& error);

class SteeringServo {
  public:
    // Borrows `pwm`; it must outlive the servo.
    SteeringServo(hal::PwmChannel& pwm, const ServoParams& params);

    // Pulse width for an angle: the calibration (clamped to its angle span and to
    // +-max_angle_deg) plus trim, clamped to [min_pulse_us, max_pulse_us].
    double pulseUs(double angle_deg) const;
    uint32_t periodNs() const;

    // Hot path: moves the commanded angle toward `angle_deg` by at most slew_deg_per_s * dt
    // and writes the pulse. NaN holds the current angle. False when a write failed.
    bool update(double angle_deg, int64_t now_ns);
    // Writes the centre pulse at once (0 deg + trim) and resets the slew state; `enable`
    // switches the pulse train on or off (off until armed: no twitch at boot).
    bool centre(bool enable);

    double angleDeg() const { return angle_deg_; }
    const ServoParams& params() const { return params_; }

  private:
    bool writePulse(double angle_deg);

    hal::PwmChannel& pwm_;
    ServoParams params_;
    double angle_deg_ = 0.0;
    int64_t last_ns_ = -1;
};

}  // namespace snomote::drivers
