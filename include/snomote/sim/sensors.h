#pragma once
// The simulated weather package and accelerometer (thesis table 1) behind hal::AdcChannel.
//
// Volts at the ADC pin. PROVISIONAL mapping, defined here and only here, until the drivers
// branch lands the real transfer functions (which the simulator will then invert):
//   temperature   V = 0.500 + 0.010 * T[degC]            (10 mV/degC, 0.5 V at 0 degC)
//   humidity      V = 0.800 + 0.031 * RH[%]              (0.8 V at 0 %, 3.9 V at 100 %)
//   pressure      V = 0.045 * P[kPa] - 0.475             (4.475 V at 110 kPa)
//   accel x/y/z   V = 1.500 + 0.300 * a[g]               (1.5 V at 0 g, 300 mV/g)
//   battery       V = V_battery / 4                       (resistor divider)
// Each reading adds Gaussian noise and is quantised to a 10-bit ADC on a 5 V reference
// (thesis table 1: Atmel 10-bit ADC), clipped to 0..5 V.

#include <array>
#include <cstdint>

#include <Eigen/Core>

#include "snomote/hal/adc.h"

namespace snomote::core {
struct Config;
}

namespace snomote::sim {

namespace adc_model {
constexpr double kRefV = 5.0;
constexpr int kBits = 10;
inline double temperatureVolts(double c) { return 0.500 + 0.010 * c; }
inline double humidityVolts(double pct) { return 0.800 + 0.031 * pct; }
inline double pressureVolts(double kpa) { return 0.045 * kpa - 0.475; }
inline double accelVolts(double g) { return 1.500 + 0.300 * g; }
inline double batteryVolts(double v) { return v / 4.0; }
inline double voltsToTemperature(double v) { return (v - 0.500) / 0.010; }
inline double voltsToHumidity(double v) { return (v - 0.800) / 0.031; }
inline double voltsToPressure(double v) { return (v + 0.475) / 0.045; }
inline double voltsToAccel(double v) { return (v - 1.500) / 0.300; }
inline double voltsToBattery(double v) { return 4.0 * v; }
}  // namespace adc_model

enum class AdcSignal : int { Temperature = 0, Humidity, Pressure, AccelX, AccelY, AccelZ, Battery };
constexpr int kAdcSignals = 7;

// One channel: returns the volts the world last set (quantised and noisy).
class SimAdcChannel final : public hal::AdcChannel {
public:
    bool readVolts(double& volts) override {
        if (failing_) return false;
        volts = volts_;
        return true;
    }
    void setVolts(double v) { volts_ = v; }
    double volts() const { return volts_; }
    void setFailing(bool failing) { failing_ = failing; }  // tests: a read error

private:
    double volts_ = 0.0;
    bool failing_ = false;
};

struct WeatherParams {
    uint64_t seed = 1;
    double temperature_c = -5.0;  // at the base camp, t = 0
    double pressure_kpa = 95.0;
    double humidity_pct = 80.0;
    double battery_v = 12.6;
    static WeatherParams fromConfig(const core::Config& cfg);
};

// True weather at a place and time: lapse rate 6.5 K/km and a barometric scale height of
// 8.4 km with height, smooth horizontal gradients and slow drifts (fronts over hours).
struct WeatherTruth {
    double temperature_c = 0.0, pressure_kpa = 0.0, humidity_pct = 0.0, battery_v = 0.0;
};

class WeatherModel {
public:
    explicit WeatherModel(const WeatherParams& p);
    WeatherTruth at(double time_s, const Eigen::Vector3d& enu) const;
    // Updates the ADC channels from the weather at the rover and its specific force.
    void sample(double time_s, const Eigen::Vector3d& enu, const Eigen::Vector3d& accel_g,
                double battery_load, std::array<SimAdcChannel, kAdcSignals>& channels);

private:
    WeatherParams p_;
    double gx_, gy_, phase_[3];
    uint64_t rng_state_;
};

}  // namespace snomote::sim
