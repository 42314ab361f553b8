// snomote-bench nmea [--dump] [--passes N] [FILE...]: NMEA parser throughput over receiver logs, or
// with
// --dump the fixes it decodes, one JSON line each, to compare with gpsd's decode of any log.
//
// Without files: every *.log under ../shared/data/nmea/ (gpsd's regression logs and
// pynmeagps' test logs, malformed ones included). The files are read into memory first and
// parsed in whole passes until at least 0.5 s of CPU time has been spent, so mb_per_s measures
// the parser alone (MB = 10^6 bytes), on this thread's CPU time: the build machines are
// shared, and wall time there measures the neighbours (wall_mb_per_s is printed too).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "bench.h"
#include "json.h"
#include "snomote/gps/nmea_parser.h"

namespace snomote::bench {
namespace {

namespace fs = std::filesystem;

struct LogFile {
    std::string name;
    std::string bytes;
};

bool readFile(const fs::path& p, std::string& out) {
    std::ifstream in(p, std::ios::binary);
    if (!in) return false;
    std::ostringstream ss;
    ss << in.rdbuf();
    out = ss.str();
    return true;
}

// "2005-06-08T10:34:48.283Z"; without a date, the ISO 8601 time of day alone "10:34:48.283Z".
std::string isoTime(const msg::GpsFix& f) {
    const auto ms_total = static_cast<int64_t>(std::llround(f.utc_time_of_day_s * 1000.0));
    const int ms = static_cast<int>(ms_total % 1000);
    const int64_t s = ms_total / 1000;
    char tod[32];
    std::snprintf(tod, sizeof tod, "%02d:%02d:%02d.%03dZ", static_cast<int>(s / 3600),
                  static_cast<int>(s / 60 % 60), static_cast<int>(s % 60), ms);
    if (f.utc_days < 0) return tod;
    // Civil date from days since 1970-01-01 (inverse of gps::daysFromCivil).
    const int64_t z = f.utc_days + 719468;
    const int64_t era = (z >= 0 ? z : z - 146096) / 146097;
    const int64_t doe = z - era * 146097;
    const int64_t yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    const int64_t doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    const int64_t mp = (5 * doy + 2) / 153;
    const int64_t d = doy - (153 * mp + 2) / 5 + 1;
    const int64_t m = mp < 10 ? mp + 3 : mp - 9;
    const int64_t y = yoe + era * 400 + (m <= 2 ? 1 : 0);
    char buf[64];
    std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%s", static_cast<int>(y), static_cast<int>(m),
                  static_cast<int>(d), tod);
    return buf;
}

void printFix(const std::string& file, const msg::GpsFix& f) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    JsonLine line("nmea");
    line.add("file", file).add("time", isoTime(f)).add("mode", f.mode);
    line.addFixed("lat", f.has_position ? f.lat_deg : nan, 9)
        .addFixed("lon", f.has_position ? f.lon_deg : nan, 9);
    if (f.has_alt) line.addFixed("alt", f.alt_m, 4);
    line.print();
}

double threadCpuS() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

bool sameEpoch(const msg::GpsFix& a, const msg::GpsFix& b) {
    return a.utc_days == b.utc_days && a.utc_time_of_day_s == b.utc_time_of_day_s;
}

// One line per epoch: a fix published again with more sentences of its epoch replaces the
// earlier publication.
void dump(const LogFile& log) {
    gps::NmeaParser parser;
    bool pending = false;
    msg::GpsFix last;
    auto take = [&]() {
        if (!parser.takeNewFix()) return;
        const msg::GpsFix& f = parser.latestFix();
        if (pending && !sameEpoch(last, f)) printFix(log.name, last);
        last = f;
        pending = true;
    };
    for (char c : log.bytes) {
        parser.feed(static_cast<uint8_t>(c), 0);
        take();
    }
    parser.resetStream();  // publishes the epoch in progress at the end of the file
    take();
    if (pending) printFix(log.name, last);
}

}  // namespace

int benchNmea(const Args& args) {
    bool dump_fixes = false;
    int fixed_passes = 0;  // 0: until 0.5 s of CPU time
    std::vector<fs::path> paths;
    for (size_t i = 0; i < args.size(); ++i) {
        const std::string& a = args[i];
        if (a == "--dump") {
            dump_fixes = true;
        } else if (a == "--passes" && i + 1 < args.size()) {
            fixed_passes = std::atoi(args[++i].c_str());
            if (fixed_passes < 1) {
                std::fprintf(stderr, "nmea: --passes needs a positive count\n");
                return 2;
            }
        } else if (a.rfind("--", 0) == 0) {
            std::fprintf(stderr, "nmea: unknown option '%s'\n", a.c_str());
            return 2;
        } else {
            paths.emplace_back(a);
        }
    }
    if (paths.empty()) {
        const fs::path root = fs::path(SNOMOTE_SHARED_DATA_DIR) / "nmea";
        std::error_code ec;
        if (!fs::is_directory(root, ec)) {
            std::fprintf(stderr, "nmea: no log directory %s\n", root.c_str());
            return 1;
        }
        for (const auto& e : fs::recursive_directory_iterator(root, ec))
            if (e.is_regular_file() && e.path().extension() == ".log") paths.push_back(e.path());
        std::sort(paths.begin(), paths.end());
        if (paths.empty()) {
            std::fprintf(stderr, "nmea: no *.log under %s\n", root.c_str());
            return 1;
        }
    }
    std::vector<LogFile> logs;
    uint64_t bytes = 0;
    for (const fs::path& p : paths) {
        LogFile f;
        f.name = p.filename().string();
        if (!readFile(p, f.bytes)) {
            std::fprintf(stderr, "nmea: cannot read %s\n", p.c_str());
            return 1;
        }
        bytes += f.bytes.size();
        logs.push_back(std::move(f));
    }
    if (dump_fixes) {
        for (const LogFile& f : logs) dump(f);
        return 0;
    }
    std::fprintf(stderr, "nmea: %zu files, %llu bytes...\n", logs.size(),
                 static_cast<unsigned long long>(bytes));
    gps::NmeaCounters totals;
    int passes = 0;
    double seconds = 0.0;
    const auto t0 = std::chrono::steady_clock::now();
    const double cpu0 = threadCpuS();
    do {
        gps::NmeaCounters pass;
        for (const LogFile& f : logs) {
            gps::NmeaParser parser;  // a fresh receiver per file, as gpsd's tests do
            parser.feed(reinterpret_cast<const uint8_t*>(f.bytes.data()), f.bytes.size(), 0);
            const gps::NmeaCounters& c = parser.counters();
            pass.bytes += c.bytes;
            pass.sentences_ok += c.sentences_ok;
            pass.unknown_type += c.unknown_type;
            pass.bad_checksum += c.bad_checksum;
            pass.no_checksum += c.no_checksum;
            pass.too_long += c.too_long;
            pass.truncated += c.truncated;
            pass.bad_fields += c.bad_fields;
            pass.comment_lines += c.comment_lines;
            pass.junk_bytes += c.junk_bytes;
            pass.fixes += c.fixes;
        }
        totals = pass;
        ++passes;
        seconds = threadCpuS() - cpu0;
    } while (fixed_passes > 0 ? passes < fixed_passes : seconds < 0.5);
    const double wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double total_bytes = static_cast<double>(bytes) * passes;
    JsonLine("nmea")
        .add("files", logs.size())
        .add("bytes", bytes)
        .add("mb_per_s", total_bytes / seconds / 1e6)
        .add("sentences_ok", totals.valid())
        .add("sentences_bad", totals.bad())
        .add("sentences_decoded", totals.sentences_ok)
        .add("sentences_unknown_type", totals.unknown_type)
        .add("bad_checksum", totals.bad_checksum)
        .add("no_checksum", totals.no_checksum)
        .add("too_long", totals.too_long)
        .add("truncated", totals.truncated)
        .add("bad_fields", totals.bad_fields)
        .add("comment_lines", totals.comment_lines)
        .add("junk_bytes", totals.junk_bytes)
        .add("fixes", totals.fixes)
        .add("wall_mb_per_s", total_bytes / wall_s / 1e6)
        .add("ns_per_byte", seconds * 1e9 / total_bytes)
        .add("passes", passes)
        .print();
    return 0;
}

}  // namespace snomote::bench
