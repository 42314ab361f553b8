#pragma once
// SocketCAN (CAN_RAW) bus, the remote sensor board's sample frames and the heartbeat frame.
// Frame layouts: drivers/can/README.md.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "snomote/hal/adc.h"
#include "snomote/hal/can.h"

namespace snomote::drivers {

struct CanFilter {
    uint32_t id = 0;
    uint32_t mask = 0x7FF;  // bits of the id that must match
    bool extended = false;
};

struct CanCounters {
    uint64_t tx = 0, tx_dropped = 0;  // dropped: queue full (ENOBUFS/EAGAIN) or interface down
    uint64_t rx = 0, rx_filtered = 0, rx_errors = 0;
    uint64_t error_frames = 0;         // every CAN_ERR_FLAG frame
    uint64_t bus_off = 0;              // CAN_ERR_BUSOFF: the controller left the bus
    uint64_t restarts = 0;             // CAN_ERR_RESTARTED: recovered from bus-off (restart-ms)
    uint64_t controller_problems = 0;  // CAN_ERR_CRTL: error-passive, warnings, overflows
};

class SocketCan final : public hal::CanBus {
  public:
    // Opens a CAN_RAW socket on `interface`, non-blocking, with the filters (none = receive
    // everything) and every error class subscribed. nullptr with a message on failure.
    static std::unique_ptr<SocketCan> open(const std::string& interface,
                                           const std::vector<CanFilter>& filters,
                                           std::string& error);
    // Adopts a connected fd carrying struct can_frame records (a socketpair in tests); sets it
    // non-blocking. The filters run in user space here (on a real socket the kernel applies
    // them too).
    static std::unique_ptr<SocketCan> fromFd(int fd, const std::vector<CanFilter>& filters);
    ~SocketCan() override;
    SocketCan(const SocketCan&) = delete;
    SocketCan& operator=(const SocketCan&) = delete;

    // Hot path: one write; false (counted) when the frame could not be queued.
    bool send(const hal::CanFrame& frame) override;
    // Hot path: returns the next data frame that passes the filters; error frames met on the
    // way are counted and skipped. False when nothing is waiting. Never blocks, never logs.
    bool receive(hal::CanFrame& frame) override;
    const CanCounters& counters() const { return counters_; }
    // True between a bus-off error frame and the next restarted frame.
    bool busOff() const { return bus_off_; }

  private:
    SocketCan(int fd, std::vector<CanFilter> filters) : fd_(fd), filters_(std::move(filters)) {}
    bool passes(uint32_t id, bool extended) const;

    int fd_;
    std::vector<CanFilter> filters_;
    CanCounters counters_;
    bool bus_off_ = false;
};

// The remote sensor board (README "Sensor board frame"): frames with id `board_id` carry three
// 15-bit ADC codes each, from channel `first` onward. Keeps the latest value of up to
// kMaxChannels channels.
class CanSensorBoard {
  public:
    static constexpr int kMaxChannels = 64;
    CanSensorBoard(uint32_t board_id, double uv_per_count, int64_t stale_ns = 2'000'000'000);

    // Feeds one received frame; false when it is not a sensor board frame (or is malformed,
    // counted). Sequence gaps are counted.
    bool handle(const hal::CanFrame& frame, int64_t now_ns);
    // Latest reading of `channel`: false when none arrived within stale_ns of `now_ns`.
    bool latest(int channel, int64_t now_ns, double& volts, bool& at_rail) const;
    uint64_t frames() const { return frames_; }
    uint64_t malformed() const { return malformed_; }
    uint64_t sequenceGaps() const { return gaps_; }

    // An hal::AdcChannel view of one channel (the WeatherSensors take it like an IIO one).
    // `now_ns` points at the loop's current time; the board must outlive the view.
    std::unique_ptr<hal::AdcChannel> channel(int channel, const int64_t* now_ns);

    // Encodes a board frame (for tests and the simulator).
    static hal::CanFrame encode(uint32_t board_id, uint8_t sequence, uint8_t first,
                                const uint16_t codes[3], const bool saturated[3]);

  private:
    struct Slot {
        int64_t time_ns = -1;
        uint16_t code = 0;
        bool saturated = false;
    };
    uint32_t id_;
    double uv_per_count_;
    int64_t stale_ns_;
    Slot slots_[kMaxChannels];
    bool have_seq_ = false;
    uint8_t last_seq_ = 0;
    uint64_t frames_ = 0, malformed_ = 0, gaps_ = 0;
};

// The heartbeat frame the loop sends every tick (README "Heartbeat frame").
struct Heartbeat {
    enum State : uint8_t { kDisarmed = 0, kArmed = 1, kFailsafe = 2, kStopped = 3, kEStop = 4 };
    uint8_t state = kDisarmed;
    uint8_t counter = 0;          // +1 every frame, wraps
    double motor_duty = 0.0;      // applied, -1..1
    double steering_deg = 0.0;    // applied
    uint8_t failsafe_causes = 0;  // FailsafeDecision::active
};
hal::CanFrame encodeHeartbeat(uint32_t id, const Heartbeat& hb);
bool decodeHeartbeat(const hal::CanFrame& frame, Heartbeat& hb);

}  // namespace snomote::drivers
