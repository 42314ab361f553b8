#include "snomote/drivers/steering_servo.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "snomote/core/config.h"

namespace snomote::drivers {
namespace {
constexpr double kMaxStepS = 0.2;  // a stalled loop must not become one large slew step
constexpr double kPulseLimitMinUs = 500.0, kPulseLimitMaxUs = 2500.0;
}  // namespace

bool parseServoCalibration(const std::string& text, std::vector<ServoPoint>& out,
                           std::string& error) {
    out.clear();
    if (text.empty()) return true;
    const char* p = text.c_str();
    while (*p) {
        char* end = nullptr;
        const double deg = std::strtod(p, &end);
        if (end == p || *end != ':') {
            error = "servo.calibration: expected 'deg:us' at '" + std::string(p) + "'";
            return false;
        }
        p = end + 1;
        const double us = std::strtod(p, &end);
        if (end == p || (*end != ',' && *end != '\0')) {
            error = "servo.calibration: expected a pulse width in us at '" + std::string(p) + "'";
            return false;
        }
        if (!std::isfinite(deg) || !std::isfinite(us) || us < kPulseLimitMinUs ||
            us > kPulseLimitMaxUs) {
            error = "servo.calibration: pulse " + std::to_string(us) + " us is outside 500..2500";
            return false;
        }
        if (!out.empty() && deg <= out.back().angle_deg) {
            error = "servo.calibration: angles must increase strictly";
            return false;
        }
        out.push_back({deg, us});
        p = *end == ',' ? end + 1 : end;
        while (*p == ' ') ++p;
    }
    if (out.size() < 2) {
        error = "servo.calibration: needs at least two 'deg:us' points";
        return false;
    }
    return true;
}

bool servoParamsFromConfig(const core::Config& cfg, ServoParams& p, std::string& error) {
    p.rate_hz = cfg.servo.rate_hz;
    p.min_pulse_us = cfg.servo.min_pulse_us;
    p.max_pulse_us = cfg.servo.max_pulse_us;
    p.trim_us = cfg.servo.trim_us;
    p.max_angle_deg = cfg.servo.max_angle_deg;
    p.slew_deg_per_s = cfg.servo.slew_deg_per_s;
    if (p.min_pulse_us >= p.max_pulse_us) {
        error = "servo.min_pulse_us must be below servo.max_pulse_us";
        return false;
    }
    if (p.max_pulse_us * 1e3 >= 1e9 / p.rate_hz) {
        error = "servo.max_pulse_us does not fit in one period at servo.rate_hz";
        return false;
    }
    return parseServoCalibration(cfg.servo.calibration, p.calibration, error);
}

SteeringServo::SteeringServo(hal::PwmChannel& pwm, const ServoParams& params)
    : pwm_(pwm), params_(params) {}

uint32_t SteeringServo::periodNs() const {
    return static_cast<uint32_t>(std::lround(1e9 / params_.rate_hz));
}

double SteeringServo::pulseUs(double angle_deg) const {
    const double a = std::clamp(angle_deg, -params_.max_angle_deg, params_.max_angle_deg);
    double us;
    const auto& c = params_.calibration;
    if (c.size() >= 2) {
        if (a <= c.front().angle_deg) {
            us = c.front().pulse_us;
        } else if (a >= c.back().angle_deg) {
            us = c.back().pulse_us;
        } else {
            size_t i = 1;
            while (c[i].angle_deg < a) ++i;
            const double t = (a - c[i - 1].angle_deg) / (c[i].angle_deg - c[i - 1].angle_deg);
            us = c[i - 1].pulse_us + t * (c[i].pulse_us - c[i - 1].pulse_us);
        }
    } else {
        const double centre = 0.5 * (params_.min_pulse_us + params_.max_pulse_us);
        const double half = 0.5 * (params_.max_pulse_us - params_.min_pulse_us);
        us = centre + a / params_.max_angle_deg * half;
    }
    return std::clamp(us + params_.trim_us, params_.min_pulse_us, params_.max_pulse_us);
}

bool SteeringServo::writePulse(double angle_deg) {
    bool ok = true;
    const uint32_t period = periodNs();
    if (pwm_.periodNs() != period) ok &= pwm_.setPeriodNs(period);
    ok &= pwm_.setDutyNs(static_cast<uint32_t>(std::lround(pulseUs(angle_deg) * 1e3)));
    return ok;
}

bool SteeringServo::update(double angle_deg, int64_t now_ns) {
    const double dt_s =
        last_ns_ < 0 ? 0.0
                     : std::clamp(static_cast<double>(now_ns - last_ns_) * 1e-9, 0.0, kMaxStepS);
    last_ns_ = now_ns;
    if (std::isfinite(angle_deg)) {
        const double goal = std::clamp(angle_deg, -params_.max_angle_deg, params_.max_angle_deg);
        const double step = params_.slew_deg_per_s * dt_s;
        angle_deg_ += std::clamp(goal - angle_deg_, -step, step);
    }
    bool ok = writePulse(angle_deg_);
    if (!pwm_.enabled()) ok &= pwm_.setEnabled(true);
    return ok;
}

bool SteeringServo::centre(bool enable) {
    angle_deg_ = 0.0;
    last_ns_ = -1;
    bool ok = writePulse(0.0);
    if (pwm_.enabled() != enable) ok &= pwm_.setEnabled(enable);
    return ok;
}

}  // namespace snomote::drivers
