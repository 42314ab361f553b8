#pragma once
// The rover's outputs as one object the daemon owns: drive motor and steering servo, armed or
// not, with neutral() callable from any thread (the watchdog, the e-stop, signal shutdown).
//
// Neutral means: motor coasting (duty 0, motor PWM disabled, bridge enable low) and servo
// centred; the servo pulse train runs only while armed (nothing twitches at boot, and
// --safe-stop leaves every PWM disabled).

#include <atomic>
#include <memory>
#include <mutex>
#include <string>

#include "snomote/drivers/hbridge_motor.h"
#include "snomote/drivers/steering_servo.h"
#include "snomote/hal/gpio.h"
#include "snomote/hal/pwm.h"
#include "snomote/msg/command.h"

namespace snomote::core {
struct Config;
}

namespace snomote::drivers {

// What the actuators drive. Any member may be null: a missing PWM means that output does not
// exist (backend "none", or a rover without it).
struct ActuatorHardware {
    std::unique_ptr<hal::PwmChannel> motor_pwm;
    std::unique_ptr<hal::GpioLine> motor_direction;
    std::unique_ptr<hal::GpioLine> motor_enable;
    std::unique_ptr<hal::PwmChannel> servo_pwm;
};

// Opens the hardware that cfg.actuators.backend names: "sysfs" opens both PWM channels under
// cfg.pwm.sysfs_dir and the motor's GPIO lines (direction forward, enable low from the moment
// of the request); "none" opens nothing. "sim" is not opened here: the simulator builds its
// own ActuatorHardware. Returns false with a message naming the device on failure.
// `best_effort` (--safe-stop): keep opening the other devices after a failure, so whatever
// can be reached is set neutral; `error` then lists every failure ("; "-separated).
bool openActuatorHardware(const core::Config& cfg, ActuatorHardware& out, std::string& error,
                          bool best_effort = false);

class Actuators {
  public:
    // Takes the hardware, and writes neutral at once (disarmed).
    Actuators(ActuatorHardware hardware, const MotorParams& motor, const ServoParams& servo);
    // Builds from the config: openActuatorHardware + the [motor] and [servo] keys. Returns
    // nullptr with a message on error. Arms at once when cfg.actuators.arm_at_start.
    static std::unique_ptr<Actuators> create(const core::Config& cfg, std::string& error);
    ~Actuators();

    // Arms: the servo pulse train starts centred, the motor may run. False when a write failed.
    bool arm();
    // Disarms and writes neutral. Thread-safe.
    bool disarm();
    bool armed() const { return armed_.load(std::memory_order_acquire); }

    // Neutral now (see the file comment), armed or not. Thread-safe: the watchdog thread calls
    // it while the loop may be inside apply(). False when a write failed.
    bool neutral();

    // Hot path, once per tick: writes the command (motor_duty -1..1, brake, steering_deg)
    // through the slew limits. `duty_scale` (0..1) limits speed ("slow" failsafe). Does
    // nothing while disarmed (returns true). False when a write failed (counted).
    bool apply(const msg::DriveCommand& cmd, int64_t now_ns, double duty_scale = 1.0);
    // Hold: motor braking, servo kept where it is. Armed only.
    bool hold(int64_t now_ns);

    bool hasMotor() const { return motor_ != nullptr; }
    bool hasServo() const { return servo_ != nullptr; }
    double appliedDuty() const;
    double steeringDeg() const;
    uint64_t writeFailures() const { return write_failures_.load(std::memory_order_relaxed); }
    // Total write errors the PWM channels counted.
    uint64_t pwmWriteErrors() const;

  private:
    bool neutralLocked();

    ActuatorHardware hw_;
    std::unique_ptr<HBridgeMotor> motor_;
    std::unique_ptr<SteeringServo> servo_;
    mutable std::mutex mutex_;
    std::atomic<bool> armed_{false};
    std::atomic<uint64_t> write_failures_{0};
};

}  // namespace snomote::drivers
