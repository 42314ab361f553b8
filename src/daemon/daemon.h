#pragma once
// The composition root: reads the config, wires drivers or the simulator into the stages of
// the loop, runs the loop, and ends with the outputs neutral.

#include <functional>

#include <Eigen/Core>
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

namespace snomote::slam {
struct Health;
struct Estimate;
}
namespace snomote::sim {
class World;
}

namespace snomote::daemon {

class Pipeline;
struct SensorSources;
class WebLink;

class Daemon {
public:
    Daemon(core::Config cfg, Options options, SignalFlags& flags);
    ~Daemon();
    // Runs until stopped (signal, --duration); returns the process exit code.
    // Same as start(), runTicks(duration or forever), finish().
    int run();

    // The steps of run(), separate so tests can look at a running loop (no allocation per tick).
    // kExitOk, or the exit code when the simulator or a required device could not be set up
    // (logged).
    int start();
    // Runs up to `ticks` ticks (0 = until stopped); returns false when stopped by a signal.
    bool runTicks(uint64_t ticks);
    int finish();
    const core::Scheduler& scheduler() const { return *scheduler_; }
    // The stages' state (vision, controller), valid after start().
    const Pipeline& pipeline() const { return *pipeline_; }

    const core::Config& config() const { return cfg_; }
    // The simulated world when [sim] is enabled (benchmarks read its ground truth), else null.
    sim::World* simWorld() { return sim_.get(); }
    // The mission state ("driving", "arrived", ...), or "running" before start().
    const char* stateName() const;
    // The localizer's position estimate (ENU, m); false before the first fix.
    bool estimatedPositionEnu(Eigen::Vector3d& out) const;
    // The localizer's whole estimate (pose mean, covariance, best particle); false before the
    // first fix.
    bool estimate(slam::Estimate& out) const;
    // The localizer's health figures (slam::Health), valid after start().
    void localizerHealth(slam::Health& out) const;
    // The operator's view's port ([web]), or 0 when it is not serving.
    int webPort() const;

private:
    std::vector<core::StageSpec> buildStages();
    void betweenTicks();
    void reloadConfig();
    void adoptSimScenario(core::Config& cfg) const;
    void adoptReplayDataset(core::Config& cfg) const;
    int setUpSources(std::string& error);

    core::Config cfg_;
    Options options_;
    SignalFlags& flags_;
    // Declared first so it is destroyed last: the actuators and the pipeline borrow its devices
    // and write neutral to them when they are destroyed.
    std::unique_ptr<sim::World> sim_;  // [sim] enabled: the simulated world in place of hardware
    std::unique_ptr<core::Clock> clock_;       // deadlines: monotonic, or simulated
    core::MonotonicClock exec_clock_;          // stage execution times, always real
    std::unique_ptr<core::Scheduler> scheduler_;
    ServiceNotifier notifier_;
    std::unique_ptr<ActuateStage> actuate_;  // outputs + watchdog + e-stop; neutral at exit
    msg::DriveCommand command_;              // written by the control stage, read by actuate
    std::unique_ptr<Pipeline> pipeline_;      // sensing, localizer, mission, control, record
    std::unique_ptr<SensorSources> sources_;  // what is left of them after the hand-over
    std::unique_ptr<WebLink> web_;            // [web] enabled: the operator's view
    bool mission_done_ = false;
    bool replay_done_ = false;
    int64_t next_stats_ns_ = 0;
    std::function<void()> between_ticks_;
};

}  // namespace snomote::daemon

namespace snomote::daemon {
// snomoted --safe-stop (systemd ExecStopPost, also after a crash): opens every actuator the
// config names through its driver and sets it neutral (motor coasting, servo centred, PWM
// disabled). Returns the exit code.
int safeStop(const core::Config& cfg);
}  // namespace snomote::daemon
