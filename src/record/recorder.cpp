#include "snomote/record/recorder.h"

#include <dirent.h>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string_view>

#include "snomote/core/config.h"
#include "snomote/core/log.h"
#include "snomote/msg/weather.h"

namespace snomote::record {

namespace {
constexpr const char* kModule = "record";

// One more than the highest RRRR of track-RRRR.* and raw-RRRR in `dir`.
int nextRun(const std::string& dir) {
    int highest = 0;
    DIR* d = ::opendir(dir.c_str());
    if (!d) return 1;
    while (dirent* e = ::readdir(d)) {
        std::string_view name(e->d_name);
        for (std::string_view prefix : {std::string_view("track-"), std::string_view("raw-")}) {
            if (name.substr(0, prefix.size()) != prefix) continue;
            int n = 0, digits = 0;
            for (size_t i = prefix.size(); i < name.size() && name[i] >= '0' && name[i] <= '9';
                 ++i) {
                n = n * 10 + (name[i] - '0');
                if (++digits > 8) break;
            }
            if (digits > 0 && digits <= 8 && n > highest) highest = n;
        }
    }
    ::closedir(d);
    return highest + 1;
}
}  // namespace

RecorderOptions RecorderOptions::fromConfig(const core::Config& cfg) {
    RecorderOptions o;
    o.science_enabled = cfg.record.enabled;
    o.dir = cfg.record.dir;
    o.sync_interval_s = cfg.record.sync_interval_s;
    o.max_file_bytes = static_cast<uint64_t>(cfg.record.max_file_mb) << 20;
    o.min_free_bytes_raw = static_cast<uint64_t>(cfg.record.min_free_mb_raw) << 20;
    o.min_free_bytes_science = static_cast<uint64_t>(cfg.record.min_free_mb_science) << 20;
    o.raw_enabled = cfg.record.raw_enabled;
    o.raw_frame_rate_hz = cfg.record.raw_frame_rate_hz;
    o.raw_jpeg = cfg.record.raw_frame_format == "jpg";
    o.raw_jpeg_quality = static_cast<int>(cfg.record.raw_jpeg_quality);
    o.raw_frame_queue = static_cast<int>(cfg.record.raw_frame_queue);
    return o;
}

Recorder::Recorder(const RecorderOptions& options, FileSystem& fs)
    : options_(options),
      fs_(fs),
      disk_check_ns_(static_cast<int64_t>(options.disk_check_interval_s * 1e9)) {}

Recorder::~Recorder() {
    close(0);
}

std::unique_ptr<Recorder> Recorder::create(const RecorderOptions& options, const CameraInfo& camera,
                                           FileSystem& fs, std::string& error) {
    if (options.min_free_bytes_science > options.min_free_bytes_raw) {
        error =
            "record.min_free_mb_science must not exceed record.min_free_mb_raw (raw "
            "recording stops first, the science log last)";
        return nullptr;
    }
    std::unique_ptr<Recorder> r(new Recorder(options, fs));
    if (!options.science_enabled && !options.raw_enabled) return r;
    if (!makeDirs(options.dir.c_str())) {
        error = "record.dir '" + options.dir + "': cannot create: " + std::strerror(errno);
        return nullptr;
    }
    r->run_ = nextRun(options.dir);
    char run[16];
    std::snprintf(run, sizeof run, "%04d", r->run_);
    uint64_t free_bytes = 0;
    const bool known = fs.freeBytes(options.dir.c_str(), free_bytes);
    if (known) r->free_bytes_ = free_bytes;
    if (options.science_enabled) {
        if (known && free_bytes < options.min_free_bytes_science) {
            SNOMOTE_ERROR(kModule, "%s: only %llu MiB free: science log not started",
                          options.dir.c_str(), static_cast<unsigned long long>(free_bytes >> 20));
            r->science_stopped_for_disk_ = true;
        } else {
            ScienceLogOptions so;
            so.dir = options.dir;
            so.sync_interval_s = options.sync_interval_s;
            so.max_file_bytes = options.max_file_bytes;
            so.buffer_bytes = options.science_buffer_bytes;
            r->science_ = ScienceLog::open(so, fs, error);
            if (!r->science_) return nullptr;
            r->gpx_ = GpxWriter::open(options.dir + "/track-" + run + ".gpx", fs, error);
            if (!r->gpx_) return nullptr;
            r->geojson_ = GeoJsonWriter::open(options.dir + "/track-" + run + ".geojson", fs,
                                              options.max_track_points, error);
            if (!r->geojson_) return nullptr;
            r->science_active_ = true;
        }
    }
    if (options.raw_enabled) {
        if (known && free_bytes < options.min_free_bytes_raw) {
            SNOMOTE_WARN(kModule, "%s: only %llu MiB free: raw recording not started",
                         options.dir.c_str(), static_cast<unsigned long long>(free_bytes >> 20));
            r->raw_stopped_for_disk_ = true;
        } else {
            RawRecorderOptions ro;
            ro.dir = options.dir + "/raw-" + run;
            ro.frame_rate_hz = options.raw_frame_rate_hz;
            ro.jpeg = options.raw_jpeg;
            ro.jpeg_quality = options.raw_jpeg_quality;
            ro.frame_queue = options.raw_frame_queue;
            ro.sync_interval_s = options.sync_interval_s;
            r->raw_ = RawRecorder::open(ro, camera, fs, error);
            if (!r->raw_) return nullptr;
            r->raw_active_ = true;
        }
    }
    return r;
}

void Recorder::onGpsFix(const msg::GpsFix& fix) {
    utc_.update(fix);
}

bool Recorder::appendSample(const msg::WeatherSample& sample, const GeoPosition& position) {
    if (!science_active_) {
        ++samples_refused_;
        return false;
    }
    const int64_t utc_ns = utc_.utcNs(sample.time_ns);
    bool ok = science_->append(sample, position, utc_ns);
    geojson_->addSample(sample, position, utc_ns);
    return ok;
}

bool Recorder::addTrackPoint(const GeoPosition& position, int64_t time_ns) {
    if (!science_active_ || !position.valid) return false;
    const int64_t utc_ns = utc_.utcNs(time_ns);
    bool ok = gpx_->add(position, utc_ns);
    ok = geojson_->addTrackPoint(position, utc_ns) && ok;
    if (ok) ++track_points_;
    return ok;
}

bool Recorder::recordFrame(const cv::Mat& gray, int64_t capture_time_ns) {
    if (!raw_active_) {
        raw_refused_ += raw_stopped_for_disk_;
        return false;
    }
    return raw_->recordFrame(gray, capture_time_ns);
}

bool Recorder::recordNmea(const uint8_t* bytes, size_t size, int64_t receive_time_ns) {
    if (!raw_active_) {
        raw_refused_ += raw_stopped_for_disk_;
        return false;
    }
    return raw_->recordNmea(bytes, size, receive_time_ns);
}

bool Recorder::recordCommand(const msg::DriveCommand& command, int64_t time_ns) {
    if (!raw_active_) {
        raw_refused_ += raw_stopped_for_disk_;
        return false;
    }
    return raw_->recordCommand(command, time_ns);
}

bool Recorder::recordActuators(const ActuatorOutputs& outputs, int64_t time_ns) {
    if (!raw_active_) {
        raw_refused_ += raw_stopped_for_disk_;
        return false;
    }
    return raw_->recordActuators(outputs, time_ns);
}

bool Recorder::recordAdc(const AdcVolts& adc, int64_t time_ns) {
    if (!raw_active_) {
        raw_refused_ += raw_stopped_for_disk_;
        return false;
    }
    return raw_->recordAdc(adc, time_ns);
}

void Recorder::stopRaw(int64_t now_ns, const char* why) {
    if (!raw_active_) return;
    raw_active_ = false;
    raw_stopped_for_disk_ = true;
    raw_->stop(now_ns);
    SNOMOTE_WARN(kModule, "raw recording stopped: %s; the science log goes on (%s)", why,
                 raw_->dir().c_str());
}

void Recorder::stopScience(int64_t now_ns, const char* why) {
    if (!science_active_) return;
    science_active_ = false;
    science_stopped_for_disk_ = true;
    science_->stop(now_ns);
    gpx_->sync();
    geojson_->sync();
    SNOMOTE_ERROR(kModule, "science log stopped: %s", why);
}

void Recorder::checkDisk(int64_t now_ns) {
    if (last_disk_check_ns_ != INT64_MIN && now_ns - last_disk_check_ns_ < disk_check_ns_) return;
    last_disk_check_ns_ = now_ns;
    if (!raw_active_ && !science_active_) return;
    uint64_t free_bytes = 0;
    if (!fs_.freeBytes(options_.dir.c_str(), free_bytes)) {
        ++disk_checks_failed_;
        SNOMOTE_LOG_EVERY(60.0, Warning, kModule, "%s: cannot read free space: %s",
                          options_.dir.c_str(), std::strerror(errno));
        return;
    }
    free_bytes_ = free_bytes;
    char why[128];
    if (raw_active_ && free_bytes < options_.min_free_bytes_raw) {
        std::snprintf(why, sizeof why, "%llu MiB free, below record.min_free_mb_raw = %llu",
                      static_cast<unsigned long long>(free_bytes >> 20),
                      static_cast<unsigned long long>(options_.min_free_bytes_raw >> 20));
        stopRaw(now_ns, why);
    }
    if (science_active_ && free_bytes < options_.min_free_bytes_science) {
        std::snprintf(why, sizeof why, "%llu MiB free, below record.min_free_mb_science = %llu",
                      static_cast<unsigned long long>(free_bytes >> 20),
                      static_cast<unsigned long long>(options_.min_free_bytes_science >> 20));
        stopScience(now_ns, why);
    }
}

void Recorder::sync(int64_t now_ns) {
    if (closed_) return;
    checkDisk(now_ns);
    if (raw_active_) {
        raw_->sync(now_ns);
        if (raw_->diskFull()) stopRaw(now_ns, "a raw file write failed: disk full");
    }
    if (science_active_) {
        const bool due =
            last_track_sync_ns_ == INT64_MIN ||
            now_ns - last_track_sync_ns_ >= static_cast<int64_t>(options_.sync_interval_s * 1e9);
        science_->sync(now_ns);
        // The track files follow the CSV's fdatasync cadence.
        if (due) {
            last_track_sync_ns_ = now_ns;
            gpx_->sync();
            geojson_->sync();
        }
    }
}

void Recorder::close(int64_t now_ns) {
    if (closed_) return;
    closed_ = true;
    if (raw_) raw_->stop(now_ns);
    if (science_) science_->close(now_ns);
    if (gpx_) gpx_->close();
    if (geojson_) geojson_->close();
    raw_active_ = science_active_ = false;
}

RecorderStats Recorder::stats() const {
    RecorderStats s;
    if (science_) s.science = science_->stats();
    if (raw_) s.raw = raw_->stats();
    s.track_points = track_points_;
    s.free_bytes = free_bytes_;
    s.disk_checks_failed = disk_checks_failed_;
    s.raw_active = raw_active_;
    s.science_active = science_active_;
    s.raw_stopped_for_disk = raw_stopped_for_disk_;
    s.science_stopped_for_disk = science_stopped_for_disk_;
    s.raw_refused = raw_refused_;
    s.samples_refused = samples_refused_;
    return s;
}

}  // namespace snomote::record
