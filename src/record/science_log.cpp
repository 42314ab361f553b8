#include "snomote/record/science_log.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string_view>

#include "snomote/core/log.h"
#include "snomote/msg/weather.h"
#include "snomote/record/utc.h"
#include "text_format.h"

namespace snomote::record {

namespace {

constexpr const char* kModule = "record";
constexpr const char* kHeader =
    "utc_iso8601,mono_time_ns,lat_deg,lon_deg,alt_m,lat_sigma_m,lon_sigma_m,alt_sigma_m,"
    "temperature_degC,humidity_pct,pressure_kPa,accel_x_g,accel_y_g,accel_z_g,battery_V,"
    "out_of_range_flags,out_of_range";
constexpr int64_t kNoDay = INT64_MIN;
constexpr size_t kMinBufferBytes = 1024;  // at least one row of the widest kind
constexpr size_t kScratchBytes = 64 * 1024;
constexpr int kMaxBadLines = 16;  // last lines checked for a bad field count

int fieldCount(const char* line, size_t len) {
    int n = 1;
    for (size_t i = 0; i < len; ++i) n += line[i] == ',';
    return n;
}

bool wellFormed(const char* line, size_t len, int fields) {
    for (size_t i = 0; i < len; ++i) {
        unsigned char c = static_cast<unsigned char>(line[i]);
        if (c < 0x20 && c != '\r' && c != '\t') return false;  // NULs from a power cut
    }
    return fieldCount(line, len) == fields;
}

// Offset of the last '\n' in [0, end) of the file, or -1.
int64_t lastNewlineBefore(int fd, uint64_t end, char* scratch, size_t scratch_size) {
    while (end > 0) {
        size_t n = static_cast<size_t>(std::min<uint64_t>(end, scratch_size));
        uint64_t start = end - n;
        ssize_t got = ::pread(fd, scratch, n, static_cast<off_t>(start));
        if (got != static_cast<ssize_t>(n)) return -2;
        for (size_t i = n; i > 0; --i)
            if (scratch[i - 1] == '\n') return static_cast<int64_t>(start + i - 1);
        end = start;
    }
    return -1;
}

bool fileExists(const char* path, uint64_t* size = nullptr) {
    struct stat st;
    if (::stat(path, &st) != 0) return false;
    if (size) *size = static_cast<uint64_t>(st.st_size);
    return true;
}

void syncDirectoryOf(const char* path) {
    char dir[4096];
    const char* slash = std::strrchr(path, '/');
    if (!slash) {
        std::strcpy(dir, ".");
    } else {
        size_t n = std::min(static_cast<size_t>(slash - path), sizeof dir - 1);
        if (n == 0) n = 1;  // "/file"
        std::memcpy(dir, path, n);
        dir[n] = '\0';
    }
    int fd = ::open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd >= 0) {
        ::fsync(fd);
        ::close(fd);
    }
}

}  // namespace

bool recoverTornTail(FileSystem& fs, const char* path, char* scratch, size_t scratch_size,
                     TornTail& out) {
    out = TornTail{};
    int fd = ::open(path, O_RDWR | O_CLOEXEC);
    if (fd < 0) return false;
    struct stat st;
    if (::fstat(fd, &st) != 0) {
        ::close(fd);
        return false;
    }
    const uint64_t size = static_cast<uint64_t>(st.st_size);
    uint64_t cut = size;
    if (size > 0) {
        size_t n = static_cast<size_t>(std::min<uint64_t>(size, scratch_size));
        if (::pread(fd, scratch, n, 0) != static_cast<ssize_t>(n)) {
            ::close(fd);
            return false;
        }
        const char* nl = static_cast<const char*>(std::memchr(scratch, '\n', n));
        if (!nl || !wellFormed(scratch, static_cast<size_t>(nl - scratch),
                               fieldCount(scratch, static_cast<size_t>(nl - scratch)))) {
            cut = 0;  // not even a complete header
        } else {
            const uint64_t header_end = static_cast<uint64_t>(nl - scratch) + 1;
            const int fields = fieldCount(scratch, header_end - 1);
            int64_t last_nl = lastNewlineBefore(fd, size, scratch, scratch_size);
            if (last_nl < -1) {
                ::close(fd);
                errno = EIO;
                return false;
            }
            cut = static_cast<uint64_t>(last_nl + 1);  // drops bytes after the last newline
            for (int k = 0; k < kMaxBadLines && cut > header_end; ++k) {
                int64_t prev = lastNewlineBefore(fd, cut - 1, scratch, scratch_size);
                if (prev < -1) break;
                uint64_t start = static_cast<uint64_t>(prev + 1);
                uint64_t len = cut - 1 - start;
                bool good = false;
                if (len < scratch_size && ::pread(fd, scratch, len, static_cast<off_t>(start)) ==
                                              static_cast<ssize_t>(len))
                    good = wellFormed(scratch, static_cast<size_t>(len), fields);
                if (good) break;
                cut = start;
            }
        }
    }
    if (cut == size) {
        out.kept_bytes = size;
        ::close(fd);
        return true;
    }
    char torn_path[4096 + 8];
    std::snprintf(torn_path, sizeof torn_path, "%s.torn", path);
    int tfd = fs.open(torn_path, O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (tfd < 0) {
        ::close(fd);
        return false;
    }
    bool ok = true;
    char last = '\n';
    for (uint64_t at = cut; at < size && ok;) {
        size_t n = static_cast<size_t>(std::min<uint64_t>(size - at, scratch_size));
        ok = ::pread(fd, scratch, n, static_cast<off_t>(at)) == static_cast<ssize_t>(n) &&
             writeAll(fs, tfd, scratch, n);
        last = scratch[n - 1];
        at += n;
    }
    // Each tear ends with a newline in the .torn file, so several tears stay apart.
    if (ok && last != '\n') ok = writeAll(fs, tfd, "\n", 1);
    ok = ok && fs.datasync(tfd) == 0;
    int saved = errno;
    fs.close(tfd);
    // Only once the torn bytes are safe is the log cut back.
    if (ok)
        ok = ::ftruncate(fd, static_cast<off_t>(cut)) == 0 && ::fdatasync(fd) == 0;
    else
        errno = saved;
    ::close(fd);
    if (!ok) return false;
    out.torn = true;
    out.kept_bytes = cut;
    out.moved_bytes = size - cut;
    return true;
}

const char* ScienceLog::header() {
    return kHeader;
}

int ScienceLog::columnCount() {
    return fieldCount(kHeader, std::strlen(kHeader));
}

ScienceLog::ScienceLog(const ScienceLogOptions& options, FileSystem& fs)
    : options_(options),
      fs_(fs),
      sync_interval_ns_(static_cast<int64_t>(options.sync_interval_s * 1e9)) {
    buffer_.resize(std::max(options.buffer_bytes, kMinBufferBytes));
    scratch_.resize(kScratchBytes);
}

ScienceLog::~ScienceLog() {
    if (fd_ >= 0) closeFile();
}

std::unique_ptr<ScienceLog> ScienceLog::open(const ScienceLogOptions& options, FileSystem& fs,
                                             std::string& error) {
    if (!makeDirs(options.dir.c_str())) {
        error = "record.dir '" + options.dir + "': cannot create: " + std::strerror(errno);
        return nullptr;
    }
    if (::access(options.dir.c_str(), W_OK) != 0) {
        error = "record.dir '" + options.dir + "': not writable: " + std::strerror(errno);
        return nullptr;
    }
    std::unique_ptr<ScienceLog> log(new ScienceLog(options, fs));
    // Set aside torn tails of every earlier file of this log (the newest is the one a power
    // cut hit; older ones are checked too because a clock jump can reorder names).
    DIR* d = ::opendir(options.dir.c_str());
    if (!d) {
        error = "record.dir '" + options.dir + "': cannot list: " + std::strerror(errno);
        return nullptr;
    }
    std::vector<std::string> names;
    const std::string want = options.prefix + "-";
    while (dirent* e = ::readdir(d)) {
        std::string_view name(e->d_name);
        if (name.size() > want.size() + 4 && name.substr(0, want.size()) == want &&
            name.substr(name.size() - 4) == ".csv")
            names.emplace_back(name);
    }
    ::closedir(d);
    std::sort(names.begin(), names.end());
    for (const std::string& name : names) {
        std::string path = options.dir + "/" + name;
        TornTail tail;
        if (!recoverTornTail(fs, path.c_str(), log->scratch_.data(), log->scratch_.size(), tail)) {
            SNOMOTE_WARN(kModule, "%s: cannot check for a torn last line: %s", path.c_str(),
                         std::strerror(errno));
            continue;
        }
        if (tail.torn) {
            ++log->stats_.torn_tails;
            SNOMOTE_WARN(kModule,
                         "%s: torn last line (power cut?): %llu bytes moved to %s.torn, log cut "
                         "to %llu bytes",
                         path.c_str(), static_cast<unsigned long long>(tail.moved_bytes),
                         path.c_str(), static_cast<unsigned long long>(tail.kept_bytes));
        }
    }
    return log;
}

bool ScienceLog::openFor(int64_t day, bool next_sequence) {
    if (fd_ >= 0) closeFile();
    char date[16];
    if (day == kNoDay)
        std::strcpy(date, "nodate");
    else
        formatDate(day, date, sizeof date);
    auto makePath = [&](int seq) {
        std::snprintf(path_, sizeof path_, "%s/%s-%s-%03d.csv", options_.dir.c_str(),
                      options_.prefix.c_str(), date, seq);
    };
    int seq = 0;
    if (next_sequence && day == day_) {
        seq = sequence_ + 1;
    } else {
        // Continue the newest file of that day (an earlier run today, or a restart).
        while (seq < 100000) {
            makePath(seq + 1);
            if (!fileExists(path_)) break;
            ++seq;
        }
    }
    const size_t header_len = std::strlen(kHeader);
    for (; seq < 100000; ++seq) {
        makePath(seq);
        uint64_t size = 0;
        if (fileExists(path_, &size) && size > 0) {
            TornTail tail;
            if (recoverTornTail(fs_, path_, scratch_.data(), scratch_.size(), tail) && tail.torn) {
                ++stats_.torn_tails;
                SNOMOTE_WARN(kModule, "%s: torn last line: %llu bytes moved to .torn", path_,
                             static_cast<unsigned long long>(tail.moved_bytes));
            }
            size = tail.kept_bytes;
            if (size >= options_.max_file_bytes) continue;
            if (size > 0) {
                // Append only to a file with our header (an older format starts a new file).
                int rfd = ::open(path_, O_RDONLY | O_CLOEXEC);
                bool same = false;
                if (rfd >= 0) {
                    ssize_t n = ::pread(rfd, scratch_.data(), header_len + 1, 0);
                    same = n == static_cast<ssize_t>(header_len + 1) &&
                           std::memcmp(scratch_.data(), kHeader, header_len) == 0 &&
                           scratch_[header_len] == '\n';
                    ::close(rfd);
                }
                if (!same) continue;
            }
        }
        fd_ = fs_.open(path_, O_WRONLY | O_CREAT | O_APPEND, 0644);
        if (fd_ < 0) {
            ++stats_.write_errors;
            SNOMOTE_LOG_EVERY(10.0, Error, kModule, "%s: cannot open: %s", path_,
                              std::strerror(errno));
            path_[0] = '\0';
            return false;
        }
        day_ = day;
        sequence_ = seq;
        file_bytes_ = size;
        ++stats_.files_opened;
        if (size == 0) {
            char line[1024];
            std::snprintf(line, sizeof line, "%s\n", kHeader);
            if (!writeAll(fs_, fd_, line, header_len + 1)) {
                ++stats_.write_errors;
                SNOMOTE_LOG_EVERY(10.0, Error, kModule, "%s: cannot write the header: %s", path_,
                                  std::strerror(errno));
                fs_.close(fd_);
                fd_ = -1;
                path_[0] = '\0';
                return false;
            }
            file_bytes_ = header_len + 1;
            dirty_ = true;
            syncDirectoryOf(path_);
        }
        SNOMOTE_INFO(kModule, "science log: %s", path_);
        return true;
    }
    path_[0] = '\0';
    return false;
}

bool ScienceLog::flushBuffer() {
    if (used_ == 0 || fd_ < 0) return true;
    size_t written = 0;
    bool ok = writeAll(fs_, fd_, buffer_.data(), used_, &written);
    for (size_t i = 0; i < written; ++i) rows_written_ += buffer_[i] == '\n';
    if (written > 0) dirty_ = true;
    if (written < used_) std::memmove(buffer_.data(), buffer_.data() + written, used_ - written);
    used_ -= written;
    if (!ok) {
        ++stats_.write_errors;
        SNOMOTE_LOG_EVERY(10.0, Error, kModule, "%s: write failed: %s (rows kept in the buffer)",
                          path_, std::strerror(errno));
    }
    return ok;
}

void ScienceLog::closeFile() {
    flushBuffer();
    if (dirty_ && fs_.datasync(fd_) == 0) {
        dirty_ = false;
        stats_.rows_synced = rows_written_;
        ++stats_.syncs;
    }
    // Rows that could not be written are lost with the file they belonged to.
    if (used_ > 0) {
        uint64_t lost = 0;
        for (size_t i = 0; i < used_; ++i) lost += buffer_[i] == '\n';
        stats_.rows_dropped += lost;
        used_ = 0;
    }
    fs_.close(fd_);
    fd_ = -1;
}

bool ScienceLog::copyIn(const char* data, size_t size) {
    if (used_ + size > buffer_.size()) flushBuffer();
    if (used_ + size > buffer_.size()) return false;
    std::memcpy(buffer_.data() + used_, data, size);
    used_ += size;
    file_bytes_ += size;
    return true;
}

bool ScienceLog::append(const msg::WeatherSample& s, const GeoPosition& p, int64_t utc_ns) {
    if (stopped_) {
        ++stats_.rows_dropped;
        return false;
    }
    char line[1024];
    TextWriter w(line, sizeof line);
    if (utc_ns != kUnknownUtc) {
        char iso[32];
        w.put(iso, formatIso8601(utc_ns, iso, sizeof iso));
    }
    w.put(',');
    w.putInt(s.time_ns);
    w.put(',');
    if (p.valid) {
        w.putDouble(p.lat_deg, 8);
        w.put(',');
        w.putDouble(p.lon_deg, 8);
        w.put(',');
        w.putDouble(p.alt_m, 2);
        w.put(',');
        w.putDouble(p.lat_sigma_m, 2);
        w.put(',');
        w.putDouble(p.lon_sigma_m, 2);
        w.put(',');
        w.putDouble(p.alt_sigma_m, 2);
    } else {
        w.put(",,,,,");
    }
    w.put(',');
    w.putDouble(s.temperature_c, 3);
    w.put(',');
    w.putDouble(s.humidity_pct, 2);
    w.put(',');
    w.putDouble(s.pressure_kpa, 3);
    for (double a : s.accel_g) {
        w.put(',');
        w.putDouble(a, 4);
    }
    w.put(',');
    w.putDouble(s.battery_v, 3);
    w.put(',');
    w.putInt(s.out_of_range_flags);
    w.put(',');
    static constexpr struct {
        uint32_t bit;
        const char* name;
    } kNames[] = {{msg::kFlagTemperature, "temperature"}, {msg::kFlagHumidity, "humidity"},
                  {msg::kFlagPressure, "pressure"},       {msg::kFlagAccelX, "accel_x"},
                  {msg::kFlagAccelY, "accel_y"},          {msg::kFlagAccelZ, "accel_z"},
                  {msg::kFlagBattery, "battery"}};
    bool first = true;
    for (const auto& f : kNames) {
        if (!(s.out_of_range_flags & f.bit)) continue;
        if (!first) w.put('|');
        w.put(f.name);
        first = false;
    }
    w.put('\n');
    if (w.overflowed()) {  // cannot happen with finite field widths; never write half a row
        ++stats_.rows_dropped;
        return false;
    }

    const int64_t day = utc_ns == kUnknownUtc ? kNoDay : utcDay(utc_ns);
    if (fd_ < 0 || day != day_) {
        if (!openFor(day, false)) {
            ++stats_.rows_dropped;
            return false;
        }
    } else if (file_bytes_ + w.size() > options_.max_file_bytes &&
               file_bytes_ > std::strlen(kHeader) + 1) {
        if (!openFor(day, true)) {
            ++stats_.rows_dropped;
            return false;
        }
    }
    if (!copyIn(line, w.size())) {
        ++stats_.rows_dropped;
        SNOMOTE_LOG_EVERY(10.0, Warning, kModule, "%s: buffer full, sample dropped", path_);
        return false;
    }
    ++stats_.rows_appended;
    return true;
}

bool ScienceLog::sync(int64_t now_ns, bool force) {
    if (fd_ < 0) return true;
    bool ok = flushBuffer();
    if (force || now_ns - last_check_ns_ >= sync_interval_ns_) {
        last_check_ns_ = now_ns;
        if (dirty_) {
            if (fs_.datasync(fd_) == 0) {
                dirty_ = false;
                stats_.rows_synced = rows_written_;
                stats_.last_sync_ns = now_ns;
                ++stats_.syncs;
            } else {
                ++stats_.write_errors;
                SNOMOTE_LOG_EVERY(10.0, Error, kModule, "%s: fdatasync failed: %s", path_,
                                  std::strerror(errno));
                ok = false;
            }
        }
    }
    return ok;
}

void ScienceLog::stop(int64_t now_ns) {
    if (stopped_) return;
    sync(now_ns, true);
    stopped_ = true;
}

bool ScienceLog::close(int64_t now_ns) {
    if (fd_ < 0) return true;
    bool ok = sync(now_ns, true) && used_ == 0;
    closeFile();
    return ok;
}

}  // namespace snomote::record
