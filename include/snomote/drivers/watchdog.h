#pragma once
// The loop watchdog: a thread that calls `on_stall` (the daemon passes Actuators::neutral,
// which writes through the drivers directly) when the loop has not called kick() for
// `missed_periods` loop periods. It also runs `on_poll` every poll interval, so inputs that
// must be watched faster than the loop runs (the e-stop) are, even while the loop is stuck.
// Time is CLOCK_MONOTONIC (std::chrono::steady_clock): a stall is a stall in real time.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>

namespace snomote::drivers {

class Watchdog {
  public:
    struct Options {
        int64_t loop_period_ns = 100'000'000;
        int missed_periods = 5;        // stall = no kick for missed_periods * loop_period_ns
        int64_t poll_ns = 10'000'000;  // how often the thread looks
    };
    // Both callbacks run on the watchdog thread; on_poll gets the monotonic time. Either may
    // be empty.
    Watchdog(const Options& options, std::function<void()> on_stall,
             std::function<void(int64_t now_ns)> on_poll = {});
    ~Watchdog();  // stops the thread
    Watchdog(const Watchdog&) = delete;
    Watchdog& operator=(const Watchdog&) = delete;

    // Starts the thread; the stall timer starts now.
    void start();
    void stop();
    // Hot path, once per tick from the loop: one atomic store.
    void kick();

    uint64_t trips() const { return trips_.load(std::memory_order_acquire); }
    bool stalled() const { return stalled_.load(std::memory_order_acquire); }
    int64_t timeoutNs() const { return options_.loop_period_ns * options_.missed_periods; }

    static int64_t nowNs();

  private:
    void run();

    Options options_;
    std::function<void()> on_stall_;
    std::function<void(int64_t)> on_poll_;
    std::atomic<int64_t> last_kick_ns_{0};
    std::atomic<uint64_t> trips_{0};
    std::atomic<bool> stalled_{false};
    std::mutex mutex_;
    std::condition_variable wake_;
    bool stop_ = false;
    std::thread thread_;
};

}  // namespace snomote::drivers
