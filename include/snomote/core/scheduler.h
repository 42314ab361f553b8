#pragma once
// Fixed-rate, table-driven scheduler (DESIGN.md "The loop"; ArduPilot AP_Scheduler's model).
//
// One table of stages {name, rate divisor, time budget, function}. Each tick has an absolute
// deadline on the injected clock; a tick that starts late by a whole period or more is not
// replayed: the missed ticks are skipped and counted, and the loop resumes on the period grid.
// Per-stage counters and execution-time statistics are kept in fixed-size storage, so running
// the loop never allocates.

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "snomote/core/clock.h"

namespace snomote::core {

// What a stage is told when it runs.
struct TickInfo {
    uint64_t tick = 0;         // index of this tick on the period grid (skipped ticks count)
    int64_t deadline_ns = 0;   // when the tick was due
    int64_t start_ns = 0;      // when the tick actually started
    int64_t period_ns = 0;     // loop period
};

struct StageSpec {
    std::string name;
    uint32_t rate_divisor = 1;  // runs on ticks where tick % rate_divisor == 0
    uint32_t budget_us = 0;     // a run longer than this is an overrun (0 = no budget)
    std::function<void(const TickInfo&)> run;
};

// Execution-time statistics over a sliding window of the most recent runs, without allocation.
class ExecStats {
public:
    static constexpr size_t kWindow = 512;
    void add(int64_t exec_ns);
    uint64_t count() const { return count_; }
    // Over the window (the last min(count, kWindow) runs). All 0 when nothing ran yet.
    int64_t minNs() const;
    int64_t maxNs() const;
    double meanNs() const;
    // 99th percentile (nearest rank) over the window; uses an internal scratch array.
    int64_t p99Ns() const;
    int64_t lifetimeMaxNs() const { return lifetime_max_ns_; }
    int64_t totalNs() const { return total_ns_; }

private:
    std::array<int64_t, kWindow> ring_{};
    mutable std::array<int64_t, kWindow> scratch_{};
    uint64_t count_ = 0;
    int64_t lifetime_max_ns_ = 0;
    int64_t total_ns_ = 0;
};

struct StageCounters {
    uint64_t runs = 0;
    uint64_t overruns = 0;  // runs longer than the budget
    uint64_t skips = 0;     // runs lost because their tick was skipped
    ExecStats exec;
};

struct SchedulerCounters {
    uint64_t ticks_run = 0;
    uint64_t ticks_skipped = 0;
    int64_t busy_ns = 0;     // time spent inside stages
    int64_t elapsed_ns = 0;  // time since the first tick
    ExecStats tick_exec;     // whole-tick execution (stages + bookkeeping)
    ExecStats lateness;      // start time minus deadline (wake-up jitter)
};

class Scheduler {
public:
    // `period_ns` > 0; every stage's rate_divisor >= 1 (checked: a bug, not input).
    // Deadlines follow `clock`. Stage execution times are measured on `exec_clock` when given:
    // on the simulated clock the daemon measures them on the real monotonic clock, so the
    // statistics show what the stages really cost while the run stays deterministic.
    Scheduler(Clock& clock, int64_t period_ns, std::vector<StageSpec> stages,
              Clock* exec_clock = nullptr);

    // Runs ticks until `stop` becomes true, or `max_ticks` ticks have run (0 = unlimited).
    // `between_ticks`, when set, runs before each tick outside any stage's timing: the daemon
    // applies a config reload and reacts to signals there.
    void run(const std::atomic<bool>& stop, uint64_t max_ticks = 0,
             const std::function<void()>& between_ticks = {});

    int64_t periodNs() const { return period_ns_; }
    size_t stageCount() const { return stages_.size(); }
    const StageSpec& stage(size_t i) const { return stages_[i]; }
    const StageCounters& counters(size_t i) const { return counters_[i]; }
    const SchedulerCounters& totals() const { return totals_; }
    // Share of wall time spent in stages since the first tick, in percent.
    double loadPercent() const;
    // Writes a table of the statistics to the log (on SIGUSR1 and at exit).
    void logStatistics() const;

private:
    void runTick(uint64_t tick, int64_t deadline_ns, int64_t start_ns);
    void countSkipped(uint64_t first_tick, uint64_t n);

    Clock& clock_;
    Clock& exec_clock_;
    int64_t period_ns_;
    std::vector<StageSpec> stages_;
    std::vector<StageCounters> counters_;
    SchedulerCounters totals_;
    uint64_t next_tick_ = 0;
    int64_t next_deadline_ns_ = 0;
    int64_t first_start_ns_ = -1;
    uint64_t first_tick_ = 0;
};

}  // namespace snomote::core
