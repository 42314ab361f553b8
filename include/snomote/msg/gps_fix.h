#pragma once
// A GPS fix as the NMEA driver decodes it (drivers/gps) and the localizer consumes it.

#include <cstdint>

namespace snomote::msg {

struct GpsFix {
    // UTC time of the fix: days since 1970-01-01 (or -1 when no date was received) and
    // seconds of the day.
    int32_t utc_days = -1;
    double utc_time_of_day_s = 0.0;
    int mode = 0;          // 0/1 no fix, 2 = 2D, 3 = 3D (as gpsd)
    int quality = 0;       // GGA fix quality (0 invalid, 1 GPS, 2 DGPS, 4 RTK, 6 dead reckoning)
    int satellites = 0;
    double lat_deg = 0.0;  // WGS84
    double lon_deg = 0.0;
    bool has_alt = false;
    double alt_m = 0.0;    // above mean sea level
    double geoid_sep_m = 0.0;
    double hdop = 0.0, vdop = 0.0, pdop = 0.0;  // 0 = unknown
    // 1-sigma errors in metres (from GST when present, else DOP times the configured UERE).
    double sigma_east_m = 0.0, sigma_north_m = 0.0, sigma_up_m = 0.0;
    bool has_velocity = false;
    double speed_mps = 0.0;
    double course_deg = 0.0;  // true, clockwise from north
    int64_t receive_time_ns = 0;  // monotonic time the last sentence of this fix arrived
    // Added by drivers/gps:
    bool has_time = false;        // utc_time_of_day_s was received (0.0 is also midnight)
    bool has_position = false;    // lat_deg/lon_deg were received in this fix
    bool sigma_from_gst = false;  // sigma_*_m came from a GST sentence (else DOP x UERE, or 0)
    bool has_course = false;      // course_deg is valid (receivers leave it empty when still)
};

}  // namespace snomote::msg
