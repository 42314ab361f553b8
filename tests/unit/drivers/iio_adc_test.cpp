#include "snomote/drivers/iio_adc.h"

#include <gtest/gtest.h>

#include <cmath>

#include "snomote/core/config.h"
#include "snomote/drivers/fake_hal.h"
#include "temp_tree.h"

using snomote::drivers::IioAdcChannel;
using snomote::drivers::WeatherSensors;
using snomote::test::TempTree;
namespace w = snomote::weather;

namespace {

TEST(IioAdc, ReadsRawScaleAndOffset) {
    TempTree t;
    t.write("in_voltage0_raw", "512\n");
    t.write("in_voltage_scale", "3.222656250\n");
    std::string err;
    auto adc = IioAdcChannel::open(t.root(), 0, 10, err);
    ASSERT_TRUE(adc) << err;
    double v = 0;
    ASSERT_TRUE(adc->readVolts(v));
    EXPECT_NEAR(v, 512 * 3.22265625e-3, 1e-12);
    EXPECT_FALSE(adc->lastAtRail());
    EXPECT_EQ(adc->lastRaw(), 512);

    // The raw file is kept open and re-read from its start each time.
    t.write("in_voltage0_raw", "1023\n");
    ASSERT_TRUE(adc->readVolts(v));
    EXPECT_TRUE(adc->lastAtRail()) << "top code of a 10-bit converter";
    t.write("in_voltage0_raw", "0\n");
    ASSERT_TRUE(adc->readVolts(v));
    EXPECT_TRUE(adc->lastAtRail());
    EXPECT_EQ(v, 0.0);
}

TEST(IioAdc, PerChannelAttributesWinOverShared) {
    TempTree t;
    t.write("in_voltage3_raw", "100\n");
    t.write("in_voltage_scale", "1.0\n");
    t.write("in_voltage3_scale", "2.0\n");
    t.write("in_voltage_offset", "-20\n");
    std::string err;
    auto adc = IioAdcChannel::open(t.root(), 3, 12, err);
    ASSERT_TRUE(adc) << err;
    EXPECT_EQ(adc->scaleMv(), 2.0);
    EXPECT_EQ(adc->offset(), -20.0);
    double v = 0;
    ASSERT_TRUE(adc->readVolts(v));
    EXPECT_NEAR(v, (100 - 20) * 2.0e-3, 1e-12);
}

TEST(IioAdc, RefusesMissingFilesAndCountsBadReads) {
    TempTree t;
    std::string err;
    EXPECT_FALSE(IioAdcChannel::open(t.root(), 0, 10, err));
    EXPECT_NE(err.find("in_voltage0_raw"), std::string::npos) << err;
    t.write("in_voltage0_raw", "5\n");
    EXPECT_FALSE(IioAdcChannel::open(t.root(), 0, 10, err));
    EXPECT_NE(err.find("in_voltage_scale"), std::string::npos) << err;
    t.write("in_voltage_scale", "fast\n");
    EXPECT_FALSE(IioAdcChannel::open(t.root(), 0, 10, err));
    EXPECT_NE(err.find("not a number"), std::string::npos) << err;
    t.write("in_voltage_scale", "1.5\n");
    auto adc = IioAdcChannel::open(t.root(), 0, 10, err);
    ASSERT_TRUE(adc) << err;
    double v = 42.0;
    t.write("in_voltage0_raw", "garbage\n");
    EXPECT_FALSE(adc->readVolts(v));
    t.write("in_voltage0_raw", "");
    EXPECT_FALSE(adc->readVolts(v));
    EXPECT_EQ(v, 42.0) << "left unchanged";
    EXPECT_EQ(adc->readErrors(), 2u);
}

// A whole sensor package laid out like an IIO device, read through the config.
TEST(WeatherSensors, ReadsTheConfiguredChannelsAtTheConfiguredRate) {
    TempTree t;
    const double scale_mv = 5000.0 / 1024.0;  // 10-bit on a 5 V reference
    const w::TransferParams p;
    auto raw = [&](double volts) {
        return std::to_string(w::voltsToRaw(volts, scale_mv, 0.0, 10)) + "\n";
    };
    t.write("in_voltage_scale", std::to_string(scale_mv) + "\n");
    t.write("in_voltage0_raw", raw(w::temperatureVolts(-3.0, p)));
    t.write("in_voltage1_raw", raw(w::humidityVolts(70.0, -3.0, p)));
    t.write("in_voltage2_raw", raw(w::pressureVolts(80.0, p)));
    t.write("in_voltage3_raw", raw(w::accelVolts(0.0, p)));
    t.write("in_voltage4_raw", raw(w::accelVolts(0.0, p)));
    t.write("in_voltage5_raw", "1023\n");  // at the top rail
    t.write("in_voltage6_raw", raw(w::batteryVolts(7.0, p)));

    snomote::core::Config cfg;
    cfg.adc.enable = true;
    cfg.adc.iio_dir = t.root();
    cfg.adc.rate_hz = 2.0;
    std::string err;
    auto sensors = WeatherSensors::create(cfg, err);
    ASSERT_TRUE(sensors) << err;

    snomote::msg::WeatherSample s;
    ASSERT_TRUE(sensors->poll(1'000'000'000, s));
    EXPECT_EQ(s.time_ns, 1'000'000'000);
    EXPECT_NEAR(s.temperature_c, -3.0, 0.5) << "within a count of a 10-bit ADC";
    EXPECT_NEAR(s.humidity_pct, 70.0, 1.0);
    EXPECT_NEAR(s.pressure_kpa, 80.0, 0.2);
    EXPECT_NEAR(s.battery_v, 7.0, 0.02);
    EXPECT_EQ(s.out_of_range_flags, uint32_t{snomote::msg::kFlagAccelZ})
        << "the railed axis, flagged";
    EXPECT_GT(s.accel_g[2], 3.0) << "and kept";

    EXPECT_FALSE(sensors->poll(1'100'000'000, s)) << "2 Hz: not due yet";
    EXPECT_FALSE(sensors->poll(1'499'000'000, s));
    EXPECT_TRUE(sensors->poll(1'500'000'000, s));
    EXPECT_EQ(sensors->samples(), 2u);

    t.write("in_voltage2_raw", "x\n");
    ASSERT_TRUE(sensors->poll(2'000'000'000, s));
    EXPECT_TRUE(s.out_of_range_flags & snomote::msg::kFlagPressure) << "a failed read is flagged";
    EXPECT_TRUE(std::isnan(s.pressure_kpa));
    EXPECT_EQ(sensors->readErrors(), 1u);

    cfg.adc.battery_channel = 9;  // not on the device
    EXPECT_FALSE(WeatherSensors::create(cfg, err));
    EXPECT_NE(err.find("in_voltage9_raw"), std::string::npos) << err;
}

TEST(WeatherSensors, WorksOnAnyAdcChannel) {
    WeatherSensors sensors(w::TransferParams{}, 1.0);
    auto adc = std::make_unique<snomote::drivers::FakeAdc>();
    adc->volts = w::temperatureVolts(10.0, w::TransferParams{});
    adc->at_rail = true;
    sensors.attach(w::kTemperature, std::move(adc));
    snomote::msg::WeatherSample s;
    ASSERT_TRUE(sensors.poll(0, s));
    EXPECT_NEAR(s.temperature_c, 10.0, 1e-9);
    EXPECT_EQ(s.out_of_range_flags, uint32_t{snomote::msg::kFlagTemperature});
}

}  // namespace
