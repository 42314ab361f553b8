#pragma once
// The rover's track as GPX 1.1 (Google Earth, QGIS, any GPS tool) and as GeoJSON (QGIS, web
// maps), written so each file is a complete, valid document after every sync():
//
// Both files are "prefix, items, suffix". New items are formatted into a buffer allocated at
// open(); sync() writes them over the old suffix followed by the suffix again, in one pwrite,
// then fdatasyncs. The file therefore ends with its closing tags (GPX) or brackets (GeoJSON)
// whenever no write is in flight, and a crash or power cut loses at most the points since the
// last sync, like the CSV. (A power cut during that one pwrite can still leave a damaged end;
// the science CSV, with its torn-line recovery, stays the record of truth.)
//
// GeoJSON cannot grow one LineString in place while Point features follow it, so during the
// run each sync appends one LineString feature with the track points since the previous sync
// (starting at the previous segment's last point, so the line is continuous). close() then
// rewrites the file in its final form: one LineString feature for the whole track followed by
// the Point features of the samples (via a temporary file and rename(2), so a crash during
// close leaves the segmented file intact).

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "snomote/record/file_system.h"
#include "snomote/record/science_log.h"

namespace snomote::msg {
struct WeatherSample;
}

namespace snomote::record {

// A document written as prefix + items + suffix, with the suffix rewritten at each sync.
class InPlaceDocument {
  public:
    InPlaceDocument(FileSystem& fs, size_t buffer_bytes);
    ~InPlaceDocument();
    InPlaceDocument(const InPlaceDocument&) = delete;
    InPlaceDocument& operator=(const InPlaceDocument&) = delete;
    // Creates (truncates) `path` and writes prefix + suffix. Returns false (errno set) on error.
    bool create(const char* path, const char* prefix, const char* suffix);
    // Queues item text; flushes (without fdatasync) first when the buffer would overflow.
    // Returns false when the item does not fit even then (write error), counted by the caller.
    bool add(const char* text, size_t size);
    size_t pending() const { return used_; }
    // Writes queued items + suffix at the end; fdatasyncs when `durable`. False on error (the
    // items stay queued).
    bool flush(bool durable);
    bool close();
    bool isOpen() const { return fd_ >= 0; }
    const char* path() const { return path_; }

  private:
    FileSystem& fs_;
    int fd_ = -1;
    std::vector<char> buffer_;  // items, then room for the suffix
    size_t used_ = 0;
    size_t suffix_len_ = 0;
    char suffix_[128] = {};
    off_t items_end_ = 0;
    bool dirty_ = false;  // written since the last fdatasync
    char path_[4096] = {};
};

// GPX 1.1: one <trk> with one <trkseg>; every point has <ele> and, once the GPS gave UTC, <time>.
class GpxWriter {
  public:
    // Returns nullptr and fills `error` when the file cannot be created.
    static std::unique_ptr<GpxWriter> open(const std::string& path, FileSystem& fs,
                                           std::string& error);
    // Hot path, no heap. Points with an invalid position are skipped (returns false).
    bool add(const GeoPosition& position, int64_t utc_ns);
    bool sync() { return doc_.flush(true); }
    bool close();
    const char* path() const { return doc_.path(); }
    uint64_t points() const { return points_; }

  private:
    explicit GpxWriter(FileSystem& fs) : doc_(fs, 64 * 1024) {}
    InPlaceDocument doc_;
    uint64_t points_ = 0;
};

// GeoJSON (RFC 7946) FeatureCollection: the track as LineString, each weather sample as a
// Point feature with its readings as properties. Coordinates are [lon, lat, alt].
class GeoJsonWriter {
  public:
    // `max_track_points`: capacity kept in memory for the final single LineString written by
    // close(); a longer track keeps the per-sync segments in the final file.
    static std::unique_ptr<GeoJsonWriter> open(const std::string& path, FileSystem& fs,
                                               size_t max_track_points, std::string& error);
    // Hot path, no heap.
    bool addTrackPoint(const GeoPosition& position, int64_t utc_ns);
    bool addSample(const msg::WeatherSample& sample, const GeoPosition& position, int64_t utc_ns);
    // Appends the track segment since the last sync and the new samples; fdatasyncs.
    bool sync();
    // Final form (one LineString + Points) and close.
    bool close();
    const char* path() const { return doc_.path(); }
    uint64_t trackPoints() const { return track_points_; }
    uint64_t samples() const { return samples_; }

  private:
    GeoJsonWriter(FileSystem& fs, size_t max_track_points);
    bool addFeature(const char* text, size_t size);
    bool flushSegment();

    FileSystem& fs_;
    InPlaceDocument doc_;
    std::vector<char> segment_;  // "[lon,lat,alt],..." since the last sync
    size_t segment_used_ = 0;
    size_t segment_count_ = 0;  // positions in segment_
    char last_coord_[96] = {};  // last position of the previous segment
    size_t last_coord_len_ = 0;
    bool first_feature_ = true;
    uint64_t segments_ = 0;
    struct Coord {
        double lon, lat, alt;
    };
    std::vector<Coord> track_;  // reserved at open
    bool track_overflow_ = false;
    uint64_t track_points_ = 0;
    uint64_t samples_ = 0;
};

}  // namespace snomote::record
