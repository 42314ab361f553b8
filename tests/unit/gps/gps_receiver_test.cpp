// GpsReceiver over a scripted SerialPort: fixes, their age, "GPS lost", link loss and the
// per-tick read bound.
#include "snomote/gps/gps_receiver.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <string>

namespace snomote::gps {
namespace {

std::string nmea(const std::string& body) {
    uint8_t sum = 0;
    for (char c : body) sum ^= static_cast<uint8_t>(c);
    char tail[8];
    std::snprintf(tail, sizeof tail, "*%02X\r\n", sum);
    return "$" + body + tail;
}

std::string epoch(int sec) {
    char hms[16];
    std::snprintf(hms, sizeof hms, "0927%02d.00", sec);
    const std::string t(hms);
    return nmea("GNRMC," + t + ",A,5321.6802,N,00630.3372,W,0.5,90.0,280511,,,A") +
           nmea("GNGGA," + t + ",5321.6802,N,00630.3372,W,1,9,0.9,61.7,M,55.2,M,,") +
           nmea("GNGSA,A,3,10,07,05,02,29,04,08,13,22,,,,1.5,0.9,1.2");
}

class ScriptedPort final : public hal::SerialPort {
  public:
    long read(uint8_t* buf, size_t size) override {
        ++reads;
        if (down) return -1;
        if (data.empty()) return 0;
        const size_t n = std::min(size, data.size());
        for (size_t i = 0; i < n; ++i) {
            buf[i] = static_cast<uint8_t>(data.front());
            data.pop_front();
        }
        return static_cast<long>(n);
    }
    bool isOpen() const override { return !down; }
    void push(const std::string& s) { data.insert(data.end(), s.begin(), s.end()); }

    std::deque<char> data;
    bool down = false;
    int reads = 0;
};

constexpr int64_t kS = 1'000'000'000;

TEST(GpsReceiver, PublishesFixesWithAgeAndLostAfterSilence) {
    auto owned = std::make_unique<ScriptedPort>();
    ScriptedPort& port = *owned;
    GpsReceiverOptions o;
    o.lost_timeout_s = 2.0;
    o.parser.uere_m = 4.0;
    GpsReceiver gps(std::move(owned), o);
    EXPECT_TRUE(gps.lost(0)) << "never polled, never heard";
    gps.poll(10 * kS);
    EXPECT_FALSE(gps.lost(11 * kS)) << "the timeout counts from the first poll";
    EXPECT_TRUE(gps.lost(13 * kS));
    EXPECT_FALSE(gps.hasFix());
    EXPECT_TRUE(std::isinf(gps.fixAgeS(13 * kS)));

    port.push(epoch(0));
    EXPECT_EQ(gps.poll(20 * kS), 0u);
    port.push(epoch(1));
    EXPECT_EQ(gps.poll(21 * kS), 2u) << "epoch 0 at epoch 1's RMC, epoch 1 at its GSA";
    ASSERT_TRUE(gps.hasFix());
    const msg::GpsFix& f = gps.latestFix();
    EXPECT_EQ(f.mode, 3);
    EXPECT_EQ(f.satellites, 9);
    EXPECT_NEAR(f.sigma_north_m, 0.9 * 4.0 / std::sqrt(2.0), 1e-12);
    EXPECT_NEAR(f.sigma_up_m, 1.2 * 4.0, 1e-12);
    EXPECT_NEAR(f.speed_mps, 0.5 * 1852.0 / 3600.0, 1e-12);
    EXPECT_DOUBLE_EQ(gps.fixAgeS(21 * kS + kS / 2), 0.5);
    EXPECT_FALSE(gps.lost(22 * kS));
    EXPECT_EQ(gps.counters().lost_events, 0u) << "lost is only noticed by a poll";

    // Silence: lost once, counted once.
    gps.poll(23 * kS + 1);
    gps.poll(24 * kS);
    EXPECT_TRUE(gps.lost(24 * kS));
    EXPECT_EQ(gps.counters().lost_events, 1u);
    // Bytes that are not NMEA do not count as the GPS being back.
    port.push(std::string(200, '\x55'));
    gps.poll(25 * kS);
    EXPECT_TRUE(gps.lost(25 * kS));
    port.push(epoch(2));
    gps.poll(26 * kS);
    EXPECT_FALSE(gps.lost(26 * kS));
    EXPECT_DOUBLE_EQ(gps.latestFix().utc_time_of_day_s, 9 * 3600 + 27 * 60 + 2.0);
}

TEST(GpsReceiver, LinkDownDropsThePartialLineAndCountsTheReconnect) {
    auto owned = std::make_unique<ScriptedPort>();
    ScriptedPort& port = *owned;
    GpsReceiver gps(std::move(owned), GpsReceiverOptions{});
    const std::string e = epoch(0);
    port.push(e.substr(0, 30));
    gps.poll(kS);
    port.down = true;
    gps.poll(2 * kS);
    gps.poll(3 * kS);
    EXPECT_EQ(gps.counters().link_down_polls, 2u);
    port.down = false;
    port.push(e.substr(30));
    gps.poll(4 * kS);
    EXPECT_EQ(gps.counters().reconnects, 1u);
    // The first RMC was cut by the link loss; the GGA and GSA after it are whole.
    EXPECT_EQ(gps.parserCounters().sentences_ok, 2u);
}

TEST(GpsReceiver, ReadsAtMostTheConfiguredBytesPerTick) {
    auto owned = std::make_unique<ScriptedPort>();
    ScriptedPort& port = *owned;
    GpsReceiverOptions o;
    o.max_read_bytes_per_tick = 1000;
    GpsReceiver gps(std::move(owned), o);
    for (int s = 0; s < 50; ++s) port.push(epoch(s));
    const size_t total = port.data.size();
    gps.poll(kS);
    EXPECT_EQ(gps.counters().bytes, 1000u);
    while (!port.data.empty()) gps.poll(2 * kS);
    EXPECT_EQ(gps.counters().bytes, total);
    EXPECT_EQ(gps.parserCounters().sentences_ok, 150u);
    EXPECT_EQ(gps.parserCounters().fixes, 50u) << "every epoch, the first when the second began";
}

}  // namespace
}  // namespace snomote::gps
