#pragma once
// The composition root: reads the config, wires drivers or the simulator into the stages of
// the loop, runs the loop, and ends with the outputs neutral.

#include <memory>
#include <vector>

#include "actuate.h"
#include "notify.h"
#include "options.h"
#include "signals.h"
#include "snomote/core/clock.h"
#include "snomote/core/config.h"
#include "snomote/core/scheduler.h"
#include "snomote/msg/command.h"

namespace snomote::daemon {

class Daemon {
public:
    Daemon(core::Config cfg, Options options, SignalFlags& flags);
    ~Daemon();
    // Runs until stopped; returns the process exit code.
    int run();

    const core::Config& config() const { return cfg_; }
    // actuators.backend = "sim": the simulator's devices (PWM, GPIO, CAN) for the actuate
    // stage. Call before run(); without it the sim backend has no outputs.
    void provideSimIo(ActuateStage::SimIo io) {
        sim_io_ = std::make_unique<ActuateStage::SimIo>(std::move(io));
    }

private:
    std::vector<core::StageSpec> buildStages();
    void betweenTicks();
    void reloadConfig();
    const char* stateName() const;

    core::Config cfg_;
    Options options_;
    SignalFlags& flags_;
    std::unique_ptr<core::Clock> clock_;
    std::unique_ptr<core::Scheduler> scheduler_;
    ServiceNotifier notifier_;
    std::unique_ptr<ActuateStage::SimIo> sim_io_;  // taken by the actuate stage at run()
    std::unique_ptr<ActuateStage> actuate_;  // outputs + watchdog + e-stop; neutral at exit
    msg::DriveCommand command_;              // written by the control stage, read by actuate
    int64_t next_stats_ns_ = 0;
};

}  // namespace snomote::daemon

namespace snomote::daemon {
// snomoted --safe-stop (systemd ExecStopPost, also after a crash): opens every actuator the
// config names through its driver and sets it neutral (motor coasting, servo centred, PWM
// disabled). Returns the exit code.
int safeStop(const core::Config& cfg);
}  // namespace snomote::daemon
