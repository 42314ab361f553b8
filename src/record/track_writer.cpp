#include "snomote/record/track_writer.h"

#include <fcntl.h>
#include <unistd.h>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string_view>

#include "snomote/core/log.h"
#include "snomote/msg/weather.h"
#include "snomote/record/utc.h"
#include "text_format.h"

namespace snomote::record {

namespace {

constexpr const char* kModule = "record";

constexpr const char* kGpxPrefix =
    "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    "<gpx version=\"1.1\" creator=\"snomoted\" xmlns=\"http://www.topografix.com/GPX/1/1\" "
    "xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" "
    "xsi:schemaLocation=\"http://www.topografix.com/GPX/1/1 "
    "http://www.topografix.com/GPX/1/1/gpx.xsd\">\n"
    "<trk><name>snomote track</name><src>snomoted localizer</src><trkseg>\n";
constexpr const char* kGpxSuffix = "</trkseg></trk>\n</gpx>\n";

constexpr const char* kJsonPrefix = "{\"type\":\"FeatureCollection\",\"features\":[";
constexpr const char* kJsonSuffix = "\n]}\n";
constexpr std::string_view kPointFeature = "{\"type\":\"Feature\",\"geometry\":{\"type\":\"Point\"";
constexpr std::string_view kNullFeature = "{\"type\":\"Feature\",\"geometry\":null";

void syncDir(const char* path) {
    std::string dir(path);
    size_t slash = dir.rfind('/');
    dir = slash == std::string::npos ? "." : slash == 0 ? "/" : dir.substr(0, slash);
    int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd >= 0) {
        ::fsync(fd);
        ::close(fd);
    }
}

}  // namespace

// ---- InPlaceDocument --------------------------------------------------------------------

InPlaceDocument::InPlaceDocument(FileSystem& fs, size_t buffer_bytes) : fs_(fs) {
    buffer_.resize(buffer_bytes + sizeof suffix_);
}

InPlaceDocument::~InPlaceDocument() {
    if (fd_ >= 0) close();
}

bool InPlaceDocument::create(const char* path, const char* prefix, const char* suffix) {
    std::snprintf(path_, sizeof path_, "%s", path);
    suffix_len_ = std::strlen(suffix);
    if (suffix_len_ >= sizeof suffix_) {
        errno = EINVAL;
        return false;
    }
    std::memcpy(suffix_, suffix, suffix_len_);
    fd_ = fs_.open(path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd_ < 0) return false;
    const size_t prefix_len = std::strlen(prefix);
    if (!pwriteAll(fs_, fd_, prefix, prefix_len, 0) ||
        !pwriteAll(fs_, fd_, suffix_, suffix_len_, static_cast<off_t>(prefix_len)) ||
        fs_.datasync(fd_) != 0) {
        int saved = errno;
        fs_.close(fd_);
        fd_ = -1;
        errno = saved;
        return false;
    }
    items_end_ = static_cast<off_t>(prefix_len);
    syncDir(path);
    return true;
}

bool InPlaceDocument::add(const char* text, size_t size) {
    const size_t room = buffer_.size() - sizeof suffix_;
    if (used_ + size > room) flush(false);
    if (used_ + size > room) return false;
    std::memcpy(buffer_.data() + used_, text, size);
    used_ += size;
    return true;
}

bool InPlaceDocument::flush(bool durable) {
    if (fd_ < 0) return false;
    if (used_ > 0) {
        // Items and suffix in one write: the document is whole again as soon as it returns.
        std::memcpy(buffer_.data() + used_, suffix_, suffix_len_);
        if (!pwriteAll(fs_, fd_, buffer_.data(), used_ + suffix_len_, items_end_)) return false;
        items_end_ += static_cast<off_t>(used_);
        used_ = 0;
        dirty_ = true;
    }
    if (!durable || !dirty_) return true;
    if (fs_.datasync(fd_) != 0) return false;
    dirty_ = false;
    return true;
}

bool InPlaceDocument::close() {
    if (fd_ < 0) return true;
    bool ok = flush(true);
    ok = fs_.close(fd_) == 0 && ok;
    fd_ = -1;
    return ok;
}

// ---- GPX --------------------------------------------------------------------------------

std::unique_ptr<GpxWriter> GpxWriter::open(const std::string& path, FileSystem& fs,
                                           std::string& error) {
    std::unique_ptr<GpxWriter> w(new GpxWriter(fs));
    if (!w->doc_.create(path.c_str(), kGpxPrefix, kGpxSuffix)) {
        error = path + ": cannot create: " + std::strerror(errno);
        return nullptr;
    }
    return w;
}

bool GpxWriter::add(const GeoPosition& p, int64_t utc_ns) {
    if (!p.valid || !std::isfinite(p.lat_deg) || !std::isfinite(p.lon_deg)) return false;
    char line[256];
    TextWriter w(line, sizeof line);
    w.put("<trkpt lat=\"");
    w.putDouble(p.lat_deg, 8);
    w.put("\" lon=\"");
    w.putDouble(p.lon_deg, 8);
    w.put("\">");
    if (std::isfinite(p.alt_m)) {
        w.put("<ele>");
        w.putDouble(p.alt_m, 2);
        w.put("</ele>");
    }
    if (utc_ns != kUnknownUtc) {
        char iso[32];
        w.put("<time>");
        w.put(iso, formatIso8601(utc_ns, iso, sizeof iso));
        w.put("</time>");
    }
    w.put("</trkpt>\n");
    if (w.overflowed() || !doc_.add(line, w.size())) return false;
    ++points_;
    return true;
}

bool GpxWriter::close() {
    return doc_.close();
}

// ---- GeoJSON ----------------------------------------------------------------------------

namespace {
constexpr size_t kSegmentBytes = 32 * 1024;
}

GeoJsonWriter::GeoJsonWriter(FileSystem& fs, size_t max_track_points)
    : fs_(fs), doc_(fs, 2 * kSegmentBytes + 64 * 1024) {
    segment_.resize(kSegmentBytes + 512);
    track_.reserve(max_track_points);
}

std::unique_ptr<GeoJsonWriter> GeoJsonWriter::open(const std::string& path, FileSystem& fs,
                                                   size_t max_track_points, std::string& error) {
    std::unique_ptr<GeoJsonWriter> w(new GeoJsonWriter(fs, max_track_points));
    if (!w->doc_.create(path.c_str(), kJsonPrefix, kJsonSuffix)) {
        error = path + ": cannot create: " + std::strerror(errno);
        return nullptr;
    }
    return w;
}

bool GeoJsonWriter::addFeature(const char* text, size_t size) {
    // Each feature on its own line, separator first, so the suffix can follow any of them.
    char sep[2] = {'\n', ','};
    if (!doc_.add(sep, first_feature_ ? 1 : 2)) return false;
    first_feature_ = false;
    return doc_.add(text, size);
}

bool GeoJsonWriter::addTrackPoint(const GeoPosition& p, int64_t /*utc_ns*/) {
    if (!p.valid || !std::isfinite(p.lat_deg) || !std::isfinite(p.lon_deg)) return false;
    char coord[96];
    TextWriter w(coord, sizeof coord);
    w.put('[');
    w.putDouble(p.lon_deg, 8);
    w.put(',');
    w.putDouble(p.lat_deg, 8);
    if (std::isfinite(p.alt_m)) {
        w.put(',');
        w.putDouble(p.alt_m, 2);
    }
    w.put(']');
    if (w.overflowed()) return false;
    if (segment_used_ + w.size() + 1 > kSegmentBytes) flushSegment();
    if (segment_used_ + w.size() + 1 > kSegmentBytes) return false;
    if (segment_count_ > 0) segment_[segment_used_++] = ',';
    std::memcpy(segment_.data() + segment_used_, coord, w.size());
    segment_used_ += w.size();
    ++segment_count_;
    if (track_.size() < track_.capacity())
        track_.push_back({p.lon_deg, p.lat_deg, p.alt_m});
    else
        track_overflow_ = true;
    ++track_points_;
    return true;
}

bool GeoJsonWriter::flushSegment() {
    if (segment_count_ == 0) return true;
    // A LineString needs two positions: a lone first point waits for the next one.
    if (segment_count_ + (last_coord_len_ > 0 ? 1 : 0) < 2) return true;
    static constexpr char kHead[] =
        "{\"type\":\"Feature\",\"geometry\":{\"type\":\"LineString\",\"coordinates\":[";
    char tail[96];
    int tail_len =
        std::snprintf(tail, sizeof tail, "]},\"properties\":{\"name\":\"track\",\"segment\":%llu}}",
                      static_cast<unsigned long long>(segments_));
    // Compose in place: shift the coordinates right to make room for the head. The buffer
    // has 512 spare bytes beyond kSegmentBytes for exactly this.
    const size_t head_len = sizeof kHead - 1 + (last_coord_len_ > 0 ? last_coord_len_ + 1 : 0);
    // Remember the segment's last position for the next one before moving things.
    const char* last_open = static_cast<const char*>(memrchr(segment_.data(), '[', segment_used_));
    char next_last[96];
    size_t next_last_len = static_cast<size_t>(segment_.data() + segment_used_ - last_open);
    std::memcpy(next_last, last_open, next_last_len);
    std::memmove(segment_.data() + head_len, segment_.data(), segment_used_);
    std::memcpy(segment_.data(), kHead, sizeof kHead - 1);
    if (last_coord_len_ > 0) {
        std::memcpy(segment_.data() + sizeof kHead - 1, last_coord_, last_coord_len_);
        segment_[head_len - 1] = ',';
    }
    size_t len = head_len + segment_used_;
    std::memcpy(segment_.data() + len, tail, static_cast<size_t>(tail_len));
    len += static_cast<size_t>(tail_len);
    bool ok = addFeature(segment_.data(), len);
    if (!ok) {
        // Put the coordinates back so they are retried with the next flush.
        std::memmove(segment_.data(), segment_.data() + head_len, segment_used_);
        return false;
    }
    std::memcpy(last_coord_, next_last, next_last_len);
    last_coord_len_ = next_last_len;
    segment_used_ = 0;
    segment_count_ = 0;
    ++segments_;
    return true;
}

bool GeoJsonWriter::addSample(const msg::WeatherSample& s, const GeoPosition& p, int64_t utc_ns) {
    char text[1024];
    TextWriter w(text, sizeof text);
    w.put("{\"type\":\"Feature\",\"geometry\":");
    if (p.valid && std::isfinite(p.lat_deg) && std::isfinite(p.lon_deg)) {
        w.put("{\"type\":\"Point\",\"coordinates\":[");
        w.putDouble(p.lon_deg, 8);
        w.put(',');
        w.putDouble(p.lat_deg, 8);
        if (std::isfinite(p.alt_m)) {
            w.put(',');
            w.putDouble(p.alt_m, 2);
        }
        w.put("]}");
    } else {
        w.put("null");  // RFC 7946 3.2: an unlocated feature
    }
    w.put(",\"properties\":{\"time\":");
    if (utc_ns != kUnknownUtc) {
        char iso[32];
        w.put('"');
        w.put(iso, formatIso8601(utc_ns, iso, sizeof iso));
        w.put('"');
    } else {
        w.put("null");
    }
    w.put(",\"mono_time_ns\":");
    w.putInt(s.time_ns);
    auto prop = [&](const char* name, double v, int precision) {
        w.put(",\"");
        w.put(name);
        w.put("\":");
        w.putDouble(v, precision, "null");
    };
    if (p.valid) {
        prop("lat_sigma_m", p.lat_sigma_m, 2);
        prop("lon_sigma_m", p.lon_sigma_m, 2);
        prop("alt_sigma_m", p.alt_sigma_m, 2);
    }
    prop("temperature_degC", s.temperature_c, 3);
    prop("humidity_pct", s.humidity_pct, 2);
    prop("pressure_kPa", s.pressure_kpa, 3);
    prop("accel_x_g", s.accel_g[0], 4);
    prop("accel_y_g", s.accel_g[1], 4);
    prop("accel_z_g", s.accel_g[2], 4);
    prop("battery_V", s.battery_v, 3);
    w.put(",\"out_of_range_flags\":");
    w.putInt(s.out_of_range_flags);
    w.put("}}");
    if (w.overflowed() || !addFeature(text, w.size())) return false;
    ++samples_;
    return true;
}

bool GeoJsonWriter::sync() {
    bool ok = flushSegment();
    return doc_.flush(true) && ok;
}

bool GeoJsonWriter::close() {
    if (!doc_.isOpen()) return true;
    bool ok = sync();
    const std::string path = doc_.path();
    ok = doc_.close() && ok;
    if (!ok) return false;
    if (track_overflow_) {
        SNOMOTE_WARN(kModule, "%s: track longer than %zu points: kept as segments", path.c_str(),
                     track_.capacity());
        return true;
    }
    // Final form: one LineString, then every sample's Point feature from the running file.
    std::ifstream in(path);
    const std::string tmp = path + ".tmp";
    std::ofstream out(tmp, std::ios::trunc);
    if (!in || !out) {
        SNOMOTE_WARN(kModule, "%s: cannot write the final form; the segmented file stays",
                     path.c_str());
        return true;
    }
    out << kJsonPrefix;
    bool first = true;
    if (track_.size() >= 2) {
        char buf[128];
        out << "\n{\"type\":\"Feature\",\"geometry\":{\"type\":\"LineString\",\"coordinates\":[";
        for (size_t i = 0; i < track_.size(); ++i) {
            TextWriter w(buf, sizeof buf);
            if (i > 0) w.put(',');
            w.put('[');
            w.putDouble(track_[i].lon, 8);
            w.put(',');
            w.putDouble(track_[i].lat, 8);
            if (std::isfinite(track_[i].alt)) {
                w.put(',');
                w.putDouble(track_[i].alt, 2);
            }
            w.put(']');
            out.write(buf, static_cast<std::streamsize>(w.size()));
        }
        out << "]},\"properties\":{\"name\":\"track\",\"points\":" << track_.size() << "}}";
        first = false;
    }
    std::string line;
    while (std::getline(in, line)) {
        std::string_view v(line);
        if (!v.empty() && v.front() == ',') v.remove_prefix(1);
        if (v.substr(0, kPointFeature.size()) != kPointFeature &&
            v.substr(0, kNullFeature.size()) != kNullFeature)
            continue;
        out << (first ? "\n" : "\n,") << v;
        first = false;
    }
    out << kJsonSuffix;
    out.flush();
    out.close();
    if (!out) {
        SNOMOTE_WARN(kModule, "%s: cannot write the final form; the segmented file stays",
                     path.c_str());
        ::unlink(tmp.c_str());
        return true;
    }
    int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd >= 0) {
        ::fsync(fd);
        ::close(fd);
    }
    if (::rename(tmp.c_str(), path.c_str()) != 0) {
        ::unlink(tmp.c_str());
        return true;
    }
    syncDir(path.c_str());
    return true;
}

}  // namespace snomote::record
