// The operator's view inside the daemon, on the simulator in lockstep: the loop allocates
// nothing while clients read the view, the status follows the mission, and operator commands
// reach the mission between ticks.
#include <gtest/gtest.h>

// Before httplib.h: it includes <resolv.h>, whose _res macro breaks Eigen's headers.
#include "daemon.h"

#include <httplib.h>

#include <atomic>
#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "support/alloc_counter.h"

using namespace snomote;
using nlohmann::json;

namespace {

constexpr const char* kToken = "field-engineer-token";

core::Config simConfig() {
    core::Config cfg;
    core::ConfigError err;
    EXPECT_TRUE(core::loadConfig(std::string(SNOMOTE_SOURCE_DIR) + "/config/sim.toml", cfg, err))
        << err.message;
    cfg.web.enabled = true;
    cfg.web.port = 0;
    cfg.web.token = kToken;
    cfg.web.publish_rate_hz = 10.0;  // every tick
    cfg.web.rate_limit_per_s = 10000.0;
    cfg.web.rate_burst = 10000;
    cfg.record.enabled = false;
    return cfg;
}

httplib::Client client(int port) {
    httplib::Client c("127.0.0.1", port);
    c.set_connection_timeout(5, 0);
    c.set_read_timeout(5, 0);
    return c;
}

json status(int port) {
    auto c = client(port);
    auto res = c.Get("/status.json");
    EXPECT_TRUE(res);
    if (!res) return json();
    return json::parse(res->body);
}

int command(int port, const std::string& name, const std::string& body = "") {
    auto c = client(port);
    auto res = c.Post("/command/" + name,
                      httplib::Headers{{"Authorization", std::string("Bearer ") + kToken}}, body,
                      "application/x-www-form-urlencoded");
    return res ? res->status : -1;
}

TEST(DaemonWebTest, LoopDoesNotAllocateWhileClientsWatch) {
    daemon::SignalFlags flags;
    daemon::Options opt;
    daemon::Daemon d(simConfig(), opt, flags);
    ASSERT_EQ(d.start(), daemon::kExitOk);
    const int port = d.webPort();
    ASSERT_GT(port, 0);

    std::atomic<bool> done{false};
    std::atomic<int> frames{0};
    std::thread watcher([&] {
        auto c = client(port);
        const char* paths[] = {"/status.json", "/frame.jpg", "/track.json"};
        for (int i = 0; !done.load(); ++i) {
            auto res = c.Get(paths[i % 3]);
            if (res && res->status == 200 && i % 3 == 1) frames.fetch_add(1);
        }
    });
    // Warm-up: first fixes and first frames for the watcher (the server encodes on its own
    // threads, so give it wall time rather than ticks: the lockstep loop would drive the whole
    // mission meanwhile). Up to 90 s: sanitizer builds on a busy machine are slow.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(90);
    bool running = true;
    while (running && frames.load() == 0 && std::chrono::steady_clock::now() < deadline) {
        running = d.runTicks(1);
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (!running || frames.load() == 0 || !d.runTicks(20)) {
        done.store(true);
        watcher.join();
        FAIL() << "no frame for the watcher within 90 s, or the mission ended first";
    }
    uint64_t allocations = 0, largest = 0;
    {
        test::AllocCounter counter;
        d.runTicks(200);
        allocations = counter.count();
        largest = counter.largest();
    }
    done.store(true);
    watcher.join();
    // The only allocations of the loop are cv::CLAHE's three scratch blocks per camera frame
    // (tests/unit/daemon/no_alloc_test.cpp); the web stage adds none.
    const core::Config cfg = simConfig();
    const uint64_t camera_frames =
        static_cast<uint64_t>(200.0 * cfg.sim.camera_rate_hz / cfg.loop.rate_hz) + 1;
    EXPECT_LE(allocations, 3u * camera_frames) << "largest allocation " << largest << " bytes";
    // While the watcher hammered, some publishes found the server reading and were skipped
    // (that is the point: the loop never waits). With nobody reading, the next ones go through.
    ASSERT_TRUE(d.runTicks(3));

    const json s = status(port);
    EXPECT_EQ(s["mission"]["state"], d.stateName());
    // Published during the last tick, which had not finished counting then.
    EXPECT_LE(s["loop"]["ticks"].get<uint64_t>(), d.scheduler().totals().ticks_run);
    EXPECT_GE(s["loop"]["ticks"].get<uint64_t>() + 2, d.scheduler().totals().ticks_run);
    EXPECT_TRUE(s["pose"]["valid"].get<bool>());
    EXPECT_TRUE(s["gps"]["has_fix"].get<bool>());
    EXPECT_TRUE(s["weather"]["valid"].get<bool>());
    EXPECT_TRUE(s["camera"]["present"].get<bool>());  // the simulator renders for the watcher
    EXPECT_GT(s["camera"]["candidates"].get<int>(), 2);
    bool has_web_stage = false;
    for (const json& st : s["stages"]) has_web_stage |= st["name"] == "web";
    EXPECT_TRUE(has_web_stage);

    auto c = client(port);
    auto frame = c.Get("/frame.jpg");
    ASSERT_TRUE(frame);
    ASSERT_EQ(frame->status, 200);
    const cv::Mat img =
        cv::imdecode(std::vector<uchar>(frame->body.begin(), frame->body.end()), cv::IMREAD_COLOR);
    ASSERT_FALSE(img.empty());
    EXPECT_EQ(img.cols, d.config().sim.camera_width_px);

    auto track = c.Get("/track.json");
    ASSERT_TRUE(track);
    EXPECT_GE(json::parse(track->body)["track"].size(), 2u);
    d.finish();
}

TEST(DaemonWebTest, OperatorCommandsReachTheMission) {
    daemon::SignalFlags flags;
    daemon::Options opt;
    daemon::Daemon d(simConfig(), opt, flags);
    ASSERT_EQ(d.start(), daemon::kExitOk);
    const int port = d.webPort();
    ASSERT_GT(port, 0);
    for (int i = 0; i < 100 && std::string(d.stateName()) != "driving"; ++i)
        ASSERT_TRUE(d.runTicks(5));
    ASSERT_STREQ(d.stateName(), "driving");

    EXPECT_EQ(command(port, "hold"), 202);
    ASSERT_TRUE(d.runTicks(2));
    EXPECT_STREQ(d.stateName(), "holding");
    json s = status(port);
    EXPECT_EQ(s["last_command"]["kind"], "hold");
    EXPECT_TRUE(s["last_command"]["accepted"].get<bool>());

    EXPECT_EQ(command(port, "arm"), 202);  // not idle: refused by the mission
    ASSERT_TRUE(d.runTicks(2));
    s = status(port);
    EXPECT_EQ(s["last_command"]["kind"], "arm");
    EXPECT_FALSE(s["last_command"]["accepted"].get<bool>());
    EXPECT_NE(s["last_command"]["reason"].get<std::string>(), "");

    EXPECT_EQ(command(port, "resume"), 202);
    ASSERT_TRUE(d.runTicks(3));
    EXPECT_STREQ(d.stateName(), "driving");

    // A new goal 50 m north of the base camp (58.4306 N: 1 deg of latitude is 111.2 km).
    const double lat = d.config().mission.base_lat_deg + 50.0 / 111'200.0;
    const std::string body =
        "lat=" + std::to_string(lat) + "&lon=" + std::to_string(d.config().mission.base_lon_deg);
    EXPECT_EQ(command(port, "goal", body), 202);
    ASSERT_TRUE(d.runTicks(2));
    s = status(port);
    EXPECT_EQ(s["last_command"]["kind"], "goal");
    EXPECT_TRUE(s["last_command"]["accepted"].get<bool>());
    EXPECT_EQ(s["mission"]["route_size"], 1);
    EXPECT_NEAR(s["mission"]["goal"]["lat_deg"].get<double>(), lat, 1e-6);

    EXPECT_EQ(command(port, "disarm"), 202);
    ASSERT_TRUE(d.runTicks(2));
    EXPECT_STREQ(d.stateName(), "idle");
    d.finish();
}

}  // namespace
