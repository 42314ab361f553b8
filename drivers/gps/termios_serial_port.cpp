#include "snomote/gps/termios_serial_port.h"

#include <fcntl.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>

#include "snomote/core/clock.h"
#include "snomote/core/log.h"

namespace snomote::gps {

TermiosSerialPort::TermiosSerialPort(const TermiosSerialPortOptions& options, core::Clock* clock)
    : options_(options), clock_(clock), backoff_s_(options.reopen_initial_s) {}

TermiosSerialPort::~TermiosSerialPort() {
    close();
}

unsigned TermiosSerialPort::baudConstant(int baud) {
    switch (baud) {
        case 1200:
            return B1200;
        case 2400:
            return B2400;
        case 4800:
            return B4800;
        case 9600:
            return B9600;
        case 19200:
            return B19200;
        case 38400:
            return B38400;
        case 57600:
            return B57600;
        case 115200:
            return B115200;
        case 230400:
            return B230400;
        case 460800:
            return B460800;
        case 921600:
            return B921600;
        default:
            return 0;
    }
}

int64_t TermiosSerialPort::nowNs() const {
    if (clock_ != nullptr) return clock_->nowNs();
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

bool TermiosSerialPort::open() {
    if (fd_ >= 0) return true;
    const speed_t speed = baudConstant(options_.baud);
    if (speed == 0) {
        std::snprintf(last_error_, sizeof last_error_, "unsupported baud rate %d", options_.baud);
        ++counters_.open_failures;
        scheduleReopen();
        return false;
    }
    const int fd = ::open(options_.device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        setError("", errno);
        ++counters_.open_failures;
        SNOMOTE_LOG_EVERY(60.0, Warning, "gps", "cannot open %s; retrying", last_error_);
        scheduleReopen();
        return false;
    }
    termios tio{};
    if (tcgetattr(fd, &tio) != 0) {
        setError("not a tty: ", errno);
        ::close(fd);
        ++counters_.open_failures;
        scheduleReopen();
        return false;
    }
    cfmakeraw(&tio);
    tio.c_cflag |= CLOCAL | CREAD;
    tio.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | CRTSCTS);
    // VMIN=1 so that "no data" is EAGAIN (O_NONBLOCK) and a 0 return really is EOF/hang-up.
    tio.c_cc[VMIN] = 1;
    tio.c_cc[VTIME] = 0;
    cfsetispeed(&tio, speed);
    cfsetospeed(&tio, speed);
    if (tcsetattr(fd, TCSANOW, &tio) != 0) {
        setError("tcsetattr: ", errno);
        ::close(fd);
        ++counters_.open_failures;
        scheduleReopen();
        return false;
    }
    fd_ = fd;
    ++counters_.opens;
    last_error_[0] = '\0';
    SNOMOTE_INFO("gps", "opened %s at %d baud", options_.device.c_str(), options_.baud);
    return true;
}

void TermiosSerialPort::setError(const char* what, int err) {
    char buf[96];
    // GNU strerror_r returns the message (maybe not in buf); no allocation either way.
    const char* msg = strerror_r(err, buf, sizeof buf);
    std::snprintf(last_error_, sizeof last_error_, "%s: %s%s", options_.device.c_str(), what, msg);
}

void TermiosSerialPort::close() {
    if (fd_ < 0) return;
    ::close(fd_);
    fd_ = -1;
}

void TermiosSerialPort::scheduleReopen() {
    next_open_ns_ = nowNs() + static_cast<int64_t>(backoff_s_ * 1e9);
    backoff_s_ = std::min(backoff_s_ * 2.0, options_.reopen_max_s);
}

long TermiosSerialPort::read(uint8_t* buf, size_t size) {
    if (fd_ < 0) {
        if (nowNs() < next_open_ns_ || !open()) return -1;
    }
    const ssize_t n = ::read(fd_, buf, size);
    if (n > 0) {
        counters_.bytes += static_cast<uint64_t>(n);
        backoff_s_ = options_.reopen_initial_s;  // the link works: next loss retries quickly
        return static_cast<long>(n);
    }
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) return 0;
    if (n == 0) {
        ++counters_.eofs;
        std::snprintf(last_error_, sizeof last_error_, "%s: hang-up", options_.device.c_str());
    } else {
        ++counters_.read_errors;
        setError("", errno);
    }
    // Not per tick: only when the link drops, which then waits at least the back-off delay.
    SNOMOTE_WARN("gps", "%s; closing, reopening in %.3g s", last_error_, backoff_s_);
    close();
    scheduleReopen();
    return -1;
}

}  // namespace snomote::gps
