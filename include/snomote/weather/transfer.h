#pragma once
// Transfer functions of the weather sensor package (thesis 2.1, table 1): volts at the ADC pin
// to physical units, and back (the simulator uses the inverses to produce raw ADC counts).
// Pure functions: no OS access, no allocation, usable on the hot path.
//
// The thesis names the makers and output spans only; the defaults follow the standard parts
// that match them (each datasheet's typical transfer function):
//   temperature  Analog Devices, 3.3 V   TMP36 class:   V = V0 + k T             (0.5 V, 10 mV/C)
//   humidity     Honeywell, 3.9 V        HIH-4000 class: V = Vs (0.0062 RH + 0.16), 3.9 V at
//                                        100 %RH on 5 V; true RH = RH / (1.0546 - 0.00216 T)
//   pressure     Freescale, 4.8 V        MPX4115A class: V = Vs (0.009 P - 0.095), 15..115 kPa,
//                                        4.8 V full scale on 5.1 V
//   acceleration Analog Devices, 2.6 V   ADXL335 class: V = V0g + S a (1.5 V, 300 mV/g on 3 V)
//   battery      resistor divider        Vbat = ratio V

#include <cstdint>

#include "snomote/msg/weather.h"

namespace snomote::core {
struct Config;
}

namespace snomote::weather {

// Channel order; bit i of WeatherSample::out_of_range_flags belongs to channel i.
enum Channel : int {
    kTemperature = 0,
    kHumidity,
    kPressure,
    kAccelX,
    kAccelY,
    kAccelZ,
    kBattery,
    kChannelCount
};

struct TransferParams {
    double temp_offset_v = 0.5;
    double temp_v_per_c = 0.010;
    double temp_min_c = -40.0;
    double temp_max_c = 125.0;
    double humidity_supply_v = 5.0;
    double pressure_supply_v = 5.1;
    double accel_zero_g_v = 1.5;
    double accel_v_per_g = 0.3;
    double accel_range_g = 3.6;
    double battery_divider = 3.0;
    double battery_min_v = 5.0;
    double battery_max_v = 9.0;
};

// The [adc] keys of the config.
TransferParams transferParamsFromConfig(const core::Config& cfg);

// Sensor ranges the readings are checked against.
constexpr double kHumidityMinPct = 0.0, kHumidityMaxPct = 100.0;
constexpr double kPressureMinKpa = 15.0, kPressureMaxKpa = 115.0;

// Forward functions: volts at the pin -> physical units. No clamping (a value outside the
// sensor's range is reported, and flagged by convert()).
double temperatureC(double volts, const TransferParams& p);
// Relative humidity, temperature compensated with `temperature_c` (HIH-4000 datasheet).
double humidityPct(double volts, double temperature_c, const TransferParams& p);
double pressureKpa(double volts, const TransferParams& p);
double accelG(double volts, const TransferParams& p);
double batteryV(double volts, const TransferParams& p);

// Inverses: physical units -> volts at the pin.
double temperatureVolts(double temperature_c, const TransferParams& p);
double humidityVolts(double humidity_pct, double temperature_c, const TransferParams& p);
double pressureVolts(double pressure_kpa, const TransferParams& p);
double accelVolts(double accel_g, const TransferParams& p);
double batteryVolts(double battery_v, const TransferParams& p);

// IIO conversion (Documentation/ABI/testing/sysfs-bus-iio: volts = (raw + offset) * scale mV).
double rawToVolts(int64_t raw, double scale_mv, double offset);
// Inverse for the simulator: the code an ADC of `bits` resolution reads, clamped to the rails.
int64_t voltsToRaw(double volts, double scale_mv, double offset, int bits);

// One reading per channel as the ADC stage collected it.
struct ChannelVolts {
    double volts[kChannelCount] = {};
    bool present[kChannelCount] = {};  // false: channel not wired (value 0, no flag)
    bool ok[kChannelCount] = {};       // false: read error (value NaN, flagged)
    bool at_rail[kChannelCount] = {};  // the ADC read its lowest or highest code (flagged)
};

// Converts every channel into `out` (all fields but time_ns). A channel at a rail, outside its
// sensor's range, or that failed to read sets its bit in out_of_range_flags; its value is kept
// (NaN for a failed read), never dropped. Humidity is compensated with the temperature reading
// when that one is good, else at 25 C (and flagged).
void convert(const ChannelVolts& in, const TransferParams& p, msg::WeatherSample& out);

}  // namespace snomote::weather
