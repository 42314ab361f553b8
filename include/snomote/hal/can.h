#pragma once
// A CAN bus (remote sensor board and the heartbeat frame). Implemented by drivers/can
// (SocketCAN CAN_RAW) and by a socketpair in tests.

#include <cstdint>

namespace snomote::hal {

struct CanFrame {
    uint32_t id = 0;  // 11- or 29-bit identifier, without flags
    bool extended = false;
    uint8_t len = 0;  // 0..8
    uint8_t data[8] = {};
};

class CanBus {
public:
    virtual ~CanBus() = default;
    // Non-blocking send; false when the frame could not be queued (counted).
    virtual bool send(const CanFrame& frame) = 0;
    // Non-blocking receive; false when no frame is waiting.
    virtual bool receive(CanFrame& frame) = 0;
};

}  // namespace snomote::hal
