#include "daemon.h"

#include <GeographicLib/LocalCartesian.hpp>

#include <cinttypes>
#include <cmath>

#include "snomote/core/log.h"
#include "snomote/core/realtime.h"
#include "snomote/slam/types.h"
#include "pipeline.h"
#include "sources.h"
#include "snomote/sim/world.h"
#include "snomote/web/server.h"
#include "web_link.h"

namespace snomote::daemon {
namespace {
constexpr const char* kLog = "daemon";
}

Daemon::Daemon(core::Config cfg, Options options, SignalFlags& flags)
    : cfg_(std::move(cfg)), options_(std::move(options)), flags_(flags) {
    if (cfg_.loop.clock == "sim")
        clock_ = std::make_unique<core::SimClock>();
    else
        clock_ = std::make_unique<core::MonotonicClock>();
}

Daemon::~Daemon() = default;

const char* Daemon::stateName() const { return pipeline_ ? pipeline_->stateName() : "running"; }

bool Daemon::estimatedPositionEnu(Eigen::Vector3d& out) const {
    return pipeline_ && pipeline_->positionEnu(out);
}

bool Daemon::estimate(slam::Estimate& out) const { return pipeline_ && pipeline_->estimate(out); }

void Daemon::localizerHealth(slam::Health& out) const { pipeline_->localizerHealth(out); }

int Daemon::webPort() const { return web_ ? web_->server().port() : 0; }

// In the simulator the scenario ([sim]) defines where the base camp, the goal and the start
// heading are; the mission takes them from there so the two can never disagree.
void Daemon::adoptSimScenario(core::Config& cfg) const {
    if (!sim_) return;
    const sim::EnuFrame& enu = sim_->enu();
    cfg.mission.base_lat_deg = cfg.sim.base_lat_deg;
    cfg.mission.base_lon_deg = cfg.sim.base_lon_deg;
    cfg.mission.base_alt_m = cfg.sim.base_alt_m;
    enu.toGeodetic(Eigen::Vector3d(cfg.sim.goal_east_m, cfg.sim.goal_north_m, 0.0),
                   cfg.mission.goal_lat_deg, cfg.mission.goal_lon_deg, cfg.mission.goal_alt_m);
    cfg.mission.goal_alt_m = cfg.sim.base_alt_m;
    cfg.mission.start_heading_deg = cfg.sim.start_heading_deg;
}

// A simulated dataset records its base camp (the ENU origin of its ground truth) and goal;
// the replay adopts them, so the estimates and the truth share one frame. A recorded dataset
// has neither: the config's mission stands.
void Daemon::adoptReplayDataset(core::Config& cfg) const {
    if (!sources_ || !sources_->dataset) return;
    const replay::Dataset& d = *sources_->dataset;
    if (!d.has_base) return;
    GeographicLib::LocalCartesian enu(d.base_lat_deg, d.base_lon_deg, d.base_alt_m);
    cfg.mission.base_lat_deg = d.base_lat_deg;
    cfg.mission.base_lon_deg = d.base_lon_deg;
    cfg.mission.base_alt_m = d.base_alt_m;
    if (d.has_goal) {
        enu.Reverse(d.goal_east_m, d.goal_north_m, 0.0, cfg.mission.goal_lat_deg,
                    cfg.mission.goal_lon_deg, cfg.mission.goal_alt_m);
        cfg.mission.goal_alt_m = d.base_alt_m;
    }
}

// Chooses the sensors (sources.h) and, for a replay, puts the loop on the simulated clock at
// the dataset's first timestamp. kExitOk or the exit code, with `error` set.
int Daemon::setUpSources(std::string& error) {
    sources_ = std::make_unique<SensorSources>();
    if (!options_.replay_dir.empty()) {
        replay::DatasetPtr data = replay::Dataset::open(options_.replay_dir, error);
        if (!data) return kExitConfig;
        SNOMOTE_INFO(kLog, "replaying %s from t = %.3f s to %.3f s: %s", data->dir().c_str(),
                     static_cast<double>(data->firstTimeNs()) * 1e-9,
                     static_cast<double>(data->lastTimeNs()) * 1e-9, data->summary().c_str());
        clock_ = std::make_unique<core::SimClock>(data->firstTimeNs());
        replaySources(cfg_, data, *clock_, *sources_);
        adoptReplayDataset(cfg_);
        return kExitOk;
    }
    if (sim_) {
        return worldSources(cfg_, *sim_, *sources_, error) ? kExitOk : kExitConfig;
    }
    return roverSources(cfg_, *clock_, *sources_, error) ? kExitOk : kExitHardware;
}

std::vector<core::StageSpec> Daemon::buildStages() {
    std::vector<core::StageSpec> stages;
    // First in the tick: the simulated world advances one period under the actuator outputs
    // of the previous tick, so the stages below read sensors of the current time.
    if (sim_)
        stages.push_back({"sim", 1, 0, [this](const core::TickInfo& t) { sim_->step(t.period_ns); }});
    stages.push_back({"sense", 1, 2000, [this](const core::TickInfo& t) { pipeline_->sense(t.start_ns); }});
    // The camera stages do their work on the ticks with a new frame (camera.rate_hz). In the
    // simulator capture includes the rendering, which is not the rover's cost: no budget.
    const uint32_t capture_budget_us = cfg_.camera.source == "sim" ? 0 : 20000;
    stages.push_back({"capture", 1, capture_budget_us, [this](const core::TickInfo& t) { pipeline_->capture(t.start_ns); }});
    stages.push_back({"enhance", 1, 10000, [this](const core::TickInfo&) { pipeline_->enhance(); }});
    stages.push_back({"horizon", 1, 20000, [this](const core::TickInfo&) { pipeline_->horizon(); }});
    stages.push_back({"slope", 1, 20000, [this](const core::TickInfo&) { pipeline_->slope(); }});
    stages.push_back({"features", 1, 20000, [this](const core::TickInfo&) { pipeline_->features(); }});
    // A frame's landmark update of every particle (src/slam/README.md has its instructions).
    stages.push_back(
        {"localize", 1, 60000, [this](const core::TickInfo& t) { pipeline_->localize(t.start_ns); }});
    stages.push_back({"mission", 1, 500,
                      [this](const core::TickInfo& t) { pipeline_->updateMission(t.start_ns); }});
    stages.push_back({"control", 1, 5000, [this](const core::TickInfo&) { pipeline_->control(command_); }});
    // Outputs (PWM, GPIO, CAN heartbeat) after the failsafe verdict on this tick's estimates.
    stages.push_back({"actuate", 1, 2000, [this](const core::TickInfo& t) {
                          actuate_->tick(t.start_ns, command_, &pipeline_->failsafeInputs());
                      }});
    stages.push_back({"record", 1, 5000,
                      [this](const core::TickInfo& t) { pipeline_->record(t.start_ns, command_); }});
    // The operator's view: a snapshot for the web server's threads (never waits for them).
    if (web_)
        stages.push_back({"web", web_->rateDivisor(), 1000, [this](const core::TickInfo& t) {
                              web_->publish(t.start_ns, *pipeline_, *scheduler_, *actuate_);
                          }});
    // Last in the tick: tell systemd the loop is alive (WATCHDOG=1) and what it is doing.
    stages.push_back({"notify", 1, 200, [this](const core::TickInfo& t) {
                          notifier_.tick(t.start_ns, stateName(), scheduler_->loadPercent());
                      }});
    return stages;
}

void Daemon::reloadConfig() {
    core::Config fresh;
    core::ConfigError err;
    if (!loadConfigFor(cfg_.source_path, options_, fresh, err)) {
        SNOMOTE_ERROR(kLog, "reload refused, keeping the running config: %s", err.message.c_str());
        return;
    }
    adoptSimScenario(fresh);
    adoptReplayDataset(fresh);
    for (const std::string& key : core::applyReload(fresh, cfg_))
        SNOMOTE_WARN(kLog, "reload: %s is not reloadable; the new value applies after a restart",
                     key.c_str());
    core::Severity sev{};
    if (!options_.verbose && core::parseSeverity(cfg_.log.level.c_str(), sev))
        core::setLogLevel(sev);
    if (pipeline_) pipeline_->applyReload(cfg_);
    if (web_) web_->configReloaded(cfg_);
    SNOMOTE_INFO(kLog, "reloaded %s", cfg_.source_path.c_str());
}

void Daemon::betweenTicks() {
    if (pipeline_ && pipeline_->missionComplete(clock_->nowNs()) && !mission_done_) {
        mission_done_ = true;
        SNOMOTE_INFO(kLog, "mission complete: arrived and logged at the goal for %.0f s",
                     cfg_.mission.exit_after_arrival_s);
        flags_.stop.store(true);
    }
    if (sources_ && sources_->dataset && !replay_done_ &&
        clock_->nowNs() > sources_->dataset->lastTimeNs()) {
        replay_done_ = true;
        SNOMOTE_INFO(kLog, "replay finished: the dataset ends at t = %.3f s",
                     static_cast<double>(sources_->dataset->lastTimeNs()) * 1e-9);
        flags_.stop.store(true);
    }
    if (web_) web_->applyCommands(*pipeline_);
    if (flags_.reload.exchange(false)) reloadConfig();
    if (flags_.dump.exchange(false)) scheduler_->logStatistics();
    if (cfg_.loop.stats_interval_s > 0.0) {
        const int64_t now = clock_->nowNs();
        if (next_stats_ns_ == 0) next_stats_ns_ = now;
        if (now >= next_stats_ns_) {
            if (scheduler_->totals().ticks_run > 0) scheduler_->logStatistics();
            next_stats_ns_ = now + static_cast<int64_t>(cfg_.loop.stats_interval_s * 1e9);
        }
    }
}

int Daemon::start() {
    core::applyRealtime(static_cast<int>(cfg_.loop.realtime_priority), cfg_.loop.lock_memory);
    if (!options_.replay_dir.empty() && cfg_.sim.enabled) {
        SNOMOTE_ERROR(kLog, "--replay and [sim] enabled = true in %s are mutually exclusive: the "
                            "dataset replaces the simulator",
                      cfg_.source_path.empty() ? "the config" : cfg_.source_path.c_str());
        return kExitConfig;
    }
    if (cfg_.sim.enabled) {
        std::string error;
        sim_ = sim::World::create(cfg_, error);
        if (!sim_) {
            SNOMOTE_ERROR(kLog, "%s", error.c_str());
            return kExitConfig;
        }
        if (!options_.scenario_path.empty())
            SNOMOTE_INFO(kLog, "simulating the world of %s (seed %lld) under %s",
                         options_.scenario_path.c_str(), static_cast<long long>(cfg_.sim.seed),
                         cfg_.source_path.empty() ? "the built-in defaults" : cfg_.source_path.c_str());
    }
    adoptSimScenario(cfg_);
    std::string error;
    if (const int rc = setUpSources(error); rc != kExitOk) {
        SNOMOTE_ERROR(kLog, "%s", error.c_str());
        return rc;
    }
    const auto period_ns = static_cast<int64_t>(std::llround(1e9 / cfg_.loop.rate_hz));
    pipeline_ = Pipeline::create(cfg_, *sources_, period_ns, error);
    if (!pipeline_) {
        SNOMOTE_ERROR(kLog, "%s", error.c_str());
        return kExitHardware;
    }
    actuate_ = ActuateStage::create(cfg_, period_ns, error, sources_->outputs.get());
    if (!actuate_) {
        SNOMOTE_ERROR(kLog, "%s", error.c_str());
        return kExitHardware;
    }
    if (cfg_.web.enabled) {
        // The view is for people; a rover that cannot serve it still drives its mission.
        std::string web_error;
        web_ = WebLink::create(cfg_, *pipeline_, web_error);
        if (!web_) SNOMOTE_ERROR(kLog, "%s; running without the operator's view", web_error.c_str());
    }
    scheduler_ =
        std::make_unique<core::Scheduler>(*clock_, period_ns, buildStages(), &exec_clock_);
    between_ticks_ = [this] { betweenTicks(); };
    SNOMOTE_INFO(kLog, "running at %.1f Hz on the %s clock%s", cfg_.loop.rate_hz,
                 sources_->dataset ? "sim" : cfg_.loop.clock.c_str(),
                 sources_->drive_actuators ? "" : " (replay: no outputs are driven)");
    notifier_.ready();
    actuate_->start();
    return kExitOk;
}

bool Daemon::runTicks(uint64_t ticks) {
    scheduler_->run(flags_.stop, ticks, between_ticks_);
    return !flags_.stop.load();
}

int Daemon::finish() {
    notifier_.stopping();
    if (web_) web_->stop();
    actuate_->shutdown();  // SIGTERM, SIGINT and --duration all end here: neutral, disarmed
    pipeline_->close(clock_->nowNs());
    if (sources_->dataset) {
        const SensorSources& src = *sources_;
        SNOMOTE_INFO(kLog,
                     "replay: %" PRIu64 " GPS bytes -> %" PRIu64 " fixes, %" PRIu64
                     " weather samples, %" PRIu64 " frames delivered (%" PRIu64
                     " dropped, %" PRIu64 " corrupt), %" PRIu64 " dataset rows skipped",
                     src.replay_gps ? src.replay_gps->bytesDelivered() : 0, pipeline_->gpsFixes(),
                     pipeline_->weatherSamples(),
                     src.replay_camera ? src.replay_camera->framesDelivered() : 0,
                     src.replay_camera ? src.replay_camera->framesDropped() : 0,
                     src.replay_camera ? src.replay_camera->framesCorrupt() : 0,
                     src.dataset->stats().skipped());
    }
    slam::Health health;
    pipeline_->localizerHealth(health);
    SNOMOTE_INFO(kLog,
                 "localizer: %" PRIu64 " GPS updates, %" PRIu64 " frames, last frame %d corners, "
                 "%d associated, %d new, %d active landmarks, %" PRIu64 " resamples",
                 health.gps_updates, health.frames, health.observations, health.associations,
                 health.new_landmarks, health.active_landmarks, health.resamples);
    SNOMOTE_INFO(kLog, "stopping after %" PRIu64 " ticks%s", scheduler_->totals().ticks_run,
                 mission_done_  ? " (mission complete)"
                 : replay_done_ ? " (replay finished)"
                 : flags_.stop.load() ? " (signal)"
                                      : "");
    scheduler_->logStatistics();
    return kExitOk;
}

int Daemon::run() {
    if (const int rc = start(); rc != kExitOk) return rc;
    const uint64_t max_ticks =
        options_.duration_s > 0.0
            ? static_cast<uint64_t>(std::llround(options_.duration_s * cfg_.loop.rate_hz))
            : 0;
    runTicks(max_ticks);
    return finish();
}

}  // namespace snomote::daemon
