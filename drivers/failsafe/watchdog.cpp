#include "snomote/drivers/watchdog.h"

#include <chrono>
#include <cinttypes>

#include "snomote/core/log.h"

namespace snomote::drivers {
namespace {
constexpr const char* kLog = "watchdog";
}

int64_t Watchdog::nowNs() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

Watchdog::Watchdog(const Options& options, std::function<void()> on_stall,
                   std::function<void(int64_t)> on_poll)
    : options_(options), on_stall_(std::move(on_stall)), on_poll_(std::move(on_poll)) {}

Watchdog::~Watchdog() {
    stop();
}

void Watchdog::start() {
    if (thread_.joinable()) return;
    {
        std::lock_guard lock(mutex_);
        stop_ = false;
    }
    last_kick_ns_.store(nowNs(), std::memory_order_release);
    thread_ = std::thread([this] { run(); });
}

void Watchdog::stop() {
    {
        std::lock_guard lock(mutex_);
        stop_ = true;
    }
    wake_.notify_all();
    if (thread_.joinable()) thread_.join();
}

void Watchdog::kick() {
    last_kick_ns_.store(nowNs(), std::memory_order_release);
}

void Watchdog::run() {
    const int64_t timeout_ns = timeoutNs();
    std::unique_lock lock(mutex_);
    while (!stop_) {
        wake_.wait_for(lock, std::chrono::nanoseconds(options_.poll_ns), [this] { return stop_; });
        if (stop_) break;
        lock.unlock();
        const int64_t now = nowNs();
        if (on_poll_) on_poll_(now);
        const int64_t since_ns = now - last_kick_ns_.load(std::memory_order_acquire);
        if (options_.missed_periods > 0 && since_ns > timeout_ns) {
            if (!stalled_.exchange(true)) {
                if (on_stall_) on_stall_();
                // Counted after the neutral write, so whoever sees the trip sees its effect.
                trips_.fetch_add(1, std::memory_order_release);
                SNOMOTE_ERROR(
                    kLog, "loop stalled: no tick for %.0f ms (limit %.0f ms); outputs neutral",
                    static_cast<double>(since_ns) * 1e-6, static_cast<double>(timeout_ns) * 1e-6);
            }
        } else if (stalled_.load() && since_ns <= timeout_ns) {
            stalled_.store(false, std::memory_order_release);
            SNOMOTE_WARN(kLog, "loop resumed after a stall (%" PRIu64 " so far)", trips());
        }
        lock.lock();
    }
}

}  // namespace snomote::drivers
