#pragma once
// The time source of the scheduler, injected so the simulator can run the loop in lockstep.

#include <cstdint>

namespace snomote::core {

class Clock {
public:
    virtual ~Clock() = default;
    // Monotonic time in nanoseconds.
    virtual int64_t nowNs() = 0;
    // Sleeps until the absolute time `deadline_ns`. Returns true when the deadline was reached,
    // false when woken early (a signal arrived): the caller checks its flags and sleeps again.
    virtual bool sleepUntilNs(int64_t deadline_ns) = 0;
};

// CLOCK_MONOTONIC with clock_nanosleep(TIMER_ABSTIME): absolute deadlines never accumulate
// the drift that relative sleeps do.
class MonotonicClock final : public Clock {
public:
    int64_t nowNs() override;
    bool sleepUntilNs(int64_t deadline_ns) override;
};

// Simulated time: sleeping jumps straight to the deadline, so a run is deterministic and as
// fast as the stages allow. Code under test (or the simulator) may advance time explicitly to
// model how long a stage takes.
class SimClock final : public Clock {
public:
    explicit SimClock(int64_t start_ns = 0) : now_ns_(start_ns) {}
    int64_t nowNs() override { return now_ns_; }
    bool sleepUntilNs(int64_t deadline_ns) override {
        if (deadline_ns > now_ns_) now_ns_ = deadline_ns;
        return true;
    }
    void advanceNs(int64_t dt_ns) { now_ns_ += dt_ns; }

private:
    int64_t now_ns_;
};

}  // namespace snomote::core
