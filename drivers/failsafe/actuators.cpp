#include "snomote/drivers/actuators.h"

#include "snomote/core/config.h"
#include "snomote/core/log.h"
#include "snomote/drivers/gpiod_line.h"
#include "snomote/drivers/sysfs_pwm.h"

namespace snomote::drivers {
namespace {
constexpr const char* kLog = "actuators";
}

bool openActuatorHardware(const core::Config& cfg, ActuatorHardware& out, std::string& error,
                          bool best_effort) {
    out = ActuatorHardware{};
    error.clear();
    if (cfg.actuators.backend == "none") return true;
    if (cfg.actuators.backend != "sysfs") {
        error = "actuators.backend '" + cfg.actuators.backend +
                "' has no drivers here (the simulator supplies its own outputs)";
        return false;
    }
    bool ok = true;
    // Records a failure; true when the caller should go on opening the rest.
    auto failed = [&](const std::string& what) {
        if (!error.empty()) error += "; ";
        error += what;
        ok = false;
        return best_effort;
    };
    std::string e;
    SysfsPwmOptions o;
    o.sysfs_dir = cfg.pwm.sysfs_dir;
    o.export_timeout_ms = static_cast<int>(cfg.pwm.export_timeout_ms);
    o.inversed = cfg.pwm.polarity == "inversed";
    if (cfg.pwm.servo_chip == cfg.pwm.motor_chip && cfg.pwm.servo_channel == cfg.pwm.motor_channel)
        return failed("pwm: the motor and the servo are on the same channel") && false;
    o.chip = static_cast<int>(cfg.pwm.motor_chip);
    o.channel = static_cast<int>(cfg.pwm.motor_channel);
    if (!(out.motor_pwm = SysfsPwm::open(o, e)) && !failed("motor: " + e)) return false;
    o.chip = static_cast<int>(cfg.pwm.servo_chip);
    o.channel = static_cast<int>(cfg.pwm.servo_channel);
    if (!(out.servo_pwm = SysfsPwm::open(o, e)) && !failed("servo: " + e)) return false;

    GpiodLineOptions g;
    g.chip = cfg.motor.gpio_chip;
    g.output = true;
    if (cfg.motor.enable_line >= 0) {
        g.offset = static_cast<int>(cfg.motor.enable_line);
        g.initial_active = false;  // bridge off: coasting
        if (!(out.motor_enable = GpiodLine::open(g, e)) && !failed("motor enable: " + e))
            return false;
    }
    if (cfg.motor.dir_line >= 0) {
        g.offset = static_cast<int>(cfg.motor.dir_line);
        g.initial_active = true;  // forward; harmless while the bridge is off
        if (!(out.motor_direction = GpiodLine::open(g, e)) && !failed("motor direction: " + e))
            return false;
    }
    return ok;
}

Actuators::Actuators(ActuatorHardware hardware, const MotorParams& motor, const ServoParams& servo)
    : hw_(std::move(hardware)) {
    if (hw_.motor_pwm)
        motor_ = std::make_unique<HBridgeMotor>(*hw_.motor_pwm, hw_.motor_direction.get(),
                                                hw_.motor_enable.get(), motor);
    if (hw_.servo_pwm) servo_ = std::make_unique<SteeringServo>(*hw_.servo_pwm, servo);
    std::lock_guard lock(mutex_);
    neutralLocked();
}

Actuators::~Actuators() {
    std::lock_guard lock(mutex_);
    armed_.store(false);
    neutralLocked();
}

std::unique_ptr<Actuators> Actuators::create(const core::Config& cfg, std::string& error) {
    ServoParams servo;
    if (!servoParamsFromConfig(cfg, servo, error)) return nullptr;
    ActuatorHardware hw;
    if (!openActuatorHardware(cfg, hw, error)) return nullptr;
    auto a = std::make_unique<Actuators>(std::move(hw), motorParamsFromConfig(cfg), servo);
    if (cfg.actuators.arm_at_start && !a->arm()) {
        error = "actuators: arming failed (PWM write error)";
        return nullptr;
    }
    return a;
}

bool Actuators::neutralLocked() {
    bool ok = true;
    if (motor_) ok &= motor_->coast();
    if (servo_) ok &= servo_->centre(armed_.load(std::memory_order_relaxed));
    if (!ok) write_failures_.fetch_add(1, std::memory_order_relaxed);
    return ok;
}

bool Actuators::neutral() {
    std::lock_guard lock(mutex_);
    return neutralLocked();
}

bool Actuators::arm() {
    std::lock_guard lock(mutex_);
    if (armed_.load()) return true;
    armed_.store(true, std::memory_order_release);
    const bool ok = neutralLocked();
    SNOMOTE_INFO(kLog, "armed");
    return ok;
}

bool Actuators::disarm() {
    std::lock_guard lock(mutex_);
    const bool was = armed_.exchange(false);
    const bool ok = neutralLocked();
    if (was) SNOMOTE_INFO(kLog, "disarmed: outputs neutral");
    return ok;
}

bool Actuators::apply(const msg::DriveCommand& cmd, int64_t now_ns, double duty_scale) {
    std::lock_guard lock(mutex_);
    if (!armed_.load(std::memory_order_relaxed)) return true;
    bool ok = true;
    if (motor_) ok &= motor_->update(cmd.motor_duty, cmd.brake, now_ns, duty_scale);
    if (servo_) ok &= servo_->update(cmd.steering_deg, now_ns);
    if (!ok) write_failures_.fetch_add(1, std::memory_order_relaxed);
    return ok;
}

bool Actuators::hold(int64_t now_ns) {
    std::lock_guard lock(mutex_);
    if (!armed_.load(std::memory_order_relaxed)) return true;
    bool ok = true;
    if (motor_) ok &= motor_->brake(now_ns);
    if (servo_) ok &= servo_->update(servo_->angleDeg(), now_ns);
    if (!ok) write_failures_.fetch_add(1, std::memory_order_relaxed);
    return ok;
}

double Actuators::appliedDuty() const {
    std::lock_guard lock(mutex_);
    return motor_ ? motor_->appliedDuty() : 0.0;
}

double Actuators::steeringDeg() const {
    std::lock_guard lock(mutex_);
    return servo_ ? servo_->angleDeg() : 0.0;
}

uint64_t Actuators::pwmWriteErrors() const {
    std::lock_guard lock(mutex_);
    uint64_t n = 0;
    if (hw_.motor_pwm) n += hw_.motor_pwm->writeErrors();
    if (hw_.servo_pwm) n += hw_.servo_pwm->writeErrors();
    return n;
}

}  // namespace snomote::drivers
