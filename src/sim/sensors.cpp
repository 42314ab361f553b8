#include "snomote/sim/sensors.h"

#include <algorithm>
#include <cmath>

#include "rng.h"
#include "snomote/core/config.h"

namespace snomote::sim {

WeatherParams WeatherParams::fromConfig(const core::Config& cfg) {
    WeatherParams p;
    p.seed = static_cast<uint64_t>(cfg.sim.seed);
    p.temperature_c = cfg.sim.temperature_c;
    p.pressure_kpa = cfg.sim.pressure_kpa;
    p.humidity_pct = cfg.sim.humidity_pct;
    p.battery_v = cfg.sim.battery_v;
    p.transfer = weather::transferParamsFromConfig(cfg);
    return p;
}

WeatherModel::WeatherModel(const WeatherParams& p) : p_(p) {
    Rng rng(subSeed(p.seed, 5));
    gx_ = rng.uniform(-1.0, 1.0);
    gy_ = rng.uniform(-1.0, 1.0);
    for (double& ph : phase_) ph = rng.uniform(0.0, 6.283185307179586);
    rng_state_ = rng.next();
}

WeatherTruth WeatherModel::at(double t, const Eigen::Vector3d& enu) const {
    WeatherTruth w;
    const double km_e = enu.x() / 1000.0, km_n = enu.y() / 1000.0;
    // Horizontal gradients of ~1 K/km, drifts with periods of hours.
    w.temperature_c = p_.temperature_c - 0.0065 * enu.z() + 1.0 * (gx_ * km_e + gy_ * km_n) +
                      1.5 * std::sin(t / 7200.0 + phase_[0]) - 1.5 * std::sin(phase_[0]);
    w.pressure_kpa = p_.pressure_kpa * std::exp(-enu.z() / 8400.0) +
                     0.3 * (std::sin(t / 10800.0 + phase_[1]) - std::sin(phase_[1])) +
                     0.05 * (gy_ * km_e - gx_ * km_n);
    w.humidity_pct = std::clamp(p_.humidity_pct + 5.0 * (gy_ * km_e + gx_ * km_n) +
                                    6.0 * (std::sin(t / 5400.0 + phase_[2]) - std::sin(phase_[2])),
                                0.0, 100.0);
    w.battery_v = p_.battery_v;
    return w;
}

namespace {
double quantise(double v, double noise) {
    const double lsb = adc_model::kRefV / (1 << adc_model::kBits);
    v = std::clamp(v + noise, 0.0, adc_model::kRefV - lsb);
    return std::floor(v / lsb) * lsb;
}
}  // namespace

void WeatherModel::sample(double t, const Eigen::Vector3d& enu, const Eigen::Vector3d& accel_g,
                          double battery_load, std::array<SimAdcChannel, kAdcSignals>& ch) {
    Rng rng(rng_state_);
    rng_state_ = rng.next();
    WeatherTruth w = at(t, enu);
    // The battery sags with use: 0.5 V per hour at full load, 0.1 V idle.
    w.battery_v = p_.battery_v - (0.1 + 0.4 * std::clamp(battery_load, 0.0, 1.0)) * t / 3600.0;
    const double sd = 0.002;  // volts of pin noise
    const weather::TransferParams& tp = p_.transfer;
    auto set = [&](AdcSignal sig, double volts) {
        ch[static_cast<int>(sig)].setVolts(quantise(volts, sd * rng.normal()));
    };
    set(AdcSignal::Temperature, weather::temperatureVolts(w.temperature_c, tp));
    set(AdcSignal::Humidity, weather::humidityVolts(w.humidity_pct, w.temperature_c, tp));
    set(AdcSignal::Pressure, weather::pressureVolts(w.pressure_kpa, tp));
    set(AdcSignal::AccelX, weather::accelVolts(accel_g.x(), tp));
    set(AdcSignal::AccelY, weather::accelVolts(accel_g.y(), tp));
    set(AdcSignal::AccelZ, weather::accelVolts(accel_g.z(), tp));
    set(AdcSignal::Battery, weather::batteryVolts(w.battery_v, tp));
}

}  // namespace snomote::sim
