#include "signals.h"

#include <csignal>

namespace snomote::daemon {
namespace {

SignalFlags* g_flags = nullptr;

void onSignal(int sig) {
    if (!g_flags) return;
    switch (sig) {
        case SIGTERM:
        case SIGINT: g_flags->stop.store(true); break;
        case SIGHUP: g_flags->reload.store(true); break;
        case SIGUSR1: g_flags->dump.store(true); break;
        default: break;
    }
}

}  // namespace

void installSignalHandlers(SignalFlags& flags) {
    static_assert(std::atomic<bool>::is_always_lock_free, "flags are set from a signal handler");
    g_flags = &flags;
    struct sigaction sa {};
    sa.sa_handler = onSignal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0;  // no SA_RESTART: interrupt clock_nanosleep
    for (int sig : {SIGTERM, SIGINT, SIGHUP, SIGUSR1}) sigaction(sig, &sa, nullptr);
    signal(SIGPIPE, SIG_IGN);  // a dropped socket is an error code, not a death
}

}  // namespace snomote::daemon
