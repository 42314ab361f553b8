#include "snomote/core/log.h"

#include <unistd.h>

#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>

namespace snomote::core {
namespace {

std::atomic<int> g_min_severity{static_cast<int>(Severity::Info)};

const char kLetter[] = {'D', 'I', 'W', 'E'};
// syslog priorities: debug 7, info 6, warning 4, error 3.
const int kSyslog[] = {7, 6, 4, 3};

bool underJournald() {
    static const bool journald = std::getenv("JOURNAL_STREAM") != nullptr;
    return journald;
}

int64_t monotonicNs() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace

void setLogLevel(Severity min_severity) { g_min_severity = static_cast<int>(min_severity); }
Severity logLevel() { return static_cast<Severity>(g_min_severity.load()); }

bool parseSeverity(const char* text, Severity& out) {
    static const char* const kNames[] = {"debug", "info", "warning", "error"};
    for (int i = 0; i < 4; ++i) {
        if (std::strcmp(text, kNames[i]) == 0) {
            out = static_cast<Severity>(i);
            return true;
        }
    }
    return false;
}

void logMessage(Severity severity, const char* module, const char* format, ...) {
    const int sev = static_cast<int>(severity);
    if (sev < g_min_severity.load(std::memory_order_relaxed)) return;
    char line[1024];
    int n = 0;
    if (underJournald()) {
        n = std::snprintf(line, sizeof line, "<%d>%s: ", kSyslog[sev], module);
    } else {
        timespec ts{};
        clock_gettime(CLOCK_REALTIME, &ts);
        tm utc{};
        gmtime_r(&ts.tv_sec, &utc);
        n = std::snprintf(line, sizeof line, "%02d:%02d:%02d.%03ld %c %s: ", utc.tm_hour,
                          utc.tm_min, utc.tm_sec, ts.tv_nsec / 1'000'000, kLetter[sev], module);
    }
    va_list args;
    va_start(args, format);
    const int m = std::vsnprintf(line + n, sizeof line - static_cast<size_t>(n) - 1, format, args);
    va_end(args);
    size_t len = static_cast<size_t>(n) + (m < 0 ? 0 : static_cast<size_t>(m));
    if (len > sizeof line - 2) len = sizeof line - 2;  // truncated
    line[len++] = '\n';
    // One write(2) per line keeps lines from different threads whole.
    ssize_t ignored = ::write(STDERR_FILENO, line, len);
    (void)ignored;
}

bool LogRateLimiter::allow(int64_t interval_ns, uint64_t& suppressed) {
    const int64_t now = monotonicNs();
    int64_t last = last_ns_.load(std::memory_order_relaxed);
    if (last != INT64_MIN && now - last < interval_ns) {
        held_.fetch_add(1, std::memory_order_relaxed);
        return false;
    }
    if (!last_ns_.compare_exchange_strong(last, now)) {
        held_.fetch_add(1, std::memory_order_relaxed);
        return false;
    }
    suppressed = held_.exchange(0);
    return true;
}

}  // namespace snomote::core
