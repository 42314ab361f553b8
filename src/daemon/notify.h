#pragma once
// systemd service notification (sd_notify): READY=1, WATCHDOG=1 and STATUS=.
// Without NOTIFY_SOCKET (not started by systemd) every call does nothing.

#include <cstdint>

namespace snomote::daemon {

class ServiceNotifier {
public:
    ServiceNotifier();
    void ready();
    void stopping();
    // Hot path (called every tick): pings the watchdog at half its interval and refreshes STATUS
    // once a second; formats into a stack buffer, never allocates.
    void tick(int64_t now_ns, const char* state, double load_pct);
    bool watchdogEnabled() const { return watchdog_interval_ns_ > 0; }

private:
    bool enabled_ = false;
    int64_t watchdog_interval_ns_ = 0;
    int64_t next_watchdog_ns_ = 0;
    int64_t next_status_ns_ = 0;
};

}  // namespace snomote::daemon
