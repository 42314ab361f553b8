#include "snomote/core/realtime.h"

#include <sched.h>
#include <sys/mman.h>
#include <sys/prctl.h>

#include <cerrno>
#include <cstring>

#include "snomote/core/log.h"

namespace snomote::core {

RealtimeResult applyRealtime(int priority, bool lock_memory) {
    RealtimeResult r;
    // The default 50 us timer slack lets the kernel defer our absolute-deadline wake-ups;
    // 1 ns asks for wake-ups as close to the deadline as the hardware allows.
    prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
    if (priority > 0) {
        sched_param p{};
        p.sched_priority = priority;
        if (sched_setscheduler(0, SCHED_FIFO, &p) == 0) {
            r.fifo_applied = true;
            SNOMOTE_INFO("core", "loop runs SCHED_FIFO at priority %d", priority);
        } else {
            SNOMOTE_WARN("core",
                         "SCHED_FIFO priority %d not permitted (%s): running with the normal "
                         "scheduler; grant CAP_SYS_NICE or LimitRTPRIO to enable it",
                         priority, std::strerror(errno));
        }
    }
    if (lock_memory) {
        if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
            r.memory_locked = true;
        } else {
            SNOMOTE_WARN("core",
                         "mlockall not permitted (%s): memory stays pageable; raise "
                         "LimitMEMLOCK or grant CAP_IPC_LOCK to enable it",
                         std::strerror(errno));
        }
    }
    return r;
}

}  // namespace snomote::core
