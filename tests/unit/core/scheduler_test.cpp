#include "snomote/core/scheduler.h"

#include <gtest/gtest.h>

#include <vector>

using namespace snomote::core;

namespace {

constexpr int64_t kMs = 1'000'000;

TEST(SchedulerTest, RunsStagesAtTheirDivisors) {
    SimClock clock;
    int a = 0, b = 0, c = 0;
    Scheduler s(clock, 100 * kMs,
                {{"a", 1, 0, [&](const TickInfo&) { ++a; }},
                 {"b", 2, 0, [&](const TickInfo&) { ++b; }},
                 {"c", 5, 0, [&](const TickInfo&) { ++c; }}});
    std::atomic<bool> stop{false};
    s.run(stop, 20);
    EXPECT_EQ(a, 20);
    EXPECT_EQ(b, 10);
    EXPECT_EQ(c, 4);
    EXPECT_EQ(s.counters(1).runs, 10u);
    EXPECT_EQ(s.totals().ticks_run, 20u);
    EXPECT_EQ(s.totals().ticks_skipped, 0u);
}

TEST(SchedulerTest, DeadlinesAreAbsoluteOnThePeriodGrid) {
    SimClock clock(5 * kMs);
    std::vector<int64_t> deadlines, starts;
    Scheduler s(clock, 10 * kMs, {{"work", 1, 0, [&](const TickInfo& t) {
                                       deadlines.push_back(t.deadline_ns);
                                       starts.push_back(t.start_ns);
                                       clock.advanceNs(3 * kMs);  // the stage takes 3 ms
                                   }}});
    std::atomic<bool> stop{false};
    s.run(stop, 4);
    // Work inside a tick does not push later deadlines (relative sleeps would drift by 3 ms).
    ASSERT_EQ(deadlines.size(), 4u);
    for (size_t i = 0; i < 4; ++i) {
        EXPECT_EQ(deadlines[i], 5 * kMs + static_cast<int64_t>(i) * 10 * kMs);
        EXPECT_EQ(starts[i], deadlines[i]);
    }
}

TEST(SchedulerTest, OverrunPastBudgetIsCounted) {
    SimClock clock;
    int n = 0;
    Scheduler s(clock, 100 * kMs, {{"slow", 1, 1000, [&](const TickInfo&) {
                                        // every third run takes 2 ms against a 1 ms budget
                                        clock.advanceNs((n++ % 3 == 0) ? 2 * kMs : kMs / 2);
                                    }}});
    std::atomic<bool> stop{false};
    s.run(stop, 9);
    EXPECT_EQ(s.counters(0).runs, 9u);
    EXPECT_EQ(s.counters(0).overruns, 3u);
    EXPECT_EQ(s.totals().ticks_skipped, 0u);  // 2 ms is far inside the 100 ms period
}

TEST(SchedulerTest, MissedTicksAreSkippedNotReplayed) {
    SimClock clock;
    std::vector<uint64_t> ticks_a;
    int b = 0;
    Scheduler s(clock, 10 * kMs,
                {{"a", 1, 5000,
                  [&](const TickInfo& t) {
                      ticks_a.push_back(t.tick);
                      if (t.tick == 2) clock.advanceNs(35 * kMs);  // stalls 3.5 periods
                  }},
                 {"b", 2, 0, [&](const TickInfo&) { ++b; }}});
    std::atomic<bool> stop{false};
    s.run(stop, 6);
    // Tick 2 ran from 20 ms to 55 ms: ticks 3 and 4 (due 30 and 40 ms) are skipped rather than
    // run back to back, and tick 5 (due 50 ms, less than a period late) runs at 55 ms.
    const std::vector<uint64_t> want = {0, 1, 2, 5, 6, 7};
    EXPECT_EQ(ticks_a, want);
    EXPECT_EQ(s.totals().ticks_skipped, 2u);
    EXPECT_EQ(s.counters(0).skips, 2u);
    EXPECT_EQ(s.counters(1).skips, 1u);  // of the skipped ticks 3 and 4 only 4 was b's
    EXPECT_EQ(s.counters(0).overruns, 1u);
    EXPECT_EQ(b, 3);                     // ticks 0, 2 and 6
}

TEST(SchedulerTest, StopFlagEndsTheLoop) {
    SimClock clock;
    std::atomic<bool> stop{false};
    int n = 0;
    Scheduler s(clock, kMs, {{"a", 1, 0, [&](const TickInfo&) {
                                  if (++n == 7) stop = true;
                              }}});
    s.run(stop);
    EXPECT_EQ(n, 7);
}

TEST(SchedulerTest, BetweenTicksHookRunsOutsideStageTiming) {
    SimClock clock;
    int hooks = 0;
    Scheduler s(clock, 10 * kMs, {{"a", 1, 1000, [](const TickInfo&) {}}});
    std::atomic<bool> stop{false};
    s.run(stop, 5, [&] {
        ++hooks;
        clock.advanceNs(kMs / 2);  // a config reload taking 0.5 ms is not charged to a stage
    });
    EXPECT_EQ(hooks, 5);
    EXPECT_EQ(s.counters(0).overruns, 0u);
    EXPECT_EQ(s.counters(0).exec.maxNs(), 0);
}

TEST(SchedulerTest, LoadIsBusyTimeOverPeriods) {
    SimClock clock;
    Scheduler s(clock, 10 * kMs, {{"a", 1, 0, [&](const TickInfo&) { clock.advanceNs(2 * kMs); }},
                                  {"b", 2, 0, [&](const TickInfo&) { clock.advanceNs(2 * kMs); }}});
    std::atomic<bool> stop{false};
    s.run(stop, 10);
    // a: 10 x 2 ms, b: 5 x 2 ms = 30 ms busy over 10 periods of 10 ms.
    EXPECT_NEAR(s.loadPercent(), 30.0, 1e-9);
}

TEST(ExecStatsTest, MinMeanMaxP99OverTheWindow) {
    ExecStats st;
    EXPECT_EQ(st.p99Ns(), 0);
    for (int i = 1; i <= 100; ++i) st.add(i * 1000);
    EXPECT_EQ(st.minNs(), 1000);
    EXPECT_EQ(st.maxNs(), 100000);
    EXPECT_DOUBLE_EQ(st.meanNs(), 50500.0);
    EXPECT_EQ(st.p99Ns(), 99000);
    // Slide the window: after kWindow more samples of 7 us, the old ones are gone...
    for (size_t i = 0; i < ExecStats::kWindow; ++i) st.add(7000);
    EXPECT_EQ(st.minNs(), 7000);
    EXPECT_EQ(st.maxNs(), 7000);
    EXPECT_EQ(st.p99Ns(), 7000);
    // ...but the lifetime maximum and the count remain.
    EXPECT_EQ(st.lifetimeMaxNs(), 100000);
    EXPECT_EQ(st.count(), 100u + ExecStats::kWindow);
}

TEST(SchedulerTest, LockstepRunsAreRepeatable) {
    auto once = [] {
        SimClock clock;
        std::vector<int64_t> trace;
        Scheduler s(clock, 10 * kMs, {{"a", 1, 2000, [&](const TickInfo& t) {
                                           trace.push_back(t.start_ns);
                                           clock.advanceNs((t.tick * 7919) % (15 * kMs));
                                       }}});
        std::atomic<bool> stop{false};
        s.run(stop, 200);
        trace.push_back(static_cast<int64_t>(s.totals().ticks_skipped));
        trace.push_back(static_cast<int64_t>(s.counters(0).overruns));
        return trace;
    };
    EXPECT_EQ(once(), once());
}

}  // namespace
