#pragma once
// The simulated weather package and accelerometer (thesis table 1) behind hal::AdcChannel.
//
// Volts at the ADC pin: the true weather through the inverse of the drivers' transfer
// functions (include/snomote/weather/transfer.h, the [adc] keys), with Gaussian pin noise,
// quantised to a 10-bit ADC on a 5 V reference (thesis table 1: Atmel 10-bit ADC).
// adc_model keeps only the ADC's reference and resolution.

#include <array>
#include <cstdint>

#include <Eigen/Core>

#include "snomote/hal/adc.h"
#include "snomote/weather/transfer.h"

namespace snomote::core {
struct Config;
}

namespace snomote::sim {

namespace adc_model {
constexpr double kRefV = 5.0;
constexpr int kBits = 10;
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
    double battery_v = 8.2;
    // The sensors' transfer functions ([adc] keys), inverted to make the pin volts: the same
    // functions the daemon's ADC driver applies, so the science log reads back the truth.
    weather::TransferParams transfer;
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
