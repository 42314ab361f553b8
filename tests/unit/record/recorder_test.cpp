// The recorder the daemon owns: the raw dataset's files, run numbering, the disk-space policy
// (raw recording stops first, the science log last) with injected free space and ENOSPC, and
// no heap allocation on the hot path.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include <opencv2/core.hpp>
#include <opencv2/core/persistence.hpp>
#include <opencv2/imgcodecs.hpp>

#include "record_test_util.h"
#include "snomote/msg/command.h"
#include "snomote/msg/gps_fix.h"
#include "snomote/msg/weather.h"
#include "snomote/record/recorder.h"
#include "support/alloc_counter.h"

namespace snomote::record {
namespace {

using test::FakeFileSystem;
using test::readFile;
using test::splitFields;
using test::splitLines;
using test::TempDir;

constexpr int64_t kUtc2009 = 1242820800LL * kNsPerSecond;
constexpr int64_t kTickNs = 100'000'000;  // 10 Hz loop

msg::WeatherSample sample(int64_t t) {
    msg::WeatherSample s;
    s.time_ns = t;
    s.temperature_c = -5.0;
    s.humidity_pct = 80.0;
    s.pressure_kpa = 95.0;
    s.accel_g[2] = 1.0;
    s.battery_v = 12.5;
    return s;
}

GeoPosition position(int64_t i) {
    GeoPosition p;
    p.valid = true;
    p.lat_deg = 58.4306 + 1e-6 * static_cast<double>(i);
    p.lon_deg = -134.556;
    p.alt_m = 450.0;
    return p;
}

RecorderOptions options(const std::string& dir, bool raw) {
    RecorderOptions o;
    o.dir = dir;
    o.raw_enabled = raw;
    o.min_free_bytes_raw = 500ull << 20;
    o.min_free_bytes_science = 50ull << 20;
    o.sync_interval_s = 1.0;
    return o;
}

msg::GpsFix fixAt(int64_t mono_ns) {
    msg::GpsFix fix;
    fix.utc_days = 14384;  // 2009-05-20
    fix.utc_time_of_day_s = 43200.0;
    fix.receive_time_ns = mono_ns;
    return fix;
}

size_t csvRows(const std::string& path) {
    auto lines = splitLines(readFile(path));
    return lines.empty() ? 0 : lines.size() - 1;
}

// Runs `ticks` loop ticks from `start`: a sample every 5 ticks (2 Hz), a track point every
// 10, raw records every tick.
void runTicks(Recorder& rec, int64_t& now, int ticks, const cv::Mat& frame) {
    static const uint8_t kNmea[] =
        "$GPGGA,120000.00,5825.836,N,13433.360,W,1,08,0.9,450.0,M,,M,,*47\r\n";
    for (int i = 0; i < ticks; ++i, now += kTickNs) {
        const int64_t tick = now / kTickNs;
        if (tick % 5 == 0) rec.appendSample(sample(now), position(tick));
        if (tick % 10 == 0) rec.addTrackPoint(position(tick), now);
        rec.recordFrame(frame, now);
        // Sentences arrive split across reads: the first half on even ticks, the rest on odd.
        const size_t half = (sizeof kNmea - 1) / 2;
        if (tick % 2 == 0)
            rec.recordNmea(kNmea, half, now);
        else
            rec.recordNmea(kNmea + half, sizeof kNmea - 1 - half, now);
        msg::DriveCommand c;
        c.motor_duty = 0.5;
        c.steering_deg = -3.25;
        rec.recordCommand(c, now);
        AdcVolts adc;
        for (int k = 0; k < kAdcSignals - 1; ++k) adc.volts[k] = 1.234567 + k;  // battery: NaN
        rec.recordAdc(adc, now);
        ActuatorOutputs out;
        out.motor_period_ns = 50000;
        out.motor_duty_ns = 25000;
        out.motor_enabled = true;
        out.servo_period_ns = 20000000;
        out.servo_duty_ns = 1500000;
        out.servo_enabled = true;
        rec.recordActuators(out, now);
        rec.sync(now);
    }
}

TEST(RecorderTest, WritesTheDatasetAndTheScienceOutputs) {
    TempDir dir;
    CameraInfo cam;
    cam.fx_px = 555.5;
    std::string error;
    auto rec = Recorder::create(options(dir.path(), true), cam, PosixFileSystem::instance(), error);
    ASSERT_TRUE(rec) << error;
    EXPECT_EQ(rec->run(), 1);
    rec->onGpsFix(fixAt(0));
    cv::Mat frame(48, 64, CV_8UC1);
    cv::randu(frame, 0, 255);
    int64_t now = 0;
    runTicks(*rec, now, 40, frame);  // 4 s
    const std::string raw = rec->rawDir();
    EXPECT_EQ(raw, dir / "raw-0001");
    rec->close(now);
    const RecorderStats st = rec->stats();

    // Frames at raw_frame_rate_hz (2 Hz of a 10 Hz camera), each decodable and identical.
    auto frames = splitLines(readFile(raw + "/frames.csv"));
    ASSERT_EQ(frames[0], "index,capture_time_ns,file");
    ASSERT_EQ(frames.size(), 9u);
    EXPECT_EQ(st.raw.frames_written, 8u);
    EXPECT_EQ(st.raw.frames_skipped, 32u);
    for (size_t i = 1; i < frames.size(); ++i) {
        auto f = splitFields(frames[i]);
        ASSERT_EQ(f.size(), 3u);
        EXPECT_EQ(std::stoll(f[1]), static_cast<long long>(i - 1) * 5 * kTickNs);
        cv::Mat back = cv::imread(raw + "/" + f[2], cv::IMREAD_UNCHANGED);
        ASSERT_FALSE(back.empty()) << f[2];
        EXPECT_EQ(cv::norm(back, frame, cv::NORM_INF), 0.0);
    }
    // NMEA bytes exactly as received, indexed by receive time, and one row per sentence.
    const std::string nmea = readFile(raw + "/nmea.log");
    auto chunks = splitLines(readFile(raw + "/nmea_chunks.csv"));
    ASSERT_EQ(chunks[0], "receive_time_ns,offset,length");
    ASSERT_EQ(chunks.size(), 41u);
    size_t offset = 0;
    for (size_t i = 1; i < chunks.size(); ++i) {
        auto f = splitFields(chunks[i]);
        EXPECT_EQ(std::stoll(f[0]), static_cast<long long>(i - 1) * kTickNs);
        EXPECT_EQ(std::stoull(f[1]), offset);
        offset += std::stoull(f[2]);
    }
    EXPECT_EQ(offset, nmea.size());
    EXPECT_EQ(nmea.size(), 20 * 66u);  // 20 sentences of 64 characters + CR LF
    auto sentences = splitLines(readFile(raw + "/nmea.csv"));
    ASSERT_EQ(sentences[0], "receive_time_ns,sentence");
    ASSERT_EQ(sentences.size(), 21u);
    EXPECT_EQ(sentences[1],
              "100000000,$GPGGA,120000.00,5825.836,N,13433.360,W,1,08,0.9,450.0,M,,M,,*47");
    EXPECT_EQ(st.raw.nmea_sentences, 20u);
    auto commands = splitLines(readFile(raw + "/commands.csv"));
    ASSERT_EQ(commands.size(), 41u);
    EXPECT_EQ(commands[0], "time_ns,speed_mps,yaw_rate_rps,steering_deg,motor_duty,brake");
    EXPECT_EQ(commands[2], "100000000,0.0000,0.00000,-3.250,0.5000,0");
    // The simulator's columns (src/sim/README.md) for the PWM outputs and the ADC volts.
    auto actuators = splitLines(readFile(raw + "/actuators.csv"));
    ASSERT_EQ(actuators.size(), 41u);
    EXPECT_EQ(actuators[0],
              "time_ns,motor_period_ns,motor_duty_ns,motor_enabled,motor_forward,"
              "servo_period_ns,servo_duty_ns,servo_enabled");
    EXPECT_EQ(actuators[1], "0,50000,25000,1,1,20000000,1500000,1");
    auto adc = splitLines(readFile(raw + "/adc.csv"));
    ASSERT_EQ(adc.size(), 41u);
    EXPECT_EQ(
        adc[0],
        "time_ns,temperature_v,humidity_v,pressure_v,accel_x_v,accel_y_v,accel_z_v,battery_v");
    EXPECT_EQ(adc[1], "0,1.23457,2.23457,3.23457,4.23457,5.23457,6.23457,");
    cv::FileStorage camera(raw + "/camera.yaml", cv::FileStorage::READ);
    ASSERT_TRUE(camera.isOpened());
    EXPECT_EQ(static_cast<int>(camera["width"]), 640);
    EXPECT_DOUBLE_EQ(static_cast<double>(camera["fx"]), 555.5);
    EXPECT_DOUBLE_EQ(static_cast<double>(camera["tilt_deg"]), 8.0);
    cv::Mat k;
    camera["camera_matrix"] >> k;
    EXPECT_DOUBLE_EQ(k.at<double>(0, 0), 555.5);
    cv::FileStorage dataset(raw + "/dataset.yaml", cv::FileStorage::READ);
    ASSERT_TRUE(dataset.isOpened());
    EXPECT_EQ(static_cast<std::string>(dataset["format"]), "snomote-dataset-1");
    EXPECT_EQ(static_cast<std::string>(dataset["source"]), "recorded");

    // Science outputs, stamped with the GPS's UTC.
    auto rows = splitLines(readFile(dir / "science-2009-05-20-000.csv"));
    ASSERT_EQ(rows.size(), 9u);
    EXPECT_EQ(splitFields(rows[2])[0], "2009-05-20T12:00:00.500Z");
    EXPECT_TRUE(std::filesystem::exists(dir / "track-0001.gpx"));
    EXPECT_TRUE(std::filesystem::exists(dir / "track-0001.geojson"));
    EXPECT_EQ(st.track_points, 4u);

    // The next run gets the next number and keeps appending to the day's CSV.
    auto again =
        Recorder::create(options(dir.path(), true), cam, PosixFileSystem::instance(), error);
    ASSERT_TRUE(again) << error;
    EXPECT_EQ(again->run(), 2);
    EXPECT_EQ(again->rawDir(), dir / "raw-0002");
}

TEST(RecorderTest, ThresholdsMustStopRawFirst) {
    TempDir dir;
    RecorderOptions o = options(dir.path(), true);
    o.min_free_bytes_science = o.min_free_bytes_raw + 1;
    std::string error;
    EXPECT_FALSE(Recorder::create(o, CameraInfo{}, PosixFileSystem::instance(), error));
    EXPECT_NE(error.find("min_free_mb_science"), std::string::npos);
}

TEST(DiskFullTest, LowFreeSpaceStopsRawFirstThenTheScienceLog) {
    TempDir dir;
    FakeFileSystem fs;
    fs.free_bytes = 2ull << 30;
    std::string error;
    auto rec = Recorder::create(options(dir.path(), true), CameraInfo{}, fs, error);
    ASSERT_TRUE(rec) << error;
    rec->onGpsFix(fixAt(0));
    cv::Mat frame(48, 64, CV_8UC1, cv::Scalar(100));
    int64_t now = 0;
    runTicks(*rec, now, 20, frame);
    const std::string raw = rec->rawDir();
    const std::string csv = dir / "science-2009-05-20-000.csv";
    EXPECT_TRUE(rec->stats().raw_active);
    const size_t commands_before = csvRows(raw + "/commands.csv");
    EXPECT_EQ(commands_before, 20u);

    // Below the raw threshold: raw stops (once), the science log goes on.
    fs.free_bytes = 300ull << 20;
    runTicks(*rec, now, 30, frame);
    RecorderStats st = rec->stats();
    EXPECT_FALSE(st.raw_active);
    EXPECT_TRUE(st.raw_stopped_for_disk);
    EXPECT_TRUE(st.science_active);
    EXPECT_GT(st.raw_refused, 100u);  // five raw records a tick, refused and counted
    EXPECT_EQ(st.free_bytes, 300ull << 20);
    const size_t commands_stopped = csvRows(raw + "/commands.csv");
    EXPECT_LE(commands_stopped, commands_before + 11);  // at most the ticks until the next check
    EXPECT_EQ(csvRows(csv), 10u);                       // 50 ticks at 2 Hz, all there
    EXPECT_EQ(st.science.rows_dropped, 0u);

    // Below the science threshold: the science log stops last.
    fs.free_bytes = 10ull << 20;
    runTicks(*rec, now, 30, frame);
    st = rec->stats();
    EXPECT_FALSE(st.science_active);
    EXPECT_TRUE(st.science_stopped_for_disk);
    EXPECT_GT(st.samples_refused, 0u);
    const size_t rows_stopped = csvRows(csv);
    EXPECT_LE(rows_stopped, 13u);
    EXPECT_EQ(csvRows(raw + "/commands.csv"), commands_stopped);  // raw stayed stopped
    rec->close(now);
    EXPECT_EQ(csvRows(csv), rows_stopped);  // nothing written after the stop
}

TEST(DiskFullTest, EnospcOnARawFileStopsRawWhileTheScienceLogContinues) {
    TempDir dir;
    FakeFileSystem fs;
    std::string error;
    auto rec = Recorder::create(options(dir.path(), true), CameraInfo{}, fs, error);
    ASSERT_TRUE(rec) << error;
    rec->onGpsFix(fixAt(0));
    cv::Mat frame(48, 64, CV_8UC1, cv::Scalar(7));
    int64_t now = 0;
    runTicks(*rec, now, 10, frame);
    ASSERT_TRUE(rec->stats().raw_active);
    // The raw dataset's files now fail with ENOSPC (free space still reads as plenty: a quota
    // or a reservation the statvfs figure does not show).
    fs.fail_writes_containing = "/raw-";
    runTicks(*rec, now, 40, frame);
    RecorderStats st = rec->stats();
    EXPECT_GT(fs.failed_writes, 0u);
    EXPECT_FALSE(st.raw_active);
    EXPECT_TRUE(st.raw_stopped_for_disk);
    EXPECT_TRUE(st.science_active);
    rec->close(now);
    EXPECT_EQ(csvRows(dir / "science-2009-05-20-000.csv"), 10u);  // every sample of 5 s at 2 Hz
    EXPECT_EQ(rec->stats().science.rows_synced, 10u);
}

TEST(DiskFullTest, NoRoomAtStartStartsNothingThatDoesNotFit) {
    TempDir dir;
    FakeFileSystem fs;
    fs.free_bytes = 100ull << 20;  // between the thresholds
    std::string error;
    auto rec = Recorder::create(options(dir.path(), true), CameraInfo{}, fs, error);
    ASSERT_TRUE(rec) << error;
    EXPECT_FALSE(rec->stats().raw_active);
    EXPECT_TRUE(rec->stats().raw_stopped_for_disk);
    EXPECT_TRUE(rec->stats().science_active);
    EXPECT_TRUE(rec->rawDir().empty());
}

TEST(RecorderTest, HotPathDoesNotAllocate) {
    TempDir dir;
    std::string error;
    auto rec = Recorder::create(options(dir.path(), true), CameraInfo{},
                                PosixFileSystem::instance(), error);
    ASSERT_TRUE(rec) << error;
    rec->onGpsFix(fixAt(0));
    cv::Mat frame(120, 160, CV_8UC1, cv::Scalar(50));
    int64_t now = 0;
    runTicks(*rec, now, 30, frame);  // warm-up: files open, frame slots sized
    uint64_t allocations = 0, largest = 0;
    {
        snomote::test::AllocCounter counter;
        runTicks(*rec, now, 200, frame);
        allocations = counter.count();
        largest = counter.largest();
    }
    EXPECT_EQ(allocations, 0u) << "largest " << largest;
    rec->close(now);
    // 230 ticks at 10 Hz keep 46 frames at 2 Hz; a slow encoder may drop some (counted).
    const RawRecorderStats raw = rec->stats().raw;
    EXPECT_EQ(raw.frames_written + raw.frames_dropped, 46u);
    EXPECT_GE(raw.frames_written, 8u);
}

}  // namespace
}  // namespace snomote::record
