#pragma once
// A byte stream to a device (the Bluetooth GPS on /dev/rfcomm0, or a simulator pty).

#include <cstddef>
#include <cstdint>

namespace snomote::hal {

class SerialPort {
public:
    virtual ~SerialPort() = default;
    // Non-blocking read of up to `size` bytes into `buf`.
    // Returns the number of bytes read (0 when none are waiting), or -1 when the link is down
    // (not open, read error, EOF, hang-up); the implementation then reopens it with back-off
    // on later calls without blocking.
    virtual long read(uint8_t* buf, size_t size) = 0;
    virtual bool isOpen() const = 0;
};

}  // namespace snomote::hal
