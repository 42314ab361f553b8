#include "snomote/sim/world.h"

#include <gtest/gtest.h>

#include <cmath>

#include "snomote/weather/transfer.h"

#include <cmath>
#include <opencv2/core.hpp>

#include "snomote/core/config.h"

using namespace snomote;

namespace {

core::Config smallWorld() {
    core::Config cfg;
    cfg.sim.enabled = true;
    cfg.sim.camera_width_px = 160;
    cfg.sim.camera_height_px = 120;
    cfg.sim.camera_fx_px = cfg.sim.camera_fy_px = 140.0;
    cfg.sim.terrain_size_m = 200.0;
    cfg.sim.terrain_origin_east_m = -100.0;
    cfg.sim.terrain_origin_north_m = -100.0;
    cfg.sim.camera_rate_hz = 5.0;
    return cfg;
}

TEST(WorldTest, AdcChannelsCarryWeatherAndAttitude) {
    std::string err;
    auto world = sim::World::create(smallWorld(), err);
    ASSERT_TRUE(world) << err;
    world->step(100'000'000);
    // The pin volts are the drivers' transfer functions inverted: converting them back gives
    // the truth within one ADC step (plus 2 mV of pin noise, 3 sigma).
    const double lsb = 5.0 / 1024.0 + 0.006;
    const weather::TransferParams tp = weather::transferParamsFromConfig(smallWorld());
    auto within = [&](double (*f)(double, const weather::TransferParams&), double v) {
        return std::abs(f(v + lsb, tp) - f(v, tp));
    };
    double v = 0;
    ASSERT_TRUE(world->adc(sim::AdcSignal::Temperature).readVolts(v));
    const sim::WeatherTruth w = world->weather().at(0.1, world->pose().position_enu);
    EXPECT_NEAR(weather::temperatureC(v, tp), w.temperature_c, within(weather::temperatureC, v));
    ASSERT_TRUE(world->adc(sim::AdcSignal::Pressure).readVolts(v));
    EXPECT_NEAR(weather::pressureKpa(v, tp), w.pressure_kpa, within(weather::pressureKpa, v));
    ASSERT_TRUE(world->adc(sim::AdcSignal::Battery).readVolts(v));
    EXPECT_NEAR(weather::batteryV(v, tp), 8.2, within(weather::batteryV, v) + 0.01);
    // At rest the accelerometer reads gravity's reaction in body axes.
    const sim::Pose& p = world->pose();
    const Eigen::Vector3d up = p.orientation.toRotationMatrix().transpose() * Eigen::Vector3d::UnitZ();
    ASSERT_TRUE(world->adc(sim::AdcSignal::AccelZ).readVolts(v));
    EXPECT_NEAR(weather::accelG(v, tp), up.z(), 0.05);
    ASSERT_TRUE(world->adc(sim::AdcSignal::AccelY).readVolts(v));
    EXPECT_NEAR(weather::accelG(v, tp), up.y(), 0.05);
    world->adc(sim::AdcSignal::AccelY).setFailing(true);
    EXPECT_FALSE(world->adc(sim::AdcSignal::AccelY).readVolts(v));
}

TEST(WorldTest, CameraDeliversEachDueFrameOnceAndCountsDrops) {
    std::string err;
    auto world = sim::World::create(smallWorld(), err);
    ASSERT_TRUE(world) << err;
    cv::Mat gray(120, 160, CV_8U);
    int64_t t = -1;
    EXPECT_FALSE(world->camera().grab(gray, t));  // nothing due before the first step
    world->step(100'000'000);
    ASSERT_TRUE(world->camera().grab(gray, t));
    EXPECT_EQ(t, 100'000'000);
    EXPECT_FALSE(world->camera().grab(gray, t));  // no new frame yet
    for (int i = 0; i < 10; ++i) world->step(100'000'000);  // 1 s at 5 Hz: 5 frames due
    ASSERT_TRUE(world->camera().grab(gray, t));
    EXPECT_EQ(t, 1'000'000'000);  // frames fall due at 0.2, 0.4, ... 1.0 s
    EXPECT_EQ(world->camera().framesDropped(), 4u);
}

TEST(WorldTest, ActuatorsDriveTheRover) {
    std::string err;
    auto world = sim::World::create(smallWorld(), err);
    ASSERT_TRUE(world) << err;
    const Eigen::Vector3d start = world->pose().position_enu;
    for (int i = 0; i < 50; ++i) world->step(100'000'000);
    EXPECT_LT((world->pose().position_enu - start).norm(), 1e-9);  // outputs neutral: it stays
    world->motorPwm().setPeriodNs(50000);
    world->motorPwm().setDutyNs(50000);
    world->motorPwm().setEnabled(true);
    world->motorForward().set(true);
    for (int i = 0; i < 50; ++i) world->step(100'000'000);
    EXPECT_GT(world->rover().distanceM(), 3.0);
    EXPECT_DOUBLE_EQ(world->actuatorState().motor_duty, 1.0);
}

TEST(WorldTest, BadDemIsAnError) {
    core::Config cfg = smallWorld();
    cfg.sim.dem_path = "/nonexistent/dem.asc";
    std::string err;
    EXPECT_FALSE(sim::World::create(cfg, err));
    EXPECT_NE(err.find("cannot open"), std::string::npos) << err;
    cfg = smallWorld();
    cfg.sim.terrain_origin_east_m = 10.0;  // base camp west of the terrain
    EXPECT_FALSE(sim::World::create(cfg, err));
    EXPECT_NE(err.find("base camp"), std::string::npos) << err;
}

}  // namespace
