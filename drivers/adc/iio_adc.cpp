#include "snomote/drivers/iio_adc.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include "snomote/core/config.h"

namespace snomote::drivers {
namespace {

// Reads a whole small attribute; false when absent or unreadable.
bool readText(const std::string& path, std::string& out) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return false;
    char buf[64];
    const ssize_t n = ::read(fd, buf, sizeof buf - 1);
    ::close(fd);
    if (n <= 0) return false;
    out.assign(buf, static_cast<size_t>(n));
    return true;
}

bool parseDouble(const std::string& s, double& v) {
    char* end = nullptr;
    v = std::strtod(s.c_str(), &end);
    if (end == s.c_str() || !std::isfinite(v)) return false;
    while (*end == '\n' || *end == ' ') ++end;
    return *end == '\0';
}

// Per-channel attribute first, then the shared one; `found` false when neither exists.
bool channelAttribute(const std::string& dir, int channel, const char* name, double& v, bool& found,
                      std::string& error) {
    std::string text;
    std::string path = dir + "/in_voltage" + std::to_string(channel) + "_" + name;
    found = readText(path, text);
    if (!found) {
        path = dir + "/in_voltage_" + name;
        found = readText(path, text);
    }
    if (found && !parseDouble(text, v)) {
        error = path + ": not a number";
        return false;
    }
    return true;
}

}  // namespace

std::unique_ptr<IioAdcChannel> IioAdcChannel::open(const std::string& dir, int channel, int bits,
                                                   std::string& error) {
    std::unique_ptr<IioAdcChannel> adc(new IioAdcChannel);
    const std::string raw = dir + "/in_voltage" + std::to_string(channel) + "_raw";
    adc->fd_ = ::open(raw.c_str(), O_RDONLY | O_CLOEXEC);
    if (adc->fd_ < 0) {
        error = raw + ": " + std::strerror(errno);
        return nullptr;
    }
    bool found = false;
    if (!channelAttribute(dir, channel, "scale", adc->scale_mv_, found, error)) return nullptr;
    if (!found) {
        error = dir + "/in_voltage_scale: missing (no in_voltage" + std::to_string(channel) +
                "_scale either)";
        return nullptr;
    }
    if (adc->scale_mv_ <= 0.0) {
        error = dir + ": in_voltage scale must be positive";
        return nullptr;
    }
    if (!channelAttribute(dir, channel, "offset", adc->offset_, found, error)) return nullptr;
    if (!found) adc->offset_ = 0.0;
    adc->max_raw_ = (int64_t{1} << bits) - 1;
    return adc;
}

IioAdcChannel::~IioAdcChannel() {
    if (fd_ >= 0) ::close(fd_);
}

bool IioAdcChannel::readVolts(double& volts) {
    char buf[32];
    const ssize_t n = ::pread(fd_, buf, sizeof buf - 1, 0);
    if (n <= 0) {
        ++read_errors_;
        return false;
    }
    buf[n] = '\0';
    char* end = nullptr;
    errno = 0;
    const long long raw = std::strtoll(buf, &end, 10);
    if (end == buf || errno != 0 || (*end != '\n' && *end != '\0')) {
        ++read_errors_;
        return false;
    }
    last_raw_ = raw;
    at_rail_ = raw <= 0 || raw >= max_raw_;
    volts = weather::rawToVolts(raw, scale_mv_, offset_);
    return true;
}

WeatherSensors::WeatherSensors(const weather::TransferParams& params, double rate_hz)
    : params_(params), period_ns_(static_cast<int64_t>(std::llround(1e9 / rate_hz))) {}

void WeatherSensors::attach(weather::Channel c, std::unique_ptr<hal::AdcChannel> adc) {
    adc_[c] = std::move(adc);
}

std::unique_ptr<WeatherSensors> WeatherSensors::create(const core::Config& cfg,
                                                       std::string& error) {
    auto s =
        std::make_unique<WeatherSensors>(weather::transferParamsFromConfig(cfg), cfg.adc.rate_hz);
    const int64_t channels[weather::kChannelCount] = {
        cfg.adc.temperature_channel, cfg.adc.humidity_channel, cfg.adc.pressure_channel,
        cfg.adc.accel_x_channel,     cfg.adc.accel_y_channel,  cfg.adc.accel_z_channel,
        cfg.adc.battery_channel};
    for (int c = 0; c < weather::kChannelCount; ++c) {
        if (channels[c] < 0) continue;
        auto adc = IioAdcChannel::open(cfg.adc.iio_dir, static_cast<int>(channels[c]),
                                       static_cast<int>(cfg.adc.bits), error);
        if (!adc) return nullptr;
        s->attach(static_cast<weather::Channel>(c), std::move(adc));
    }
    return s;
}

bool WeatherSensors::poll(int64_t now_ns, msg::WeatherSample& out) {
    if (next_ns_ != INT64_MIN && now_ns < next_ns_) return false;
    // Keep the phase unless we fell a whole period behind (then restart from now).
    next_ns_ = (next_ns_ == INT64_MIN || now_ns - next_ns_ >= period_ns_) ? now_ns + period_ns_
                                                                          : next_ns_ + period_ns_;
    weather::ChannelVolts v;
    for (int c = 0; c < weather::kChannelCount; ++c) {
        if (!adc_[c]) continue;
        v.present[c] = true;
        v.ok[c] = adc_[c]->readVolts(v.volts[c]);
        if (!v.ok[c]) ++read_errors_;
        v.at_rail[c] = v.ok[c] && adc_[c]->lastAtRail();
    }
    weather::convert(v, params_, out);
    out.time_ns = now_ns;
    ++samples_;
    return true;
}

}  // namespace snomote::drivers
