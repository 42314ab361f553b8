#include "notify.h"

#include <systemd/sd-daemon.h>

#include <cstdio>
#include <cstdlib>

namespace snomote::daemon {

ServiceNotifier::ServiceNotifier() {
    enabled_ = std::getenv("NOTIFY_SOCKET") != nullptr;
    uint64_t usec = 0;
    if (enabled_ && sd_watchdog_enabled(0, &usec) > 0)
        watchdog_interval_ns_ = static_cast<int64_t>(usec) * 1000;
}

void ServiceNotifier::ready() {
    if (enabled_) sd_notify(0, "READY=1\nSTATUS=running");
}

void ServiceNotifier::stopping() {
    if (enabled_) sd_notify(0, "STOPPING=1\nSTATUS=stopping");
}

void ServiceNotifier::tick(int64_t now_ns, const char* state, double load_pct) {
    if (!enabled_) return;
    if (watchdog_interval_ns_ > 0 && now_ns >= next_watchdog_ns_) {
        sd_notify(0, "WATCHDOG=1");
        next_watchdog_ns_ = now_ns + watchdog_interval_ns_ / 2;
    }
    if (now_ns >= next_status_ns_) {
        char status[128];
        std::snprintf(status, sizeof status, "STATUS=%s, load %.1f%%", state, load_pct);
        sd_notify(0, status);
        next_status_ns_ = now_ns + 1'000'000'000;
    }
}

}  // namespace snomote::daemon
