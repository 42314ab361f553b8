// Hardware in the loop: `snomote-sim serve` runs the world in real time behind a GPS pty, a
// fake PWM/IIO sysfs tree and an MJPEG camera; the real snomoted drives it through its real
// NMEA, sysfs PWM and IIO ADC drivers. Checks: the MJPEG stream decodes with the capture
// module's client, the daemon parsed fixes from the pty, armed and drove the rover toward the
// goal, logged weather that matches the simulated fields, and left the outputs neutral.
// No timing assertions: only generous timeouts (the machine may be slow and loaded).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "snomote/capture/mjpeg_stream.h"
#include "snomote/core/clock.h"
#include "support/process.h"

using namespace snomote;
using namespace snomote::test;

namespace {

const std::string kBin = std::string(SNOMOTE_BINARY_DIR) + "/bin/";

long long leadingNumber(const std::string& s) { return s.empty() ? -1 : std::atoll(s.c_str()); }

struct TruthRow {
    long long mono_ns;
    double east, north, motor_duty, temperature_c, pressure_kpa, humidity_pct;
};

std::vector<TruthRow> readTruth(const std::string& path) {
    std::vector<TruthRow> rows;
    for (const std::vector<std::string>& f : csvRows(path)) {
        if (f.size() != 15) continue;
        rows.push_back({std::atoll(f[0].c_str()), std::atof(f[2].c_str()), std::atof(f[3].c_str()),
                        std::atof(f[10].c_str()), std::atof(f[12].c_str()), std::atof(f[13].c_str()),
                        std::atof(f[14].c_str())});
    }
    return rows;
}

TEST(HilTest, SnomotedDrivesTheServedWorldThroughItsRealDrivers) {
    TempDir dir("snomote-hil-test");
    ASSERT_FALSE(dir.path().empty());
    const std::string root = dir.file("root");
    // config/sim.toml (the rolling-hills mission) with small frames, so streaming stays cheap.
    std::string cfg = readFile(std::string(SNOMOTE_SOURCE_DIR) + "/config/sim.toml");
    ASSERT_FALSE(cfg.empty());
    cfg = patchToml(cfg, "sim", "camera_width_px", "160");
    cfg = patchToml(cfg, "sim", "camera_height_px", "120");
    cfg = patchToml(cfg, "sim", "camera_fx_px", "140.0");
    cfg = patchToml(cfg, "sim", "camera_fy_px", "140.0");
    cfg = patchToml(cfg, "sim", "camera_rate_hz", "2.0");
    cfg = patchToml(cfg, "sim", "render_threads", "1");
    writeFile(dir.file("world.toml"), cfg);

    const std::string serve_log = dir.file("serve.log");
    const pid_t serve = spawnLogged(kBin + "snomote-sim",
                                    {"serve", "--config", dir.file("world.toml"), "--root", root, "--port", "0"},
                                    serve_log);
    ASSERT_GT(serve, 0);
    struct Stopper {  // SIGTERM to serve on every exit path of the test
        pid_t pid;
        int code = -2;
        int stop() {
            if (code == -2) {
                ::kill(pid, SIGTERM);
                code = waitExit(pid, 30.0);
            }
            return code;
        }
        ~Stopper() { stop(); }
    } stopper{serve};
    ASSERT_TRUE(waitForFile(root + "/snomoted-hil.toml", 240.0)) << readFile(serve_log);
    ASSERT_TRUE(waitForFile(root + "/camera-url", 5.0));

    // The camera: one JPEG part through src/capture's MJPEG client.
    {
        std::string url = readFile(root + "/camera-url");
        while (!url.empty() && url.back() == '\n') url.pop_back();
        core::MonotonicClock clock;
        capture::MjpegHttpOptions o;
        o.url = url;
        o.size = cv::Size(160, 120);
        std::string error;
        auto cam = capture::MjpegHttpCamera::open(o, clock, error);
        ASSERT_NE(cam, nullptr) << error;
        cv::Mat gray(120, 160, CV_8U, cv::Scalar(0));
        int64_t t = 0;
        bool got = false;
        for (int i = 0; i < 3000 && !got; ++i) {  // up to 30 s
            got = cam->grab(gray, t);
            if (!got) std::this_thread::sleep_for(std::chrono::milliseconds(10));
        }
        ASSERT_TRUE(got) << "no MJPEG frame from " << url << "\n" << readFile(serve_log);
        cv::Scalar mean, sd;
        cv::meanStdDev(gray, mean, sd);
        EXPECT_GT(sd[0], 2.0) << "a rendered frame has sky, snow and texture";
    }

    const std::string daemon_log = dir.file("snomoted.log");
    const pid_t daemon =
        spawnLogged(kBin + "snomoted", {"--config", root + "/snomoted-hil.toml", "--duration", "15"}, daemon_log);
    ASSERT_GT(daemon, 0);
    EXPECT_EQ(waitExit(daemon, 240.0), 0) << readFile(daemon_log);
    EXPECT_EQ(stopper.stop(), 0) << readFile(serve_log);
    const std::string log = readFile(daemon_log);

    // GPS: the real NMEA parser got fixes through the pty.
    EXPECT_NE(log.find("localizer initialised at the first fix"), std::string::npos) << log;

    // Armed and drove: the served rover moved toward the goal (sim.toml: (500, 120) m ENU).
    const std::vector<TruthRow> truth = readTruth(root + "/truth.csv");
    ASSERT_GT(truth.size(), 20u) << readFile(serve_log);
    auto toGoal = [](const TruthRow& r) { return std::hypot(500.0 - r.east, 120.0 - r.north); };
    double max_duty = 0.0;
    for (const TruthRow& r : truth) max_duty = std::max(max_duty, r.motor_duty);
    EXPECT_GT(max_duty, 0.2) << "the PWM files never commanded the motor";
    EXPECT_GT(toGoal(truth.front()) - toGoal(truth.back()), 3.0) << "the rover did not approach the goal";

    // Science log: positions, and weather through the real IIO driver matching the fields.
    ASSERT_FALSE(listFiles(root + "/record", "science-", ".csv").empty()) << log;
    int rows = 0, with_position = 0;
    for (const std::vector<std::string>& f : scienceRows(root + "/record")) {
        const std::string line = joinCsv(f);
        ASSERT_GE(f.size(), 11u) << line;
        ++rows;
        if (!f[2].empty()) ++with_position;
        const long long t = std::atoll(f[1].c_str());
        // The truth row nearest in time (both on CLOCK_MONOTONIC).
        const TruthRow* best = &truth.front();
        for (const TruthRow& r : truth)
            if (std::llabs(r.mono_ns - t) < std::llabs(best->mono_ns - t)) best = &r;
        // Serve may stall on a loaded machine (then catches up): the fields change slowly.
        ASSERT_LT(std::llabs(best->mono_ns - t), 3'000'000'000LL) << "no truth near " << line;
        // One ADC count: 0.49 degC, 0.16 %RH, 0.11 kPa; plus 2 mV pin noise.
        EXPECT_NEAR(std::atof(f[8].c_str()), best->temperature_c, 1.2) << line;
        EXPECT_NEAR(std::atof(f[9].c_str()), best->humidity_pct, 3.0) << line;
        EXPECT_NEAR(std::atof(f[10].c_str()), best->pressure_kpa, 0.5) << line;
    }
    // record.rate_hz = 2 over the 15 s run: 30 rows, unless the loop had to skip ticks.
    EXPECT_GE(rows, 20);
    EXPECT_GT(with_position, 5);

    // Neutral after the exit: motor duty 0 and disabled, servo centred and disabled.
    const std::string pwm = root + "/sys/class/pwm/pwmchip0/";
    EXPECT_EQ(leadingNumber(readFile(pwm + "pwm0/duty_cycle")), 0);
    EXPECT_EQ(leadingNumber(readFile(pwm + "pwm0/enable")), 0);
    EXPECT_EQ(leadingNumber(readFile(pwm + "pwm1/duty_cycle")), 1500000);
    EXPECT_EQ(leadingNumber(readFile(pwm + "pwm1/enable")), 0);
}

}  // namespace
