#pragma once
// Logging to stderr, one category per module (STYLE.md 12). Under systemd (JOURNAL_STREAM set)
// lines carry a syslog priority prefix "<N>" so journald keeps the severity; otherwise they
// start with the wall-clock time. Formatting uses a stack buffer and one write(2): no heap.
//
// Hot-path code must not log on every call: use SNOMOTE_LOG_EVERY, which prints at most once
// per interval per call site and reports how many lines it held back.

#include <atomic>
#include <cstdint>

namespace snomote::core {

enum class Severity : int { Debug = 0, Info = 1, Warning = 2, Error = 3 };

void setLogLevel(Severity min_severity);
Severity logLevel();
// Parses "debug", "info", "warning", "error"; returns false for anything else.
bool parseSeverity(const char* text, Severity& out);

void logMessage(Severity severity, const char* module, const char* format, ...)
    __attribute__((format(printf, 3, 4)));

// Per-call-site limiter; constant-initialised, so a function-local static costs no guard.
class LogRateLimiter {
public:
    constexpr LogRateLimiter() = default;
    // True when a line may be printed now; `suppressed` gets the number held back since the
    // last printed one.
    bool allow(int64_t interval_ns, uint64_t& suppressed);

private:
    std::atomic<int64_t> last_ns_{INT64_MIN};
    std::atomic<uint64_t> held_{0};
};

}  // namespace snomote::core

#define SNOMOTE_LOG(sev, module, ...) \
    ::snomote::core::logMessage(::snomote::core::Severity::sev, module, __VA_ARGS__)
#define SNOMOTE_DEBUG(module, ...) SNOMOTE_LOG(Debug, module, __VA_ARGS__)
#define SNOMOTE_INFO(module, ...) SNOMOTE_LOG(Info, module, __VA_ARGS__)
#define SNOMOTE_WARN(module, ...) SNOMOTE_LOG(Warning, module, __VA_ARGS__)
#define SNOMOTE_ERROR(module, ...) SNOMOTE_LOG(Error, module, __VA_ARGS__)

// Logs at most once per `interval_s` seconds from this call site.
#define SNOMOTE_LOG_EVERY(interval_s, sev, module, fmt, ...)                                   \
    do {                                                                                       \
        static ::snomote::core::LogRateLimiter snomote_rl_;                                    \
        uint64_t snomote_held_ = 0;                                                            \
        if (snomote_rl_.allow(static_cast<int64_t>((interval_s) * 1e9), snomote_held_)) {      \
            if (snomote_held_ > 0)                                                             \
                SNOMOTE_LOG(sev, module, fmt " (%llu similar suppressed)" __VA_OPT__(,) __VA_ARGS__,      \
                            static_cast<unsigned long long>(snomote_held_));                   \
            else                                                                               \
                SNOMOTE_LOG(sev, module, fmt __VA_OPT__(,) __VA_ARGS__);                                  \
        }                                                                                      \
    } while (0)
