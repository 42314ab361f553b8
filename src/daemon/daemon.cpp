#include "daemon.h"

#include <cinttypes>
#include <cmath>

#include "snomote/core/log.h"
#include "snomote/core/realtime.h"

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

const char* Daemon::stateName() const { return "running"; }

std::vector<core::StageSpec> Daemon::buildStages() {
    std::vector<core::StageSpec> stages;
    // Outputs (PWM, GPIO, CAN heartbeat). Failsafe inputs arrive when the estimator stages do.
    stages.push_back({"actuate", 1, 2000, [this](const core::TickInfo& t) {
                          actuate_->tick(t.start_ns, command_, nullptr);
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
    if (!core::loadConfig(cfg_.source_path, fresh, err)) {
        SNOMOTE_ERROR(kLog, "reload refused, keeping the running config: %s", err.message.c_str());
        return;
    }
    for (const std::string& key : core::applyReload(fresh, cfg_))
        SNOMOTE_WARN(kLog, "reload: %s is not reloadable; the new value applies after a restart",
                     key.c_str());
    core::Severity sev{};
    if (!options_.verbose && core::parseSeverity(cfg_.log.level.c_str(), sev))
        core::setLogLevel(sev);
    SNOMOTE_INFO(kLog, "reloaded %s", cfg_.source_path.c_str());
}

void Daemon::betweenTicks() {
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

int Daemon::run() {
    core::applyRealtime(static_cast<int>(cfg_.loop.realtime_priority), cfg_.loop.lock_memory);
    const auto period_ns = static_cast<int64_t>(std::llround(1e9 / cfg_.loop.rate_hz));
    std::string error;
    if (!(actuate_ = ActuateStage::create(cfg_, period_ns, error, sim_io_.get()))) {
        SNOMOTE_ERROR(kLog, "%s", error.c_str());
        return kExitHardware;
    }
    scheduler_ = std::make_unique<core::Scheduler>(*clock_, period_ns, buildStages());
    const uint64_t max_ticks =
        options_.duration_s > 0.0
            ? static_cast<uint64_t>(std::llround(options_.duration_s * cfg_.loop.rate_hz))
            : 0;
    SNOMOTE_INFO(kLog, "running at %.1f Hz on the %s clock%s", cfg_.loop.rate_hz,
                 cfg_.loop.clock.c_str(), max_ticks ? " for a fixed duration" : "");
    notifier_.ready();
    actuate_->start();
    scheduler_->run(flags_.stop, max_ticks, [this] { betweenTicks(); });
    notifier_.stopping();
    actuate_->shutdown();  // SIGTERM, SIGINT and --duration all end here: neutral, disarmed
    SNOMOTE_INFO(kLog, "stopping after %" PRIu64 " ticks", scheduler_->totals().ticks_run);
    scheduler_->logStatistics();
    return kExitOk;
}

}  // namespace snomote::daemon
