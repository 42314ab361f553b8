#include "snomote/core/scheduler.h"

#include <algorithm>
#include <cassert>
#include <cinttypes>

#include "snomote/core/log.h"

namespace snomote::core {

namespace {
constexpr const char* kLog = "scheduler";
}

void ExecStats::add(int64_t exec_ns) {
    ring_[count_ % kWindow] = exec_ns;
    ++count_;
    total_ns_ += exec_ns;
    lifetime_max_ns_ = std::max(lifetime_max_ns_, exec_ns);
}

int64_t ExecStats::minNs() const {
    const size_t n = std::min<uint64_t>(count_, kWindow);
    if (n == 0) return 0;
    return *std::min_element(ring_.begin(), ring_.begin() + static_cast<long>(n));
}

int64_t ExecStats::maxNs() const {
    const size_t n = std::min<uint64_t>(count_, kWindow);
    if (n == 0) return 0;
    return *std::max_element(ring_.begin(), ring_.begin() + static_cast<long>(n));
}

double ExecStats::meanNs() const {
    const size_t n = std::min<uint64_t>(count_, kWindow);
    if (n == 0) return 0.0;
    double sum = 0.0;
    for (size_t i = 0; i < n; ++i) sum += static_cast<double>(ring_[i]);
    return sum / static_cast<double>(n);
}

int64_t ExecStats::p99Ns() const {
    const size_t n = std::min<uint64_t>(count_, kWindow);
    if (n == 0) return 0;
    std::copy(ring_.begin(), ring_.begin() + static_cast<long>(n), scratch_.begin());
    // Nearest rank: the smallest value with at least 99% of the samples at or below it.
    const size_t rank = (99 * n + 99) / 100;  // ceil(0.99 n), 1-based
    auto nth = scratch_.begin() + static_cast<long>(rank - 1);
    std::nth_element(scratch_.begin(), nth, scratch_.begin() + static_cast<long>(n));
    return *nth;
}

Scheduler::Scheduler(Clock& clock, int64_t period_ns, std::vector<StageSpec> stages,
                     Clock* exec_clock)
    : clock_(clock),
      exec_clock_(exec_clock ? *exec_clock : clock),
      period_ns_(period_ns), stages_(std::move(stages)), counters_(stages_.size()) {
    assert(period_ns_ > 0);
    for ([[maybe_unused]] const StageSpec& s : stages_) assert(s.rate_divisor >= 1 && s.run);
}

void Scheduler::run(const std::atomic<bool>& stop, uint64_t max_ticks,
                    const std::function<void()>& between_ticks) {
    if (first_start_ns_ < 0) next_deadline_ns_ = clock_.nowNs();
    uint64_t ran = 0;
    while (!stop.load(std::memory_order_relaxed) && (max_ticks == 0 || ran < max_ticks)) {
        if (between_ticks) between_ticks();
        if (stop.load(std::memory_order_relaxed)) break;
        if (!clock_.sleepUntilNs(next_deadline_ns_)) continue;  // a signal: look at the flags
        int64_t now = clock_.nowNs();
        if (now < next_deadline_ns_) continue;  // woken early without an error
        // Late by whole periods: skip those ticks rather than running them back to back.
        const int64_t late = now - next_deadline_ns_;
        if (late >= period_ns_) {
            const uint64_t missed = static_cast<uint64_t>(late / period_ns_);
            countSkipped(next_tick_, missed);
            next_tick_ += missed;
            next_deadline_ns_ += static_cast<int64_t>(missed) * period_ns_;
        }
        runTick(next_tick_, next_deadline_ns_, now);
        ++next_tick_;
        next_deadline_ns_ += period_ns_;
        ++ran;
    }
}

void Scheduler::countSkipped(uint64_t first_tick, uint64_t n) {
    totals_.ticks_skipped += n;
    for (size_t i = 0; i < stages_.size(); ++i) {
        const uint64_t d = stages_[i].rate_divisor;
        // Multiples of d in [first_tick, first_tick + n).
        const uint64_t upto = (first_tick + n + d - 1) / d;
        const uint64_t below = (first_tick + d - 1) / d;
        counters_[i].skips += upto - below;
    }
}

void Scheduler::runTick(uint64_t tick, int64_t deadline_ns, int64_t start_ns) {
    if (first_start_ns_ < 0) {
        first_start_ns_ = start_ns;
        first_tick_ = tick;
    }
    const TickInfo info{tick, deadline_ns, start_ns, period_ns_};
    totals_.lateness.add(start_ns - deadline_ns);
    const int64_t tick_t0 = exec_clock_.nowNs();
    for (size_t i = 0; i < stages_.size(); ++i) {
        if (tick % stages_[i].rate_divisor != 0) continue;
        const int64_t t0 = exec_clock_.nowNs();
        stages_[i].run(info);
        const int64_t dt = exec_clock_.nowNs() - t0;
        StageCounters& c = counters_[i];
        ++c.runs;
        c.exec.add(dt);
        totals_.busy_ns += dt;
        if (stages_[i].budget_us > 0 && dt > static_cast<int64_t>(stages_[i].budget_us) * 1000)
            ++c.overruns;
    }
    totals_.tick_exec.add(exec_clock_.nowNs() - tick_t0);
    ++totals_.ticks_run;
    totals_.elapsed_ns = clock_.nowNs() - first_start_ns_;
}

double Scheduler::loadPercent() const {
    // Busy time over the time the ticks so far were given (skipped ticks included), so a loop
    // that is busy all the time reads 100% and an idle one 0%.
    if (totals_.ticks_run == 0) return 0.0;
    const double span_ns = static_cast<double>(next_tick_ - first_tick_) * period_ns_;
    return 100.0 * static_cast<double>(totals_.busy_ns) / span_ns;
}

void Scheduler::logStatistics() const {
    SNOMOTE_INFO(kLog,
                 "ticks run %" PRIu64 ", skipped %" PRIu64 ", load %.1f%%, period %.3f ms, "
                 "lateness mean %.1f us p99 %.1f us max %.1f us",
                 totals_.ticks_run, totals_.ticks_skipped, loadPercent(), period_ns_ / 1e6,
                 totals_.lateness.meanNs() / 1e3, totals_.lateness.p99Ns() / 1e3,
                 totals_.lateness.lifetimeMaxNs() / 1e3);
    SNOMOTE_INFO(kLog, "%-10s %4s %9s %9s %9s %9s %9s %9s %9s %9s", "stage", "div", "budget_us",
                 "runs", "overruns", "skips", "min_us", "mean_us", "p99_us", "max_us");
    for (size_t i = 0; i < stages_.size(); ++i) {
        const StageCounters& c = counters_[i];
        SNOMOTE_INFO(kLog, "%-10s %4u %9u %9" PRIu64 " %9" PRIu64 " %9" PRIu64 " %9.1f %9.1f %9.1f %9.1f",
                     stages_[i].name.c_str(), stages_[i].rate_divisor, stages_[i].budget_us,
                     c.runs, c.overruns, c.skips, c.exec.minNs() / 1e3, c.exec.meanNs() / 1e3,
                     c.exec.p99Ns() / 1e3, c.exec.lifetimeMaxNs() / 1e3);
    }
}

}  // namespace snomote::core
