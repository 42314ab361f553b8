// End to end: the real snomoted on config/sim.toml (real-time clock, the web view on a free
// port), the page opened in headless Chromium with no network beyond 127.0.0.1. Checks that
// the annotated frame and the status table appear, that the values move between two loads,
// and saves a screenshot into the build tree (web-e2e/operator_view.png).
// Skips only when Chromium is not installed (Debian package chromium).
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <httplib.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

extern char** environ;

namespace {

const std::string kDaemon = std::string(SNOMOTE_BINARY_DIR) + "/bin/snomoted";
const std::string kOutDir = std::string(SNOMOTE_BINARY_DIR) + "/web-e2e";

std::string readFile(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

// Sets `key = value` in [section] of a TOML text; false when the section has no such line.
bool setKey(std::string& toml, const std::string& section, const std::string& key,
            const std::string& value) {
    const size_t sec = toml.find("\n[" + section + "]\n");
    if (sec == std::string::npos) return false;
    const size_t next = toml.find("\n[", sec + 1);
    const size_t line = toml.find("\n" + key + " = ", sec);
    if (line == std::string::npos || (next != std::string::npos && line > next)) return false;
    const size_t end = toml.find('\n', line + 1);
    toml.replace(line + 1, end - line - 1, key + " = " + value);
    return true;
}

std::string findChromium() {
    if (const char* env = std::getenv("SNOMOTE_CHROMIUM")) return env;
    for (const char* p :
         {"/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/lib/chromium/chromium"})
        if (access(p, X_OK) == 0) return p;
    return {};
}

// Headless chromium usually needs 2-10 s per page, but next to the sanitized suite on two
// loaded cores one screenshot took over 25 s (CI, session 7), and at a load of 7-12 (benchmarks
// beside the suite, sessions 12 and 13) the screenshot passed 120 s: a generous bound, not a
// timing check.
constexpr int kChromiumTimeoutS = 400;

// Runs argv with stdout and stderr to files, in its own process group; kills the group after
// `timeout_s`. Returns the exit status (-1 when it had to be killed or could not start).
int run(const std::vector<std::string>& args, const std::string& out, const std::string& err,
        int timeout_s, pid_t* background = nullptr) {
    std::vector<char*> argv;
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (err == out)
        posix_spawn_file_actions_adddup2(&fa, 1, 2);
    else
        posix_spawn_file_actions_addopen(&fa, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawnattr_t attr;
    posix_spawnattr_init(&attr);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);
    posix_spawnattr_setpgroup(&attr, 0);
    pid_t pid = -1;
    const int rc = posix_spawn(&pid, argv[0], &fa, &attr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    posix_spawnattr_destroy(&attr);
    if (rc != 0) return -1;
    if (background) {
        *background = pid;
        return 0;
    }
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(timeout_s);
    int status = 0;
    while (waitpid(pid, &status, WNOHANG) == 0) {
        if (std::chrono::steady_clock::now() > deadline) {
            kill(-pid, SIGKILL);
            waitpid(pid, &status, 0);
            return -1;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    kill(-pid, SIGKILL);  // helpers Chromium may have left in its group
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// Headless Chromium with no network but 127.0.0.1: every other host resolves to nothing and
// any other connection would go to a proxy on the discard port that nobody serves.
std::vector<std::string> chromiumArgs(const std::string& chromium, const std::string& profile) {
    return {chromium,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--no-default-browser-check",
            "--user-data-dir=" + profile,
            "--proxy-server=127.0.0.1:9",
            "--proxy-bypass-list=127.0.0.1",
            "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-extensions",
            "--disable-default-apps",
            "--mute-audio",
            "--hide-scrollbars",
            "--virtual-time-budget=4000"};
}

// The text of the element with id `id` (first text up to the next tag), or "".
std::string elementText(const std::string& dom, const std::string& id) {
    const std::regex re("id=\"" + id + "\"[^>]*>([^<]*)<");
    std::smatch m;
    return std::regex_search(dom, m, re) ? m[1].str() : std::string();
}

// The opening tag of the element with id `id`, or "".
std::string elementTag(const std::string& dom, const std::string& id) {
    const std::regex re("<[a-z]+[^>]*id=\"" + id + "\"[^>]*>");
    std::smatch m;
    return std::regex_search(dom, m, re) ? m[0].str() : std::string();
}

std::string attribute(const std::string& tag, const std::string& name) {
    const std::regex re(" " + name + "=\"([^\"]*)\"");
    std::smatch m;
    return std::regex_search(tag, m, re) ? m[1].str() : std::string();
}

class OperatorViewE2E : public ::testing::Test {
  protected:
    void TearDown() override {
        if (daemon_ > 0) {
            kill(daemon_, SIGTERM);
            int status = 0;
            waitpid(daemon_, &status, 0);
        }
        if (!tmp_.empty()) std::system(("rm -rf " + tmp_).c_str());
    }
    pid_t daemon_ = -1;
    std::string tmp_;
};

TEST_F(OperatorViewE2E, PageShowsTheAnnotatedFrameAndLiveStatus) {
    const std::string chromium = findChromium();
    if (chromium.empty())
        GTEST_SKIP() << "chromium is not installed (apt-get install chromium; "
                        "cmake/setup-debian.sh lists it)";

    char tmpl[] = "/tmp/snomote-web-e2e-XXXXXX";
    ASSERT_TRUE(mkdtemp(tmpl));
    tmp_ = tmpl;
    mkdir(kOutDir.c_str(), 0755);

    // config/sim.toml on the real-time clock (so there is time to look), with the view on.
    std::string toml = readFile(std::string(SNOMOTE_SOURCE_DIR) + "/config/sim.toml");
    ASSERT_TRUE(setKey(toml, "loop", "clock", "\"monotonic\""));
    ASSERT_TRUE(setKey(toml, "web", "enabled", "true"));
    ASSERT_TRUE(setKey(toml, "web", "port", "0"));
    ASSERT_TRUE(setKey(toml, "record", "dir", "\"" + tmp_ + "/record\""));
    const std::string config = tmp_ + "/sim-web.toml";
    std::ofstream(config) << toml;

    const std::string daemon_log = tmp_ + "/snomoted.log";
    ASSERT_EQ(
        run({kDaemon, "--config", config, "--duration", "50"}, daemon_log, daemon_log, 0, &daemon_),
        0);
    int port = 0;
    const std::regex listening("operator's view on http://127\\.0\\.0\\.1:([0-9]+)/");
    for (int i = 0; i < 400 && port == 0; ++i) {
        std::smatch m;
        const std::string log = readFile(daemon_log);
        if (std::regex_search(log, m, listening))
            port = std::stoi(m[1].str());
        else
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ASSERT_GT(port, 0) << readFile(daemon_log);
    const std::string url = "http://127.0.0.1:" + std::to_string(port) + "/";

    // Frames are rendered only while someone watches and the loop runs in real time: ask for
    // one until it is there, so the page finds a frame within its virtual time.
    httplib::Client c("127.0.0.1", port);
    c.set_read_timeout(5, 0);
    // The map needs a first track point too (the localizer's first fix, then the first
    // metres): on a slow sanitizer build it can come after the first frame.
    bool have_frame = false, have_track = false;
    for (int i = 0; i < 900 && !(have_frame && have_track); ++i) {  // up to 90 s (sanitizers)
        if (!have_frame) {
            auto res = c.Get("/frame.jpg");
            have_frame = res && res->status == 200;
        }
        if (!have_track) {
            auto res = c.Get("/track.json");
            have_track = res && res->status == 200 &&
                         res->body.find("\"track\":[]") == std::string::npos &&
                         res->body.find("\"track\":[") != std::string::npos;
        }
        if (!(have_frame && have_track)) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    ASSERT_TRUE(have_frame) << readFile(daemon_log);
    ASSERT_TRUE(have_track) << readFile(daemon_log);

    auto load = [&](const std::string& name) {
        const std::string out = tmp_ + "/" + name + ".html";
        std::vector<std::string> args = chromiumArgs(chromium, tmp_ + "/profile-" + name);
        args.push_back("--dump-dom");
        args.push_back(url);
        const int rc = run(args, out, tmp_ + "/" + name + ".err", kChromiumTimeoutS);
        EXPECT_EQ(rc, 0) << readFile(tmp_ + "/" + name + ".err");
        return readFile(out);
    };
    const std::string first = load("first");
    // The status table is there and filled from /status.json.
    ASSERT_NE(first.find("id=\"status\""), std::string::npos) << first;
    ASSERT_NE(first.find("id=\"stages\""), std::string::npos);
    const std::string ticks1 = elementText(first, "v-ticks");
    ASSERT_FALSE(ticks1.empty() || ticks1 == "-") << first;
    const std::string state1 = elementText(first, "v-state");
    EXPECT_NE(state1.find(" for "), std::string::npos) << state1;
    EXPECT_NE(elementText(first, "v-gps").find("sats"), std::string::npos);
    EXPECT_NE(first.find(">sense<"), std::string::npos);  // a row of the stage table
    EXPECT_NE(first.find(">web<"), std::string::npos);
    // The annotated frame loaded (the page counts loads and notes its width).
    const std::string img = elementTag(first, "frame");
    ASSERT_FALSE(img.empty()) << first;
    EXPECT_EQ(img.find(" hidden"), std::string::npos) << img;
    EXPECT_GE(std::atoi(attribute(img, "data-loads").c_str()), 1) << img;
    EXPECT_EQ(attribute(img, "data-width"), "640") << img;
    EXPECT_GE(std::atoi(attribute(elementTag(first, "map"), "data-track-points").c_str()), 1);

    std::this_thread::sleep_for(std::chrono::seconds(1));
    const std::string second = load("second");
    const std::string ticks2 = elementText(second, "v-ticks");
    ASSERT_FALSE(ticks2.empty() || ticks2 == "-") << second;
    EXPECT_GT(std::stoull(ticks2), std::stoull(ticks1));
    EXPECT_NE(elementText(second, "v-loop"), elementText(first, "v-loop"));
    EXPECT_GE(std::atoi(attribute(elementTag(second, "frame"), "data-loads").c_str()), 1);

    // The screenshot, for people (and kept in the build tree).
    const std::string shot = kOutDir + "/operator_view.png";
    std::remove(shot.c_str());
    std::vector<std::string> args = chromiumArgs(chromium, tmp_ + "/profile-shot");
    args.push_back("--window-size=1280,1200");
    args.push_back("--screenshot=" + shot);
    args.push_back(url);
    EXPECT_EQ(run(args, tmp_ + "/shot.out", tmp_ + "/shot.err", kChromiumTimeoutS), 0)
        << readFile(tmp_ + "/shot.err");
    const cv::Mat png = cv::imread(shot, cv::IMREAD_COLOR);
    ASSERT_FALSE(png.empty()) << shot;
    EXPECT_EQ(png.cols, 1280);
    cv::Scalar mean, sd;
    cv::meanStdDev(png, mean, sd);
    EXPECT_GT(sd[0] + sd[1] + sd[2], 10.0);  // not a blank page

    // The daemon ends cleanly on SIGTERM.
    kill(daemon_, SIGTERM);
    int status = 0;
    waitpid(daemon_, &status, 0);
    daemon_ = -1;
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << readFile(daemon_log);
    const std::string log = readFile(daemon_log);
    EXPECT_EQ(log.find("running without the operator's view"), std::string::npos);
}

}  // namespace
