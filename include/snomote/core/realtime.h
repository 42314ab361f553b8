#pragma once
// Optional real-time settings for the loop thread (config keys loop.realtime_priority and
// loop.lock_memory). Not being permitted is not an error: the daemon runs on with one warning.

namespace snomote::core {

struct RealtimeResult {
    bool fifo_applied = false;
    bool memory_locked = false;
};

// priority 0 = leave the scheduler alone; 1..99 = SCHED_FIFO at that priority.
RealtimeResult applyRealtime(int priority, bool lock_memory);

}  // namespace snomote::core
