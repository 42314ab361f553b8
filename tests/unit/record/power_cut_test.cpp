// Power cut: a child process appends and syncs the science log as fast as it can and is
// killed with SIGKILL in the middle of it. At restart nothing up to the last fdatasync the
// child reported may be missing, the rows must be the child's rows in order, and a torn last
// row must be set aside in <file>.torn, not appended to.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>
#include <csignal>
#include <cstdint>
#include <random>

#include "record_test_util.h"
#include "snomote/msg/weather.h"
#include "snomote/record/science_log.h"
#include "snomote/record/utc.h"

namespace snomote::record {
namespace {

using test::readFile;
using test::splitFields;
using test::splitLines;

constexpr int64_t kUtc2009 = 1242820800LL * kNsPerSecond;
constexpr int64_t kRowPeriodNs = 10'000'000;

msg::WeatherSample rowSample(int64_t i) {
    msg::WeatherSample s;
    s.time_ns = i * kRowPeriodNs;
    s.temperature_c = static_cast<double>(i);  // the row's identity
    s.humidity_pct = 50.0;
    s.pressure_kpa = 95.0;
    s.accel_g[2] = 1.0;
    s.battery_v = 12.0;
    return s;
}

GeoPosition rowPosition() {
    GeoPosition p;
    p.valid = true;
    p.lat_deg = 58.43;
    p.lon_deg = -134.55;
    p.alt_m = 450.0;
    return p;
}

// The child: append + sync forever; report rows_synced through the pipe after each fdatasync.
[[noreturn]] void writerChild(const std::string& dir, int report_fd) {
    test::FakeFileSystem fs;
    // Short writes, so a kill can land inside a row, and most of the child's time is spent
    // writing rather than in fdatasync.
    fs.max_write_bytes = 4;
    ScienceLogOptions o;
    o.dir = dir;
    o.sync_interval_s = 5.0;  // 500 rows between fdatasyncs
    std::string error;
    auto log = ScienceLog::open(o, fs, error);
    if (!log) _exit(2);
    uint64_t reported = 0;
    for (int64_t i = 0;; ++i) {
        log->append(rowSample(i), rowPosition(), kUtc2009 + i * kRowPeriodNs);
        log->sync(i * kRowPeriodNs);
        const uint64_t synced = log->stats().rows_synced;
        if (synced != reported) {
            reported = synced;
            if (::write(report_fd, &synced, sizeof synced) != sizeof synced) _exit(3);
        }
    }
}

struct RoundResult {
    bool torn = false;
};

void runRound(std::mt19937& rng, RoundResult& result) {
    test::TempDir dir;
    int fds[2];
    ASSERT_EQ(::pipe(fds), 0);
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
        ::close(fds[0]);
        writerChild(dir.path(), fds[1]);
    }
    ::close(fds[1]);
    // Let it pass one to three fdatasyncs, then kill it at a random moment.
    const uint64_t target = std::uniform_int_distribution<uint64_t>(1, 1200)(rng);
    uint64_t last_synced = 0, value = 0;
    while (last_synced < target && ::read(fds[0], &value, sizeof value) == sizeof value)
        last_synced = value;
    ::usleep(std::uniform_int_distribution<unsigned>(0, 5000)(rng));
    ASSERT_EQ(::kill(pid, SIGKILL), 0);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFSIGNALED(status)) << "the writer exited by itself, status " << status;
    while (::read(fds[0], &value, sizeof value) == sizeof value) last_synced = value;
    ::close(fds[0]);
    ASSERT_GE(last_synced, target);

    const std::string path = dir / "science-2009-05-20-000.csv";
    const std::string before = readFile(path);
    const bool ends_torn = !before.empty() && before.back() != '\n';

    // Restart the writer: recovery runs at open.
    std::string error;
    ScienceLogOptions o;
    o.dir = dir.path();
    auto log = ScienceLog::open(o, PosixFileSystem::instance(), error);
    ASSERT_TRUE(log) << error;
    EXPECT_EQ(log->stats().torn_tails, ends_torn ? 1u : 0u);

    const std::string after = readFile(path);
    ASSERT_FALSE(after.empty());
    EXPECT_EQ(after.back(), '\n');
    auto lines = splitLines(after);
    ASSERT_GE(lines.size(), 1u);
    EXPECT_EQ(lines[0], ScienceLog::header());
    int64_t rows = 0;
    for (size_t i = 1; i < lines.size(); ++i) {
        auto f = splitFields(lines[i]);
        ASSERT_EQ(static_cast<int>(f.size()), ScienceLog::columnCount()) << lines[i];
        ASSERT_EQ(std::stod(f[8]), static_cast<double>(rows)) << "row " << i << " out of order";
        ++rows;
    }
    // Nothing before the last sync is lost.
    EXPECT_GE(static_cast<uint64_t>(rows), last_synced);

    if (ends_torn) {
        result.torn = true;
        const std::string torn = readFile(path + ".torn");
        ASSERT_GE(torn.size(), 2u);
        EXPECT_EQ(torn.back(), '\n');
        const std::string tail = torn.substr(0, torn.size() - 1);
        // The torn bytes are the start of the row after the last complete one.
        EXPECT_EQ(before, after + tail);
        char iso[32];
        formatIso8601(kUtc2009 + rows * kRowPeriodNs, iso, sizeof iso);
        const std::string expected_start(iso);
        EXPECT_TRUE(
            tail.rfind(expected_start.substr(0, std::min(tail.size(), expected_start.size())), 0) ==
            0)
            << "torn '" << tail << "' is not the start of row " << rows;
        EXPECT_LT(static_cast<int>(splitFields(tail).size()), ScienceLog::columnCount() + 1);
    } else {
        EXPECT_EQ(before, after);
    }

    // Appending goes on after the last complete row.
    ASSERT_TRUE(log->append(rowSample(rows), rowPosition(), kUtc2009 + rows * kRowPeriodNs));
    log->close(0);
    auto final_lines = splitLines(readFile(path));
    ASSERT_EQ(final_lines.size(), lines.size() + 1);
    EXPECT_EQ(std::stod(splitFields(final_lines.back())[8]), static_cast<double>(rows));
}

TEST(PowerCutTest, SigkillMidWriteLosesNothingSyncedAndSetsTheTornRowAside) {
    std::mt19937 rng(12345);
    int torn_rounds = 0, rounds = 0;
    // A kill can land between rows; repeat until a round tore one (almost always the first).
    for (; rounds < 20 && torn_rounds < 2; ++rounds) {
        RoundResult r;
        runRound(rng, r);
        if (HasFatalFailure()) return;
        torn_rounds += r.torn;
    }
    EXPECT_GE(torn_rounds, 1) << "no round killed the writer inside a row in " << rounds
                              << " rounds";
    std::printf("power cut: %d rounds, %d with a torn row\n", rounds, torn_rounds);
}

}  // namespace
}  // namespace snomote::record
