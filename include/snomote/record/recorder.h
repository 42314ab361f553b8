#pragma once
// What the daemon owns for the `record` stage: the science log (CSV), the track (GPX and
// GeoJSON), the raw dataset for replay, and the disk-space policy over all of them.
//
//   auto rec = record::Recorder::create(record::RecorderOptions::fromConfig(cfg), camera,
//                                       record::PosixFileSystem::instance(), error);
//   per GPS fix:         rec->onGpsFix(fix);            (UTC for the stamps)
//   when a sample is due rec->appendSample(sample, position);   (record.rate_hz)
//   when a point is due  rec->addTrackPoint(position, now_ns);  (record.track_rate_hz)
//   raw, as data comes:  rec->recordFrame / recordNmea / recordCommand / recordActuators /
//                        recordAdc
//   every tick:          rec->sync(now_ns);
//   at exit:             rec->close(now_ns);
//
// Files under record.dir: science-YYYY-MM-DD-NNN.csv (per UTC day and size limit, kept
// across runs), track-RRRR.gpx and track-RRRR.geojson (one pair per run), raw-RRRR/ (the run's
// dataset), RRRR being one more than the highest run number already there.
//
// Disk policy, checked once a second in sync(): below record.min_free_mb_raw free, or on the
// first ENOSPC from a raw file, raw recording stops for the rest of the run (logged once,
// counted); the science log and the track go on until free space falls below
// record.min_free_mb_science, where they stop too. Everything on the hot path is
// allocation-free once the first frame has sized the frame slots.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "snomote/record/file_system.h"
#include "snomote/record/raw_recorder.h"
#include "snomote/record/science_log.h"
#include "snomote/record/track_writer.h"
#include "snomote/record/utc.h"

namespace snomote::core {
struct Config;
}
namespace snomote::msg {
struct GpsFix;
struct WeatherSample;
struct DriveCommand;
}  // namespace snomote::msg
namespace cv {
class Mat;
}

namespace snomote::record {

struct RecorderOptions {
    bool science_enabled = true;
    std::string dir;
    double sync_interval_s = 2.0;
    uint64_t max_file_bytes = 64ull << 20;
    uint64_t min_free_bytes_raw = 512ull << 20;
    uint64_t min_free_bytes_science = 32ull << 20;
    bool raw_enabled = false;
    double raw_frame_rate_hz = 2.0;
    bool raw_jpeg = false;
    int raw_jpeg_quality = 90;
    int raw_frame_queue = 8;
    size_t max_track_points = 100000;  // final single GeoJSON LineString (28 h at 1 Hz)
    double disk_check_interval_s = 1.0;
    size_t science_buffer_bytes = 64 * 1024;
    static RecorderOptions fromConfig(const core::Config& cfg);
};

struct RecorderStats {
    ScienceLogStats science;
    RawRecorderStats raw;
    uint64_t track_points = 0;
    uint64_t free_bytes = 0;  // at the last check (0 = never checked or unknown)
    uint64_t disk_checks_failed = 0;
    bool raw_active = false;
    bool science_active = false;
    bool raw_stopped_for_disk = false;
    bool science_stopped_for_disk = false;
    uint64_t raw_refused = 0;      // raw records refused after raw recording stopped
    uint64_t samples_refused = 0;  // samples refused after the science log stopped
};

class Recorder {
  public:
    // Opens everything `options` enables. Returns nullptr and fills `error` when a directory
    // or file cannot be created or the thresholds contradict each other.
    static std::unique_ptr<Recorder> create(const RecorderOptions& options,
                                            const CameraInfo& camera, FileSystem& fs,
                                            std::string& error);
    ~Recorder();
    Recorder(const Recorder&) = delete;
    Recorder& operator=(const Recorder&) = delete;

    // Takes UTC from a fix that carries a date (before the first one, rows have no UTC).
    void onGpsFix(const msg::GpsFix& fix);
    void setUtc(int64_t utc_ns, int64_t mono_ns) { utc_.set(utc_ns, mono_ns); }
    const UtcReference& utc() const { return utc_; }

    // Hot path, no heap. A science row (and a GeoJSON Point) stamped at sample.time_ns.
    bool appendSample(const msg::WeatherSample& sample, const GeoPosition& position);
    // A track point (GPX trkpt, GeoJSON LineString position) at monotonic `time_ns`.
    bool addTrackPoint(const GeoPosition& position, int64_t time_ns);
    // Raw dataset; each is a no-op returning false when raw recording is off or stopped.
    bool recordFrame(const cv::Mat& gray, int64_t capture_time_ns);
    bool recordNmea(const uint8_t* bytes, size_t size, int64_t receive_time_ns);
    bool recordCommand(const msg::DriveCommand& command, int64_t time_ns);
    bool recordActuators(const ActuatorOutputs& outputs, int64_t time_ns);
    bool recordAdc(const AdcVolts& adc, int64_t time_ns);

    // Every tick: writes buffers, fdatasyncs at record.sync_interval_s, applies the disk policy.
    void sync(int64_t now_ns);
    // Final sync; writes the GeoJSON's final form; closes everything. Idempotent.
    void close(int64_t now_ns);

    RecorderStats stats() const;
    const char* sciencePath() const { return science_ ? science_->currentPath() : ""; }
    std::string gpxPath() const { return gpx_ ? gpx_->path() : ""; }
    std::string geoJsonPath() const { return geojson_ ? geojson_->path() : ""; }
    std::string rawDir() const { return raw_ ? raw_->dir() : ""; }
    int run() const { return run_; }

  private:
    Recorder(const RecorderOptions& options, FileSystem& fs);
    void checkDisk(int64_t now_ns);
    void stopRaw(int64_t now_ns, const char* why);
    void stopScience(int64_t now_ns, const char* why);

    RecorderOptions options_;
    FileSystem& fs_;
    UtcReference utc_;
    std::unique_ptr<ScienceLog> science_;
    std::unique_ptr<GpxWriter> gpx_;
    std::unique_ptr<GeoJsonWriter> geojson_;
    std::unique_ptr<RawRecorder> raw_;
    int run_ = 0;
    bool raw_active_ = false;
    bool science_active_ = false;
    bool raw_stopped_for_disk_ = false;
    bool science_stopped_for_disk_ = false;
    bool closed_ = false;
    uint64_t free_bytes_ = 0;
    uint64_t disk_checks_failed_ = 0;
    uint64_t raw_refused_ = 0;
    uint64_t samples_refused_ = 0;
    uint64_t track_points_ = 0;
    int64_t last_disk_check_ns_ = INT64_MIN;
    int64_t last_track_sync_ns_ = INT64_MIN;
    int64_t disk_check_ns_;
};

}  // namespace snomote::record
