#include "snomote/drivers/sysfs_pwm.h"

#include <fcntl.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "snomote/core/log.h"

namespace snomote::drivers {
namespace {
constexpr const char* kLog = "pwm";
constexpr int kPollMs = 10;

std::string errnoText() {
    return std::strerror(errno);
}

// Reads a small sysfs attribute; "" on error.
std::string readAttribute(const std::string& path) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return "";
    char buf[64];
    const ssize_t n = ::read(fd, buf, sizeof buf - 1);
    ::close(fd);
    if (n <= 0) return "";
    buf[n] = '\0';
    std::string s(buf);
    while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
    return s;
}

uint64_t parseNumber(const std::string& s) {
    char* end = nullptr;
    const unsigned long long v = std::strtoull(s.c_str(), &end, 10);
    return end == s.c_str() ? 0 : v;
}

// Writes a whole attribute (start-up only), truncating so a regular file reads back the same.
bool writeAttribute(const std::string& path, const char* text) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_TRUNC | O_CLOEXEC);
    if (fd < 0) return false;
    const auto len = static_cast<ssize_t>(std::strlen(text));
    const bool ok = ::write(fd, text, static_cast<size_t>(len)) == len;
    const int saved = errno;
    ::close(fd);
    errno = saved;
    return ok;
}

void sleepMs(int ms) {
    timespec ts{ms / 1000, static_cast<long>(ms % 1000) * 1000000L};
    while (nanosleep(&ts, &ts) != 0 && errno == EINTR) {
    }
}
}  // namespace

std::unique_ptr<SysfsPwm> SysfsPwm::open(const SysfsPwmOptions& o, std::string& error) {
    const std::string chip_dir = o.sysfs_dir + "/pwmchip" + std::to_string(o.chip);
    const std::string dir = chip_dir + "/pwm" + std::to_string(o.channel);
    if (::access(chip_dir.c_str(), F_OK) != 0) {
        error = chip_dir + ": " + errnoText() + " (no such PWM chip)";
        return nullptr;
    }
    if (::access((dir + "/duty_cycle").c_str(), F_OK) != 0) {
        const std::string number = std::to_string(o.channel);
        // EBUSY: exported already (by us before a restart, or by a race with udev): fine.
        if (!writeAttribute(chip_dir + "/export", number.c_str()) && errno != EBUSY) {
            error = chip_dir + "/export: " + errnoText();
            return nullptr;
        }
    }
    // The kernel creates pwmM/ at once, but udev may change its owner a little later, so wait
    // until the files open for writing rather than until they exist.
    std::unique_ptr<SysfsPwm> pwm(new SysfsPwm);
    pwm->dir_ = dir;
    for (int waited_ms = 0;; waited_ms += kPollMs) {
        if (pwm->period_fd_ < 0)
            pwm->period_fd_ = ::open((dir + "/period").c_str(), O_WRONLY | O_CLOEXEC);
        if (pwm->duty_fd_ < 0)
            pwm->duty_fd_ = ::open((dir + "/duty_cycle").c_str(), O_WRONLY | O_CLOEXEC);
        if (pwm->enable_fd_ < 0)
            pwm->enable_fd_ = ::open((dir + "/enable").c_str(), O_WRONLY | O_CLOEXEC);
        if (pwm->period_fd_ >= 0 && pwm->duty_fd_ >= 0 && pwm->enable_fd_ >= 0) break;
        if (waited_ms >= o.export_timeout_ms) {
            error = dir + ": period, duty_cycle or enable not writable after " +
                    std::to_string(o.export_timeout_ms) + " ms: " + errnoText();
            return nullptr;
        }
        sleepMs(kPollMs);
    }
    pwm->period_ns_ = static_cast<uint32_t>(parseNumber(readAttribute(dir + "/period")));
    pwm->duty_ns_ = static_cast<uint32_t>(parseNumber(readAttribute(dir + "/duty_cycle")));
    pwm->enabled_ = readAttribute(dir + "/enable") == "1";
    pwm->period_len_ = 64;  // unknown: truncate on the first write
    pwm->duty_len_ = 64;
    pwm->enable_len_ = 64;

    // Polarity can only change while disabled; drivers without polarity support lack the file.
    const std::string polarity_path = dir + "/polarity";
    const char* want = o.inversed ? "inversed" : "normal";
    const std::string have = readAttribute(polarity_path);
    if (::access(polarity_path.c_str(), F_OK) == 0 && have != want) {
        if (pwm->enabled_ && !pwm->setEnabled(false)) {
            error = dir + "/enable: cannot disable to change the polarity";
            return nullptr;
        }
        if (!writeAttribute(polarity_path, want)) {
            error = polarity_path + ": cannot write '" + want + "': " + errnoText();
            return nullptr;
        }
    } else if (o.inversed && ::access(polarity_path.c_str(), F_OK) != 0) {
        error = dir + ": inversed polarity requested but the driver has no polarity file";
        return nullptr;
    }
    SNOMOTE_INFO(kLog, "%s: period %u ns, duty %u ns, %s", dir.c_str(), pwm->period_ns_,
                 pwm->duty_ns_, pwm->enabled_ ? "enabled" : "disabled");
    return pwm;
}

SysfsPwm::~SysfsPwm() {
    for (int fd : {period_fd_, duty_fd_, enable_fd_})
        if (fd >= 0) ::close(fd);
}

// One pwrite at offset 0 (sysfs takes each write whole). A regular file standing in for sysfs
// in tests would keep the tail of a longer earlier value, so truncate when the text shrinks;
// on sysfs that truncate is a no-op and it only happens when the digit count drops.
bool SysfsPwm::writeNumber(int fd, int& last_len, uint64_t value) {
    char buf[24];
    int len = 0;
    char digits[24];
    do {
        digits[len++] = static_cast<char>('0' + value % 10);
        value /= 10;
    } while (value != 0);
    for (int i = 0; i < len; ++i) buf[i] = digits[len - 1 - i];
    buf[len++] = '\n';
    if (::pwrite(fd, buf, static_cast<size_t>(len), 0) != len) {
        ++write_errors_;
        return false;
    }
    if (len < last_len && ::ftruncate(fd, len) != 0) {
        // sysfs attributes may refuse a truncate; the value was taken, so this is no error.
    }
    last_len = len;
    return true;
}

bool SysfsPwm::setPeriodNs(uint32_t period_ns) {
    if (period_ns == period_ns_) return true;
    if (duty_ns_ != 0) {
        if (!writeNumber(duty_fd_, duty_len_, 0)) return false;
        duty_ns_ = 0;
    }
    if (!writeNumber(period_fd_, period_len_, period_ns)) return false;
    period_ns_ = period_ns;
    return true;
}

bool SysfsPwm::setDutyNs(uint32_t duty_ns) {
    if (duty_ns > period_ns_ || (period_ns_ == 0 && duty_ns != 0)) {
        ++refusals_;
        return false;
    }
    if (!writeNumber(duty_fd_, duty_len_, duty_ns)) return false;
    duty_ns_ = duty_ns;
    return true;
}

bool SysfsPwm::setEnabled(bool enabled) {
    if (!writeNumber(enable_fd_, enable_len_, enabled ? 1 : 0)) return false;
    enabled_ = enabled;
    return true;
}

}  // namespace snomote::drivers
