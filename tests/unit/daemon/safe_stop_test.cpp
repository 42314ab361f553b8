// The built snomoted binary against a temporary directory laid out like /sys/class/pwm:
// --safe-stop and SIGTERM both leave the outputs neutral.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <thread>

#include "../drivers/temp_tree.h"

using snomote::test::TempTree;

namespace {

const std::string kDaemon = std::string(SNOMOTE_BINARY_DIR) + "/bin/snomoted";

void layOut(const TempTree& t, const char* servo_enable = "1\n") {
    t.makePwmChip(0);
    // As a crashed run would leave them: both enabled, motor at 60 %, servo hard left.
    t.makePwmChannel(0, 0, "50000\n", "30000\n", "1\n");
    t.makePwmChannel(0, 1, "20000000\n", "2000000\n", servo_enable);
}

std::string config(const TempTree& t, const std::string& extra = "") {
    const std::string path = t.path("snomoted.toml");
    t.write("snomoted.toml",
            "[actuators]\nbackend = \"sysfs\"\narm_at_start = true\n"
            "[pwm]\nsysfs_dir = \"" +
                t.root() + "\"\nexport_timeout_ms = 100\n" + extra);
    return path;
}

// Runs snomoted with `args`; returns its exit status (or -1).
int run(const std::vector<std::string>& args) {
    const pid_t pid = ::fork();
    if (pid == 0) {
        std::vector<char*> argv;
        argv.push_back(const_cast<char*>(kDaemon.c_str()));
        for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
        argv.push_back(nullptr);
        ::execv(kDaemon.c_str(), argv.data());
        ::_exit(127);
    }
    int status = 0;
    if (pid < 0 || ::waitpid(pid, &status, 0) != pid) return -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

void expectNeutral(const TempTree& t) {
    EXPECT_EQ(t.read("pwmchip0/pwm0/duty_cycle"), "0\n") << "motor duty 0";
    EXPECT_EQ(t.read("pwmchip0/pwm0/enable"), "0\n") << "motor PWM disabled";
    EXPECT_EQ(t.read("pwmchip0/pwm1/duty_cycle"), "1500000\n") << "servo centred";
    EXPECT_EQ(t.read("pwmchip0/pwm1/enable"), "0\n") << "servo PWM disabled";
}

TEST(SafeStop, LeavesTheFakeSysfsNeutral) {
    TempTree t;
    layOut(t);
    EXPECT_EQ(run({"--safe-stop", "--config", config(t)}), 0);
    expectNeutral(t);
}

TEST(SafeStop, NeutralisesWhatItCanWhenADeviceIsMissing) {
    TempTree t;
    layOut(t);
    // The servo's channel does not exist: exit 3 (hardware), but the motor is still stopped.
    EXPECT_EQ(run({"--safe-stop", "--config", config(t, "servo_channel = 7\n")}), 3);
    EXPECT_EQ(t.read("pwmchip0/pwm0/duty_cycle"), "0\n");
    EXPECT_EQ(t.read("pwmchip0/pwm0/enable"), "0\n");
}

TEST(SafeStop, NothingToDoWithoutHardware) {
    TempTree t;
    t.write("none.toml", "[actuators]\nbackend = \"none\"\n");
    EXPECT_EQ(run({"--safe-stop", "--config", t.path("none.toml")}), 0);
}

TEST(Daemon, SigtermEndsNeutral) {
    TempTree t;
    layOut(t, "0\n");  // so "1" below means the daemon armed
    const std::string cfg = config(t);
    const pid_t pid = ::fork();
    if (pid == 0) {
        ::execl(kDaemon.c_str(), kDaemon.c_str(), "--config", cfg.c_str(), nullptr);
        ::_exit(127);
    }
    ASSERT_GT(pid, 0);
    // Armed at start: the servo pulse train starts (centred). Wait for it (bounded).
    bool armed = false;
    for (int i = 0; i < 1000 && !armed; ++i) {
        armed = t.read("pwmchip0/pwm1/enable") == "1\n";
        if (!armed) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    EXPECT_TRUE(armed) << "the daemon did not arm";
    EXPECT_EQ(t.read("pwmchip0/pwm1/duty_cycle"), "1500000\n");
    ASSERT_EQ(::kill(pid, SIGTERM), 0);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 0);
    expectNeutral(t);
}

}  // namespace
