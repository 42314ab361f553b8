// SocketCAN driver over a socketpair(AF_UNIX, SOCK_SEQPACKET) carrying struct can_frame, as
// the kernel's CAN_RAW socket delivers them (one frame per read).
#include "snomote/drivers/socket_can.h"

#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstring>

using namespace snomote::drivers;
using snomote::hal::CanFrame;

namespace {

struct Pair {
    int far = -1;
    std::unique_ptr<SocketCan> bus;
    explicit Pair(const std::vector<CanFilter>& filters = {}) {
        int fds[2];
        if (::socketpair(AF_UNIX, SOCK_SEQPACKET, 0, fds) != 0) return;
        far = fds[1];
        bus = SocketCan::fromFd(fds[0], filters);
    }
    ~Pair() {
        if (far >= 0) ::close(far);
    }
    void inject(canid_t id, std::initializer_list<uint8_t> data) const {
        can_frame f{};
        f.can_id = id;
        f.len = static_cast<uint8_t>(data.size());
        if (data.size() > 0) std::memcpy(f.data, data.begin(), data.size());
        ASSERT_EQ(::write(far, &f, sizeof f), static_cast<ssize_t>(sizeof f));
    }
    bool take(can_frame& f) const {
        return ::read(far, &f, sizeof f) == static_cast<ssize_t>(sizeof f);
    }
};

TEST(SocketCan, SendsAndReceivesFrames) {
    Pair p;
    ASSERT_TRUE(p.bus);
    CanFrame out;
    out.id = 0x123;
    out.len = 3;
    out.data[0] = 1, out.data[1] = 2, out.data[2] = 3;
    ASSERT_TRUE(p.bus->send(out));
    can_frame k{};
    ASSERT_TRUE(p.take(k));
    EXPECT_EQ(k.can_id, 0x123u);
    EXPECT_EQ(k.len, 3);
    EXPECT_EQ(k.data[2], 3);

    out.id = 0x1ABCDEF;
    out.extended = true;
    ASSERT_TRUE(p.bus->send(out));
    ASSERT_TRUE(p.take(k));
    EXPECT_EQ(k.can_id, 0x1ABCDEFu | CAN_EFF_FLAG);

    CanFrame in;
    EXPECT_FALSE(p.bus->receive(in)) << "non-blocking: nothing waiting";
    p.inject(0x181, {9, 8, 7, 6, 5, 4, 3, 2});
    p.inject(0x10000 | CAN_EFF_FLAG, {1});
    ASSERT_TRUE(p.bus->receive(in));
    EXPECT_EQ(in.id, 0x181u);
    EXPECT_FALSE(in.extended);
    EXPECT_EQ(in.len, 8);
    EXPECT_EQ(in.data[7], 2);
    ASSERT_TRUE(p.bus->receive(in));
    EXPECT_EQ(in.id, 0x10000u);
    EXPECT_TRUE(in.extended);
    EXPECT_FALSE(p.bus->receive(in));
    EXPECT_EQ(p.bus->counters().tx, 2u);
    EXPECT_EQ(p.bus->counters().rx, 2u);
}

TEST(SocketCan, FiltersFrames) {
    Pair p({{0x180, 0x7F0, false}});
    p.inject(0x181, {1});
    p.inject(0x200, {2});
    p.inject(0x18F, {3});
    p.inject(0x181 | CAN_EFF_FLAG, {4});
    p.inject(0x181 | CAN_RTR_FLAG, {});
    CanFrame in;
    ASSERT_TRUE(p.bus->receive(in));
    EXPECT_EQ(in.data[0], 1);
    ASSERT_TRUE(p.bus->receive(in));
    EXPECT_EQ(in.data[0], 3);
    EXPECT_FALSE(p.bus->receive(in));
    EXPECT_EQ(p.bus->counters().rx_filtered, 3u);
}

TEST(SocketCan, CountsErrorFramesAndBusOff) {
    Pair p;
    p.inject(CAN_ERR_FLAG | CAN_ERR_CRTL, {0, CAN_ERR_CRTL_RX_PASSIVE, 0, 0, 0, 0, 0, 0});
    p.inject(CAN_ERR_FLAG | CAN_ERR_BUSOFF, {0, 0, 0, 0, 0, 0, 0, 0});
    CanFrame in;
    EXPECT_FALSE(p.bus->receive(in)) << "error frames are not data";
    EXPECT_TRUE(p.bus->busOff());
    p.inject(CAN_ERR_FLAG | CAN_ERR_RESTARTED, {0, 0, 0, 0, 0, 0, 0, 0});
    p.inject(0x100, {5});
    ASSERT_TRUE(p.bus->receive(in));
    EXPECT_FALSE(p.bus->busOff());
    const CanCounters& c = p.bus->counters();
    EXPECT_EQ(c.error_frames, 3u);
    EXPECT_EQ(c.bus_off, 1u);
    EXPECT_EQ(c.restarts, 1u);
    EXPECT_EQ(c.controller_problems, 1u);
}

TEST(SocketCan, SurvivesShortRecordsAndAPeerThatLeft) {
    Pair p;
    const uint8_t junk[5] = {1, 2, 3, 4, 5};
    ASSERT_EQ(::write(p.far, junk, sizeof junk), 5);
    p.inject(0x100, {7});
    CanFrame in;
    ASSERT_TRUE(p.bus->receive(in));
    EXPECT_EQ(in.data[0], 7);
    EXPECT_EQ(p.bus->counters().rx_errors, 1u);
    ::close(p.far);
    p.far = -1;
    EXPECT_FALSE(p.bus->receive(in));
    CanFrame out;
    out.id = 1;
    EXPECT_FALSE(p.bus->send(out));
    EXPECT_EQ(p.bus->counters().tx_dropped, 1u);
}

TEST(SocketCan, SendCountsAFullQueue) {
    Pair p;
    CanFrame out;
    out.id = 0x701;
    out.len = 8;
    int sent = 0;
    while (p.bus->send(out) && sent < 100000) ++sent;  // nobody reads the far side
    EXPECT_LT(sent, 100000);
    EXPECT_EQ(p.bus->counters().tx_dropped, 1u);
}

TEST(SocketCan, OpenReportsAMissingInterface) {
    std::string err;
    EXPECT_FALSE(SocketCan::open("nocan7", {}, err));
    EXPECT_FALSE(err.empty());
}

TEST(CanSensorBoard, DecodesSamplesAndFeedsAdcChannels) {
    Pair p;
    CanSensorBoard board(0x181, 1000.0);  // 1 mV per count
    const uint16_t a[3] = {750, 4095, 0xFFFF};
    const bool sat[3] = {false, true, false};
    const uint16_t b[3] = {1, 2, 3};
    const bool none[3] = {false, false, false};
    ASSERT_TRUE(p.bus);
    // Through the bus, as the board would send them.
    for (const CanFrame& f : {CanSensorBoard::encode(0x181, 10, 0, a, sat),
                              CanSensorBoard::encode(0x181, 12, 3, b, none)}) {
        can_frame k{};
        k.can_id = f.id;
        k.len = f.len;
        std::memcpy(k.data, f.data, 8);
        ASSERT_EQ(::write(p.far, &k, sizeof k), static_cast<ssize_t>(sizeof k));
    }
    int64_t now = 5'000'000'000;
    CanFrame in;
    while (p.bus->receive(in)) EXPECT_TRUE(board.handle(in, now));
    EXPECT_EQ(board.frames(), 2u);
    EXPECT_EQ(board.sequenceGaps(), 1u) << "11 is missing";

    auto ch0 = board.channel(0, &now);
    auto ch1 = board.channel(1, &now);
    auto ch2 = board.channel(2, &now);
    auto ch5 = board.channel(5, &now);
    double v = 0;
    ASSERT_TRUE(ch0->readVolts(v));
    EXPECT_NEAR(v, 0.750, 1e-12);
    EXPECT_FALSE(ch0->lastAtRail());
    ASSERT_TRUE(ch1->readVolts(v));
    EXPECT_TRUE(ch1->lastAtRail()) << "the board flagged saturation";
    EXPECT_FALSE(ch2->readVolts(v)) << "absent on the board";
    ASSERT_TRUE(ch5->readVolts(v));
    EXPECT_NEAR(v, 0.003, 1e-12);
    now += 3'000'000'000;
    EXPECT_FALSE(ch0->readVolts(v)) << "stale after 2 s";

    CanFrame bad = CanSensorBoard::encode(0x181, 13, 62, b, none);
    EXPECT_FALSE(board.handle(bad, now));
    EXPECT_EQ(board.malformed(), 1u);
    CanFrame other = CanSensorBoard::encode(0x182, 13, 0, b, none);
    EXPECT_FALSE(board.handle(other, now));
    EXPECT_EQ(board.malformed(), 1u) << "another id is not malformed, just not ours";
}

TEST(Heartbeat, RoundTripsAndRejectsCorruption) {
    Heartbeat hb;
    hb.state = Heartbeat::kFailsafe;
    hb.counter = 200;
    hb.motor_duty = -0.4321;
    hb.steering_deg = 12.34;
    hb.failsafe_causes = 0x5;
    CanFrame f = encodeHeartbeat(0x701, hb);
    EXPECT_EQ(f.id, 0x701u);
    EXPECT_EQ(f.len, 8);
    Heartbeat back;
    ASSERT_TRUE(decodeHeartbeat(f, back));
    EXPECT_EQ(back.state, Heartbeat::kFailsafe);
    EXPECT_EQ(back.counter, 200);
    EXPECT_NEAR(back.motor_duty, -0.4321, 1e-4);
    EXPECT_NEAR(back.steering_deg, 12.34, 1e-2);
    EXPECT_EQ(back.failsafe_causes, 0x5);
    f.data[0] = Heartbeat::kArmed;
    EXPECT_FALSE(decodeHeartbeat(f, back));
}

}  // namespace
