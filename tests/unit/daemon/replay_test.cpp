// The replay sources of snomoted --replay (src/daemon/replay.*) on hand-written datasets:
// delivery by time, and torn, truncated and corrupt files skipped and counted, never fatal.
#include "replay.h"

#include <sys/stat.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "daemon.h"
#include "snomote/core/clock.h"
#include "snomote/core/config.h"

using namespace snomote;
using namespace snomote::daemon::replay;

namespace {

class TempDir {
public:
    TempDir() {
        char tmpl[] = "/tmp/snomote-replay-test-XXXXXX";
        path_ = mkdtemp(tmpl);
    }
    ~TempDir() { std::system(("rm -rf " + path_).c_str()); }
    std::string file(const std::string& name) const { return path_ + "/" + name; }
    const std::string& path() const { return path_; }

private:
    std::string path_;
};

void writeFile(const std::string& path, const std::string& text) {
    std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
}

const char* kYaml = "%YAML:1.0\n---\nformat: snomote-dataset-1\nsource: recorded\n";

TEST(ReplayDatasetTest, MissingDirectoryOrWrongFormatIsAClearError) {
    std::string error;
    EXPECT_EQ(Dataset::open("/nonexistent/snomote-dataset", error), nullptr);
    EXPECT_NE(error.find("dataset.yaml: missing"), std::string::npos) << error;

    TempDir dir;
    writeFile(dir.file("dataset.yaml"), "%YAML:1.0\n---\nformat: something-else\n");
    error.clear();
    EXPECT_EQ(Dataset::open(dir.path(), error), nullptr);
    EXPECT_NE(error.find("snomote-dataset-1"), std::string::npos) << error;

    // A YAML file torn in the middle of a mapping.
    writeFile(dir.file("dataset.yaml"), "%YAML:1.0\n---\nformat: \"snomote-data");
    error.clear();
    EXPECT_EQ(Dataset::open(dir.path(), error), nullptr);
    EXPECT_FALSE(error.empty());

    // The right format but nothing to play.
    writeFile(dir.file("dataset.yaml"), kYaml);
    error.clear();
    EXPECT_EQ(Dataset::open(dir.path(), error), nullptr);
    EXPECT_NE(error.find("no usable rows"), std::string::npos) << error;
}

TEST(ReplayDatasetTest, TornAndCorruptRowsAreSkippedAndCounted) {
    TempDir dir;
    writeFile(dir.file("dataset.yaml"), kYaml);
    writeFile(dir.file("nmea.csv"),
              "receive_time_ns,sentence\n"
              "1000,$GPGGA,a,b*00\n"
              "not-a-time,$GPRMC*00\n"
              "3000,$GPRMC,c*11\n"
              "2000,$GPGSA*22\n"  // back in time: skipped
              "4000,$GPGST,torn");  // no newline: torn by a power cut
    writeFile(dir.file("adc.csv"),
              "time_ns,temperature_v,humidity_v,pressure_v,accel_x_v,accel_y_v,accel_z_v,battery_v\n"
              "1500,0.45,2.0,4.0,1.5,1.5,1.8,2.7\n"
              "2500,0.46,,4.0,1.5,1.5,1.8,2.7\n"  // humidity read failed: empty field
              "3500,0.47,2.0,4.0\n"               // too few fields
              "4500,0.48,2.0,4.0,1.5,1.5,1.8,2.");
    std::string error;
    DatasetPtr d = Dataset::open(dir.path(), error);
    ASSERT_NE(d, nullptr) << error;
    EXPECT_EQ(d->stats().nmea.rows, 2u);
    EXPECT_EQ(d->stats().nmea.skipped, 3u);
    EXPECT_EQ(d->stats().adc.rows, 2u);
    EXPECT_EQ(d->stats().adc.skipped, 2u);
    EXPECT_FALSE(d->stats().frames.present);
    EXPECT_EQ(d->firstTimeNs(), 1000);
    EXPECT_EQ(d->lastTimeNs(), 3000);
    EXPECT_NE(d->summary().find("skipped"), std::string::npos);

    core::SimClock clock(0);
    ReplaySerialPort port(d, clock);
    uint8_t buf[64];
    EXPECT_EQ(port.read(buf, sizeof buf), 0);  // nothing received yet
    clock.sleepUntilNs(1000);
    // Each row comes back with CR LF, split across small reads.
    const std::string first = "$GPGGA,a,b*00\r\n";
    std::string got;
    long n;
    while ((n = port.read(buf, 4)) > 0) got.append(reinterpret_cast<char*>(buf), static_cast<size_t>(n));
    EXPECT_EQ(got, first);
    clock.sleepUntilNs(5000);
    n = port.read(buf, sizeof buf);
    EXPECT_EQ(std::string(reinterpret_cast<char*>(buf), static_cast<size_t>(n)), "$GPRMC,c*11\r\n");
    EXPECT_TRUE(port.finished());
    EXPECT_EQ(port.read(buf, sizeof buf), 0);

    core::SimClock c2(0);
    ReplayAdcChannel temp(d, 0, c2), hum(d, 1, c2);
    double v = -1.0;
    EXPECT_FALSE(temp.readVolts(v));  // before the first row
    c2.sleepUntilNs(2000);
    ASSERT_TRUE(temp.readVolts(v));
    EXPECT_DOUBLE_EQ(v, 0.45);
    ASSERT_TRUE(hum.readVolts(v));
    EXPECT_DOUBLE_EQ(v, 2.0);
    c2.sleepUntilNs(9000);  // the newest row holds
    ASSERT_TRUE(temp.readVolts(v));
    EXPECT_DOUBLE_EQ(v, 0.46);
    v = -1.0;
    EXPECT_FALSE(hum.readVolts(v));  // the failed reading stays a failed reading
    EXPECT_EQ(v, -1.0);
}

TEST(ReplayDatasetTest, ChunksBeyondATruncatedLogAreSkipped) {
    TempDir dir;
    writeFile(dir.file("dataset.yaml"), kYaml);
    writeFile(dir.file("nmea.log"), "$GPGGA*00\r\n$GPRMC*0");  // cut short
    writeFile(dir.file("nmea_chunks.csv"),
              "receive_time_ns,offset,length\n10,0,11\n20,11,11\n");
    std::string error;
    DatasetPtr d = Dataset::open(dir.path(), error);
    ASSERT_NE(d, nullptr) << error;
    EXPECT_EQ(d->stats().nmea.rows, 1u);
    EXPECT_EQ(d->stats().nmea.skipped, 1u);
    core::SimClock clock(100);
    ReplaySerialPort port(d, clock);
    uint8_t buf[64];
    const long n = port.read(buf, sizeof buf);
    EXPECT_EQ(std::string(reinterpret_cast<char*>(buf), static_cast<size_t>(n)), "$GPGGA*00\r\n");
}

TEST(ReplayDatasetTest, CameraDeliversTheNewestFrameAndCountsUnreadableOnes) {
    TempDir dir;
    writeFile(dir.file("dataset.yaml"), kYaml);
    ::mkdir(dir.file("frames").c_str(), 0755);
    cv::Mat a(24, 32, CV_8U, cv::Scalar(10)), b(24, 32, CV_8U, cv::Scalar(200));
    ASSERT_TRUE(cv::imwrite(dir.file("frames/000000.png"), a));
    ASSERT_TRUE(cv::imwrite(dir.file("frames/000001.png"), b));
    writeFile(dir.file("frames/000002.png"), "\x89PNG\r\n\x1a\n truncated");
    writeFile(dir.file("frames.csv"),
              "index,capture_time_ns,file\n"
              "0,100,frames/000000.png\n"
              "1,200,frames/000001.png\n"
              "2,300,frames/000002.png\n"
              "3,400,frames/missing.png\n"
              "4,500,frames/000000.png\n");
    std::string error;
    DatasetPtr d = Dataset::open(dir.path(), error);
    ASSERT_NE(d, nullptr) << error;
    core::SimClock clock(0);
    ReplayCamera cam(d, clock);
    cv::Mat gray(12, 16, CV_8U);  // half size: frames are resized to it
    int64_t t = 0;
    EXPECT_FALSE(cam.grab(gray, t));
    clock.sleepUntilNs(250);  // frames 0 and 1 are due: 0 is superseded
    ASSERT_TRUE(cam.grab(gray, t));
    EXPECT_EQ(t, 200);
    EXPECT_EQ(gray.size(), cv::Size(16, 12));
    EXPECT_EQ(gray.at<uint8_t>(5, 5), 200);
    EXPECT_EQ(cam.framesDropped(), 1u);
    EXPECT_FALSE(cam.grab(gray, t));  // nothing new
    clock.sleepUntilNs(300);
    EXPECT_FALSE(cam.grab(gray, t));  // corrupt file
    clock.sleepUntilNs(400);
    EXPECT_FALSE(cam.grab(gray, t));  // missing file
    EXPECT_EQ(cam.framesCorrupt(), 2u);
    clock.sleepUntilNs(500);
    ASSERT_TRUE(cam.grab(gray, t));
    EXPECT_EQ(gray.at<uint8_t>(5, 5), 10);
    EXPECT_EQ(cam.framesDelivered(), 2u);
    EXPECT_EQ(cam.framesDropped(), 3u);
}

TEST(ReplayDatasetTest, MotionDecodesThePwmOutputsThroughTheCalibration) {
    TempDir dir;
    writeFile(dir.file("dataset.yaml"), kYaml);
    writeFile(dir.file("actuators.csv"),
              "time_ns,motor_period_ns,motor_duty_ns,motor_enabled,motor_forward,"
              "servo_period_ns,servo_duty_ns,servo_enabled\n"
              "0,50000,0,1,1,20000000,1500000,1\n"
              "100,50000,25000,1,1,20000000,2000000,1\n"
              "200,50000,25000,0,1,20000000,1250000,1\n"
              "300,50000,25000,1,x,20000000,1250000,1\n");
    std::string error;
    DatasetPtr d = Dataset::open(dir.path(), error);
    ASSERT_NE(d, nullptr) << error;
    EXPECT_EQ(d->stats().actuators.rows, 3u);
    EXPECT_EQ(d->stats().actuators.skipped, 1u);
    core::Config cfg;
    cfg.control.speed_at_full_duty_mps = 1.0;
    cfg.control.duty_deadband = 0.0;
    cfg.control.wheelbase_m = 0.5;
    cfg.servo.min_pulse_us = 1000;
    cfg.servo.max_pulse_us = 2000;
    cfg.servo.trim_us = 0;
    cfg.servo.max_angle_deg = 30;
    ReplayMotion m(d, cfg);
    msg::DriveCommand c;
    EXPECT_TRUE(m.commandAt(50, c));
    EXPECT_DOUBLE_EQ(c.speed_mps, 0.0);
    EXPECT_DOUBLE_EQ(c.steering_deg, 0.0);
    EXPECT_TRUE(m.commandAt(150, c));
    EXPECT_DOUBLE_EQ(c.speed_mps, 0.5);
    EXPECT_DOUBLE_EQ(c.steering_deg, 30.0);  // full left
    EXPECT_NEAR(c.yaw_rate_rps, 0.5 * std::tan(30.0 * M_PI / 180.0) / 0.5, 1e-12);
    EXPECT_TRUE(m.commandAt(250, c));
    EXPECT_DOUBLE_EQ(c.speed_mps, 0.0);  // motor disabled: coasting
    EXPECT_DOUBLE_EQ(c.steering_deg, -15.0);
}

TEST(ReplayDaemonTest, ReplayWithTheSimulatorEnabledIsRefused) {
    TempDir dir;
    writeFile(dir.file("dataset.yaml"), kYaml);
    writeFile(dir.file("adc.csv"), "time_ns,a,b,c,d,e,f,g\n0,1,1,1,1,1,1,1\n");
    core::Config cfg;
    cfg.sim.enabled = true;
    daemon::Options opt;
    opt.replay_dir = dir.path();
    daemon::SignalFlags flags;
    daemon::Daemon d(cfg, opt, flags);
    EXPECT_EQ(d.start(), daemon::kExitConfig);

    cfg.sim.enabled = false;
    opt.replay_dir = dir.file("nonexistent");
    daemon::Daemon d2(cfg, opt, flags);
    EXPECT_EQ(d2.start(), daemon::kExitConfig);
}

}  // namespace
