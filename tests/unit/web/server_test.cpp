// The web server on its own, fed by this test in place of the loop: the documents, the frame
// and the stream, the token, the body and rate limits, and publishing from a "loop" thread
// (no allocation, no waiting) while clients hammer the server.
#include <gtest/gtest.h>

#include <httplib.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "snomote/web/server.h"
#include "support/alloc_counter.h"

using namespace snomote;
using nlohmann::json;

namespace {

constexpr int kWidth = 160, kHeight = 120;

web::ServerOptions testOptions() {
    web::ServerOptions o;
    o.port = 0;  // any free port
    o.config_path = "/etc/snomote/snomoted.toml";
    o.config_load_time_ns = 1'700'000'000'000'000'000;
    o.version = "test";
    o.rate_limit_per_s = 10000.0;
    o.rate_burst = 10000.0;
    return o;
}

web::Server::Reserve testReserve() {
    web::Server::Reserve r;
    r.track_points = 64;
    r.image_width = kWidth;
    r.candidates = 9;
    r.arc_points = 16;
    return r;
}

std::unique_ptr<web::Server> startServer(const web::ServerOptions& o) {
    std::string error;
    auto s = web::Server::create(o, testReserve(), error);
    EXPECT_TRUE(s) << error;
    return s;
}

// Fills a snapshot the way the daemon does, with `k` varying the values (frame included).
void fill(web::Snapshot& s, int k, bool with_frame) {
    // Allocation-free itself, like the daemon's filling, so the test counts publish() alone.
    s.mono_ns = 1'000'000'000LL * k;
    s.wall_ns = 1'765'000'000'000'000'000LL + s.mono_ns;
    s.ticks = static_cast<uint64_t>(10 * k);
    s.state = "driving";
    s.route_size = 2;
    s.route_enu.clear();
    s.route_enu.push_back({10.0f, 20.0f});
    s.route_enu.push_back({100.0f, 200.0f});
    s.goal_lat_deg = 58.418;
    s.goal_lon_deg = -134.542;
    s.pose_valid = true;
    s.east_m = 1.5 * k;
    s.north_m = 2.5;
    s.sigma_east_m = 1.25;
    s.sigma_north_m = 1.5;
    s.lat_deg = 58.4167123;
    s.lon_deg = -134.5459321;
    s.gps_present = s.gps_has_fix = true;
    s.gps_mode = 3;
    s.gps_satellites = 7;
    s.gps_hdop = 1.2;
    s.gps_age_s = 0.4;
    s.weather_valid = true;
    s.temperature_c = -4.5;
    s.humidity_pct = 81.0;
    s.pressure_kpa = 95.1;
    s.battery_v = 8.1;
    s.failsafe_active[0] = "gps_lost";
    s.failsafe_active_count = 1;
    s.failsafe_reaction = "hold";
    s.stage_count = 2;
    std::strcpy(s.stages[0].name.data(), "sense");
    s.stages[0].runs = static_cast<uint64_t>(k);
    s.stages[0].mean_us = 12.5f;
    std::strcpy(s.stages[1].name.data(), "localize");
    s.stages[1].overruns = 3;
    if (s.track.size() < s.track.capacity()) s.track.push_back({static_cast<float>(k), 0.0f});
    web::VisionSnapshot& v = s.vision;
    if (with_frame) {
        v.gray.create(kHeight, kWidth, CV_8U);
        // (memset: cv::Mat::setTo with an integer allocates a scratch buffer per call)
        std::memset(v.gray.data, 40 + k % 100, v.gray.total());
        v.frame_index = static_cast<uint64_t>(k + 1);
        v.horizon_row.assign(kWidth, 30);
        v.slope_deg.create(4, 8, CV_32F);
        v.slope_deg.setTo(12.0f);
        v.slope_confidence.create(4, 8, CV_32F);
        v.slope_confidence.setTo(0.8f);
        v.slope_origin_x_px = 10.0f;
        v.slope_origin_y_px = 60.0f;
        v.slope_cell_x_px = v.slope_cell_y_px = 20.0f;
        v.votes.clear();
        v.candidate_yaw_rps.clear();
        for (int i = 0; i < 9; ++i) {
            v.votes.push_back(0.1f * static_cast<float>(i));
            v.candidate_yaw_rps.push_back(-0.2f + 0.05f * static_cast<float>(i));
        }
        v.has_choice = true;
        v.chosen_yaw_rps = 0.1f;
        v.arc_px.clear();
        for (int i = 0; i < 16; ++i)
            v.arc_px.emplace_back(80.0f + static_cast<float>(i),
                                  119.0f - 4.0f * static_cast<float>(i));
    }
}

// The counters are updated once a response is sent, so a client may see its answer first.
template <typename F>
bool eventually(F f) {
    for (int i = 0; i < 200; ++i) {
        if (f()) return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return f();
}

// keep_alive: one connection, so its requests are answered (and counted) in order. Streams
// use a connection of their own, closed when the test stops reading.
httplib::Client client(const web::Server& s, bool keep_alive = true) {
    httplib::Client c("127.0.0.1", s.port());
    c.set_keep_alive(keep_alive);
    c.set_connection_timeout(5, 0);
    c.set_read_timeout(5, 0);
    return c;
}

json getJson(httplib::Client& c, const char* path) {
    auto res = c.Get(path);
    EXPECT_TRUE(res) << path;
    if (!res) return json();
    EXPECT_EQ(res->status, 200) << path;
    EXPECT_EQ(res->get_header_value("Content-Type"), "application/json");
    return json::parse(res->body);  // throws (fails the test) when it is not JSON
}

TEST(WebServerTest, StatusJsonCarriesTheState) {
    auto server = startServer(testOptions());
    ASSERT_TRUE(server);
    auto c = client(*server);
    json before = getJson(c, "/status.json");
    EXPECT_EQ(before["published"], false);

    fill(server->staging(), 3, false);
    ASSERT_TRUE(server->publish());
    json j = getJson(c, "/status.json");
    EXPECT_EQ(j["published"], true);
    EXPECT_EQ(j["seq"], 1);
    EXPECT_EQ(j["mission"]["state"], "driving");
    EXPECT_EQ(j["mission"]["route_size"], 2);
    EXPECT_DOUBLE_EQ(j["pose"]["enu_m"]["east"].get<double>(), 4.5);
    EXPECT_DOUBLE_EQ(j["pose"]["sigma_m"]["north"].get<double>(), 1.5);
    EXPECT_DOUBLE_EQ(j["pose"]["lat_deg"].get<double>(), 58.4167123);
    EXPECT_DOUBLE_EQ(j["pose"]["lon_deg"].get<double>(), -134.5459321);
    EXPECT_EQ(j["gps"]["mode"], 3);
    EXPECT_EQ(j["gps"]["satellites"], 7);
    EXPECT_DOUBLE_EQ(j["gps"]["hdop"].get<double>(), 1.2);
    EXPECT_DOUBLE_EQ(j["gps"]["age_s"].get<double>(), 0.4);
    EXPECT_DOUBLE_EQ(j["weather"]["temperature_c"].get<double>(), -4.5);
    EXPECT_DOUBLE_EQ(j["weather"]["pressure_kpa"].get<double>(), 95.1);
    ASSERT_EQ(j["failsafe"]["active"].size(), 1u);
    EXPECT_EQ(j["failsafe"]["active"][0], "gps_lost");
    EXPECT_EQ(j["failsafe"]["reaction"], "hold");
    ASSERT_EQ(j["stages"].size(), 2u);
    EXPECT_EQ(j["stages"][0]["name"], "sense");
    EXPECT_EQ(j["stages"][0]["runs"], 3);
    EXPECT_DOUBLE_EQ(j["stages"][0]["mean_us"].get<double>(), 12.5);
    EXPECT_EQ(j["stages"][1]["overruns"], 3);
    EXPECT_EQ(j["config"]["path"], "/etc/snomote/snomoted.toml");
    EXPECT_EQ(j["config"]["loaded_utc"], "2023-11-14T22:13:20.000Z");
    EXPECT_EQ(j["camera"]["present"], false);
    EXPECT_EQ(j["web"]["commands_enabled"], false);
    EXPECT_EQ(j["web"]["publishes"], 1);
    // This request and the one before it are counted.
    EXPECT_EQ(j["web"]["requests"], 2);
    EXPECT_EQ(j["time"]["utc"], "2025-12-06T05:46:43.000Z");

    json t = getJson(c, "/track.json");
    ASSERT_EQ(t["track"].size(), 1u);
    EXPECT_DOUBLE_EQ(t["track"][0][0].get<double>(), 3.0);
    ASSERT_EQ(t["route"].size(), 2u);
    EXPECT_DOUBLE_EQ(t["route"][1][1].get<double>(), 200.0);

    server->setConfigInfo("/tmp/reloaded.toml", 0);
    EXPECT_EQ(getJson(c, "/status.json")["config"]["path"], "/tmp/reloaded.toml");
}

TEST(WebServerTest, PageIsSelfContained) {
    auto server = startServer(testOptions());
    ASSERT_TRUE(server);
    auto c = client(*server);
    auto res = c.Get("/");
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 200);
    const std::string& html = res->body;
    EXPECT_NE(html.find("id=\"frame\""), std::string::npos);
    EXPECT_NE(html.find("id=\"status\""), std::string::npos);
    EXPECT_NE(html.find("id=\"stages\""), std::string::npos);
    EXPECT_NE(html.find("/status.json"), std::string::npos);
    EXPECT_NE(html.find("/frame.jpg?n="), std::string::npos);
    // Nothing from anywhere else: no absolute URLs, and a policy forbidding them.
    EXPECT_EQ(html.find("http://"), std::string::npos);
    EXPECT_EQ(html.find("https://"), std::string::npos);
    EXPECT_EQ(html.find("src=\"//"), std::string::npos);
    EXPECT_NE(res->get_header_value("Content-Security-Policy").find("default-src 'none'"),
              std::string::npos);
    auto missing = c.Get("/nothing-here");
    ASSERT_TRUE(missing);
    EXPECT_EQ(missing->status, 404);
}

TEST(WebServerTest, FrameIsAnAnnotatedJpeg) {
    auto server = startServer(testOptions());
    ASSERT_TRUE(server);
    auto c = client(*server);
    fill(server->staging(), 1, false);
    server->publish();
    auto none = c.Get("/frame.jpg?n=1");
    ASSERT_TRUE(none);
    EXPECT_EQ(none->status, 404);         // no camera: the page says so
    EXPECT_TRUE(server->framesWanted());  // someone asked

    fill(server->staging(), 1, true);
    server->publish();
    auto res = c.Get("/frame.jpg?n=2");
    ASSERT_TRUE(res);
    ASSERT_EQ(res->status, 200);
    EXPECT_EQ(res->get_header_value("Content-Type"), "image/jpeg");
    const std::vector<uchar> bytes(res->body.begin(), res->body.end());
    const cv::Mat img = cv::imdecode(bytes, cv::IMREAD_COLOR);
    ASSERT_FALSE(img.empty());
    EXPECT_EQ(img.cols, kWidth);
    EXPECT_EQ(img.rows, kHeight);
    // The horizon (row 30) is drawn yellow on a gray frame: red and green well above blue.
    const cv::Vec3b h = img.at<cv::Vec3b>(30, kWidth / 2);
    EXPECT_GT(h[2], h[0] + 80);
    EXPECT_GT(h[1], h[0] + 80);
    // A slope cell (12 deg: yellow-orange) tints the gray at (50, 70).
    const cv::Vec3b cell = img.at<cv::Vec3b>(70, 50);
    EXPECT_GT(cell[2], cell[0] + 40);
    // Same frame index: encoded once, whoever asks.
    const uint64_t encoded = server->counters().frames_encoded;
    ASSERT_TRUE(c.Get("/frame.jpg?n=3"));
    EXPECT_TRUE(eventually([&] { return server->counters().frames_encoded == encoded; }))
        << server->counters().frames_encoded;
}

// Reads parts of a multipart/x-mixed-replace stream until `want` JPEGs arrived.
std::vector<std::string> readStream(const web::Server& server, size_t want, int* status,
                                    std::string* content_type) {
    std::vector<std::string> parts;
    std::string buf;
    auto c = client(server, false);
    auto res = c.Get(
        "/stream.mjpg",
        [&](const httplib::Response& r) {
            *status = r.status;
            *content_type = r.get_header_value("Content-Type");
            return true;
        },
        [&](const char* data, size_t n) {
            buf.append(data, n);
            for (;;) {
                const size_t start = buf.find("--snomoteframe\r\n");
                if (start == std::string::npos) break;
                const size_t hdr_end = buf.find("\r\n\r\n", start);
                if (hdr_end == std::string::npos) break;
                const std::string headers = buf.substr(start, hdr_end - start);
                const size_t cl = headers.find("Content-Length: ");
                if (cl == std::string::npos) return false;
                const size_t len = std::stoul(headers.substr(cl + 16));
                if (buf.size() < hdr_end + 4 + len) break;
                parts.push_back(buf.substr(hdr_end + 4, len));
                buf.erase(0, hdr_end + 4 + len);
            }
            return parts.size() < want;
        });
    (void)res;  // ends with an error: this client closed the stream
    return parts;
}

TEST(WebServerTest, MjpegStreamDeliversDecodableParts) {
    web::ServerOptions o = testOptions();
    o.stream_fps = 20.0;
    o.max_streams = 1;
    auto server = startServer(o);
    ASSERT_TRUE(server);
    std::atomic<bool> done{false};
    std::thread loop([&] {
        for (int k = 0; !done.load(); ++k) {
            fill(server->staging(), k, true);
            server->publish();
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
    });
    int status = 0;
    std::string type;
    const std::vector<std::string> parts = readStream(*server, 3, &status, &type);
    EXPECT_EQ(status, 200);
    EXPECT_EQ(type, "multipart/x-mixed-replace; boundary=snomoteframe");
    ASSERT_GE(parts.size(), 2u);
    for (const std::string& p : parts) {
        const cv::Mat img = cv::imdecode(std::vector<uchar>(p.begin(), p.end()), cv::IMREAD_COLOR);
        ASSERT_FALSE(img.empty());
        EXPECT_EQ(img.cols, kWidth);
    }
    EXPECT_NE(parts[0], parts[1]);  // new frames, not the same one again

    // One stream allowed: a second, while the first is open, is refused.
    ASSERT_TRUE(eventually([&] { return server->counters().streams_active == 0u; }));
    std::atomic<bool> first_open{false}, first_done{false};
    std::thread first([&] {
        auto c = client(*server, false);
        int first_status = 0;
        c.Get(
            "/stream.mjpg",
            [&](const httplib::Response& r) {
                first_status = r.status;
                return true;
            },
            [&](const char*, size_t) {
                if (first_status == 200) first_open.store(true);
                return !first_done.load();
            });
    });
    ASSERT_TRUE(eventually([&] { return first_open.load(); }));
    auto c = client(*server, false);
    int second_status = 0;
    c.Get(
        "/stream.mjpg",
        [&](const httplib::Response& r) {
            second_status = r.status;
            return true;
        },
        [&](const char*, size_t) { return second_status != 200; });  // never read a stream
    EXPECT_EQ(second_status, 503);
    first_done.store(true);  // the loop goes on publishing, so the first stream sees a last frame
    first.join();
    done.store(true);
    loop.join();
    EXPECT_TRUE(eventually([&] { return server->counters().unavailable >= 1u; }));
}

TEST(WebServerTest, StreamWithoutCameraSendsTheNoCameraCard) {
    auto server = startServer(testOptions());
    ASSERT_TRUE(server);
    fill(server->staging(), 1, false);
    server->publish();
    int status = 0;
    std::string type;
    const std::vector<std::string> parts = readStream(*server, 1, &status, &type);
    ASSERT_EQ(parts.size(), 1u);
    const cv::Mat img =
        cv::imdecode(std::vector<uchar>(parts[0].begin(), parts[0].end()), cv::IMREAD_COLOR);
    ASSERT_FALSE(img.empty());
    EXPECT_EQ(img.cols, kWidth);
}

TEST(WebServerTest, CommandsAreRefusedWithoutAToken) {
    auto server = startServer(testOptions());  // no token configured: read-only
    ASSERT_TRUE(server);
    auto c = client(*server);
    auto res = c.Post("/command/arm", httplib::Headers{{"Authorization", "Bearer anything"}}, "",
                      "text/plain");
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 403);
    EXPECT_NE(res->body.find("web.token is not set"), std::string::npos);
    EXPECT_TRUE(eventually([&] { return server->counters().auth_refused == 1u; }))
        << server->counters().auth_refused;
    EXPECT_EQ(server->commands().size(), 0u);
}

TEST(WebServerTest, TokenChecks) {
    web::ServerOptions o = testOptions();
    o.token = "correct horse battery staple";
    auto server = startServer(o);
    ASSERT_TRUE(server);
    auto c = client(*server);
    auto missing = c.Post("/command/hold", "", "text/plain");
    ASSERT_TRUE(missing);
    EXPECT_EQ(missing->status, 403);
    auto wrong = c.Post("/command/hold",
                        httplib::Headers{{"Authorization", "Bearer correct horse battery stapler"}},
                        "", "text/plain");
    ASSERT_TRUE(wrong);
    EXPECT_EQ(wrong->status, 403);
    auto basic = c.Post("/command/hold", httplib::Headers{{"Authorization", "Basic Y29ycmVjdA=="}},
                        "", "text/plain");
    ASSERT_TRUE(basic);
    EXPECT_EQ(basic->status, 403);
    EXPECT_TRUE(eventually([&] { return server->counters().auth_refused == 3u; }))
        << server->counters().auth_refused;
    EXPECT_EQ(server->commands().size(), 0u);

    const httplib::Headers auth{{"Authorization", "Bearer correct horse battery staple"}};
    auto right = c.Post("/command/hold", auth, "", "text/plain");
    ASSERT_TRUE(right);
    EXPECT_EQ(right->status, 202);
    EXPECT_NE(right->body.find("queued #1 hold"), std::string::npos);
    auto bad_goal =
        c.Post("/command/goal", auth, "lat=91&lon=10", "application/x-www-form-urlencoded");
    ASSERT_TRUE(bad_goal);
    EXPECT_EQ(bad_goal->status, 400);
    auto text_goal =
        c.Post("/command/goal", auth, "lat=58.4x&lon=10", "application/x-www-form-urlencoded");
    ASSERT_TRUE(text_goal);
    EXPECT_EQ(text_goal->status, 400);
    auto goal = c.Post("/command/goal", auth, "lat=58.4181&lon=-134.5401",
                       "application/x-www-form-urlencoded");
    ASSERT_TRUE(goal);
    EXPECT_EQ(goal->status, 202);
    auto unknown = c.Post("/command/selfdestruct", auth, "", "text/plain");
    ASSERT_TRUE(unknown);
    EXPECT_EQ(unknown->status, 404);

    web::Command cmd;
    ASSERT_TRUE(server->commands().tryPop(cmd));
    EXPECT_EQ(cmd.kind, web::CommandKind::Hold);
    ASSERT_TRUE(server->commands().tryPop(cmd));
    EXPECT_EQ(cmd.kind, web::CommandKind::SetGoal);
    EXPECT_DOUBLE_EQ(cmd.lat_deg, 58.4181);
    EXPECT_DOUBLE_EQ(cmd.lon_deg, -134.5401);
    EXPECT_FALSE(server->commands().tryPop(cmd));
    ASSERT_TRUE(eventually([&] { return server->counters().bad_request == 2u; }));
    const web::RequestCounters n = server->counters();
    EXPECT_EQ(n.auth_refused, 3u);
    EXPECT_EQ(n.commands_queued, 2u);
    EXPECT_EQ(n.bad_request, 2u);
    // GET never commands.
    auto get = c.Get("/command/hold");
    ASSERT_TRUE(get);
    EXPECT_NE(get->status, 202);
}

TEST(WebServerTest, BodySizeIsBounded) {
    web::ServerOptions o = testOptions();
    o.token = "t0ken";
    o.max_body_bytes = 256;
    auto server = startServer(o);
    ASSERT_TRUE(server);
    auto c = client(*server);
    const httplib::Headers auth{{"Authorization", "Bearer t0ken"}};
    auto big = c.Post("/command/goal", auth, "lat=58.4&lon=-134.5&pad=" + std::string(2000, 'x'),
                      "application/x-www-form-urlencoded");
    ASSERT_TRUE(big);
    EXPECT_EQ(big->status, 413);
    EXPECT_TRUE(eventually([&] { return server->counters().too_large == 1u; }))
        << server->counters().too_large;
    EXPECT_EQ(server->commands().size(), 0u);
    auto small =
        c.Post("/command/goal", auth, "lat=58.4&lon=-134.5", "application/x-www-form-urlencoded");
    ASSERT_TRUE(small);
    EXPECT_EQ(small->status, 202);
}

TEST(WebServerTest, ForeignHostNamesAreRefused) {
    web::ServerOptions o = testOptions();
    o.token = "t0ken";
    o.allowed_hosts = "rover.local";
    auto server = startServer(o);
    ASSERT_TRUE(server);
    auto c = client(*server);
    // What a DNS-rebinding page sends: our address behind the attacker's name.
    auto read = c.Get("/status.json", httplib::Headers{{"Host", "attacker.example:8080"}});
    ASSERT_TRUE(read);
    EXPECT_EQ(read->status, 421);
    EXPECT_EQ(read->body.find("\"pose\""), std::string::npos);
    auto command = c.Post("/command/hold",
                          httplib::Headers{{"Host", "attacker.example"},
                                           {"Authorization", "Bearer t0ken"}},
                          "", "text/plain");
    ASSERT_TRUE(command);
    EXPECT_EQ(command->status, 421);
    EXPECT_EQ(server->commands().size(), 0u);
    EXPECT_TRUE(eventually([&] { return server->counters().host_refused == 2u; }))
        << server->counters().host_refused;
    // The listed name and the default Host (127.0.0.1:port) are served.
    auto listed = c.Get("/status.json", httplib::Headers{{"Host", "rover.local:8080"}});
    ASSERT_TRUE(listed);
    EXPECT_EQ(listed->status, 200);
    const json j = getJson(c, "/status.json");
    EXPECT_EQ(j["web"]["host_refused"], 2);
}

TEST(WebServerTest, RequestRateIsBoundedPerClient) {
    web::ServerOptions o = testOptions();
    o.rate_limit_per_s = 0.5;
    o.rate_burst = 5;
    auto server = startServer(o);
    ASSERT_TRUE(server);
    auto c = client(*server);
    int ok = 0, limited = 0;
    for (int i = 0; i < 12; ++i) {
        auto res = c.Get("/status.json");
        ASSERT_TRUE(res);
        if (res->status == 200) ++ok;
        if (res->status == 429) {
            ++limited;
            EXPECT_EQ(res->get_header_value("Retry-After"), "1");
        }
    }
    // 5 at once, and at most one more from the refill while the loop ran.
    EXPECT_GE(ok, 5);
    EXPECT_LE(ok, 6);
    EXPECT_EQ(ok + limited, 12);
    EXPECT_TRUE(eventually([&] {
        return server->counters().rate_limited == static_cast<uint64_t>(limited);
    })) << server->counters().rate_limited;
}

TEST(WebServerTest, BindErrorsAreReported) {
    auto first = startServer(testOptions());
    ASSERT_TRUE(first);
    web::ServerOptions o = testOptions();
    o.port = first->port();
    std::string error;
    EXPECT_FALSE(web::Server::create(o, testReserve(), error));
    EXPECT_NE(error.find("cannot listen on 127.0.0.1:" + std::to_string(o.port)), std::string::npos)
        << error;
    o.port = 0;
    o.max_streams = 5;
    o.threads = 6;
    EXPECT_FALSE(web::Server::create(o, testReserve(), error));
    EXPECT_NE(error.find("web.max_streams"), std::string::npos) << error;
}

// The loop's side: publishing allocates nothing after warm-up and never waits, while four
// clients read every document, the frame and the stream as fast as they can. Run under the
// asan preset too.
TEST(WebServerTest, PublishFromTheLoopWhileClientsHammer) {
    web::ServerOptions o = testOptions();
    o.stream_fps = 50.0;
    auto server = startServer(o);
    ASSERT_TRUE(server);
    std::atomic<bool> done{false};
    std::atomic<uint64_t> answers{0};
    std::vector<std::thread> clients;
    for (int i = 0; i < 4; ++i) {
        clients.emplace_back([&, i] {
            auto c = client(*server, i != 3);
            const char* paths[] = {"/status.json", "/frame.jpg", "/track.json", "/"};
            while (!done.load()) {
                if (i == 3) {
                    c.Get("/stream.mjpg", [&](const char*, size_t) { return !done.load(); });
                    continue;
                }
                auto res = c.Get(paths[(answers.load() + static_cast<uint64_t>(i)) % 4]);
                if (res && (res->status == 200 || res->status == 404)) answers.fetch_add(1);
            }
        });
    }
    web::Snapshot& s = server->staging();
    // Warm-up: every buffer at its steady size (track full, frame allocated).
    for (int k = 0; k < 80; ++k) {
        fill(s, k, true);
        server->publish();
    }
    uint64_t allocations = 0, largest = 0;
    int published = 0;
    int k = 80;
    {
        test::AllocCounter counter;
        // At least 400 publishes, and on until the clients got 20 answers in between (a slow
        // sanitizer build on a busy machine answers few per publish), for at most 120 s.
        const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
        for (; k < 480 || (answers.load() < 20 && std::chrono::steady_clock::now() < deadline);
             ++k) {
            fill(s, k, true);
            published += server->publish() ? 1 : 0;
            std::this_thread::sleep_for(std::chrono::microseconds(500));
        }
        allocations = counter.count();
        largest = counter.largest();
    }
    done.store(true);
    for (std::thread& t : clients) t.join();
    EXPECT_EQ(allocations, 0u) << "largest allocation " << largest << " bytes";
    EXPECT_GT(published, 0);
    EXPECT_GE(answers.load(), 20u);
    const web::RequestCounters c = server->counters();
    EXPECT_EQ(c.publishes + c.publishes_skipped, static_cast<uint64_t>(k));
    // The last snapshot is the one the server shows.
    fill(s, 1000, true);
    while (!server->publish()) std::this_thread::yield();
    auto cl = client(*server);
    json j = getJson(cl, "/status.json");
    EXPECT_EQ(j["loop"]["ticks"], 10000);
    EXPECT_EQ(j["camera"]["frame_index"], 1001);
}

}  // namespace
