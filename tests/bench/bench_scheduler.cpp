// snomote-bench scheduler: wake-up jitter of the real-time loop and the scheduler's own cost.
//
// Runs the real Scheduler on CLOCK_MONOTONIC with four trivial stages (divisors 1, 1, 2, 10)
// and reports, per rate, how late each tick started against its absolute deadline (p50, p99,
// max) and the time per tick spent outside the stages (bookkeeping and statistics).
#include <cstdio>
#include <vector>

#include "bench.h"
#include "json.h"
#include "snomote/core/clock.h"
#include "snomote/core/realtime.h"
#include "snomote/core/scheduler.h"

namespace snomote::bench {
namespace {

volatile double g_sink = 0.0;

void trivialWork() {
    double x = g_sink;
    for (int i = 0; i < 100; ++i) x = x * 0.999 + 1.0;
    g_sink = x;
}

void runOnce(double rate_hz, double seconds) {
    core::MonotonicClock clock;
    const auto period_ns = static_cast<int64_t>(1e9 / rate_hz);
    const auto ticks = static_cast<uint64_t>(seconds * rate_hz);
    std::vector<double> late_us;
    late_us.reserve(ticks + 1);
    std::vector<core::StageSpec> stages = {
        {"first", 1, 100,
         [&](const core::TickInfo& t) {
             late_us.push_back(static_cast<double>(t.start_ns - t.deadline_ns) / 1e3);
             trivialWork();
         }},
        {"every", 1, 100, [](const core::TickInfo&) { trivialWork(); }},
        {"half", 2, 100, [](const core::TickInfo&) { trivialWork(); }},
        {"tenth", 10, 100, [](const core::TickInfo&) { trivialWork(); }},
    };
    core::Scheduler sched(clock, period_ns, std::move(stages));
    std::atomic<bool> stop{false};
    std::fprintf(stderr, "scheduler: %.0f Hz for %.1f s...\n", rate_hz, seconds);
    sched.run(stop, ticks);
    const core::SchedulerCounters& t = sched.totals();
    const double overhead_us =
        t.ticks_run ? static_cast<double>(t.tick_exec.totalNs() - t.busy_ns) / 1e3 /
                          static_cast<double>(t.ticks_run)
                    : 0.0;
    JsonLine("scheduler")
        .add("rate_hz", rate_hz)
        .add("seconds", seconds)
        .add("ticks", t.ticks_run)
        .add("ticks_skipped", t.ticks_skipped)
        .add("jitter_p50_us", percentile(late_us, 50))
        .add("jitter_p99_us", percentile(late_us, 99))
        .add("jitter_max_us", percentile(late_us, 100))
        .add("overhead_us_per_tick", overhead_us)
        .add("load_pct", sched.loadPercent())
        .print();
}

}  // namespace

int benchScheduler(const Args& args) {
    double rate = 0.0;
    double seconds = 0.0;
    if (!optionDouble(args, "--rate-hz", 0.0, rate) || !optionDouble(args, "--seconds", 5.0, seconds))
        return 2;
    if (rate < 0.0 || rate > 10000.0 || seconds <= 0.0) {
        std::fprintf(stderr, "scheduler: need 0 < --rate-hz <= 10000 and --seconds > 0\n");
        return 2;
    }
    core::applyRealtime(0, false);  // the daemon's timer-slack setting, no privileges needed
    if (rate > 0.0) {
        runOnce(rate, seconds);
    } else {
        runOnce(10.0, seconds);  // the rover's loop rate
        runOnce(100.0, seconds);
    }
    return 0;
}

}  // namespace snomote::bench
