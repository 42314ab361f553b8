// snomoted --replay end to end: `snomote-sim render` writes a short dataset of the
// rolling-hills mission (small frames), snomoted replays it with the simulator off, and the
// science log's positions agree with the dataset's ground-truth poses within the localizer's
// error; every NMEA byte and the expected fixes and samples were replayed.
#include <gtest/gtest.h>

#include <GeographicLib/LocalCartesian.hpp>

#include <cmath>
#include <cstdio>
#include <map>
#include <regex>
#include <string>
#include <vector>

#include "support/process.h"

using namespace snomote::test;

namespace {

const std::string kBin = std::string(SNOMOTE_BINARY_DIR) + "/bin/";

// config/sim.toml with small frames; `replay` turns the simulator off and records into `rec`.
std::string config(bool replay, const std::string& rec) {
    std::string cfg = readFile(std::string(SNOMOTE_SOURCE_DIR) + "/config/sim.toml");
    cfg = patchToml(cfg, "sim", "camera_width_px", "160");
    cfg = patchToml(cfg, "sim", "camera_height_px", "120");
    cfg = patchToml(cfg, "sim", "camera_fx_px", "140.0");
    cfg = patchToml(cfg, "sim", "camera_fy_px", "140.0");
    // The camera the vision stages expect: the same small frames.
    cfg = patchToml(cfg, "slam", "camera_width_px", "160");
    cfg = patchToml(cfg, "slam", "camera_height_px", "120");
    cfg = patchToml(cfg, "slam", "camera_fx_px", "140.0");
    cfg = patchToml(cfg, "slam", "camera_fy_px", "140.0");
    cfg = patchToml(cfg, "slam", "camera_cx_px", "79.5");
    cfg = patchToml(cfg, "slam", "camera_cy_px", "59.5");
    // The localizer with the camera path, whatever the shipped default.
    cfg = patchToml(cfg, "features", "enabled", "true");
    // Frames a quarter of the daemon's: corners on the frame itself (level 1 of 160x120 would
    // leave an 80x60 image).
    cfg = patchToml(cfg, "features", "pyramid_level", "0");
    if (replay) {
        cfg = patchToml(cfg, "sim", "enabled", "false");
        cfg = patchToml(cfg, "record", "dir", "\"" + rec + "\"");
        cfg = patchToml(cfg, "record", "enabled", "true");
    }
    return cfg;
}

size_t countRows(const std::string& path) {
    const std::string text = readFile(path);
    size_t n = 0;
    for (char c : text) n += c == '\n';
    return n > 0 ? n - 1 : 0;  // without the header
}

// Generous: building the world takes tens of seconds under ASan on a loaded machine.
constexpr double kTimeoutS = 300.0;

// One 40 s dataset rendered for the suite (building the world is the slow part).
class ReplayRunTest : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        render_dir_ = new TempDir("snomote-replay-run");
        writeFile(render_dir_->file("render.toml"), config(false, ""));
        const pid_t render = spawnLogged(kBin + "snomote-sim",
                                         {"render", "--scenario", render_dir_->file("render.toml"), "--out",
                                          render_dir_->file("dataset"), "--seconds", "40", "--frame-rate-hz", "1",
                                          "--sift-frames", "0"},
                                         render_dir_->file("render.log"));
        render_rc_ = render > 0 ? waitExit(render, kTimeoutS) : -1;
    }
    static void TearDownTestSuite() {
        delete render_dir_;
        render_dir_ = nullptr;
    }
    void SetUp() override {
        ASSERT_EQ(render_rc_, 0) << readFile(render_dir_->file("render.log"));
    }
    static std::string dataset() { return render_dir_->file("dataset"); }

    static TempDir* render_dir_;
    static int render_rc_;
};
TempDir* ReplayRunTest::render_dir_ = nullptr;
int ReplayRunTest::render_rc_ = -1;

TEST_F(ReplayRunTest, ReplayedDatasetGivesPositionsWithinTheLocalizerError) {
    TempDir dir("snomote-replay-run");
    ASSERT_FALSE(dir.path().empty());
    const std::string ds = dataset();

    writeFile(dir.file("replay.toml"), config(true, dir.file("rec")));
    const std::string log_path = dir.file("replay.log");
    const pid_t replay =
        spawnLogged(kBin + "snomoted", {"--config", dir.file("replay.toml"), "--replay", ds}, log_path);
    ASSERT_GT(replay, 0);
    ASSERT_EQ(waitExit(replay, kTimeoutS), 0) << readFile(log_path);
    const std::string log = readFile(log_path);
    EXPECT_NE(log.find("replay finished"), std::string::npos) << log;
    EXPECT_NE(log.find("no outputs are driven"), std::string::npos) << log;

    // Counts: every NMEA byte, a fix per emitted GPS epoch, a weather sample per ADC period.
    std::smatch m;
    ASSERT_TRUE(std::regex_search(log, m,
                                  std::regex(R"(replay: (\d+) GPS bytes -> (\d+) fixes, (\d+) weather samples)")))
        << log;
    const long long bytes = std::stoll(m[1]), fixes = std::stoll(m[2]), samples = std::stoll(m[3]);
    EXPECT_EQ(bytes, static_cast<long long>(readFile(ds + "/nmea.log").size()));
    const long long epochs = static_cast<long long>(countRows(ds + "/truth/gps.csv"));
    ASSERT_GT(epochs, 30);
    // The parser publishes a fix per epoch (GGA + RMC + GSA + GST of one second).
    EXPECT_GE(fixes, epochs - 1);
    EXPECT_LE(fixes, 2 * epochs);
    // adc.rate_hz = 2 over 40 s.
    EXPECT_NEAR(static_cast<double>(samples), 80.0, 3.0);

    // The frames reached the localizer: corners associated with its landmarks.
    ASSERT_TRUE(std::regex_search(
        log, m, std::regex(R"(localizer: (\d+) GPS updates, (\d+) frames, last frame (\d+) corners, (\d+) associated)")))
        << log;
    EXPECT_GE(std::stoll(m[2]), 30);
    EXPECT_GT(std::stoll(m[3]), 20);
    EXPECT_GT(std::stoll(m[4]), 5);

    // Truth poses by time.
    std::map<long long, std::pair<double, double>> poses;
    for (const std::vector<std::string>& f : csvRows(ds + "/truth/poses.csv"))
        if (f.size() >= 3) poses[std::atoll(f[0].c_str())] = {std::atof(f[1].c_str()), std::atof(f[2].c_str())};
    ASSERT_GT(poses.size(), 300u);
    const double moved = std::hypot(poses.rbegin()->second.first, poses.rbegin()->second.second);
    EXPECT_GT(moved, 10.0) << "the dataset's rover should have driven";

    // dataset.yaml's base camp is sim.toml's [sim] base (the ENU origin of truth/).
    const std::string yaml = readFile(ds + "/dataset.yaml");
    auto yamlValue = [&](const std::string& key) {
        std::smatch v;
        EXPECT_TRUE(std::regex_search(yaml, v, std::regex(key + R"(: ([-0-9.eE+]+))"))) << key;
        return std::stod(v[1]);
    };
    GeographicLib::LocalCartesian enu(yamlValue("base_lat_deg"), yamlValue("base_lon_deg"),
                                      yamlValue("base_alt_m"));

    ASSERT_FALSE(listFiles(dir.file("rec"), "science-", ".csv").empty()) << log;
    int rows = 0, positioned = 0, outside = 0;
    double err2 = 0.0;
    for (const std::vector<std::string>& f : scienceRows(dir.file("rec"))) {
        ASSERT_GE(f.size(), 8u);
        ++rows;
        if (f[2].empty()) continue;
        const long long t = std::atoll(f[1].c_str());
        auto it = poses.upper_bound(t);  // the truth at or just before the sample time
        if (it == poses.begin()) continue;
        --it;
        double e = 0, n = 0, u = 0;
        enu.Forward(std::atof(f[2].c_str()), std::atof(f[3].c_str()), std::atof(f[4].c_str()), e, n, u);
        const double err = std::hypot(e - it->second.first, n - it->second.second);
        const double sigma = std::hypot(std::atof(f[5].c_str()), std::atof(f[6].c_str()));
        err2 += err * err;
        ++positioned;
        if (err > 3.0 * sigma + 1.0) ++outside;
    }
    EXPECT_NEAR(rows, samples, 2);
    ASSERT_GT(positioned, 50);
    const double rmse = std::sqrt(err2 / positioned);
    std::printf("replay: %d positioned rows, RMSE %.2f m against the truth, %d outside 3 sigma\n",
                positioned, rmse, outside);
    // The simulator's GPS: 4.1 m per axis. The localizer fuses it with the recorded commands
    // and the frames (1.7 m measured; 3.3 m, with 28 of 79 rows outside 3 sigma, when the
    // start's uncertainty lived in the particle spread that each frame's resampling collapsed).
    EXPECT_LT(rmse, 3.0);
    EXPECT_LE(outside, positioned / 20) << "more than 5% of the rows outside their own 3 sigma";
}

TEST_F(ReplayRunTest, ReplayOfATruncatedDatasetStillRunsAndCountsWhatItSkipped) {
    TempDir dir("snomote-replay-torn");
    const std::string ds = dir.file("dataset");
    ASSERT_EQ(std::system(("cp -r '" + dataset() + "' '" + ds + "'").c_str()), 0);
    // Cut adc.csv in the middle of a row and drop nmea.csv's tail: a copy interrupted.
    std::string adc = readFile(ds + "/adc.csv");
    writeFile(ds + "/adc.csv", adc.substr(0, adc.size() / 2 + 7));
    std::string nmea = readFile(ds + "/nmea.csv");
    writeFile(ds + "/nmea.csv", nmea.substr(0, nmea.size() - 5));
    ::unlink((ds + "/frames.csv").c_str());
    writeFile(dir.file("replay.toml"), config(true, dir.file("rec")));
    const pid_t replay = spawnLogged(kBin + "snomoted", {"--config", dir.file("replay.toml"), "--replay", ds},
                                     dir.file("replay.log"));
    ASSERT_GT(replay, 0);
    const std::string log_path = dir.file("replay.log");
    ASSERT_EQ(waitExit(replay, kTimeoutS), 0) << readFile(log_path);
    const std::string log = readFile(log_path);
    EXPECT_NE(log.find("frames absent"), std::string::npos) << log;
    std::smatch m;
    ASSERT_TRUE(std::regex_search(log, m, std::regex(R"((\d+) dataset rows skipped)"))) << log;
    EXPECT_EQ(std::stoi(m[1]), 2) << "one torn row in adc.csv and one in nmea.csv";
}

// A field run: the daemon records its raw dataset (record.raw_enabled) while driving (here in
// the lockstep simulator, standing in for the rover), then --replay plays that recording with
// the simulator off. The GPS bytes, ADC readings and commands are the ones the live loop used,
// on the same ticks, so the replayed science log repeats the live one.
TEST_F(ReplayRunTest, ReplayOfARecordedRunRepeatsItsScienceLog) {
    TempDir dir("snomote-replay-field");
    std::string live = config(false, "");
    live = patchToml(live, "record", "dir", "\"" + dir.file("live") + "\"");
    live = patchToml(live, "record", "raw_enabled", "true");
    writeFile(dir.file("live.toml"), live);
    const pid_t run = spawnLogged(kBin + "snomoted", {"--config", dir.file("live.toml"), "--duration", "30"},
                                  dir.file("live.log"));
    ASSERT_GT(run, 0);
    ASSERT_EQ(waitExit(run, kTimeoutS), 0) << readFile(dir.file("live.log"));
    const std::vector<std::string> raws = listFiles(dir.file("live"), "raw-", "");
    ASSERT_EQ(raws.size(), 1u) << readFile(dir.file("live.log"));
    EXPECT_GT(readFile(raws[0] + "/nmea.log").size(), 1000u);
    EXPECT_GT(countRows(raws[0] + "/commands.csv"), 200u);
    EXPECT_GT(countRows(raws[0] + "/adc.csv"), 50u);
    // The camera stages' frames at record.raw_frame_rate_hz (config/sim.toml: 5 Hz, the camera's
    // rate, so the replayed localizer sees every frame the live one used; 30 s).
    EXPECT_GT(countRows(raws[0] + "/frames.csv"), 40u);

    // The replay: the rover's view only (no [sim]); the base camp as the live run adopted it.
    std::string cfg = config(true, dir.file("replayed"));
    std::smatch m;
    const std::string sim_section = live.substr(live.find("\n[sim]"));
    for (const char* key : {"base_lat_deg", "base_lon_deg", "base_alt_m"}) {
        ASSERT_TRUE(std::regex_search(sim_section, m, std::regex(std::string("\n") + key + R"( = ([-0-9.]+))")));
        cfg = patchToml(cfg, "mission", key, m[1]);
    }
    writeFile(dir.file("replay.toml"), cfg);
    const pid_t replay = spawnLogged(kBin + "snomoted", {"--config", dir.file("replay.toml"), "--replay", raws[0]},
                                     dir.file("replay.log"));
    ASSERT_GT(replay, 0);
    ASSERT_EQ(waitExit(replay, kTimeoutS), 0) << readFile(dir.file("replay.log"));
    EXPECT_NE(readFile(dir.file("replay.log")).find("commands "), std::string::npos);
    // The recorded frames went through the replayed loop's camera stages.
    const std::string replay_log = readFile(dir.file("replay.log"));
    ASSERT_TRUE(std::regex_search(replay_log, m, std::regex(R"((\d+) frames delivered)")))
        << replay_log;
    EXPECT_GT(std::stoi(m[1]), 40);

    auto science = [](const std::string& d) {
        std::map<long long, std::vector<std::string>> rows;
        for (std::vector<std::string>& f : scienceRows(d))
            if (f.size() > 10 && !f[2].empty()) rows[std::atoll(f[1].c_str())] = std::move(f);
        return rows;
    };
    const auto a = science(dir.file("live")), b = science(dir.file("replayed"));
    ASSERT_GT(a.size(), 40u);
    int common = 0;
    double max_err = 0.0;
    for (const auto& [t, row] : a) {
        const auto it = b.find(t);
        if (it == b.end()) continue;
        ++common;
        GeographicLib::LocalCartesian enu(std::atof(row[2].c_str()), std::atof(row[3].c_str()), 0.0);
        double e = 0, n = 0, u = 0;
        enu.Forward(std::atof(it->second[2].c_str()), std::atof(it->second[3].c_str()), 0.0, e, n, u);
        max_err = std::max(max_err, std::hypot(e, n));
        EXPECT_EQ(row[8], it->second[8]) << "temperature at " << t;
        EXPECT_EQ(row[10], it->second[10]) << "pressure at " << t;
    }
    std::printf("recorded run: %d rows in both logs, largest position difference %.3f m\n", common, max_err);
    EXPECT_GE(common, static_cast<int>(a.size()) - 2);
    EXPECT_LT(max_err, 0.5);
}

}  // namespace
