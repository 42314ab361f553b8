#include "snomote/record/raw_recorder.h"

#include <fcntl.h>
#include <cerrno>
#include <cstdio>
#include <cstring>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "snomote/core/log.h"
#include "snomote/msg/command.h"
#include "text_format.h"

namespace snomote::record {

namespace {
constexpr const char* kModule = "record";
constexpr int kFormatVersion = 1;
}  // namespace

// One append-only file with a preallocated buffer: the loop copies into it, sync() writes it
// out and fdatasyncs at the configured interval.
class RawRecorder::Stream {
  public:
    Stream(FileSystem& fs, size_t capacity) : fs_(fs) { buffer_.resize(capacity); }
    ~Stream() { close(); }
    bool open(const std::string& path, const char* header) {
        path_ = path;
        fd_ = fs_.open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (fd_ < 0) return false;
        return !header || writeAll(fs_, fd_, header, std::strlen(header));
    }
    // Copies `size` bytes; writes the buffer out first when they would not fit. False when
    // they still do not fit (a write is failing).
    bool add(const void* data, size_t size) {
        if (fd_ < 0) return false;
        if (used_ + size > buffer_.size()) flush();
        if (used_ + size > buffer_.size()) return false;
        std::memcpy(buffer_.data() + used_, data, size);
        used_ += size;
        return true;
    }
    // Returns false with errno set on a write error (unwritten bytes stay buffered).
    bool flush() {
        if (fd_ < 0 || used_ == 0) return true;
        size_t written = 0;
        bool ok = writeAll(fs_, fd_, buffer_.data(), used_, &written);
        if (written < used_)
            std::memmove(buffer_.data(), buffer_.data() + written, used_ - written);
        used_ -= written;
        dirty_ = dirty_ || written > 0;
        return ok;
    }
    bool datasync() {
        if (fd_ < 0 || !dirty_) return true;
        dirty_ = false;
        return fs_.datasync(fd_) == 0;
    }
    void close() {
        if (fd_ < 0) return;
        flush();
        datasync();
        fs_.close(fd_);
        fd_ = -1;
    }

  private:
    FileSystem& fs_;
    std::vector<char> buffer_;
    size_t used_ = 0;
    int fd_ = -1;
    bool dirty_ = false;
    std::string path_;
};

struct RawRecorder::Slot {
    cv::Mat image;
    int64_t time_ns = 0;
    uint64_t index = 0;
};

RawRecorder::RawRecorder(const RawRecorderOptions& options, FileSystem& fs)
    : options_(options),
      fs_(fs),
      frame_period_ns_(static_cast<int64_t>(1e9 / options.frame_rate_hz)) {}

RawRecorder::~RawRecorder() {
    stop(0);
}

std::unique_ptr<RawRecorder> RawRecorder::open(const RawRecorderOptions& options,
                                               const CameraInfo& camera, FileSystem& fs,
                                               std::string& error) {
    const std::string frames_dir = options.dir + "/frames";
    if (!makeDirs(frames_dir.c_str())) {
        error = "raw dataset '" + options.dir + "': cannot create: " + std::strerror(errno);
        return nullptr;
    }
    std::unique_ptr<RawRecorder> r(new RawRecorder(options, fs));
    // Metadata in the simulator's layout (OpenCV FileStorage YAML), so replay reads one format.
    try {
        cv::FileStorage ds(options.dir + "/dataset.yaml", cv::FileStorage::WRITE);
        ds << "format"
           << "snomote-dataset-1";
        ds << "source"
           << "recorded";
        ds << "frame_rate_hz" << options.frame_rate_hz;
        ds << "frame_format" << (options.jpeg ? "jpg" : "png");
        ds.release();
        cv::FileStorage cs(options.dir + "/camera.yaml", cv::FileStorage::WRITE);
        cs << "width" << camera.width_px << "height" << camera.height_px << "fx" << camera.fx_px
           << "fy" << camera.fy_px << "cx" << camera.cx_px << "cy" << camera.cy_px;
        const cv::Matx33d k(camera.fx_px, 0, camera.cx_px, 0, camera.fy_px, camera.cy_px, 0, 0, 1);
        cs << "camera_matrix" << cv::Mat(k) << "distortion" << cv::Mat::zeros(1, 5, CV_64F);
        cs << "mount_height_m" << camera.height_m << "mount_forward_m" << camera.forward_m
           << "tilt_deg" << camera.tilt_deg;
        cs.release();
    } catch (const cv::Exception& e) {  // start-up only: FileStorage reports errors by throwing
        error = "raw dataset '" + options.dir + "': cannot write its metadata: " + e.what();
        return nullptr;
    }

    const size_t cap = options.buffer_bytes;
    for (auto* s : {&r->nmea_raw_, &r->nmea_sentences_, &r->nmea_chunks_, &r->commands_,
                    &r->actuators_, &r->adc_})
        *s = std::make_unique<Stream>(fs, cap);
    const std::string& d = options.dir;
    if (!r->nmea_raw_->open(d + "/nmea.log", nullptr) ||
        !r->nmea_sentences_->open(d + "/nmea.csv", "receive_time_ns,sentence\n") ||
        !r->nmea_chunks_->open(d + "/nmea_chunks.csv", "receive_time_ns,offset,length\n") ||
        !r->commands_->open(d + "/commands.csv",
                            "time_ns,speed_mps,yaw_rate_rps,steering_deg,motor_duty,brake\n") ||
        !r->actuators_->open(d + "/actuators.csv",
                             "time_ns,motor_period_ns,motor_duty_ns,motor_enabled,motor_forward,"
                             "servo_period_ns,servo_duty_ns,servo_enabled\n") ||
        !r->adc_->open(d + "/adc.csv",
                       "time_ns,temperature_v,humidity_v,pressure_v,accel_x_v,accel_y_v,"
                       "accel_z_v,battery_v\n")) {
        error = "raw dataset '" + d + "': cannot create its files: " + std::strerror(errno);
        return nullptr;
    }
    r->frames_csv_fd_ = fs.open((d + "/frames.csv").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    static constexpr char kFramesHeader[] = "index,capture_time_ns,file\n";
    if (r->frames_csv_fd_ < 0 ||
        !writeAll(fs, r->frames_csv_fd_, kFramesHeader, sizeof kFramesHeader - 1)) {
        error = d + "/frames.csv: cannot create: " + std::strerror(errno);
        return nullptr;
    }
    const int n = std::max(1, options.frame_queue);
    r->free_.reserve(static_cast<size_t>(n));
    r->queued_.reserve(static_cast<size_t>(n));
    for (int i = 0; i < n; ++i) {
        r->slots_.push_back(std::make_unique<Slot>());
        r->free_.push_back(i);
    }
    r->encoder_ = std::thread([p = r.get()] { p->encoderLoop(); });
    SNOMOTE_INFO(kModule, "raw dataset: %s", d.c_str());
    return r;
}

void RawRecorder::noteError(int err) {
    if (err == ENOSPC || err == EDQUOT) disk_full_.store(true, std::memory_order_relaxed);
}

bool RawRecorder::recordFrame(const cv::Mat& gray, int64_t capture_time_ns) {
    if (stopped_ || gray.empty()) {
        if (stopped_) ++stats_.frames_dropped;
        return false;
    }
    if (last_frame_ns_ != INT64_MIN && capture_time_ns - last_frame_ns_ < frame_period_ns_) {
        ++stats_.frames_skipped;
        return false;
    }
    // The frame is due: it counts against the rate whether a slot is free or not, so a busy
    // encoder loses frames at the configured rate, never more.
    last_frame_ns_ = capture_time_ns;
    int slot;
    {
        std::lock_guard<std::mutex> lock(mutex_);
        if (free_.empty()) {
            ++stats_.frames_dropped;
            return false;
        }
        slot = free_.back();
        free_.pop_back();
        // Size every idle slot for this frame at once, so which slot comes next never
        // matters to the allocator (only the first frame, or a change of size, allocates).
        if (gray.cols != slot_cols_ || gray.rows != slot_rows_ || gray.type() != slot_type_) {
            slot_cols_ = gray.cols;
            slot_rows_ = gray.rows;
            slot_type_ = gray.type();
            slots_[static_cast<size_t>(slot)]->image.create(gray.size(), gray.type());
            for (int i : free_)
                slots_[static_cast<size_t>(i)]->image.create(gray.size(), gray.type());
        }
    }
    Slot& s = *slots_[static_cast<size_t>(slot)];
    gray.copyTo(s.image);  // reuses the slot's buffer once it has the frame's size
    s.time_ns = capture_time_ns;
    s.index = next_frame_index_++;
    {
        std::lock_guard<std::mutex> lock(mutex_);
        queued_.push_back(slot);
    }
    wake_.notify_one();
    return true;
}

void RawRecorder::encoderLoop() {
    std::vector<uchar> encoded;
    std::vector<int> params;
    if (options_.jpeg)
        params = {cv::IMWRITE_JPEG_QUALITY, options_.jpeg_quality};
    else
        params = {cv::IMWRITE_PNG_COMPRESSION, 1};  // fast: the board has two cores
    const char* ext = options_.jpeg ? ".jpg" : ".png";
    const int64_t sync_ns = static_cast<int64_t>(options_.sync_interval_s * 1e9);
    int64_t last_sync_ns = INT64_MIN;
    bool dirty = false;
    for (;;) {
        int slot;
        {
            std::unique_lock<std::mutex> lock(mutex_);
            wake_.wait(lock, [&] { return quit_ || !queued_.empty(); });
            if (queued_.empty() || (quit_ && disk_full_.load())) break;
            slot = queued_.front();
            queued_.erase(queued_.begin());
        }
        Slot& s = *slots_[static_cast<size_t>(slot)];
        char name[32], path[4096], row[128];
        std::snprintf(name, sizeof name, "frames/%06llu%s",
                      static_cast<unsigned long long>(s.index), ext);
        std::snprintf(path, sizeof path, "%s/%s", options_.dir.c_str(), name);
        bool ok = !disk_full_.load() && cv::imencode(ext, s.image, encoded, params);
        int err = 0;
        if (ok) {
            int fd = fs_.open(path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
            ok = fd >= 0 && writeAll(fs_, fd, encoded.data(), encoded.size());
            err = errno;
            if (fd >= 0) fs_.close(fd);
        }
        if (ok) {
            int n = std::snprintf(row, sizeof row, "%llu,%lld,%s\n",
                                  static_cast<unsigned long long>(s.index),
                                  static_cast<long long>(s.time_ns), name);
            ok = writeAll(fs_, frames_csv_fd_, row, static_cast<size_t>(n));
            err = errno;
            dirty = true;
        }
        if (ok && dirty && (last_sync_ns == INT64_MIN || s.time_ns - last_sync_ns >= sync_ns)) {
            ok = fs_.datasync(frames_csv_fd_) == 0;
            err = errno;
            last_sync_ns = s.time_ns;
            dirty = false;
        }
        if (ok) {
            frames_written_.fetch_add(1, std::memory_order_relaxed);
        } else {
            frame_errors_.fetch_add(1, std::memory_order_relaxed);
            if (err != 0) noteError(err);
            ::unlink(path);  // no half-written image for the replay to trip over
        }
        std::lock_guard<std::mutex> lock(mutex_);
        free_.push_back(slot);
    }
    if (dirty) fs_.datasync(frames_csv_fd_);
}

bool RawRecorder::recordNmea(const uint8_t* bytes, size_t size, int64_t receive_time_ns) {
    if (stopped_ || size == 0) {
        if (stopped_) ++stats_.records_dropped;
        return false;
    }
    char row[96];
    TextWriter w(row, sizeof row);
    w.putInt(receive_time_ns);
    w.put(',');
    w.putInt(static_cast<int64_t>(nmea_offset_));
    w.put(',');
    w.putInt(static_cast<int64_t>(size));
    w.put('\n');
    // The chunk row is added only once its bytes are in, so offsets never point past the data.
    if (!nmea_raw_->add(bytes, size)) {
        ++stats_.records_dropped;
        return false;
    }
    nmea_offset_ += size;
    stats_.nmea_bytes += size;
    if (!nmea_chunks_->add(row, w.size())) ++stats_.records_dropped;
    // One nmea.csv row per line, stamped with the receive time of the read that ended it.
    // Control bytes (binary junk between sentences) become '?' there; nmea.log keeps them.
    char line[sizeof nmea_line_ + 32];
    for (size_t i = 0; i < size; ++i) {
        const uint8_t c = bytes[i];
        if (c == '\r') continue;
        if (c != '\n') {
            if (nmea_line_len_ < sizeof nmea_line_)
                nmea_line_[nmea_line_len_++] = (c < 0x20 || c == 0x7f) ? '?' : static_cast<char>(c);
            continue;
        }
        if (nmea_line_len_ == 0) continue;
        TextWriter lw(line, sizeof line);
        lw.putInt(receive_time_ns);
        lw.put(',');
        lw.put(nmea_line_, nmea_line_len_);
        lw.put('\n');
        nmea_line_len_ = 0;
        if (lw.overflowed() || !nmea_sentences_->add(line, lw.size()))
            ++stats_.records_dropped;
        else
            ++stats_.nmea_sentences;
    }
    return true;
}

// One CSV row of `fill`'s fields into `stream`, counted in `counter`; a row the stopped recorder,
// its buffer or the stream refuses is counted in records_dropped instead.
template <class Fill>
bool RawRecorder::appendRow(Stream& stream, uint64_t& counter, Fill&& fill) {
    if (stopped_) {
        ++stats_.records_dropped;
        return false;
    }
    char row[256];
    TextWriter w(row, sizeof row);
    fill(w);
    w.put('\n');
    if (w.overflowed() || !stream.add(row, w.size())) {
        ++stats_.records_dropped;
        return false;
    }
    ++counter;
    return true;
}

bool RawRecorder::recordCommand(const msg::DriveCommand& c, int64_t time_ns) {
    return appendRow(*commands_, stats_.commands, [&](TextWriter& w) {
        w.putInt(time_ns);
        w.put(',');
        w.putDouble(c.speed_mps, 4);
        w.put(',');
        w.putDouble(c.yaw_rate_rps, 5);
        w.put(',');
        w.putDouble(c.steering_deg, 3);
        w.put(',');
        w.putDouble(c.motor_duty, 4);
        w.put(',');
        w.put(c.brake ? '1' : '0');
    });
}

bool RawRecorder::recordActuators(const ActuatorOutputs& a, int64_t time_ns) {
    return appendRow(*actuators_, stats_.actuator_samples, [&](TextWriter& w) {
        w.putInt(time_ns);
        for (int64_t v :
             {int64_t{a.motor_period_ns}, int64_t{a.motor_duty_ns}, int64_t{a.motor_enabled},
              int64_t{a.motor_forward}, int64_t{a.servo_period_ns}, int64_t{a.servo_duty_ns},
              int64_t{a.servo_enabled}}) {
            w.put(',');
            w.putInt(v);
        }
    });
}

bool RawRecorder::recordAdc(const AdcVolts& adc, int64_t time_ns) {
    return appendRow(*adc_, stats_.adc_samples, [&](TextWriter& w) {
        w.putInt(time_ns);
        for (double v : adc.volts) {
            w.put(',');
            w.putDouble(v, 5);
        }
    });
}

bool RawRecorder::sync(int64_t now_ns, bool force) {
    if (stopped_) return true;
    bool ok = true;
    Stream* streams[] = {nmea_raw_.get(), nmea_sentences_.get(), nmea_chunks_.get(),
                         commands_.get(), actuators_.get(),      adc_.get()};
    for (Stream* s : streams) {
        if (!s->flush()) {
            ok = false;
            noteError(errno);
        }
    }
    const int64_t sync_ns = static_cast<int64_t>(options_.sync_interval_s * 1e9);
    if (force || last_sync_ns_ == INT64_MIN || now_ns - last_sync_ns_ >= sync_ns) {
        last_sync_ns_ = now_ns;
        for (Stream* s : streams) {
            if (!s->datasync()) {
                ok = false;
                noteError(errno);
            }
        }
    }
    if (!ok) {
        ++stats_.write_errors;
        SNOMOTE_LOG_EVERY(10.0, Error, kModule, "raw dataset %s: write failed: %s",
                          options_.dir.c_str(), std::strerror(errno));
    }
    return ok;
}

void RawRecorder::stop(int64_t now_ns) {
    if (stopped_) return;
    if (!disk_full_.load()) sync(now_ns, true);
    stopped_ = true;
    {
        std::lock_guard<std::mutex> lock(mutex_);
        quit_ = true;
    }
    wake_.notify_one();
    if (encoder_.joinable()) encoder_.join();
    for (auto* s : {nmea_raw_.get(), nmea_sentences_.get(), nmea_chunks_.get(), commands_.get(),
                    actuators_.get(), adc_.get()})
        if (s) s->close();
    if (frames_csv_fd_ >= 0) {
        fs_.close(frames_csv_fd_);
        frames_csv_fd_ = -1;
    }
}

RawRecorderStats RawRecorder::stats() const {
    RawRecorderStats s = stats_;
    s.frames_written = frames_written_.load(std::memory_order_relaxed);
    s.frames_dropped += frame_errors_.load(std::memory_order_relaxed);
    return s;
}

}  // namespace snomote::record
