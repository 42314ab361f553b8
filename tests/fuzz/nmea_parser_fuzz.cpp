// libFuzzer target: arbitrary bytes through gps::NmeaParser, fed in pieces whose sizes come from
// the input itself, with invariants on its counters and fixes.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "snomote/gps/nmea_parser.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    snomote::gps::NmeaParserOptions options;
    options.require_checksum = size > 0 && (data[0] & 1) != 0;
    snomote::gps::NmeaParser parser(options);
    size_t i = 0;
    int64_t now_ns = 0;
    while (i < size) {
        const size_t chunk = 1 + (data[i] % 64);
        const size_t n = chunk < size - i ? chunk : size - i;
        parser.feed(data + i, n, now_ns);
        now_ns += 1000;
        i += n;
        const snomote::msg::GpsFix& f = parser.current();
        if (f.has_position && (std::fabs(f.lat_deg) > 90.0 || std::fabs(f.lon_deg) > 180.0))
            std::abort();
        if (f.has_time && (f.utc_time_of_day_s < 0.0 || f.utc_time_of_day_s >= 86401.0))
            std::abort();
        if (f.mode < 0 || f.mode > 3) std::abort();
        if (parser.lastSentence().size() > snomote::gps::NmeaParser::kMaxSentenceBytes)
            std::abort();
    }
    if (parser.counters().bytes != size) std::abort();
    parser.resetStream();
    return 0;
}
