#pragma once
// Signal handling: handlers only set flags; the loop acts on them between two ticks.
// Installed without SA_RESTART so a sleeping loop wakes at once.

#include <atomic>

namespace snomote::daemon {

struct SignalFlags {
    std::atomic<bool> stop{false};    // SIGTERM, SIGINT
    std::atomic<bool> reload{false};  // SIGHUP
    std::atomic<bool> dump{false};    // SIGUSR1
};

// Installs the handlers, writing into `flags` (which must outlive them).
void installSignalHandlers(SignalFlags& flags);

}  // namespace snomote::daemon
