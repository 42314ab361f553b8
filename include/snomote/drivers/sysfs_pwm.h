#pragma once
// A PWM channel through Linux sysfs (Documentation/driver-api/pwm.rst):
//   <sysfs_dir>/pwmchipN/export          write M to create pwmM/
//   <sysfs_dir>/pwmchipN/pwmM/{period,duty_cycle,enable,polarity}
// The base directory comes from the config, so tests and the simulator point it at a
// temporary directory laid out the same way.

#include <cstdint>
#include <memory>
#include <string>

#include "snomote/hal/pwm.h"

namespace snomote::drivers {

struct SysfsPwmOptions {
    std::string sysfs_dir = "/sys/class/pwm";
    int chip = 0;
    int channel = 0;
    int export_timeout_ms = 1000;  // wait this long for pwmM/ to appear (udev may chown it late)
    bool inversed = false;         // polarity written while the channel is disabled
};

class SysfsPwm final : public hal::PwmChannel {
  public:
    // Exports the channel (an "already exported" EBUSY is fine), waits for its files to become
    // writable, sets the polarity (disabling the output first if it must) and reads back the
    // current period, duty and enable state. It does not otherwise change the output: the
    // caller decides what neutral is. Returns nullptr with a message in `error` on failure.
    static std::unique_ptr<SysfsPwm> open(const SysfsPwmOptions& options, std::string& error);
    ~SysfsPwm() override;
    SysfsPwm(const SysfsPwm&) = delete;
    SysfsPwm& operator=(const SysfsPwm&) = delete;

    // Writes duty 0 first (the kernel rejects a period below the duty), then the period; the
    // duty stays 0 afterwards. No write when the period is unchanged.
    bool setPeriodNs(uint32_t period_ns) override;
    // Hot path: one pwrite to the duty file kept open; never logs. Refuses (false, counted in
    // refusals()) a duty above the period or any duty while the period is 0.
    bool setDutyNs(uint32_t duty_ns) override;
    bool setEnabled(bool enabled) override;
    uint32_t periodNs() const override { return period_ns_; }
    uint32_t dutyNs() const override { return duty_ns_; }
    bool enabled() const override { return enabled_; }
    uint64_t writeErrors() const override { return write_errors_; }
    uint64_t refusals() const { return refusals_; }
    const std::string& path() const { return dir_; }

  private:
    SysfsPwm() = default;
    bool writeNumber(int fd, int& last_len, uint64_t value);

    std::string dir_;
    int period_fd_ = -1, duty_fd_ = -1, enable_fd_ = -1;
    int period_len_ = 0, duty_len_ = 0, enable_len_ = 0;
    uint32_t period_ns_ = 0, duty_ns_ = 0;
    bool enabled_ = false;
    uint64_t write_errors_ = 0, refusals_ = 0;
};

}  // namespace snomote::drivers
