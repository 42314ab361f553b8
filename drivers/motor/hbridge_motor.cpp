#include "snomote/drivers/hbridge_motor.h"

#include <algorithm>
#include <cmath>

#include "snomote/core/config.h"

namespace snomote::drivers {
namespace {
// A stalled loop must not turn into one large slew step.
constexpr double kMaxStepS = 0.2;

int signOf(double v) {
    return v > 0.0 ? 1 : (v < 0.0 ? -1 : 0);
}
}  // namespace

MotorParams motorParamsFromConfig(const core::Config& cfg) {
    MotorParams p;
    p.period_ns = static_cast<uint32_t>(cfg.pwm.motor_period_ns);
    p.max_duty = cfg.motor.max_duty;
    p.min_duty = std::min(cfg.motor.min_duty, cfg.motor.max_duty);
    p.deadband = cfg.motor.deadband;
    p.slew_per_s = cfg.motor.slew_per_s;
    p.brake_delay_ns = cfg.motor.brake_delay_ms * 1'000'000;
    return p;
}

HBridgeMotor::HBridgeMotor(hal::PwmChannel& pwm, hal::GpioLine* direction, hal::GpioLine* enable,
                           const MotorParams& params)
    : pwm_(pwm), dir_(direction), enable_(enable), params_(params) {
    params_.min_duty = std::min(params_.min_duty, params_.max_duty);
}

double HBridgeMotor::shape(double cmd) const {
    if (!std::isfinite(cmd)) return 0.0;
    cmd = std::clamp(cmd, -1.0, 1.0);
    const double mag = std::fabs(cmd);
    if (mag < params_.deadband || mag == 0.0) return 0.0;
    const double span = 1.0 - params_.deadband;
    const double t = span > 0.0 ? (mag - params_.deadband) / span : 1.0;
    const double duty = params_.min_duty + t * (params_.max_duty - params_.min_duty);
    return cmd > 0.0 ? duty : -duty;
}

bool HBridgeMotor::write(Mode mode, double duty) {
    bool ok = true;
    const bool want_enable = mode != Mode::Coast;
    const bool want_forward = mode == Mode::Drive ? duty > 0.0 : dir_forward_;
    const auto duty_ns = static_cast<uint32_t>(
        std::lround(std::fabs(duty) * static_cast<double>(params_.period_ns)));
    if (pwm_.periodNs() != params_.period_ns) ok &= pwm_.setPeriodNs(params_.period_ns);
    // Lower the duty before the lines change, raise it only after they have.
    if (duty_ns == 0) ok &= pwm_.setDutyNs(0);
    if (dir_ && (!line_known_ || want_forward != dir_forward_)) ok &= dir_->set(want_forward);
    if (enable_ && (!line_known_ || want_enable != enable_on_)) ok &= enable_->set(want_enable);
    dir_forward_ = want_forward;
    enable_on_ = want_enable;
    line_known_ = ok;
    if (pwm_.enabled() != want_enable) ok &= pwm_.setEnabled(want_enable);
    if (duty_ns != 0) ok &= pwm_.setDutyNs(duty_ns);
    mode_ = mode;
    return ok;
}

bool HBridgeMotor::update(double cmd, bool brake_cmd, int64_t now_ns, double scale) {
    const double dt_s =
        last_ns_ < 0 ? 0.0
                     : std::clamp(static_cast<double>(now_ns - last_ns_) * 1e-9, 0.0, kMaxStepS);
    last_ns_ = now_ns;
    if (brake_cmd) return brake(now_ns);

    if (!std::isfinite(scale)) scale = 0.0;
    double target = shape(cmd) * std::clamp(scale, 0.0, 1.0);
    if (!dir_ && target < 0.0) target = 0.0;  // no direction line: forward only
    // A reverse must pass through zero and brake first.
    if (brake_until_ns_ >= 0) {
        if (now_ns < brake_until_ns_) return write(Mode::Brake, 0.0);
        brake_until_ns_ = -1;
    }
    const int s_applied = signOf(applied_), s_target = signOf(target);
    const bool reversing = s_applied != 0 && s_target != 0 && s_applied != s_target;
    const double goal = reversing ? 0.0 : target;
    const double step = params_.slew_per_s * dt_s;
    double next = applied_ + std::clamp(goal - applied_, -step, step);
    // Duties below min_duty only heat the motor: jump over that band in either direction.
    if (next != 0.0 && std::fabs(next) < params_.min_duty) {
        if (goal == 0.0 || signOf(goal) != signOf(next))
            next = 0.0;
        else
            next = signOf(next) * std::min(params_.min_duty, std::fabs(goal));
    }
    applied_ = next;
    if (applied_ == 0.0 && reversing) {
        brake_until_ns_ = now_ns + params_.brake_delay_ns;
        if (params_.brake_delay_ns > 0) return write(Mode::Brake, 0.0);
        brake_until_ns_ = -1;
    }
    if (applied_ == 0.0) return write(Mode::Coast, 0.0);
    return write(Mode::Drive, applied_);
}

bool HBridgeMotor::coast() {
    applied_ = 0.0;
    brake_until_ns_ = -1;
    last_ns_ = -1;        // the next ramp starts from scratch
    line_known_ = false;  // rewrite the lines: this is also the recovery path
    return write(Mode::Coast, 0.0);
}

bool HBridgeMotor::brake(int64_t now_ns) {
    last_ns_ = now_ns;
    applied_ = 0.0;
    brake_until_ns_ = -1;
    return write(Mode::Brake, 0.0);
}

}  // namespace snomote::drivers
