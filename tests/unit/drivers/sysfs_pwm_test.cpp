#include "snomote/drivers/sysfs_pwm.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>

#include <atomic>
#include <chrono>
#include <thread>

#include "temp_tree.h"

using snomote::drivers::SysfsPwm;
using snomote::drivers::SysfsPwmOptions;
using snomote::test::TempTree;

namespace {

SysfsPwmOptions options(const TempTree& t, int chip = 0, int channel = 0) {
    SysfsPwmOptions o;
    o.sysfs_dir = t.root();
    o.chip = chip;
    o.channel = channel;
    o.export_timeout_ms = 200;
    return o;
}

TEST(SysfsPwm, OpensAnExportedChannelAndReadsItsState) {
    TempTree t;
    t.makePwmChip(0);
    t.makePwmChannel(0, 1, "20000000\n", "1500000\n", "1\n");
    std::string err;
    auto pwm = SysfsPwm::open(options(t, 0, 1), err);
    ASSERT_TRUE(pwm) << err;
    EXPECT_EQ(pwm->periodNs(), 20000000u);
    EXPECT_EQ(pwm->dutyNs(), 1500000u);
    EXPECT_TRUE(pwm->enabled());
    EXPECT_EQ(t.read("pwmchip0/export"), "") << "an exported channel is not exported again";
    EXPECT_EQ(t.read("pwmchip0/pwm1/enable"), "1\n") << "opening does not change the output";
}

TEST(SysfsPwm, ExportsAndWaitsForTheChannelToAppear) {
    TempTree t;
    t.makePwmChip(2);
    // Play the kernel: once "3" is written to export, pwm3/ appears a little later.
    std::atomic<bool> done{false};
    std::thread kernel([&] {
        for (int i = 0; i < 400 && !done; ++i) {
            if (t.read("pwmchip2/export") == "3") {
                std::this_thread::sleep_for(std::chrono::milliseconds(30));
                t.makePwmChannel(2, 3);
                return;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(2));
        }
    });
    std::string err;
    auto o = options(t, 2, 3);
    o.export_timeout_ms = 2000;
    auto pwm = SysfsPwm::open(o, err);
    done = true;
    kernel.join();
    ASSERT_TRUE(pwm) << err;
    EXPECT_EQ(t.read("pwmchip2/export"), "3");
    EXPECT_EQ(pwm->path(), t.path("pwmchip2/pwm3"));
}

TEST(SysfsPwm, GivesUpWhenTheChannelNeverAppears) {
    TempTree t;
    t.makePwmChip(0);
    std::string err;
    EXPECT_FALSE(SysfsPwm::open(options(t), err));
    EXPECT_NE(err.find("not writable after 200 ms"), std::string::npos) << err;
}

TEST(SysfsPwm, RefusesAMissingChip) {
    TempTree t;
    std::string err;
    EXPECT_FALSE(SysfsPwm::open(options(t, 4), err));
    EXPECT_NE(err.find("pwmchip4"), std::string::npos) << err;
}

TEST(SysfsPwm, ReportsAnExportThatFails) {
    TempTree t;
    t.write("pwmchip0/export/x", "");  // export is a directory: writing it fails (EISDIR)
    std::string err;
    EXPECT_FALSE(SysfsPwm::open(options(t), err));
    EXPECT_NE(err.find("export"), std::string::npos) << err;
}

// Makes every descriptor this process holds on `path` fail its writes (ENOSPC), as a sysfs
// attribute does when the kernel rejects a value.
int breakWrites(const std::string& path) {
    const int full = ::open("/dev/full", O_WRONLY);
    int broken = 0;
    for (int fd = 3; fd < 1024 && full >= 0; ++fd) {
        char link[64], target[4096];
        std::snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
        const ssize_t n = ::readlink(link, target, sizeof target - 1);
        if (n <= 0) continue;
        target[n] = '\0';
        if (path == target && ::dup2(full, fd) == fd) ++broken;
    }
    if (full >= 0) ::close(full);
    return broken;
}

TEST(SysfsPwm, WritesEachFileAndLeavesNoTail) {
    TempTree t;
    t.makePwmChip(0);
    t.makePwmChannel(0, 0, "20000000\n", "1500000\n", "1\n");
    std::string err;
    auto pwm = SysfsPwm::open(options(t), err);
    ASSERT_TRUE(pwm) << err;
    ASSERT_TRUE(pwm->setPeriodNs(50000));
    EXPECT_EQ(t.read("pwmchip0/pwm0/duty_cycle"), "0\n");
    EXPECT_EQ(t.read("pwmchip0/pwm0/period"), "50000\n");
    EXPECT_EQ(pwm->dutyNs(), 0u);
    EXPECT_EQ(pwm->periodNs(), 50000u);
    ASSERT_TRUE(pwm->setDutyNs(25000));
    EXPECT_EQ(t.read("pwmchip0/pwm0/duty_cycle"), "25000\n");
    ASSERT_TRUE(pwm->setDutyNs(7));
    EXPECT_EQ(t.read("pwmchip0/pwm0/duty_cycle"), "7\n") << "a shorter value leaves no tail";
    ASSERT_TRUE(pwm->setEnabled(false));
    EXPECT_EQ(t.read("pwmchip0/pwm0/enable"), "0\n");
    ASSERT_TRUE(pwm->setEnabled(true));
    EXPECT_EQ(t.read("pwmchip0/pwm0/enable"), "1\n");
    EXPECT_TRUE(pwm->setPeriodNs(50000)) << "same period: nothing to write";
    EXPECT_EQ(t.read("pwmchip0/pwm0/duty_cycle"), "7\n");
    EXPECT_EQ(pwm->writeErrors(), 0u);
}

TEST(SysfsPwm, DutyIsZeroedBeforeThePeriodIsWritten) {
    TempTree t;
    t.makePwmChip(0);
    t.makePwmChannel(0, 0, "20000000\n", "1500000\n", "1\n");
    std::string err;
    auto pwm = SysfsPwm::open(options(t), err);
    ASSERT_TRUE(pwm) << err;
    ASSERT_EQ(breakWrites(t.path("pwmchip0/pwm0/period")), 1);
    EXPECT_FALSE(pwm->setPeriodNs(50000));
    EXPECT_EQ(t.read("pwmchip0/pwm0/duty_cycle"), "0\n") << "duty went to 0 first";
    EXPECT_EQ(pwm->periodNs(), 20000000u);
    EXPECT_EQ(pwm->writeErrors(), 1u);
}

TEST(SysfsPwm, PeriodIsLeftAloneWhenZeroingTheDutyFails) {
    TempTree t;
    t.makePwmChip(0);
    t.makePwmChannel(0, 0, "20000000\n", "1500000\n", "1\n");
    std::string err;
    auto pwm = SysfsPwm::open(options(t), err);
    ASSERT_TRUE(pwm) << err;
    ASSERT_EQ(breakWrites(t.path("pwmchip0/pwm0/duty_cycle")), 1);
    EXPECT_FALSE(pwm->setPeriodNs(50000));
    EXPECT_EQ(t.read("pwmchip0/pwm0/period"), "20000000\n");
    EXPECT_EQ(pwm->periodNs(), 20000000u);
    EXPECT_EQ(pwm->writeErrors(), 1u);
    EXPECT_FALSE(pwm->setDutyNs(10));
    EXPECT_EQ(pwm->writeErrors(), 2u) << "every failed write is counted";
}

TEST(SysfsPwm, RefusesADutyAboveThePeriod) {
    TempTree t;
    t.makePwmChip(0);
    t.makePwmChannel(0, 0, "0\n", "0\n", "0\n");
    std::string err;
    auto pwm = SysfsPwm::open(options(t), err);
    ASSERT_TRUE(pwm) << err;
    EXPECT_FALSE(pwm->setDutyNs(100)) << "no period yet";
    ASSERT_TRUE(pwm->setPeriodNs(1000));
    EXPECT_FALSE(pwm->setDutyNs(1001));
    EXPECT_EQ(t.read("pwmchip0/pwm0/duty_cycle"), "0\n");
    EXPECT_EQ(pwm->refusals(), 2u);
    EXPECT_EQ(pwm->writeErrors(), 0u);
    EXPECT_TRUE(pwm->setDutyNs(1000));
    EXPECT_EQ(t.read("pwmchip0/pwm0/duty_cycle"), "1000\n");
}

TEST(SysfsPwm, SetsPolarityWhileDisabled) {
    TempTree t;
    t.makePwmChip(0);
    t.makePwmChannel(0, 0, "1000\n", "500\n", "1\n");
    std::string err;
    auto o = options(t);
    o.inversed = true;
    auto pwm = SysfsPwm::open(o, err);
    ASSERT_TRUE(pwm) << err;
    EXPECT_EQ(t.read("pwmchip0/pwm0/polarity"), "inversed");
    EXPECT_EQ(t.read("pwmchip0/pwm0/enable"), "0\n") << "disabled first: the kernel requires it";
    EXPECT_FALSE(pwm->enabled());
}

TEST(SysfsPwm, RefusesInversedPolarityWithoutSupport) {
    TempTree t;
    t.makePwmChip(0);
    t.makePwmChannel(0, 0, "1000\n", "0\n", "0\n", /*polarity=*/false);
    std::string err;
    auto o = options(t);
    o.inversed = true;
    EXPECT_FALSE(SysfsPwm::open(o, err));
    EXPECT_NE(err.find("polarity"), std::string::npos) << err;
}

}  // namespace
