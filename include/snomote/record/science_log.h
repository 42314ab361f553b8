#pragma once
// The science log (thesis 2.2): one CSV row per weather sample, stamped with GPS UTC and the
// monotonic time, georeferenced with the localizer's position and its 1-sigma.
//
// Files: <dir>/<prefix>-YYYY-MM-DD-NNN.csv, one series per UTC day, NNN counting up when a file
// reaches the size limit (<prefix>-nodate-NNN.csv holds rows taken before the GPS gave a date).
// The first line is the header; every column name ends in its unit.
//
// Durability: rows are formatted into a buffer allocated once at open(); sync() writes the
// buffer out (so a crash of the process loses nothing already synced) and calls fdatasync at
// least every sync_interval_s (so a power cut loses at most that much). A buffer that fills
// between syncs is written out as it is, possibly ending in the middle of a row; a power cut
// or SIGKILL there leaves a torn last line, which the next open() moves into <file>.torn and
// cuts off before appending (see recoverTornTail).

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "snomote/record/file_system.h"

namespace snomote::msg {
struct WeatherSample;
}

namespace snomote::record {

// Position from the localizer, WGS84. Sigmas are 1-sigma in metres along north (latitude),
// east (longitude) and up (altitude).
struct GeoPosition {
    bool valid = false;
    double lat_deg = 0.0;
    double lon_deg = 0.0;
    double alt_m = 0.0;  // as the localizer reports it (the GPS altitude above mean sea level)
    double lat_sigma_m = 0.0;
    double lon_sigma_m = 0.0;
    double alt_sigma_m = 0.0;
};

struct ScienceLogOptions {
    std::string dir;
    std::string prefix = "science";
    double sync_interval_s = 2.0;
    uint64_t max_file_bytes = 64ull << 20;
    // Capacity of the row buffer; when it fills between syncs it is written out. Tests make it
    // tiny so that rows are torn across writes.
    size_t buffer_bytes = 64 * 1024;
};

struct ScienceLogStats {
    uint64_t rows_appended = 0;  // accepted by append()
    uint64_t rows_synced = 0;    // of those, on stable storage (fdatasync returned)
    uint64_t rows_dropped = 0;   // refused: stopped, or the buffer was full after a write error
    uint64_t write_errors = 0;
    uint64_t syncs = 0;
    uint64_t files_opened = 0;
    uint64_t torn_tails = 0;  // torn tails set aside at open
    int64_t last_sync_ns = 0;
};

// Result of recoverTornTail.
struct TornTail {
    bool torn = false;         // something was cut off
    uint64_t kept_bytes = 0;   // the file's new size (ends with a complete line)
    uint64_t moved_bytes = 0;  // bytes appended to <path>.torn
};

// If the file at `path` does not end with a complete, well-formed line, moves its tail (the
// bytes after the last newline, and any last lines whose field count differs from the header's
// or that hold control characters, e.g. the NULs a power cut can leave) to `<path>.torn`
// (appended, so earlier tears are kept), fsyncs that, then truncates `path` to the last good
// line. A file without one complete line loses everything to the .torn file. `scratch` is a
// caller-owned buffer (no heap). Returns false on an I/O error (errno set).
bool recoverTornTail(FileSystem& fs, const char* path, char* scratch, size_t scratch_size,
                     TornTail& out);

class ScienceLog {
  public:
    // Creates `dir` if needed and sets aside torn tails of existing <prefix>-*.csv files
    // (logged). Returns nullptr and fills `error` when the directory cannot be used.
    static std::unique_ptr<ScienceLog> open(const ScienceLogOptions& options, FileSystem& fs,
                                            std::string& error);
    ~ScienceLog();
    ScienceLog(const ScienceLog&) = delete;
    ScienceLog& operator=(const ScienceLog&) = delete;

    // Hot path, no heap: formats one row. `utc_ns` is UTC (ns since 1970) or kUnknownUtc,
    // which leaves the time column empty. NaN readings and an invalid position give empty
    // fields. Opens the next file on a new UTC day or at the size limit. Returns false when
    // the row was dropped (log stopped, or unwritable and the buffer full).
    bool append(const msg::WeatherSample& sample, const GeoPosition& position, int64_t utc_ns);
    // Per tick: writes buffered rows; fdatasyncs when sync_interval_s has passed since the last
    // one (or `force`). Returns false on a write or sync error (rows stay buffered for retry).
    bool sync(int64_t now_ns, bool force = false);
    // Disk policy: syncs what is buffered and refuses further rows (counted as dropped).
    void stop(int64_t now_ns);
    bool stopped() const { return stopped_; }
    // Final sync and close. Returns false if the final sync failed.
    bool close(int64_t now_ns);

    const ScienceLogStats& stats() const { return stats_; }
    // Path of the file being written ("" before the first row).
    const char* currentPath() const { return path_; }

    // The header line (without newline) and its number of columns.
    static const char* header();
    static int columnCount();

  private:
    ScienceLog(const ScienceLogOptions& options, FileSystem& fs);
    bool openFor(int64_t day, bool next_sequence);
    bool flushBuffer();
    void closeFile();
    bool copyIn(const char* data, size_t size);

    ScienceLogOptions options_;
    FileSystem& fs_;
    int64_t sync_interval_ns_;
    std::vector<char> buffer_;  // capacity options_.buffer_bytes, allocated at open()
    size_t used_ = 0;
    std::vector<char> scratch_;  // torn-tail recovery on rollover
    int fd_ = -1;
    int64_t day_ = 0;
    int sequence_ = 0;
    uint64_t file_bytes_ = 0;    // written + buffered
    uint64_t rows_written_ = 0;  // rows fully handed to write(2)
    uint64_t rows_buffered_ = 0;
    bool stopped_ = false;
    bool dirty_ = false;  // written since the last fdatasync
    int64_t last_check_ns_ = INT64_MIN / 2;
    char path_[4096] = {};
    ScienceLogStats stats_;
};

}  // namespace snomote::record
