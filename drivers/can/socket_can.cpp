#include "snomote/drivers/socket_can.h"

#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

namespace snomote::drivers {
namespace {

void setNonBlocking(int fd) {
    const int flags = ::fcntl(fd, F_GETFL);
    if (flags >= 0) ::fcntl(fd, F_SETFL, flags | O_NONBLOCK);
}

int16_t toInt16(double v, double scale) {
    if (!std::isfinite(v)) return 0;
    return static_cast<int16_t>(std::clamp(std::lround(v * scale), -32767L, 32767L));
}

}  // namespace

std::unique_ptr<SocketCan> SocketCan::open(const std::string& interface,
                                           const std::vector<CanFilter>& filters,
                                           std::string& error) {
    const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (fd < 0) {
        error = std::string("CAN_RAW socket: ") + std::strerror(errno);
        return nullptr;
    }
    auto fail = [&](const std::string& what) {
        error = "can " + interface + ": " + what + ": " + std::strerror(errno);
        ::close(fd);
        return nullptr;
    };
    if (interface.size() >= IFNAMSIZ) {
        errno = ENAMETOOLONG;
        return fail("interface name");
    }
    ifreq ifr{};
    std::memcpy(ifr.ifr_name, interface.c_str(), interface.size());
    if (::ioctl(fd, SIOCGIFINDEX, &ifr) < 0) return fail("no such interface");
    if (!filters.empty()) {
        std::vector<can_filter> kf;
        for (const CanFilter& f : filters)
            kf.push_back(
                {f.id | (f.extended ? CAN_EFF_FLAG : 0u), f.mask | CAN_EFF_FLAG | CAN_RTR_FLAG});
        if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, kf.data(),
                         static_cast<socklen_t>(kf.size() * sizeof(can_filter))) < 0)
            return fail("CAN_RAW_FILTER");
    }
    const can_err_mask_t err_mask = CAN_ERR_MASK;
    if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask) < 0)
        return fail("CAN_RAW_ERR_FILTER");
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0) return fail("bind");
    return std::unique_ptr<SocketCan>(new SocketCan(fd, filters));
}

std::unique_ptr<SocketCan> SocketCan::fromFd(int fd, const std::vector<CanFilter>& filters) {
    setNonBlocking(fd);
    return std::unique_ptr<SocketCan>(new SocketCan(fd, filters));
}

SocketCan::~SocketCan() {
    if (fd_ >= 0) ::close(fd_);
}

bool SocketCan::passes(uint32_t id, bool extended) const {
    if (filters_.empty()) return true;
    for (const CanFilter& f : filters_)
        if (f.extended == extended && (id & f.mask) == (f.id & f.mask)) return true;
    return false;
}

bool SocketCan::send(const hal::CanFrame& f) {
    can_frame k{};
    k.can_id = f.extended ? ((f.id & CAN_EFF_MASK) | CAN_EFF_FLAG) : (f.id & CAN_SFF_MASK);
    k.len = std::min<uint8_t>(f.len, CAN_MAX_DLEN);
    std::memcpy(k.data, f.data, k.len);
    // MSG_NOSIGNAL: a vanished peer (socketpair) must be an error, not SIGPIPE.
    if (::send(fd_, &k, sizeof k, MSG_NOSIGNAL) != static_cast<ssize_t>(sizeof k)) {
        ++counters_.tx_dropped;
        return false;
    }
    ++counters_.tx;
    return true;
}

bool SocketCan::receive(hal::CanFrame& out) {
    for (;;) {
        can_frame k{};
        const ssize_t n = ::read(fd_, &k, sizeof k);
        if (n < 0) {
            if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) ++counters_.rx_errors;
            return false;
        }
        if (n != static_cast<ssize_t>(sizeof k) || k.len > CAN_MAX_DLEN) {
            ++counters_.rx_errors;  // EOF (peer gone) or a short record
            if (n == 0) return false;
            continue;
        }
        if (k.can_id & CAN_ERR_FLAG) {
            ++counters_.error_frames;
            if (k.can_id & CAN_ERR_BUSOFF) {
                ++counters_.bus_off;
                bus_off_ = true;
            }
            if (k.can_id & CAN_ERR_RESTARTED) {
                ++counters_.restarts;
                bus_off_ = false;
            }
            if (k.can_id & CAN_ERR_CRTL) ++counters_.controller_problems;
            continue;
        }
        if (k.can_id & CAN_RTR_FLAG) {
            ++counters_.rx_filtered;  // nobody on this bus asks us for data
            continue;
        }
        const bool extended = k.can_id & CAN_EFF_FLAG;
        const uint32_t id = extended ? (k.can_id & CAN_EFF_MASK) : (k.can_id & CAN_SFF_MASK);
        if (!passes(id, extended)) {
            ++counters_.rx_filtered;
            continue;
        }
        // Any frame means the bus carries traffic again.
        bus_off_ = false;
        out.id = id;
        out.extended = extended;
        out.len = k.len;
        std::memset(out.data, 0, sizeof out.data);
        std::memcpy(out.data, k.data, k.len);
        ++counters_.rx;
        return true;
    }
}

CanSensorBoard::CanSensorBoard(uint32_t board_id, double uv_per_count, int64_t stale_ns)
    : id_(board_id), uv_per_count_(uv_per_count), stale_ns_(stale_ns) {}

bool CanSensorBoard::handle(const hal::CanFrame& f, int64_t now_ns) {
    if (f.extended || f.id != id_) return false;
    if (f.len != 8 || f.data[1] > kMaxChannels - 3) {
        ++malformed_;
        return false;
    }
    const uint8_t seq = f.data[0];
    if (have_seq_ && seq != static_cast<uint8_t>(last_seq_ + 1)) ++gaps_;
    have_seq_ = true;
    last_seq_ = seq;
    for (int i = 0; i < 3; ++i) {
        const auto v = static_cast<uint16_t>(f.data[2 + 2 * i] | (f.data[3 + 2 * i] << 8));
        if ((v & 0x7FFF) == 0x7FFF) continue;  // channel absent on the board
        Slot& s = slots_[f.data[1] + i];
        s.time_ns = now_ns;
        s.code = v & 0x7FFF;
        s.saturated = v & 0x8000;
    }
    ++frames_;
    return true;
}

bool CanSensorBoard::latest(int channel, int64_t now_ns, double& volts, bool& at_rail) const {
    if (channel < 0 || channel >= kMaxChannels) return false;
    const Slot& s = slots_[channel];
    if (s.time_ns < 0 || now_ns - s.time_ns > stale_ns_) return false;
    volts = static_cast<double>(s.code) * uv_per_count_ * 1e-6;
    at_rail = s.saturated;
    return true;
}

namespace {
class BoardChannel final : public hal::AdcChannel {
  public:
    BoardChannel(const CanSensorBoard& board, int channel, const int64_t* now_ns)
        : board_(board), channel_(channel), now_ns_(now_ns) {}
    bool readVolts(double& volts) override {
        bool rail = false;
        if (!board_.latest(channel_, *now_ns_, volts, rail)) return false;
        at_rail_ = rail;
        return true;
    }
    bool lastAtRail() const override { return at_rail_; }

  private:
    const CanSensorBoard& board_;
    int channel_;
    const int64_t* now_ns_;
    bool at_rail_ = false;
};
}  // namespace

std::unique_ptr<hal::AdcChannel> CanSensorBoard::channel(int channel, const int64_t* now_ns) {
    return std::make_unique<BoardChannel>(*this, channel, now_ns);
}

hal::CanFrame CanSensorBoard::encode(uint32_t board_id, uint8_t sequence, uint8_t first,
                                     const uint16_t codes[3], const bool saturated[3]) {
    hal::CanFrame f;
    f.id = board_id;
    f.len = 8;
    f.data[0] = sequence;
    f.data[1] = first;
    for (int i = 0; i < 3; ++i) {
        // Codes are 0..0x7FFE: 0xFFFF (all ones, saturated or not) means "absent".
        const uint16_t v = codes[i] == 0xFFFF
                               ? 0xFFFF
                               : static_cast<uint16_t>(std::min<uint16_t>(codes[i], 0x7FFE) |
                                                       (saturated[i] ? 0x8000 : 0));
        f.data[2 + 2 * i] = static_cast<uint8_t>(v & 0xFF);
        f.data[3 + 2 * i] = static_cast<uint8_t>(v >> 8);
    }
    return f;
}

hal::CanFrame encodeHeartbeat(uint32_t id, const Heartbeat& hb) {
    hal::CanFrame f;
    f.id = id;
    f.len = 8;
    f.data[0] = hb.state;
    f.data[1] = hb.counter;
    const int16_t duty = toInt16(hb.motor_duty, 10000.0);
    const int16_t steer = toInt16(hb.steering_deg, 100.0);
    f.data[2] = static_cast<uint8_t>(static_cast<uint16_t>(duty) & 0xFF);
    f.data[3] = static_cast<uint8_t>(static_cast<uint16_t>(duty) >> 8);
    f.data[4] = static_cast<uint8_t>(static_cast<uint16_t>(steer) & 0xFF);
    f.data[5] = static_cast<uint8_t>(static_cast<uint16_t>(steer) >> 8);
    f.data[6] = hb.failsafe_causes;
    f.data[7] = static_cast<uint8_t>(hb.state ^ hb.counter ^ 0xA5);  // cheap integrity check
    return f;
}

bool decodeHeartbeat(const hal::CanFrame& f, Heartbeat& hb) {
    if (f.len != 8 || f.data[7] != static_cast<uint8_t>(f.data[0] ^ f.data[1] ^ 0xA5)) return false;
    hb.state = f.data[0];
    hb.counter = f.data[1];
    hb.motor_duty = static_cast<int16_t>(f.data[2] | (f.data[3] << 8)) / 10000.0;
    hb.steering_deg = static_cast<int16_t>(f.data[4] | (f.data[5] << 8)) / 100.0;
    hb.failsafe_causes = f.data[6];
    return true;
}

}  // namespace snomote::drivers
