// Real receiver logs: every gpsd regression log (../shared/data/nmea/gpsd/*.log) through the
// parser, compared with gpsd 3.22's own decode (*.log.chk); every pynmeagps log (malformed ones
// included) parses without a crash, with its bad lines counted.
//
// How records are matched: a .chk file echoes each sentence gpsd accepted, followed by the TPV
// reports gpsd made after it. The log is fed to the parser byte by byte; each sentence the
// parser accepts is looked up among the next echoes, and the TPVs after that echo are compared
// with the epoch the parser is assembling at that moment (NmeaParser::current()), which is what
// gpsd reports incrementally. Compared: time of day, mode (0 and 1 both mean no fix), latitude
// and longitude within 1e-7 degrees when the TPV has them, altitude (MSL) within 1 mm when the
// TPV has it. The date is not compared: gpsd guesses it in logs without RMC or ZDA (its GPS
// week-rollover years, 2034 for a 2014 log), and the parser leaves it unknown there.
//
// At least 95% of all TPV records must agree, and every disagreement must fall in one of these
// named classes (an unexplained one fails the test):
//  - proprietary: the TPV follows a proprietary sentence gpsd decodes and the parser counts as
//    unknown (Garmin $PGRMZ: altitude in feet, which gpsd prefers to GGA's and reports as 2D).
//  - gga-quality-invalid: GGA quality 0 or empty with a position. gpsd 3.22 decides from the
//    satellite count; the parser follows NMEA 0183, where quality 0 means "fix not valid",
//    because a rover must not steer on an invalid fix.
//  - gga-few-satellites: the epoch's (or the previous epoch's) GGA has 0 to 3 satellites or
//    an empty satellite field. gpsd's 2D/3D/no-fix guess there depends on its history (the
//    same 00-satellite Garmin GGA is no fix in one log and 3D in another); the parser says no
//    fix with 0 satellites and otherwise 3D when GGA has an altitude, as gpsd usually does.
//  - invalid-status-vs-gsa: an RMC or GLL of the same epoch said V (not valid) and a later GSA
//    says 3D; gpsd takes the GSA, the parser keeps "not valid".
//  - stale-time-no-fix: no fix on either side; gpsd still reports the time of an older epoch.
//  Each of these carries into the following records of the log while the mode carried over
//  from that epoch still differs.
//  - unmatched: the TPV follows an echo that the alignment skipped; in a corrupted stretch
//    (gp-320fw cold boot) gpsd echoes fragments, and identical repeated sentences
//    ($GPGSA,A,1,,,...) let the parser's sentence match a later echo.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "snomote/gps/nmea_parser.h"

namespace snomote::gps {
namespace {

namespace fs = std::filesystem;

struct Tpv {
    bool has_time = false;
    double tod_s = 0.0;
    int mode = 0;
    bool has_pos = false;
    double lat = 0.0, lon = 0.0;
    bool has_alt = false;
    double alt = 0.0;
};

struct Echo {
    std::string text;
    std::vector<Tpv> tpvs;
};

bool jsonNumber(const std::string& line, const char* key, double& out) {
    const std::string k = std::string("\"") + key + "\":";
    const size_t p = line.find(k);
    if (p == std::string::npos) return false;
    char* end = nullptr;
    out = std::strtod(line.c_str() + p + k.size(), &end);
    return end != line.c_str() + p + k.size();
}

bool jsonTimeOfDay(const std::string& line, double& tod_s) {
    const std::string k = "\"time\":\"";
    const size_t p = line.find(k);
    if (p == std::string::npos) return false;
    const size_t t = line.find('T', p + k.size());
    if (t == std::string::npos || t + 9 > line.size()) return false;
    const int hh = std::atoi(line.substr(t + 1, 2).c_str());
    const int mm = std::atoi(line.substr(t + 4, 2).c_str());
    const double ss = std::strtod(line.c_str() + t + 7, nullptr);
    tod_s = hh * 3600.0 + mm * 60.0 + ss;
    return true;
}

std::vector<Echo> loadChk(const fs::path& path) {
    std::vector<Echo> echoes(1);  // [0]: TPVs before any echo
    std::ifstream in(path, std::ios::binary);
    std::string line;
    while (std::getline(in, line)) {
        while (!line.empty() && (line.back() == '\r' || line.back() == '\n')) line.pop_back();
        if (line.rfind("{\"class\":", 0) != 0) {
            echoes.push_back({line, {}});
            continue;
        }
        if (line.rfind("{\"class\":\"TPV\"", 0) != 0) continue;
        Tpv t;
        double mode = 0.0;
        jsonNumber(line, "mode", mode);
        t.mode = static_cast<int>(mode);
        t.has_time = jsonTimeOfDay(line, t.tod_s);
        t.has_pos = jsonNumber(line, "lat", t.lat) && jsonNumber(line, "lon", t.lon);
        t.has_alt = jsonNumber(line, "altMSL", t.alt) || jsonNumber(line, "alt", t.alt);
        echoes.back().tpvs.push_back(t);
    }
    return echoes;
}

std::string readFile(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

std::vector<fs::path> logsIn(const fs::path& dir) {
    std::vector<fs::path> out;
    if (!fs::is_directory(dir)) return out;
    for (const auto& e : fs::directory_iterator(dir))
        if (e.path().extension() == ".log") out.push_back(e.path());
    std::sort(out.begin(), out.end());
    return out;
}

enum Field { kAgree, kTime, kMode, kPosition, kAltitude };
const char* const kFieldNames[] = {"agree", "time", "mode", "position", "altitude"};

Field compare(const Tpv& t, const msg::GpsFix& f) {
    if (t.has_time && (!f.has_time || std::fabs(t.tod_s - f.utc_time_of_day_s) > 1.5e-3))
        return kTime;
    const int tm = t.mode <= 1 ? 1 : t.mode;
    const int fm = f.mode <= 1 ? 1 : f.mode;
    if (tm != fm) return kMode;
    if (t.has_pos && (!f.has_position || std::fabs(t.lat - f.lat_deg) > 1e-7 ||
                      std::fabs(t.lon - f.lon_deg) > 1e-7))
        return kPosition;
    if (t.has_alt && (!f.has_alt || std::fabs(t.alt - f.alt_m) > 1e-3)) return kAltitude;
    return kAgree;
}

enum Reason {
    kAgreed,
    kProprietary,
    kGgaQualityInvalid,
    kGgaFewSatellites,
    kInvalidStatusVsGsa,
    kStaleTimeNoFix,
    kUnmatched,
    kUnexplained,
    kReasons
};
const char* const kReasonNames[kReasons] = {"agree",
                                            "proprietary",
                                            "gga-quality-invalid",
                                            "gga-few-satellites",
                                            "invalid-status-vs-gsa",
                                            "stale-time-no-fix",
                                            "unmatched",
                                            "UNEXPLAINED"};

// Field `i` of an echoed sentence ("" when absent).
std::string sentenceField(const std::string& s, size_t i) {
    size_t b = 0;
    for (size_t k = 0; k < i; ++k) {
        b = s.find(',', b);
        if (b == std::string::npos) return "";
        ++b;
    }
    size_t e = s.find_first_of(",*", b);
    return s.substr(b, e == std::string::npos ? std::string::npos : e - b);
}

// `last_gga`: the last GGA echoed before this record (the epoch's, or the one before, whose
// mode carries over); `previous`: the reason of the previous record of this log.
Reason classify(const std::string& echo, Field field, const Tpv& t, const msg::GpsFix& f,
                const std::string& last_gga, Reason previous) {
    if (field == kAgree) return kAgreed;
    const std::string type = echo.size() >= 6 ? echo.substr(3, 3) : "";
    if (echo.rfind("$P", 0) == 0) return kProprietary;
    if (field == kTime && t.mode <= 1 && f.mode <= 1) return kStaleTimeNoFix;
    if (field != kMode) return kUnexplained;
    if (!last_gga.empty()) {
        const std::string quality = sentenceField(last_gga, 6);
        const std::string sats = sentenceField(last_gga, 7);
        if ((quality.empty() || quality == "0") && f.mode <= 1 && t.mode >= 2)
            return kGgaQualityInvalid;
        if (sats.empty() || std::atoi(sats.c_str()) <= 3) return kGgaFewSatellites;
    }
    if (type == "GSA" && f.mode <= 1 && t.mode >= 2) return kInvalidStatusVsGsa;
    // The mode carries over into the next epoch, and with it the cause of a disagreement.
    if (previous != kAgreed && previous != kUnexplained && previous != kUnmatched) return previous;
    return kUnexplained;
}

TEST(NmeaGpsdLogs, AgreeWithGpsdDecodes) {
    const fs::path dir = fs::path(SNOMOTE_SHARED_DATA_DIR) / "nmea" / "gpsd";
    const auto logs = logsIn(dir);
    if (logs.empty()) GTEST_SKIP() << "no gpsd logs in " << dir;
    ASSERT_GE(logs.size(), 60u) << "the shared data lists 64 gpsd logs";
    const bool verbose = std::getenv("SNOMOTE_NMEA_VERBOSE") != nullptr;
    uint64_t total[kReasons] = {};
    for (const fs::path& log : logs) {
        const auto echoes = loadChk(log.string() + ".chk");
        const std::string bytes = readFile(log);
        NmeaParser parser;
        uint64_t counts[kReasons] = {};
        auto skipped = [&](size_t k, const char* where) {
            counts[kUnmatched] += echoes[k].tpvs.size();
            if (verbose && !echoes[k].tpvs.empty())
                std::printf("  %s: unmatched %s '%s'\n", log.filename().c_str(), where,
                            echoes[k].text.c_str());
        };
        skipped(0, "before the first echo");
        std::string last_gga;
        Reason previous = kAgreed;
        size_t next = 1;
        constexpr size_t kLookahead = 40;
        for (char ch : bytes) {
            if (parser.feed(static_cast<uint8_t>(ch), 0) != NmeaParser::Event::Sentence) continue;
            const std::string_view s = parser.lastSentence();
            size_t j = next;
            while (j < echoes.size() && j < next + kLookahead && echoes[j].text != s) ++j;
            if (j >= echoes.size() || j >= next + kLookahead) continue;  // gpsd did not echo it
            for (size_t k = next; k < j; ++k) skipped(k, "after");
            if (echoes[j].text.size() > 6 && echoes[j].text.compare(3, 3, "GGA") == 0)
                last_gga = echoes[j].text;
            for (const Tpv& t : echoes[j].tpvs) {
                const msg::GpsFix& f = parser.current();
                const Field field = compare(t, f);
                const Reason r = classify(echoes[j].text, field, t, f, last_gga, previous);
                previous = r;
                ++counts[r];
                if (verbose && r != kAgreed)
                    std::printf(
                        "  %s: %s (%s) after '%s': gpsd mode %d tod %.3f lat %.9f alt "
                        "%s%.3f; parser mode %d tod %.3f lat %.9f alt %s%.3f\n",
                        log.filename().c_str(), kReasonNames[r], kFieldNames[field],
                        echoes[j].text.c_str(), t.mode, t.tod_s, t.lat, t.has_alt ? "" : "-", t.alt,
                        f.mode, f.utc_time_of_day_s, f.lat_deg, f.has_alt ? "" : "-", f.alt_m);
            }
            next = j + 1;
        }
        for (size_t k = next; k < echoes.size(); ++k) skipped(k, "at the end after");
        uint64_t n = 0;
        for (int r = 0; r < kReasons; ++r) {
            n += counts[r];
            total[r] += counts[r];
        }
        std::printf("%-40s tpv %5llu", log.filename().c_str(), static_cast<unsigned long long>(n));
        for (int r = 0; r < kReasons; ++r)
            if (counts[r] != 0)
                std::printf(" %s %llu", kReasonNames[r],
                            static_cast<unsigned long long>(counts[r]));
        std::printf("  (sentences valid %llu bad %llu)\n",
                    static_cast<unsigned long long>(parser.counters().valid()),
                    static_cast<unsigned long long>(parser.counters().bad()));
    }
    uint64_t n = 0;
    for (int r = 0; r < kReasons; ++r) n += total[r];
    ASSERT_GT(n, 5000u) << "the .chk files hold 5132 TPV records";
    const double agree = static_cast<double>(total[kAgreed]) / static_cast<double>(n);
    std::printf("gpsd agreement: %.2f%% of %llu TPV records;", agree * 100.0,
                static_cast<unsigned long long>(n));
    for (int r = 1; r < kReasons; ++r)
        std::printf(" %s %llu", kReasonNames[r], static_cast<unsigned long long>(total[r]));
    std::printf("\n");
    EXPECT_GE(agree, 0.95);
    EXPECT_EQ(total[kUnexplained], 0u) << "rerun with SNOMOTE_NMEA_VERBOSE=1 to see them";
}

// Every pynmeagps log, the deliberately malformed ones included, parses to the end without a
// crash (ASan/UBSan builds check memory too), every byte is accounted for, and the bad lines of
// the malformed logs are counted.
TEST(NmeaPynmeagpsLogs, ParseWithBadLinesCounted) {
    const fs::path dir = fs::path(SNOMOTE_SHARED_DATA_DIR) / "nmea" / "pynmeagps";
    const auto logs = logsIn(dir);
    if (logs.empty()) GTEST_SKIP() << "no pynmeagps logs in " << dir;
    ASSERT_GE(logs.size(), 25u) << "the shared data lists 29 pynmeagps logs";
    uint64_t valid = 0, bad = 0;
    for (const fs::path& log : logs) {
        const std::string bytes = readFile(log);
        NmeaParser parser;
        // Byte by byte and in one call must agree.
        for (char ch : bytes) parser.feed(static_cast<uint8_t>(ch), 0);
        NmeaParser whole;
        whole.feed(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), 0);
        const NmeaCounters& c = parser.counters();
        const std::string name = log.filename().string();
        EXPECT_EQ(c.bytes, bytes.size()) << name;
        EXPECT_EQ(whole.counters().valid(), c.valid()) << name;
        EXPECT_EQ(whole.counters().bad(), c.bad()) << name;
        EXPECT_GT(c.valid(), 0u) << name << ": every log holds some good sentences";
        if (name.find("badck") != std::string::npos) {
            EXPECT_GT(c.bad_checksum, 0u) << name;
        }
        if (name.find("BADHDR") != std::string::npos) {
            EXPECT_GT(c.bad(), 0u) << name;
        }
        if (name.find("mixed") != std::string::npos) {
            EXPECT_GT(c.junk_bytes, 100u) << name;
        }
        if (name.find("nmeafoo") != std::string::npos) {
            EXPECT_GT(c.unknown_type, 0u) << name;
        }
        std::printf("%-40s valid %4llu (decoded %llu) bad %llu fixes %llu\n", name.c_str(),
                    static_cast<unsigned long long>(c.valid()),
                    static_cast<unsigned long long>(c.sentences_ok),
                    static_cast<unsigned long long>(c.bad()),
                    static_cast<unsigned long long>(c.fixes));
        valid += c.valid();
        bad += c.bad();
    }
    EXPECT_GT(valid, 500u);
    EXPECT_GT(bad, 3u);
}

}  // namespace
}  // namespace snomote::gps
