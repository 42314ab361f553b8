#include "snomote/weather/transfer.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace snomote::weather;
using snomote::msg::WeatherSample;

namespace {

TEST(Transfer, DefaultsMatchTheThesisOutputSpans) {
    const TransferParams p;
    // Table 1: humidity 3.9 V, pressure 4.8 V full-scale outputs.
    EXPECT_NEAR(humidityVolts(100.0, 25.0, p), 3.9, 0.01);
    EXPECT_NEAR(pressureVolts(115.0, p), 4.79, 0.01);
    EXPECT_NEAR(pressureVolts(15.0, p), 0.204, 0.001);
    // Accelerometer stays inside its 3 V supply (table 1: 2.6 V output) at +-3.6 g.
    EXPECT_LT(accelVolts(3.6, p), 2.7);
    EXPECT_GT(accelVolts(-3.6, p), 0.3);
    // TMP36-class temperature sensor: 750 mV at 25 C, fits a 3.3 V part to 125 C.
    EXPECT_NEAR(temperatureVolts(25.0, p), 0.75, 1e-12);
    EXPECT_LT(temperatureVolts(125.0, p), 3.3);
}

TEST(Transfer, InversesRoundTrip) {
    const TransferParams p;
    for (double t = -40.0; t <= 40.0; t += 7.5)
        EXPECT_NEAR(temperatureC(temperatureVolts(t, p), p), t, 1e-9);
    for (double rh = 0.0; rh <= 100.0; rh += 12.5)
        for (double t : {-20.0, 0.0, 25.0})
            EXPECT_NEAR(humidityPct(humidityVolts(rh, t, p), t, p), rh, 1e-9);
    for (double kpa = 15.0; kpa <= 115.0; kpa += 10.0)
        EXPECT_NEAR(pressureKpa(pressureVolts(kpa, p), p), kpa, 1e-9);
    for (double g = -3.0; g <= 3.0; g += 0.5) EXPECT_NEAR(accelG(accelVolts(g, p), p), g, 1e-9);
    EXPECT_NEAR(batteryV(batteryVolts(7.4, p), p), 7.4, 1e-12);
}

TEST(Transfer, HumidityIsTemperatureCompensated) {
    const TransferParams p;
    const double v = humidityVolts(60.0, 25.0, p);
    // HIH-4000: true RH = sensor RH / (1.0546 - 0.00216 T): the same voltage reads lower in the
    // cold.
    EXPECT_LT(humidityPct(v, -10.0, p), humidityPct(v, 25.0, p));
    EXPECT_NEAR(humidityPct(v, -10.0, p), 60.0 * (1.0546 - 0.054) / (1.0546 + 0.0216), 1e-9);
}

TEST(Transfer, RawCountsAndBack) {
    // 10-bit ADC on a 3.3 V reference: 3.2227 mV per count.
    const double scale_mv = 3300.0 / 1024.0;
    EXPECT_NEAR(rawToVolts(512, scale_mv, 0.0), 1.65, 1e-9);
    EXPECT_NEAR(rawToVolts(10, scale_mv, -10.0), 0.0, 1e-12);
    EXPECT_EQ(voltsToRaw(1.65, scale_mv, 0.0, 10), 512);
    EXPECT_EQ(voltsToRaw(-1.0, scale_mv, 0.0, 10), 0);
    EXPECT_EQ(voltsToRaw(5.0, scale_mv, 0.0, 10), 1023) << "clamped to the top rail";
    EXPECT_EQ(voltsToRaw(std::nan(""), scale_mv, 0.0, 10), 0);
}

ChannelVolts allGood(const TransferParams& p) {
    ChannelVolts v;
    for (int c = 0; c < kChannelCount; ++c) v.present[c] = v.ok[c] = true;
    v.volts[kTemperature] = temperatureVolts(-5.0, p);
    v.volts[kHumidity] = humidityVolts(80.0, -5.0, p);
    v.volts[kPressure] = pressureVolts(85.0, p);
    v.volts[kAccelX] = accelVolts(0.1, p);
    v.volts[kAccelY] = accelVolts(-0.2, p);
    v.volts[kAccelZ] = accelVolts(1.0, p);
    v.volts[kBattery] = batteryVolts(7.2, p);
    return v;
}

TEST(Transfer, ConvertsAGoodSampleWithoutFlags) {
    const TransferParams p;
    WeatherSample s;
    convert(allGood(p), p, s);
    EXPECT_EQ(s.out_of_range_flags, 0u);
    EXPECT_NEAR(s.temperature_c, -5.0, 1e-9);
    EXPECT_NEAR(s.humidity_pct, 80.0, 1e-9);
    EXPECT_NEAR(s.pressure_kpa, 85.0, 1e-9);
    EXPECT_NEAR(s.accel_g[2], 1.0, 1e-9);
    EXPECT_NEAR(s.battery_v, 7.2, 1e-9);
}

TEST(Transfer, FlagsRailsRangesAndFailuresButKeepsValues) {
    const TransferParams p;
    WeatherSample s;
    ChannelVolts v = allGood(p);
    v.at_rail[kPressure] = true;
    v.volts[kAccelX] = accelVolts(5.0, p);  // beyond +-3.6 g
    v.ok[kBattery] = false;
    convert(v, p, s);
    EXPECT_EQ(s.out_of_range_flags,
              uint32_t{snomote::msg::kFlagPressure | snomote::msg::kFlagAccelX |
                       snomote::msg::kFlagBattery});
    EXPECT_NEAR(s.pressure_kpa, 85.0, 1e-9) << "a flagged value is kept";
    EXPECT_NEAR(s.accel_g[0], 5.0, 1e-9);
    EXPECT_TRUE(std::isnan(s.battery_v)) << "a failed read is NaN, and flagged";

    v = allGood(p);
    v.volts[kTemperature] = temperatureVolts(-60.0, p);  // below the sensor's -40 C
    convert(v, p, s);
    EXPECT_EQ(s.out_of_range_flags,
              uint32_t{snomote::msg::kFlagTemperature | snomote::msg::kFlagHumidity})
        << "humidity compensated with a bad temperature is flagged too";

    v = allGood(p);
    v.volts[kHumidity] = 0.1;  // below 0 %RH
    v.present[kAccelY] = false;
    convert(v, p, s);
    EXPECT_EQ(s.out_of_range_flags, uint32_t{snomote::msg::kFlagHumidity});
    EXPECT_LT(s.humidity_pct, 0.0);
    EXPECT_EQ(s.accel_g[1], 0.0) << "an absent channel is 0 and not flagged";
}

}  // namespace
