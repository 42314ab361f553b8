#include "snomote/weather/transfer.h"

#include <cmath>
#include <limits>

#include "snomote/core/config.h"

namespace snomote::weather {
using namespace msg;  // the WeatherFlag bits
namespace {
// HIH-4000 datasheet: Vout = Vs (0.0062 RH + 0.16) at 25 C; true RH = RH / (1.0546 - 0.00216 T).
constexpr double kHumiditySlope = 0.0062, kHumidityZero = 0.16;
constexpr double kHumidityComp0 = 1.0546, kHumidityCompT = 0.00216;
// MPX4115A datasheet: Vout = Vs (0.009 P - 0.095).
constexpr double kPressureSlope = 0.009, kPressureZero = 0.095;
constexpr double kDefaultCompensationC = 25.0;

bool inside(double v, double lo, double hi) {
    return std::isfinite(v) && v >= lo && v <= hi;
}
}  // namespace

TransferParams transferParamsFromConfig(const core::Config& cfg) {
    TransferParams p;
    p.temp_offset_v = cfg.adc.temp_offset_v;
    p.temp_v_per_c = cfg.adc.temp_v_per_c;
    p.temp_min_c = cfg.adc.temp_min_c;
    p.temp_max_c = cfg.adc.temp_max_c;
    p.humidity_supply_v = cfg.adc.humidity_supply_v;
    p.pressure_supply_v = cfg.adc.pressure_supply_v;
    p.accel_zero_g_v = cfg.adc.accel_zero_g_v;
    p.accel_v_per_g = cfg.adc.accel_v_per_g;
    p.accel_range_g = cfg.adc.accel_range_g;
    p.battery_divider = cfg.adc.battery_divider;
    p.battery_min_v = cfg.adc.battery_min_v;
    p.battery_max_v = cfg.adc.battery_max_v;
    return p;
}

double temperatureC(double volts, const TransferParams& p) {
    return (volts - p.temp_offset_v) / p.temp_v_per_c;
}
double temperatureVolts(double temperature_c, const TransferParams& p) {
    return p.temp_offset_v + p.temp_v_per_c * temperature_c;
}

double humidityPct(double volts, double temperature_c, const TransferParams& p) {
    const double sensor_rh = (volts / p.humidity_supply_v - kHumidityZero) / kHumiditySlope;
    return sensor_rh / (kHumidityComp0 - kHumidityCompT * temperature_c);
}
double humidityVolts(double humidity_pct, double temperature_c, const TransferParams& p) {
    const double sensor_rh = humidity_pct * (kHumidityComp0 - kHumidityCompT * temperature_c);
    return p.humidity_supply_v * (kHumiditySlope * sensor_rh + kHumidityZero);
}

double pressureKpa(double volts, const TransferParams& p) {
    return (volts / p.pressure_supply_v + kPressureZero) / kPressureSlope;
}
double pressureVolts(double pressure_kpa, const TransferParams& p) {
    return p.pressure_supply_v * (kPressureSlope * pressure_kpa - kPressureZero);
}

double accelG(double volts, const TransferParams& p) {
    return (volts - p.accel_zero_g_v) / p.accel_v_per_g;
}
double accelVolts(double accel_g, const TransferParams& p) {
    return p.accel_zero_g_v + p.accel_v_per_g * accel_g;
}

double batteryV(double volts, const TransferParams& p) {
    return volts * p.battery_divider;
}
double batteryVolts(double battery_v, const TransferParams& p) {
    return battery_v / p.battery_divider;
}

double rawToVolts(int64_t raw, double scale_mv, double offset) {
    return (static_cast<double>(raw) + offset) * scale_mv * 1e-3;
}

int64_t voltsToRaw(double volts, double scale_mv, double offset, int bits) {
    const int64_t top = (int64_t{1} << bits) - 1;
    if (!std::isfinite(volts) || scale_mv <= 0.0) return 0;
    const double raw = std::round(volts * 1e3 / scale_mv - offset);
    if (raw <= 0.0) return 0;
    if (raw >= static_cast<double>(top)) return top;
    return static_cast<int64_t>(raw);
}

void convert(const ChannelVolts& in, const TransferParams& p, msg::WeatherSample& out) {
    constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
    uint32_t flags = 0;
    double value[kChannelCount] = {};
    for (int c = 0; c < kChannelCount; ++c) {
        if (!in.present[c]) continue;
        if (!in.ok[c] || in.at_rail[c]) flags |= 1u << c;
    }
    auto ready = [&](int c) { return in.present[c] && in.ok[c]; };

    if (ready(kTemperature)) {
        value[kTemperature] = temperatureC(in.volts[kTemperature], p);
        if (!inside(value[kTemperature], p.temp_min_c, p.temp_max_c)) flags |= kFlagTemperature;
    } else if (in.present[kTemperature]) {
        value[kTemperature] = kNan;
    }
    if (ready(kHumidity)) {
        const bool temp_good = ready(kTemperature) && !(flags & kFlagTemperature);
        value[kHumidity] = humidityPct(in.volts[kHumidity],
                                       temp_good ? value[kTemperature] : kDefaultCompensationC, p);
        if (!temp_good || !inside(value[kHumidity], kHumidityMinPct, kHumidityMaxPct))
            flags |= kFlagHumidity;
    } else if (in.present[kHumidity]) {
        value[kHumidity] = kNan;
    }
    if (ready(kPressure)) {
        value[kPressure] = pressureKpa(in.volts[kPressure], p);
        if (!inside(value[kPressure], kPressureMinKpa, kPressureMaxKpa)) flags |= kFlagPressure;
    } else if (in.present[kPressure]) {
        value[kPressure] = kNan;
    }
    for (int c = kAccelX; c <= kAccelZ; ++c) {
        if (ready(c)) {
            value[c] = accelG(in.volts[c], p);
            if (!inside(value[c], -p.accel_range_g, p.accel_range_g)) flags |= 1u << c;
        } else if (in.present[c]) {
            value[c] = kNan;
        }
    }
    if (ready(kBattery)) {
        value[kBattery] = batteryV(in.volts[kBattery], p);
        if (!inside(value[kBattery], p.battery_min_v, p.battery_max_v)) flags |= kFlagBattery;
    } else if (in.present[kBattery]) {
        value[kBattery] = kNan;
    }

    out.temperature_c = value[kTemperature];
    out.humidity_pct = value[kHumidity];
    out.pressure_kpa = value[kPressure];
    out.accel_g[0] = value[kAccelX];
    out.accel_g[1] = value[kAccelY];
    out.accel_g[2] = value[kAccelZ];
    out.battery_v = value[kBattery];
    out.out_of_range_flags = flags;
}

}  // namespace snomote::weather
