// snomoted as a process: signals (SIGTERM, SIGINT, SIGHUP with good and bad files, SIGUSR1),
// exit codes, --check-config, --print-config and --version.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace {

const std::string kBinary = std::string(SNOMOTE_BINARY_DIR) + "/bin/snomoted";

class TempDir {
public:
    TempDir() {
        char tmpl[] = "/tmp/snomoted-test-XXXXXX";
        path_ = mkdtemp(tmpl);
    }
    ~TempDir() { std::system(("rm -rf " + path_).c_str()); }
    std::string file(const std::string& name) const { return path_ + "/" + name; }
    const std::string& path() const { return path_; }

private:
    std::string path_;
};

void writeFile(const std::string& path, const std::string& text) {
    std::ofstream(path, std::ios::trunc) << text;
}

std::string readFile(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

struct Process {
    pid_t pid = -1;
    std::string log;  // file receiving stdout and stderr
};

Process spawn(const std::vector<std::string>& args, const std::string& log) {
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(kBinary.c_str()));
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    Process p;
    p.log = log;
    EXPECT_EQ(posix_spawn(&p.pid, kBinary.c_str(), &fa, nullptr, argv.data(), environ), 0);
    posix_spawn_file_actions_destroy(&fa);
    return p;
}

// Waits up to `timeout_s` for the process to exit; returns its exit code, or -1 on timeout
// (the process is then killed), or 128+signal.
int waitExit(const Process& p, double timeout_s) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < until) {
        int status = 0;
        if (waitpid(p.pid, &status, WNOHANG) == p.pid)
            return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    kill(p.pid, SIGKILL);
    waitpid(p.pid, nullptr, 0);
    return -1;
}

// Waits up to `timeout_s` (generous: CI machines are slow) for `text` to appear `times` times.
bool waitLog(const Process& p, const std::string& text, double timeout_s = 30.0, int times = 1) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < until) {
        const std::string log = readFile(p.log);
        int n = 0;
        for (size_t pos = log.find(text); pos != std::string::npos; pos = log.find(text, pos + 1))
            ++n;
        if (n >= times) return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
}

int runToEnd(const std::vector<std::string>& args, const std::string& log) {
    return waitExit(spawn(args, log), 60.0);
}

const char* kGoodConfig = "[loop]\nrate_hz = 20\n[log]\nlevel = \"info\"\n";

TEST(DaemonProcessTest, SigtermStopsPromptlyWithExitZero) {
    TempDir dir;
    writeFile(dir.file("c.toml"), kGoodConfig);
    Process p = spawn({"--config", dir.file("c.toml")}, dir.file("log"));
    ASSERT_TRUE(waitLog(p, "running at")) << readFile(p.log);
    const auto t0 = std::chrono::steady_clock::now();
    kill(p.pid, SIGTERM);
    EXPECT_EQ(waitExit(p, 30.0), 0) << readFile(p.log);
    const double stop_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("SIGTERM to exit: %.3f s\n", stop_s);
    const std::string log = readFile(p.log);
    EXPECT_NE(log.find("stopping after"), std::string::npos) << log;
    EXPECT_NE(log.find("(signal)"), std::string::npos) << log;
    EXPECT_NE(log.find("stage"), std::string::npos) << "statistics at exit: " << log;
}

TEST(DaemonProcessTest, SigintStopsToo) {
    TempDir dir;
    writeFile(dir.file("c.toml"), kGoodConfig);
    Process p = spawn({"--config", dir.file("c.toml")}, dir.file("log"));
    ASSERT_TRUE(waitLog(p, "running at")) << readFile(p.log);
    kill(p.pid, SIGINT);
    EXPECT_EQ(waitExit(p, 30.0), 0) << readFile(p.log);
}

TEST(DaemonProcessTest, Sigusr1LogsStatistics) {
    TempDir dir;
    writeFile(dir.file("c.toml"), kGoodConfig);
    Process p = spawn({"--config", dir.file("c.toml")}, dir.file("log"));
    ASSERT_TRUE(waitLog(p, "running at")) << readFile(p.log);
    kill(p.pid, SIGUSR1);
    EXPECT_TRUE(waitLog(p, "budget_us")) << readFile(p.log);
    EXPECT_TRUE(waitLog(p, "notify ")) << readFile(p.log);
    kill(p.pid, SIGTERM);
    EXPECT_EQ(waitExit(p, 30.0), 0);
}

TEST(DaemonProcessTest, SighupReloadsGoodFileAndKeepsOldOnBadFile) {
    TempDir dir;
    const std::string cfg = dir.file("c.toml");
    writeFile(cfg, kGoodConfig);
    Process p = spawn({"--config", cfg}, dir.file("log"));
    ASSERT_TRUE(waitLog(p, "running at")) << readFile(p.log);

    // Good file: a reloadable key applies, a non-reloadable one is reported and kept.
    writeFile(cfg, "[loop]\nrate_hz = 50\n[log]\nlevel = \"debug\"\n");
    kill(p.pid, SIGHUP);
    ASSERT_TRUE(waitLog(p, "reloaded " + cfg)) << readFile(p.log);
    EXPECT_TRUE(waitLog(p, "loop.rate_hz is not reloadable")) << readFile(p.log);

    // Bad file: refused with the file, line and key; the daemon keeps running.
    writeFile(cfg, "[loop]\nrate_hz = 10\nstats_interval_s = -4\n");
    kill(p.pid, SIGHUP);
    EXPECT_TRUE(waitLog(p, "reload refused, keeping the running config: " + cfg +
                               ":3: loop.stats_interval_s: -4 is out of range"))
        << readFile(p.log);
    kill(p.pid, SIGUSR1);  // still alive and looping
    EXPECT_TRUE(waitLog(p, "budget_us")) << readFile(p.log);
    kill(p.pid, SIGTERM);
    EXPECT_EQ(waitExit(p, 30.0), 0) << readFile(p.log);
}

TEST(DaemonProcessTest, BadConfigExitsTwoBeforeStarting) {
    TempDir dir;
    writeFile(dir.file("c.toml"), "[loop]\nrate_hzz = 10\n");
    EXPECT_EQ(runToEnd({"--config", dir.file("c.toml")}, dir.file("log")), 2);
    const std::string log = readFile(dir.file("log"));
    EXPECT_EQ(log, "snomoted: " + dir.file("c.toml") +
                       ":2: unknown key 'loop.rate_hzz' (did you mean 'rate_hz'?)\n");
    EXPECT_EQ(runToEnd({"--config", dir.file("missing.toml")}, dir.file("log")), 2);
    EXPECT_EQ(runToEnd({"--bogus"}, dir.file("log")), 2);
}

TEST(DaemonProcessTest, CheckConfig) {
    TempDir dir;
    for (const char* f : {"snomoted.toml", "sim.toml"}) {
        EXPECT_EQ(runToEnd({"--check-config", std::string(SNOMOTE_SOURCE_DIR) + "/config/" + f},
                           dir.file("log")),
                  0)
            << readFile(dir.file("log"));
    }
    writeFile(dir.file("bad.toml"), "[loop]\nrate_hz = 0\n");
    EXPECT_EQ(runToEnd({"--check-config", dir.file("bad.toml")}, dir.file("log")), 2);
    EXPECT_NE(readFile(dir.file("log")).find("bad.toml:2: loop.rate_hz: 0 is out of range"),
              std::string::npos);
}

TEST(DaemonProcessTest, PrintConfigRoundTrips) {
    TempDir dir;
    writeFile(dir.file("c.toml"), kGoodConfig);
    ASSERT_EQ(runToEnd({"--print-config", "--config", dir.file("c.toml")}, dir.file("out.toml")), 0);
    EXPECT_NE(readFile(dir.file("out.toml")).find("rate_hz = 20.0"), std::string::npos);
    EXPECT_EQ(runToEnd({"--check-config", dir.file("out.toml")}, dir.file("log")), 0)
        << readFile(dir.file("log"));
}

// --scenario: the scenario's world over config/sim.toml, the daemon's camera kept; a reload
// keeps the scenario (it would otherwise report every world key as not reloadable).
TEST(DaemonProcessTest, ScenarioGivesTheWorldAndKeepsTheDaemonsCamera) {
    TempDir dir;
    const std::string src = SNOMOTE_SOURCE_DIR;
    const std::string sim = src + "/config/sim.toml";
    const std::string scenario = src + "/config/scenarios/crevasse-field.toml";
    ASSERT_EQ(runToEnd({"--print-config", "--config", sim, "--scenario", scenario}, dir.file("out.toml")), 0)
        << readFile(dir.file("out.toml"));
    const std::string out = readFile(dir.file("out.toml"));
    const size_t sim_at = out.find("\n[sim]\n");
    ASSERT_NE(sim_at, std::string::npos) << out;
    const std::string sim_section = out.substr(sim_at, out.find("\n[", sim_at + 1) - sim_at);
    EXPECT_NE(sim_section.find("\nseed = 7\n"), std::string::npos) << sim_section;  // the scenario's
    EXPECT_NE(sim_section.find("\ncamera_rate_hz = 5.0\n"), std::string::npos) << sim_section;  // sim.toml's
    EXPECT_EQ(runToEnd({"--check-config", sim, "--scenario", dir.file("missing.toml")}, dir.file("log")), 2);
    EXPECT_NE(readFile(dir.file("log")).find("missing.toml"), std::string::npos) << readFile(dir.file("log"));
    EXPECT_EQ(runToEnd({"--config", sim, "--scenario", scenario, "--replay", dir.path()}, dir.file("log")), 2);

    // Run it on a copy of sim.toml (a reload re-reads the file) for 100 ticks = 10 simulated s.
    const std::string cfg = dir.file("sim.toml");
    writeFile(cfg, readFile(sim));
    Process p = spawn({"--config", cfg, "--scenario", scenario, "--duration", "10"}, dir.file("run.log"));
    ASSERT_TRUE(waitLog(p, "simulating the world of " + scenario + " (seed 7) under " + cfg, 120.0))
        << readFile(p.log);
    ASSERT_TRUE(waitLog(p, "running at", 120.0)) << readFile(p.log);
    kill(p.pid, SIGHUP);
    EXPECT_TRUE(waitLog(p, "reloaded " + cfg, 120.0)) << readFile(p.log);
    EXPECT_EQ(waitExit(p, 600.0), 0) << readFile(p.log);
    const std::string log = readFile(p.log);
    EXPECT_EQ(log.find("not reloadable"), std::string::npos) << log;
    EXPECT_EQ(log.find("differs from camera.rate_hz"), std::string::npos) << log;
}

TEST(DaemonProcessTest, VersionAndDuration) {
    TempDir dir;
    EXPECT_EQ(runToEnd({"--version"}, dir.file("log")), 0);
    EXPECT_EQ(readFile(dir.file("log")).rfind("snomoted ", 0), 0u);
    writeFile(dir.file("c.toml"), "[loop]\nclock = \"sim\"\n");
    EXPECT_EQ(runToEnd({"--config", dir.file("c.toml"), "--duration", "3"}, dir.file("log")), 0);
    EXPECT_NE(readFile(dir.file("log")).find("stopping after 30 ticks"), std::string::npos)
        << readFile(dir.file("log"));
}

}  // namespace
