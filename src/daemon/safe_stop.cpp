#include "daemon.h"
#include "snomote/core/log.h"
#include "snomote/drivers/actuators.h"

namespace snomote::daemon {
namespace {
constexpr const char* kLog = "daemon";
}

int safeStop(const core::Config& cfg) {
    if (cfg.actuators.backend != "sysfs") {
        SNOMOTE_INFO(kLog, "safe-stop: actuators.backend is '%s': no hardware to set neutral",
                     cfg.actuators.backend.c_str());
        return kExitOk;
    }
    // Best effort: after a crash a device may be gone; still neutral everything reachable.
    drivers::ActuatorHardware hw;
    std::string open_error;
    const bool opened = drivers::openActuatorHardware(cfg, hw, open_error, /*best_effort=*/true);
    drivers::ServoParams servo;
    std::string servo_error;
    if (!drivers::servoParamsFromConfig(cfg, servo, servo_error)) {
        // The servo is only centred; a bad calibration must not stop the motor being stopped.
        SNOMOTE_WARN(kLog, "safe-stop: %s; centring with the endpoint calibration",
                     servo_error.c_str());
        servo.calibration.clear();
        if (servo.min_pulse_us >= servo.max_pulse_us) servo = drivers::ServoParams{};
    }
    // The constructor writes neutral (disarmed: motor coasting, servo centred, PWM disabled).
    drivers::Actuators actuators(std::move(hw), drivers::motorParamsFromConfig(cfg), servo);
    const bool written = actuators.neutral();
    if (!opened) {
        SNOMOTE_ERROR(kLog, "safe-stop: %s", open_error.c_str());
        return kExitHardware;
    }
    if (!written) {
        SNOMOTE_ERROR(kLog, "safe-stop: a neutral write failed (%llu PWM write errors)",
                      static_cast<unsigned long long>(actuators.pwmWriteErrors()));
        return kExitFailure;
    }
    SNOMOTE_INFO(kLog, "safe-stop: outputs neutral (motor coasting, servo centred, PWM disabled)");
    return kExitOk;
}

}  // namespace snomote::daemon
