#include "sim_hardware.h"

#include "snomote/sim/world.h"

namespace snomote::daemon {
namespace {

class BorrowedPwm final : public hal::PwmChannel {
public:
    explicit BorrowedPwm(hal::PwmChannel& p) : p_(p) {}
    bool setPeriodNs(uint32_t period_ns) override { return p_.setPeriodNs(period_ns); }
    bool setDutyNs(uint32_t duty_ns) override { return p_.setDutyNs(duty_ns); }
    bool setEnabled(bool enabled) override { return p_.setEnabled(enabled); }
    uint32_t periodNs() const override { return p_.periodNs(); }
    uint32_t dutyNs() const override { return p_.dutyNs(); }
    bool enabled() const override { return p_.enabled(); }
    uint64_t writeErrors() const override { return p_.writeErrors(); }

private:
    hal::PwmChannel& p_;
};

class BorrowedLine final : public hal::GpioLine {
public:
    explicit BorrowedLine(hal::GpioLine& l) : l_(l) {}
    bool set(bool active) override { return l_.set(active); }
    bool get(bool& active) override { return l_.get(active); }

private:
    hal::GpioLine& l_;
};

// The simulated H-bridge has no enable input: a line that only remembers its level.
class UnconnectedLine final : public hal::GpioLine {
public:
    bool set(bool active) override {
        level_ = active;
        return true;
    }
    bool get(bool& active) override {
        active = level_;
        return true;
    }

private:
    bool level_ = false;
};

}  // namespace

drivers::ActuatorHardware simActuatorHardware(sim::World& world) {
    drivers::ActuatorHardware hw;
    hw.motor_pwm = std::make_unique<BorrowedPwm>(world.motorPwm());
    hw.motor_direction = std::make_unique<BorrowedLine>(world.motorForward());
    hw.motor_enable = std::make_unique<UnconnectedLine>();
    hw.servo_pwm = std::make_unique<BorrowedPwm>(world.servoPwm());
    return hw;
}

}  // namespace snomote::daemon
