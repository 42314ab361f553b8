#pragma once
// hal::SerialPort on a Linux tty through termios: raw 8N1, the configured baud, non-blocking.
//
// Made for a Bluetooth SPP link (/dev/rfcomm0) that comes and goes: a read error, EOF or
// hang-up closes the port, and later read() calls reopen it with exponential back-off (the
// delay doubles from `reopen_initial_s` up to `reopen_max_s`, and resets once data flows).
// Neither open() nor read() ever blocks: the device is opened with O_NONBLOCK (an rfcomm tty
// then does not wait for the Bluetooth connection) and VMIN=1/VTIME=0 makes an empty read
// return EAGAIN, which tells "no data yet" from EOF.

#include <cstdint>
#include <string>

#include "snomote/hal/serial.h"

namespace snomote::core {
class Clock;
}

namespace snomote::gps {

struct SerialCounters {
    uint64_t opens = 0;          // successful opens
    uint64_t open_failures = 0;  // failed open attempts (missing device, tcsetattr, ...)
    uint64_t read_errors = 0;    // read() errors other than EAGAIN (EIO when the peer hung up)
    uint64_t eofs = 0;           // read() returned 0 (hang-up)
    uint64_t bytes = 0;
};

struct TermiosSerialPortOptions {
    std::string device = "/dev/rfcomm0";
    int baud = 9600;
    double reopen_initial_s = 0.5;
    double reopen_max_s = 30.0;
};

class TermiosSerialPort final : public hal::SerialPort {
  public:
    // Does not open the device: the first read() does. `clock` (borrowed, may be null for
    // CLOCK_MONOTONIC) times the back-off.
    explicit TermiosSerialPort(const TermiosSerialPortOptions& options,
                               core::Clock* clock = nullptr);
    ~TermiosSerialPort() override;
    TermiosSerialPort(const TermiosSerialPort&) = delete;
    TermiosSerialPort& operator=(const TermiosSerialPort&) = delete;

    // hal::SerialPort. read() returns the bytes read, 0 when none are waiting, or -1 when the
    // port is closed (an open attempt is made first when its back-off delay has passed).
    long read(uint8_t* buf, size_t size) override;
    bool isOpen() const override { return fd_ >= 0; }

    // Tries to open now, ignoring the back-off. Returns true when the port is open.
    bool open();
    void close();

    // The termios speed constant for `baud`, or 0 when it is not a standard rate.
    static unsigned baudConstant(int baud);

    const SerialCounters& counters() const { return counters_; }
    // The delay before the next open attempt (s).
    double backoffS() const { return backoff_s_; }
    // The last open or read failure ("" after a successful open).
    const char* lastError() const { return last_error_; }

  private:
    int64_t nowNs() const;
    void scheduleReopen();
    void setError(const char* what, int err);

    TermiosSerialPortOptions options_;
    core::Clock* clock_;
    int fd_ = -1;
    double backoff_s_;
    int64_t next_open_ns_ = 0;
    SerialCounters counters_;
    char last_error_[160] = {};  // fixed: failures repeat every back-off, and must not allocate
};

}  // namespace snomote::gps
