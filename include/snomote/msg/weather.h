#pragma once
// One weather sample from the ADC sensor package (thesis 2.1, table 1).

#include <cstdint>

namespace snomote::msg {

struct WeatherSample {
    int64_t time_ns = 0;  // monotonic
    double temperature_c = 0.0;
    double humidity_pct = 0.0;
    double pressure_kpa = 0.0;
    double accel_g[3] = {0.0, 0.0, 0.0};
    double battery_v = 0.0;
    // Bit i set: reading i is at a rail or out of the sensor's range (see WeatherFlag).
    uint32_t out_of_range_flags = 0;
};

enum WeatherFlag : uint32_t {
    kFlagTemperature = 1u << 0,
    kFlagHumidity = 1u << 1,
    kFlagPressure = 1u << 2,
    kFlagAccelX = 1u << 3,
    kFlagAccelY = 1u << 4,
    kFlagAccelZ = 1u << 5,
    kFlagBattery = 1u << 6,
};

}  // namespace snomote::msg
