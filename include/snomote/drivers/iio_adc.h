#pragma once
// ADC channels through Linux IIO sysfs (Documentation/ABI/testing/sysfs-bus-iio):
//   <iio_dir>/in_voltageN_raw, in_voltageN_scale or in_voltage_scale (mV per count),
//   in_voltageN_offset or in_voltage_offset (counts, optional)
// and the weather sensor package read from them at a configured rate.

#include <cstdint>
#include <memory>
#include <string>

#include "snomote/hal/adc.h"
#include "snomote/msg/weather.h"
#include "snomote/weather/transfer.h"

namespace snomote::core {
struct Config;
}

namespace snomote::drivers {

class IioAdcChannel final : public hal::AdcChannel {
  public:
    // Opens in_voltageN_raw (kept open) and reads the scale and offset once. `bits` sets the
    // rails (raw 0 and 2^bits - 1). Returns nullptr with a message in `error`.
    static std::unique_ptr<IioAdcChannel> open(const std::string& iio_dir, int channel, int bits,
                                               std::string& error);
    ~IioAdcChannel() override;
    IioAdcChannel(const IioAdcChannel&) = delete;
    IioAdcChannel& operator=(const IioAdcChannel&) = delete;

    // One pread of the raw file. False (counted) on a read error or an unparseable value.
    bool readVolts(double& volts) override;
    bool lastAtRail() const override { return at_rail_; }
    // The raw count of the last successful read.
    int64_t lastRaw() const { return last_raw_; }
    double scaleMv() const { return scale_mv_; }
    double offset() const { return offset_; }
    uint64_t readErrors() const { return read_errors_; }

  private:
    IioAdcChannel() = default;
    int fd_ = -1;
    double scale_mv_ = 1.0;
    double offset_ = 0.0;
    int64_t max_raw_ = 1023;
    int64_t last_raw_ = 0;
    bool at_rail_ = false;
    uint64_t read_errors_ = 0;
};

// The sensor package: one optional AdcChannel per weather::Channel, sampled at rate_hz and
// converted by weather::convert (readings at a rail or out of range are flagged, not dropped).
class WeatherSensors {
  public:
    WeatherSensors(const weather::TransferParams& params, double rate_hz);
    // Gives channel `c` its ADC (nullptr = not wired).
    void attach(weather::Channel c, std::unique_ptr<hal::AdcChannel> adc);
    // Opens every channel the [adc] keys name (channel >= 0) on cfg.adc.iio_dir. Returns
    // nullptr with a message naming the file when one cannot be opened.
    static std::unique_ptr<WeatherSensors> create(const core::Config& cfg, std::string& error);

    // Hot path, once per tick: when a sample is due, reads every channel into `out` and
    // returns true; otherwise returns false and leaves `out` alone. No allocation, no log
    // (read errors are counted).
    bool poll(int64_t now_ns, msg::WeatherSample& out);
    uint64_t samples() const { return samples_; }
    uint64_t readErrors() const { return read_errors_; }

  private:
    weather::TransferParams params_;
    int64_t period_ns_;
    int64_t next_ns_ = INT64_MIN;
    std::unique_ptr<hal::AdcChannel> adc_[weather::kChannelCount];
    uint64_t samples_ = 0;
    uint64_t read_errors_ = 0;
};

}  // namespace snomote::drivers
