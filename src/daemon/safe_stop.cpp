#include "daemon.h"
#include "snomote/core/log.h"

namespace snomote::daemon {

int safeStop(const core::Config& cfg) {
    (void)cfg;
    // The actuator drivers add their neutral writes here as they land (drivers issue).
    SNOMOTE_INFO("daemon", "safe-stop: no actuator is configured; nothing to set neutral");
    return kExitOk;
}

}  // namespace snomote::daemon
