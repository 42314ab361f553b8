#include "snomote/record/utc.h"

#include <cmath>
#include <cstdio>

#include "snomote/msg/gps_fix.h"

namespace snomote::record {

void UtcReference::update(const msg::GpsFix& fix) {
    if (fix.utc_days < 0 || !std::isfinite(fix.utc_time_of_day_s)) return;
    int64_t utc_ns = static_cast<int64_t>(fix.utc_days) * kNsPerDay +
                     static_cast<int64_t>(std::llround(fix.utc_time_of_day_s * 1e9));
    set(utc_ns, fix.receive_time_ns);
}

void UtcReference::set(int64_t utc_ns, int64_t mono_ns) {
    offset_ns_ = utc_ns - mono_ns;
    known_ = true;
}

// Howard Hinnant's days-to-civil algorithm (public domain, "chrono-Compatible Low-Level Date
// Algorithms"): eras of 400 years, March-based years so the leap day comes last.
CivilDate civilFromDays(int64_t days) {
    days += 719468;
    const int64_t era = (days >= 0 ? days : days - 146096) / 146097;
    const int64_t doe = days - era * 146097;                                    // [0, 146096]
    const int64_t yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;  // [0, 399]
    const int64_t doy = doe - (365 * yoe + yoe / 4 - yoe / 100);                // [0, 365]
    const int64_t mp = (5 * doy + 2) / 153;                                     // [0, 11]
    const int64_t d = doy - (153 * mp + 2) / 5 + 1;
    const int64_t m = mp < 10 ? mp + 3 : mp - 9;
    const int64_t y = yoe + era * 400 + (m <= 2 ? 1 : 0);
    return CivilDate{static_cast<int>(y), static_cast<int>(m), static_cast<int>(d)};
}

int64_t utcDay(int64_t utc_ns) {
    int64_t d = utc_ns / kNsPerDay;
    if (utc_ns % kNsPerDay < 0) --d;
    return d;
}

size_t formatIso8601(int64_t utc_ns, char* out, size_t size) {
    if (size < 25) return 0;
    const int64_t day = utcDay(utc_ns);
    const int64_t ns_of_day = utc_ns - day * kNsPerDay;
    const CivilDate c = civilFromDays(day);
    const int64_t ms = ns_of_day / 1'000'000;
    const int h = static_cast<int>(ms / 3'600'000);
    const int mi = static_cast<int>(ms / 60'000 % 60);
    const int s = static_cast<int>(ms / 1000 % 60);
    const int milli = static_cast<int>(ms % 1000);
    int n = std::snprintf(out, size, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", c.year, c.month, c.day,
                          h, mi, s, milli);
    return n > 0 && static_cast<size_t>(n) < size ? static_cast<size_t>(n) : 0;
}

size_t formatDate(int64_t day, char* out, size_t size) {
    const CivilDate c = civilFromDays(day);
    int n = std::snprintf(out, size, "%04d-%02d-%02d", c.year, c.month, c.day);
    return n > 0 && static_cast<size_t>(n) < size ? static_cast<size_t>(n) : 0;
}

}  // namespace snomote::record
