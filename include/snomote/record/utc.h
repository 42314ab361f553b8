#pragma once
// UTC from the GPS, mapped onto the monotonic clock, and ISO 8601 formatting without the heap.

#include <cstddef>
#include <cstdint>

namespace snomote::msg {
struct GpsFix;
}

namespace snomote::record {

inline constexpr int64_t kNsPerSecond = 1'000'000'000;
inline constexpr int64_t kNsPerDay = 86'400 * kNsPerSecond;
inline constexpr int64_t kUnknownUtc = INT64_MIN;

// Keeps the offset between UTC (from the newest GPS fix carrying a date) and the monotonic
// clock, so any monotonic time can be stamped with UTC even between fixes or after the GPS is
// lost. The fix's time is taken as its receive time: the receiver's latency (well under a
// second on NMEA at 1 Hz) is the error of the stamp.
class UtcReference {
  public:
    // Takes the offset from a fix that carries a date (utc_days >= 0); ignores others.
    void update(const msg::GpsFix& fix);
    // Sets the offset directly: UTC `utc_ns` (since 1970) at monotonic `mono_ns`.
    void set(int64_t utc_ns, int64_t mono_ns);
    bool known() const { return known_; }
    // UTC in ns since 1970 at monotonic time `mono_ns`, or kUnknownUtc before the first fix.
    int64_t utcNs(int64_t mono_ns) const { return known_ ? mono_ns + offset_ns_ : kUnknownUtc; }

  private:
    bool known_ = false;
    int64_t offset_ns_ = 0;
};

struct CivilDate {
    int year;
    int month;  // 1..12
    int day;    // 1..31
};

// Proleptic Gregorian date of `days` since 1970-01-01 (negative allowed).
CivilDate civilFromDays(int64_t days);
// Days since 1970-01-01 of a UTC time in ns (floor division, so before 1970 works too).
int64_t utcDay(int64_t utc_ns);

// Writes "YYYY-MM-DDThh:mm:ss.sssZ" (24 characters and a NUL) into `out`, which must hold
// at least 25 bytes. Returns the length written, or 0 when `size` is too small.
size_t formatIso8601(int64_t utc_ns, char* out, size_t size);
// Writes "YYYY-MM-DD" (10 characters and a NUL); returns the length or 0.
size_t formatDate(int64_t day, char* out, size_t size);

}  // namespace snomote::record
