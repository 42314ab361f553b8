// TermiosSerialPort and GpsReceiver against a pseudo-terminal pair, as the rover's rfcomm tty:
// the port opens a symlink (like /dev/rfcomm0) to the pty's slave; the test writes NMEA on the
// master, splits sentences across reads, then closes the master (the Bluetooth link drops) and
// opens a new pair behind the same symlink (the link comes back).
#include "snomote/gps/termios_serial_port.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>

#include "snomote/core/config.h"
#include "snomote/gps/gps_receiver.h"

namespace snomote::gps {
namespace {

namespace fs = std::filesystem;

std::string nmea(const std::string& body) {
    uint8_t sum = 0;
    for (char c : body) sum ^= static_cast<uint8_t>(c);
    char tail[8];
    std::snprintf(tail, sizeof tail, "*%02X\r\n", sum);
    return "$" + body + tail;
}

int64_t nowNs() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

void sleepMs(int ms) {
    std::this_thread::sleep_for(std::chrono::milliseconds(ms));
}

// A pty pair whose slave is reachable through `link`.
class Pty {
  public:
    explicit Pty(const fs::path& link) : link_(link) { open(); }
    ~Pty() { close(); }
    void open() {
        int slave = -1;
        char name[256] = {};
        ASSERT_EQ(openpty(&master_, &slave, name, nullptr, nullptr), 0);
        ::close(slave);  // the port under test opens it by name
        fs::remove(link_);
        fs::create_symlink(name, link_);
    }
    void close() {
        if (master_ >= 0) ::close(master_);
        master_ = -1;
    }
    void write(const std::string& s) {
        ASSERT_EQ(::write(master_, s.data(), s.size()), static_cast<ssize_t>(s.size()));
    }

  private:
    fs::path link_;
    int master_ = -1;
};

class PtyTest : public ::testing::Test {
  protected:
    void SetUp() override {
        char tmpl[] = "/tmp/snomote-gps-XXXXXX";
        ASSERT_NE(mkdtemp(tmpl), nullptr);
        dir_ = tmpl;
        link_ = dir_ / "rfcomm0";
    }
    void TearDown() override { fs::remove_all(dir_); }
    TermiosSerialPortOptions options() const {
        TermiosSerialPortOptions o;
        o.device = link_.string();
        o.baud = 115200;
        o.reopen_initial_s = 0.005;
        o.reopen_max_s = 0.04;
        return o;
    }
    fs::path dir_, link_;
};

const std::string kGga = nmea("GPGGA,092750.000,5321.6802,N,00630.3372,W,1,8,1.03,61.7,M,55.2,M,,");

TEST_F(PtyTest, OpensRawNonBlockingAtTheConfiguredBaud) {
    Pty pty(link_);
    TermiosSerialPort port(options());
    uint8_t buf[64];
    EXPECT_EQ(port.read(buf, sizeof buf), 0) << "opened, nothing waiting, did not block";
    ASSERT_TRUE(port.isOpen()) << port.lastError();
    // Check the line discipline through a second descriptor on the same tty.
    const int fd = ::open(link_.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK);
    ASSERT_GE(fd, 0);
    termios tio{};
    ASSERT_EQ(tcgetattr(fd, &tio), 0);
    ::close(fd);
    EXPECT_EQ(cfgetispeed(&tio), static_cast<speed_t>(B115200));
    EXPECT_EQ(tio.c_lflag & (ICANON | ECHO | ISIG), 0u) << "raw mode";
    EXPECT_EQ(tio.c_iflag & (ICRNL | IXON), 0u) << "no CR translation or flow control";
    EXPECT_EQ(tio.c_cflag & CSIZE, static_cast<tcflag_t>(CS8));
    // Data flows through unchanged (no CR/LF translation).
    pty.write("ab\r\ncd");
    sleepMs(5);
    long n = 0;
    for (int i = 0; i < 100 && n == 0; ++i, sleepMs(2)) n = port.read(buf, sizeof buf);
    ASSERT_EQ(n, 6);
    EXPECT_EQ(std::string(reinterpret_cast<char*>(buf), 6), "ab\r\ncd");
}

TEST_F(PtyTest, MissingDeviceRetriesWithBackoffWithoutBlocking) {
    TermiosSerialPort port(options());
    uint8_t buf[16];
    const int64_t t0 = nowNs();
    EXPECT_EQ(port.read(buf, sizeof buf), -1);
    EXPECT_FALSE(port.isOpen());
    EXPECT_EQ(port.counters().open_failures, 1u);
    EXPECT_NE(std::string(port.lastError()).find("rfcomm0: No such file"), std::string::npos)
        << port.lastError();
    // Within the back-off delay no new attempt is made.
    EXPECT_EQ(port.read(buf, sizeof buf), -1);
    EXPECT_EQ(port.counters().open_failures, 1u);
    // The delay doubles up to the maximum.
    for (int i = 0; i < 30; ++i, sleepMs(3)) port.read(buf, sizeof buf);
    EXPECT_GT(port.counters().open_failures, 2u);
    EXPECT_DOUBLE_EQ(port.backoffS(), 0.04);
    EXPECT_LT(static_cast<double>(nowNs() - t0) * 1e-9, 30.0) << "never blocked for long";
    // The device appears: the next attempt after the delay opens it.
    Pty pty(link_);
    for (int i = 0; i < 200 && !port.isOpen(); ++i, sleepMs(2)) port.read(buf, sizeof buf);
    EXPECT_TRUE(port.isOpen());
    EXPECT_EQ(port.counters().opens, 1u);
}

TEST_F(PtyTest, ReceiverAssemblesSentencesSplitAcrossReadsAndReconnects) {
    auto pty = std::make_unique<Pty>(link_);
    auto owned = std::make_unique<TermiosSerialPort>(options());
    TermiosSerialPort& port = *owned;
    GpsReceiverOptions ro;
    ro.lost_timeout_s = 60.0;
    GpsReceiver gps(std::move(owned), ro);
    gps.poll(nowNs());
    ASSERT_TRUE(port.isOpen()) << port.lastError();

    // A sentence in three pieces, each read on its own.
    pty->write(kGga.substr(0, 10));
    for (int i = 0; i < 50 && port.counters().bytes < 10; ++i, sleepMs(2)) gps.poll(nowNs());
    ASSERT_EQ(port.counters().bytes, 10u);
    EXPECT_EQ(gps.parserCounters().sentences_ok, 0u);
    pty->write(kGga.substr(10, 30));
    for (int i = 0; i < 50 && port.counters().bytes < 40; ++i, sleepMs(2)) gps.poll(nowNs());
    EXPECT_EQ(gps.parserCounters().sentences_ok, 0u);
    pty->write(kGga.substr(40));
    for (int i = 0; i < 50 && gps.parserCounters().sentences_ok < 1; ++i, sleepMs(2))
        gps.poll(nowNs());
    ASSERT_EQ(gps.parserCounters().sentences_ok, 1u);
    EXPECT_EQ(gps.parser().current().mode, 3);
    EXPECT_FALSE(gps.lost(nowNs()));

    // The link drops in the middle of a sentence.
    pty->write(kGga.substr(0, 25));
    for (int i = 0; i < 50 && port.counters().bytes < kGga.size() + 25; ++i, sleepMs(2))
        gps.poll(nowNs());
    pty->close();
    for (int i = 0; i < 50 && port.isOpen(); ++i, sleepMs(2)) gps.poll(nowNs());
    EXPECT_FALSE(port.isOpen());
    EXPECT_EQ(port.counters().read_errors + port.counters().eofs, 1u);
    EXPECT_GT(gps.counters().link_down_polls, 0u);

    // A new connection behind the same name; the half sentence from before must not be spliced
    // with the rest of one from the new connection.
    pty = std::make_unique<Pty>(link_);
    for (int i = 0; i < 200 && !port.isOpen(); ++i, sleepMs(2)) gps.poll(nowNs());
    ASSERT_TRUE(port.isOpen()) << port.lastError();
    EXPECT_EQ(port.counters().opens, 2u);
    EXPECT_EQ(gps.counters().reconnects, 1u);
    pty->write(kGga.substr(25));
    pty->write(kGga);
    for (int i = 0; i < 100 && gps.parserCounters().sentences_ok < 2; ++i, sleepMs(2))
        gps.poll(nowNs());
    EXPECT_EQ(gps.parserCounters().sentences_ok, 2u);
    EXPECT_EQ(port.backoffS(), 0.005) << "data flowed: back-off reset";
}

TEST(GpsReceiverConfig, FromConfigOnAMissingDeviceIsLostNotBroken) {
    core::Config cfg;
    cfg.gps.device = "/nonexistent/snomote-gps-tty";
    cfg.gps.lost_timeout_s = 0.5;
    auto gps = GpsReceiver::fromConfig(cfg);
    ASSERT_NE(gps, nullptr);
    gps->poll(1'000'000'000);
    EXPECT_FALSE(gps->port().isOpen());
    EXPECT_FALSE(gps->lost(1'200'000'000));
    EXPECT_TRUE(gps->lost(1'600'000'000));
    EXPECT_FALSE(gps->hasFix());
    cfg.gps.lost_timeout_s = 1.0;
    gps->applyReload(cfg);
    EXPECT_FALSE(gps->lost(1'600'000'000));
    cfg.gps.baud = 12345;
    EXPECT_EQ(GpsReceiver::fromConfig(cfg), nullptr) << "not a termios rate";
}

}  // namespace
}  // namespace snomote::gps
