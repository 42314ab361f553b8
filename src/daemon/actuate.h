#pragma once
// The daemon's outputs and safety plumbing, owned as one object: Actuators (motor + servo),
// the loop Watchdog (which also polls the e-stop), the status LED, the failsafe evaluator and
// the CAN heartbeat. The daemon creates it before the loop, calls tick() from the "actuate"
// stage and shutdown() when the loop ends, so every exit path ends neutral.

#include <cstdint>
#include <memory>
#include <string>

#include "snomote/core/config.h"
#include "snomote/drivers/actuators.h"
#include "snomote/drivers/estop.h"
#include "snomote/drivers/failsafe.h"
#include "snomote/drivers/socket_can.h"
#include "snomote/drivers/watchdog.h"
#include "snomote/msg/command.h"

namespace snomote::daemon {

class ActuateStage {
  public:
    // The hardware the simulator (or a test) supplies when actuators.backend = "sim"; any
    // member may be null (that device does not exist).
    struct SimIo {
        drivers::ActuatorHardware outputs;
        std::unique_ptr<hal::GpioLine> estop_line;  // get() true = pressed
        std::unique_ptr<hal::GpioLine> led_line;
        std::unique_ptr<hal::CanBus> can;  // heartbeat frames go here
    };

    // Opens what the config names (actuators.backend, gpio.estop_line, gpio.led_line,
    // can.enable). With backend "sim" or a non-null `sim` nothing is opened: `sim` supplies the
    // devices (null members = none; replay passes an empty set). nullptr with a message naming
    // the device when something configured cannot be opened.
    static std::unique_ptr<ActuateStage> create(const core::Config& cfg, int64_t loop_period_ns,
                                                std::string& error, SimIo* sim = nullptr);
    ~ActuateStage();  // shutdown()

    // Starts the watchdog thread (and with it the e-stop polling).
    void start();
    // Once per tick (hot path): kicks the watchdog, evaluates the failsafes at `now_ns` when
    // `inputs` is given (null: no estimator stage is wired yet, so there is nothing to judge),
    // applies the reaction or the command, blinks the LED and sends the heartbeat.
    void tick(int64_t now_ns, const msg::DriveCommand& cmd, const drivers::FailsafeInputs* inputs);
    // Stops the watchdog and leaves everything neutral and disarmed. Idempotent.
    void shutdown();

    drivers::Actuators& actuators() { return *actuators_; }
    const drivers::FailsafeEvaluator& failsafe() const { return failsafe_; }
    const drivers::Watchdog* watchdog() const { return watchdog_.get(); }
    const drivers::EStop* estop() const { return estop_.get(); }
    uint64_t heartbeatsDropped() const { return heartbeats_dropped_; }
    // The failsafe reaction applied on the last tick.
    drivers::Reaction reaction() const { return reaction_; }

  private:
    explicit ActuateStage(const core::Config& cfg);
    drivers::StatusLed::State ledState() const;

    std::unique_ptr<drivers::Actuators> actuators_;
    std::unique_ptr<hal::GpioLine> estop_line_, led_line_;
    std::unique_ptr<drivers::EStop> estop_;
    std::unique_ptr<drivers::StatusLed> led_;
    std::unique_ptr<drivers::Watchdog> watchdog_;
    std::unique_ptr<hal::CanBus> can_;
    uint64_t heartbeats_dropped_ = 0;
    drivers::FailsafeEvaluator failsafe_;
    drivers::Reaction reaction_ = drivers::Reaction::None;
    uint32_t heartbeat_id_ = 0;
    uint8_t heartbeat_counter_ = 0;
    bool stopped_by_failsafe_ = false;
    bool shut_down_ = false;
};

}  // namespace snomote::daemon
