// The science log's CSV: header and units, rows, empty fields, rollover by UTC day and by
// size, torn-line recovery on constructed files, and no heap allocation per row.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

#include "record_test_util.h"
#include "snomote/msg/gps_fix.h"
#include "snomote/msg/weather.h"
#include "snomote/record/science_log.h"
#include "snomote/record/utc.h"
#include "support/alloc_counter.h"

namespace snomote::record {
namespace {

using test::listFiles;
using test::readFile;
using test::splitFields;
using test::splitLines;
using test::TempDir;

constexpr int64_t kUtc2009 = 1242820800LL * kNsPerSecond;  // 2009-05-20T12:00:00Z

msg::WeatherSample sample(int64_t time_ns, double temperature_c) {
    msg::WeatherSample s;
    s.time_ns = time_ns;
    s.temperature_c = temperature_c;
    s.humidity_pct = 81.25;
    s.pressure_kpa = 95.125;
    s.accel_g[0] = 0.01;
    s.accel_g[1] = -0.02;
    s.accel_g[2] = 0.998;
    s.battery_v = 12.6;
    return s;
}

GeoPosition position() {
    GeoPosition p;
    p.valid = true;
    p.lat_deg = 58.4306;
    p.lon_deg = -134.556;
    p.alt_m = 452.5;
    p.lat_sigma_m = 3.1;
    p.lon_sigma_m = 2.9;
    p.alt_sigma_m = 6.2;
    return p;
}

std::unique_ptr<ScienceLog> openLog(const std::string& dir, ScienceLogOptions o = {}) {
    o.dir = dir;
    std::string error;
    auto log = ScienceLog::open(o, PosixFileSystem::instance(), error);
    EXPECT_TRUE(log) << error;
    return log;
}

TEST(UtcTest, CivilDatesAndIso8601) {
    EXPECT_EQ(civilFromDays(0).year, 1970);
    CivilDate d = civilFromDays(14384);  // 2009-05-20
    EXPECT_EQ(d.year, 2009);
    EXPECT_EQ(d.month, 5);
    EXPECT_EQ(d.day, 20);
    d = civilFromDays(11016);  // 2000-02-29, a leap day of a century year
    EXPECT_EQ(d.month, 2);
    EXPECT_EQ(d.day, 29);
    char iso[32];
    ASSERT_EQ(formatIso8601(kUtc2009 + 283'999'999, iso, sizeof iso), 24u);
    EXPECT_STREQ(iso, "2009-05-20T12:00:00.283Z");
    ASSERT_GT(formatIso8601(-1, iso, sizeof iso), 0u);
    EXPECT_STREQ(iso, "1969-12-31T23:59:59.999Z");
    EXPECT_EQ(formatIso8601(0, iso, 10), 0u);
}

TEST(UtcTest, ReferenceFromGpsFix) {
    UtcReference utc;
    EXPECT_EQ(utc.utcNs(5), kUnknownUtc);
    msg::GpsFix fix;
    fix.utc_days = -1;  // time of day without a date: not enough
    fix.utc_time_of_day_s = 10.0;
    fix.receive_time_ns = 1000;
    utc.update(fix);
    EXPECT_FALSE(utc.known());
    fix.utc_days = 14384;
    fix.utc_time_of_day_s = 43200.5;
    fix.receive_time_ns = 7 * kNsPerSecond;
    utc.update(fix);
    ASSERT_TRUE(utc.known());
    EXPECT_EQ(utc.utcNs(7 * kNsPerSecond), kUtc2009 + 500'000'000);
    EXPECT_EQ(utc.utcNs(9 * kNsPerSecond), kUtc2009 + 2'500'000'000);
}

TEST(ScienceLogTest, HeaderNamesUnitsAndRowsCarryValues) {
    TempDir dir;
    auto log = openLog(dir.path());
    msg::WeatherSample s = sample(123'456'789, -4.25);
    s.out_of_range_flags = msg::kFlagTemperature | msg::kFlagBattery;
    ASSERT_TRUE(log->append(s, position(), kUtc2009 + 500'000'000));
    ASSERT_TRUE(log->sync(0, true));
    EXPECT_EQ(log->stats().rows_synced, 1u);
    const std::string path = log->currentPath();
    EXPECT_EQ(path, dir / "science-2009-05-20-000.csv");
    log->close(0);

    auto lines = splitLines(readFile(path));
    ASSERT_EQ(lines.size(), 2u);
    auto header = splitFields(lines[0]);
    ASSERT_EQ(static_cast<int>(header.size()), ScienceLog::columnCount());
    EXPECT_EQ(ScienceLog::columnCount(), 17);
    // Every column's unit is in its name.
    for (const char* name :
         {"utc_iso8601", "mono_time_ns", "lat_deg", "lon_deg", "alt_m", "lat_sigma_m",
          "lon_sigma_m", "alt_sigma_m", "temperature_degC", "humidity_pct", "pressure_kPa",
          "accel_x_g", "accel_y_g", "accel_z_g", "battery_V", "out_of_range_flags", "out_of_range"})
        EXPECT_NE(std::find(header.begin(), header.end(), name), header.end()) << name;
    auto row = splitFields(lines[1]);
    ASSERT_EQ(row.size(), header.size());
    auto col = [&](const char* name) {
        return row[static_cast<size_t>(std::find(header.begin(), header.end(), name) -
                                       header.begin())];
    };
    EXPECT_EQ(col("utc_iso8601"), "2009-05-20T12:00:00.500Z");
    EXPECT_EQ(col("mono_time_ns"), "123456789");
    EXPECT_DOUBLE_EQ(std::stod(col("lat_deg")), 58.4306);
    EXPECT_DOUBLE_EQ(std::stod(col("lon_deg")), -134.556);
    EXPECT_DOUBLE_EQ(std::stod(col("alt_m")), 452.5);
    EXPECT_DOUBLE_EQ(std::stod(col("lat_sigma_m")), 3.1);
    EXPECT_DOUBLE_EQ(std::stod(col("alt_sigma_m")), 6.2);
    EXPECT_DOUBLE_EQ(std::stod(col("temperature_degC")), -4.25);
    EXPECT_DOUBLE_EQ(std::stod(col("humidity_pct")), 81.25);
    EXPECT_DOUBLE_EQ(std::stod(col("pressure_kPa")), 95.125);
    EXPECT_DOUBLE_EQ(std::stod(col("accel_y_g")), -0.02);
    EXPECT_DOUBLE_EQ(std::stod(col("accel_z_g")), 0.998);
    EXPECT_DOUBLE_EQ(std::stod(col("battery_V")), 12.6);
    EXPECT_EQ(col("out_of_range_flags"), "65");
    EXPECT_EQ(col("out_of_range"), "temperature|battery");
}

TEST(ScienceLogTest, UnknownTimePositionAndReadingsLeaveEmptyFields) {
    TempDir dir;
    auto log = openLog(dir.path());
    msg::WeatherSample s = sample(5, NAN);
    ASSERT_TRUE(log->append(s, GeoPosition{}, kUnknownUtc));
    const std::string path = log->currentPath();
    EXPECT_EQ(path, dir / "science-nodate-000.csv");
    log->close(0);
    auto lines = splitLines(readFile(path));
    ASSERT_EQ(lines.size(), 2u);
    auto row = splitFields(lines[1]);
    ASSERT_EQ(static_cast<int>(row.size()), ScienceLog::columnCount());
    EXPECT_EQ(row[0], "");
    EXPECT_EQ(row[1], "5");
    for (int i = 2; i <= 8; ++i)
        EXPECT_EQ(row[static_cast<size_t>(i)], "") << i;  // position, temperature
    EXPECT_EQ(row[9], "81.25");
}

TEST(ScienceLogTest, OneFilePerUtcDay) {
    TempDir dir;
    auto log = openLog(dir.path());
    const int64_t midnight = (utcDay(kUtc2009) + 1) * kNsPerDay;  // 2009-05-21T00:00:00Z
    for (int i = 0; i < 4; ++i)
        ASSERT_TRUE(
            log->append(sample(i, i), position(), midnight - 2 * kNsPerSecond + i * kNsPerSecond));
    log->close(0);
    auto files = listFiles(dir.path(), "science-", ".csv");
    ASSERT_EQ(files.size(), 2u);
    EXPECT_EQ(files[0], "science-2009-05-20-000.csv");
    EXPECT_EQ(files[1], "science-2009-05-21-000.csv");
    auto a = splitLines(readFile(dir / files[0]));
    auto b = splitLines(readFile(dir / files[1]));
    ASSERT_EQ(a.size(), 3u);  // header + 23:59:58, 23:59:59
    ASSERT_EQ(b.size(), 3u);  // header + 00:00:00, 00:00:01
    EXPECT_EQ(a[0], ScienceLog::header());
    EXPECT_EQ(b[0], ScienceLog::header());
    EXPECT_EQ(splitFields(a[2])[0], "2009-05-20T23:59:59.000Z");
    EXPECT_EQ(splitFields(b[1])[0], "2009-05-21T00:00:00.000Z");
    EXPECT_EQ(log->stats().files_opened, 2u);
}

TEST(ScienceLogTest, SizeLimitStartsTheNextFileAndLosesNoRow) {
    TempDir dir;
    ScienceLogOptions o;
    o.max_file_bytes = 2000;
    auto log = openLog(dir.path(), o);
    const int n = 60;
    for (int i = 0; i < n; ++i) {
        ASSERT_TRUE(log->append(sample(i, i), position(), kUtc2009 + i * kNsPerSecond));
        log->sync(i * kNsPerSecond);
    }
    log->close(0);
    auto files = listFiles(dir.path(), "science-2009-05-20-", ".csv");
    ASSERT_GE(files.size(), 4u);
    int next = 0;
    for (size_t f = 0; f < files.size(); ++f) {
        char expected[64];
        std::snprintf(expected, sizeof expected, "science-2009-05-20-%03zu.csv", f);
        EXPECT_EQ(files[f], expected);
        std::string text = readFile(dir / files[f]);
        EXPECT_LE(text.size(), o.max_file_bytes);
        auto lines = splitLines(text);
        ASSERT_GE(lines.size(), 2u);
        EXPECT_EQ(lines[0], ScienceLog::header());
        for (size_t i = 1; i < lines.size(); ++i)
            EXPECT_EQ(std::stod(splitFields(lines[i])[8]), next++);
    }
    EXPECT_EQ(next, n);
}

TEST(ScienceLogTest, RestartSameDayAppendsWithoutSecondHeader) {
    TempDir dir;
    {
        auto log = openLog(dir.path());
        log->append(sample(1, 1), position(), kUtc2009);
        log->close(0);
    }
    {
        auto log = openLog(dir.path());
        log->append(sample(2, 2), position(), kUtc2009 + kNsPerSecond);
        log->close(0);
    }
    auto lines = splitLines(readFile(dir / "science-2009-05-20-000.csv"));
    ASSERT_EQ(lines.size(), 3u);
    EXPECT_EQ(lines[0], ScienceLog::header());
    EXPECT_EQ(splitFields(lines[2])[1], "2");
}

// A log as a power cut leaves it: the last row stops half-way.
TEST(ScienceLogTest, TornLastLineIsSetAsideAndCutOff) {
    TempDir dir;
    const std::string path = dir / "science-2009-05-20-000.csv";
    {
        auto log = openLog(dir.path());
        for (int i = 0; i < 3; ++i)
            log->append(sample(i, i), position(), kUtc2009 + i * kNsPerSecond);
        log->close(0);
    }
    const std::string good = readFile(path);
    const std::string torn = "2009-05-20T12:00:03.000Z,3,58.43060000,-134.5";
    test::writeFile(path, good + torn);

    auto log = openLog(dir.path());
    EXPECT_EQ(log->stats().torn_tails, 1u);
    EXPECT_EQ(readFile(path), good);
    EXPECT_EQ(readFile(path + ".torn"), torn + "\n");
    log->append(sample(4, 4), position(), kUtc2009 + 4 * kNsPerSecond);
    log->close(0);
    auto lines = splitLines(readFile(path));
    ASSERT_EQ(lines.size(), 5u);
    for (const auto& l : lines)
        EXPECT_EQ(static_cast<int>(splitFields(l).size()), ScienceLog::columnCount());
    EXPECT_EQ(splitFields(lines[4])[1], "4");
}

TEST(ScienceLogTest, CompleteLineWithWrongFieldCountOrNulsIsSetAside) {
    TempDir dir;
    const std::string path = dir / "science-2009-05-20-000.csv";
    {
        auto log = openLog(dir.path());
        for (int i = 0; i < 2; ++i)
            log->append(sample(i, i), position(), kUtc2009 + i * kNsPerSecond);
        log->close(0);
    }
    const std::string good = readFile(path);
    // Two bad lines: one short (two writes interleaved), one of NULs (unwritten blocks).
    const std::string bad = "2009-05-20T12:00:02.000Z,2,58.4\n" + std::string(40, '\0') + "\n";
    test::writeFile(path, good + bad);
    TornTail tail;
    char scratch[4096];
    ASSERT_TRUE(
        recoverTornTail(PosixFileSystem::instance(), path.c_str(), scratch, sizeof scratch, tail));
    EXPECT_TRUE(tail.torn);
    EXPECT_EQ(tail.kept_bytes, good.size());
    EXPECT_EQ(tail.moved_bytes, bad.size());
    EXPECT_EQ(readFile(path), good);
    EXPECT_EQ(readFile(path + ".torn"), bad);
    // Idempotent: a clean file is left alone.
    ASSERT_TRUE(
        recoverTornTail(PosixFileSystem::instance(), path.c_str(), scratch, sizeof scratch, tail));
    EXPECT_FALSE(tail.torn);
    EXPECT_EQ(readFile(path), good);
}

TEST(ScienceLogTest, FileWithoutACompleteHeaderIsSetAsideWhole) {
    TempDir dir;
    const std::string path = dir / "science-2009-05-20-000.csv";
    test::writeFile(path, "utc_iso8601,mono_ti");
    auto log = openLog(dir.path());
    EXPECT_EQ(log->stats().torn_tails, 1u);
    EXPECT_EQ(readFile(path + ".torn"), "utc_iso8601,mono_ti\n");
    log->append(sample(1, 1), position(), kUtc2009);
    log->close(0);
    auto lines = splitLines(readFile(path));
    ASSERT_EQ(lines.size(), 2u);
    EXPECT_EQ(lines[0], ScienceLog::header());
}

TEST(ScienceLogTest, FileOfAnotherFormatIsNotAppendedTo) {
    TempDir dir;
    test::writeFile(dir / "science-2009-05-20-000.csv", "time,temp\n1,2\n");
    auto log = openLog(dir.path());
    log->append(sample(1, 1), position(), kUtc2009);
    EXPECT_EQ(std::string(log->currentPath()), dir / "science-2009-05-20-001.csv");
    log->close(0);
    EXPECT_EQ(readFile(dir / "science-2009-05-20-000.csv"), "time,temp\n1,2\n");
}

TEST(ScienceLogTest, SyncIntervalBoundsWhatIsNotYetDurable) {
    TempDir dir;
    ScienceLogOptions o;
    o.sync_interval_s = 2.0;
    auto log = openLog(dir.path(), o);
    int64_t now = 0;
    for (int i = 0; i < 50; ++i, now += 500'000'000) {  // 2 Hz samples, one sync call per sample
        log->append(sample(now, i), position(), kUtc2009 + now);
        log->sync(now);
        // Rows not yet fdatasync'ed never span more than the interval.
        const uint64_t unsynced = log->stats().rows_appended - log->stats().rows_synced;
        EXPECT_LE(unsynced, 4u) << i;
    }
    EXPECT_GE(log->stats().syncs, 12u);
    EXPECT_LE(log->stats().syncs, 14u);
    log->close(now);
    EXPECT_EQ(log->stats().rows_synced, 50u);
}

TEST(ScienceLogTest, AppendAndSyncDoNotAllocate) {
    TempDir dir;
    auto log = openLog(dir.path());
    log->append(sample(0, 0), position(), kUtc2009);  // opens the day's file
    log->sync(0, true);
    uint64_t allocations = 0;
    {
        snomote::test::AllocCounter counter;
        for (int64_t i = 1; i < 2000; ++i) {
            log->append(sample(i, static_cast<double>(i) * 0.01), position(),
                        kUtc2009 + i * 10'000'000);
            log->sync(i * 10'000'000);
        }
        allocations = counter.count();
    }
    EXPECT_EQ(allocations, 0u);
    log->close(0);
    EXPECT_EQ(log->stats().rows_synced, 2000u);
}

}  // namespace
}  // namespace snomote::record
