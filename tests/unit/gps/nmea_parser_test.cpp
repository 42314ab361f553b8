// NmeaParser: each sentence type, checksums, line endings, junk, overlong lines, reads split
// anywhere, and how epochs become fixes.
#include "snomote/gps/nmea_parser.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <random>
#include <string>
#include <vector>

// Heap allocations made while g_count_allocations is set (this binary replaces operator new).
std::atomic<bool> g_count_allocations{false};
std::atomic<int> g_allocations{0};

void* operator new(size_t size) {
    if (g_count_allocations.load(std::memory_order_relaxed)) ++g_allocations;
    if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
    throw std::bad_alloc();
}
// GCC 12 takes the malloc/free pair of a replaced operator new/delete for a mismatch.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void operator delete(void* p) noexcept {
    std::free(p);
}
void operator delete(void* p, size_t) noexcept {
    std::free(p);
}
#pragma GCC diagnostic pop

namespace snomote::gps {
namespace {

// "$" + body + "*hh\r\n" with the right checksum.
std::string nmea(const std::string& body, char start = '$') {
    uint8_t sum = 0;
    for (char c : body) sum ^= static_cast<uint8_t>(c);
    char tail[8];
    std::snprintf(tail, sizeof tail, "*%02X\r\n", sum);
    return std::string(1, start) + body + tail;
}

void feedAll(NmeaParser& p, const std::string& s, int64_t now_ns = 0) {
    p.feed(reinterpret_cast<const uint8_t*>(s.data()), s.size(), now_ns);
}

const std::string kGga = "GPGGA,092750.000,5321.6802,N,00630.3372,W,1,8,1.03,61.7,M,55.2,M,,";
const std::string kRmc = "GPRMC,092750.000,A,5321.6802,N,00630.3372,W,0.02,31.66,280511,,,A";
const std::string kGsa = "GPGSA,A,3,10,07,05,02,29,04,08,13,,,,,1.72,1.03,1.38";
const std::string kGst = "GPGST,092750.000,2.4,1.5,1.1,34.2,1.4,1.2,2.9";
const std::string kVtg = "GPVTG,31.66,T,,M,0.02,N,0.04,K,A";

TEST(NmeaParser, DecodesGga) {
    NmeaParser p;
    feedAll(p, nmea(kGga));
    EXPECT_EQ(p.counters().sentences_ok, 1u);
    const msg::GpsFix& f = p.current();
    EXPECT_TRUE(f.has_time);
    EXPECT_DOUBLE_EQ(f.utc_time_of_day_s, 9 * 3600 + 27 * 60 + 50.0);
    EXPECT_NEAR(f.lat_deg, 53.0 + 21.6802 / 60.0, 1e-12);
    EXPECT_NEAR(f.lon_deg, -(6.0 + 30.3372 / 60.0), 1e-12);
    EXPECT_TRUE(f.has_position);
    EXPECT_TRUE(f.has_alt);
    EXPECT_DOUBLE_EQ(f.alt_m, 61.7);
    EXPECT_DOUBLE_EQ(f.geoid_sep_m, 55.2);
    EXPECT_EQ(f.quality, 1);
    EXPECT_EQ(f.satellites, 8);
    EXPECT_DOUBLE_EQ(f.hdop, 1.03);
    EXPECT_EQ(f.mode, 3);
    EXPECT_EQ(f.utc_days, -1) << "GGA has no date";
    // No GST: HDOP x UERE (5 m default) is the horizontal RMS radius, split over two axes.
    EXPECT_NEAR(f.sigma_east_m, 1.03 * 5.0 / std::sqrt(2.0), 1e-12);
    EXPECT_FALSE(f.sigma_from_gst);
}

TEST(NmeaParser, GgaWithoutAltitudeIs2dAndQualityZeroIsNoFix) {
    NmeaParser p;
    feedAll(p, nmea("GPGGA,092750.000,5321.6802,N,00630.3372,W,1,8,1.03,,M,,M,,"));
    EXPECT_EQ(p.current().mode, 2);
    EXPECT_FALSE(p.current().has_alt);
    feedAll(p, nmea("GPGGA,092751.000,,,,,0,0,,,M,,M,,"));
    EXPECT_EQ(p.current().mode, 1);
    EXPECT_FALSE(p.current().has_position);
    EXPECT_EQ(p.counters().sentences_ok, 2u);
}

TEST(NmeaParser, DecodesRmcWithDateSpeedAndCourse) {
    NmeaParser p;
    feedAll(p, nmea(kRmc));
    const msg::GpsFix& f = p.current();
    EXPECT_EQ(f.utc_days, daysFromCivil(2011, 5, 28));
    EXPECT_EQ(daysFromCivil(1970, 1, 1), 0);
    EXPECT_EQ(daysFromCivil(2000, 3, 1), 11017);
    EXPECT_EQ(f.mode, 2);
    EXPECT_TRUE(f.has_velocity);
    EXPECT_NEAR(f.speed_mps, 0.02 * 1852.0 / 3600.0, 1e-12);
    EXPECT_TRUE(f.has_course);
    EXPECT_DOUBLE_EQ(f.course_deg, 31.66);
    // Status V: no fix, no position.
    NmeaParser q;
    feedAll(q, nmea("GPRMC,092751.000,V,,,,,,,280511,,,N"));
    EXPECT_EQ(q.current().mode, 1);
    EXPECT_FALSE(q.current().has_position);
    EXPECT_EQ(q.current().utc_days, daysFromCivil(2011, 5, 28));
}

TEST(NmeaParser, DecodesGsaAcrossConstellations) {
    NmeaParser p;
    feedAll(p, nmea("GNRMC,223745.00,A,3806.62964,N,12237.61382,W,0.040,,110720,,,D,V"));
    feedAll(p, nmea("GNGSA,A,3,29,20,18,16,51,13,44,26,,,,,0.99,0.54,0.83,1"));
    feedAll(p, nmea("GNGSA,A,3,82,73,74,67,81,83,68,,,,,,0.99,0.54,0.83,2"));
    const msg::GpsFix& f = p.current();
    EXPECT_EQ(f.mode, 3);
    EXPECT_EQ(f.satellites, 15);
    EXPECT_DOUBLE_EQ(f.pdop, 0.99);
    EXPECT_DOUBLE_EQ(f.hdop, 0.54);
    EXPECT_DOUBLE_EQ(f.vdop, 0.83);
    EXPECT_NEAR(f.sigma_up_m, 0.83 * 5.0, 1e-12);
    EXPECT_FALSE(f.has_course) << "empty course field";
    feedAll(p, nmea("GPGSA,A,1,,,,,,,,,,,,,,,"));
    EXPECT_EQ(p.current().mode, 1);
}

TEST(NmeaParser, GstGivesSigmas) {
    NmeaParser p;
    feedAll(p, nmea(kGga));
    feedAll(p, nmea(kGsa));
    feedAll(p, nmea(kGst));
    const msg::GpsFix& f = p.current();
    EXPECT_TRUE(f.sigma_from_gst);
    EXPECT_DOUBLE_EQ(f.sigma_north_m, 1.4);
    EXPECT_DOUBLE_EQ(f.sigma_east_m, 1.2);
    EXPECT_DOUBLE_EQ(f.sigma_up_m, 2.9);
    EXPECT_EQ(p.counters().sentences_ok, 3u);
}

TEST(NmeaParser, DecodesVtgBothLayouts) {
    NmeaParser p;
    feedAll(p, nmea(kGga));
    feedAll(p, nmea("GPVTG,054.7,T,034.4,M,005.5,N,010.2,K,A"));
    EXPECT_TRUE(p.current().has_velocity);
    EXPECT_NEAR(p.current().speed_mps, 5.5 * 1852.0 / 3600.0, 1e-12);
    EXPECT_DOUBLE_EQ(p.current().course_deg, 54.7);
    // NMEA before 2.3: no unit letters.
    feedAll(p, nmea("GPVTG,100.0,090.0,002.0,003.7"));
    EXPECT_NEAR(p.current().speed_mps, 2.0 * 1852.0 / 3600.0, 1e-12);
    EXPECT_DOUBLE_EQ(p.current().course_deg, 100.0);
    // Only km/h.
    feedAll(p, nmea("GPVTG,,T,,M,,N,36.0,K,A"));
    EXPECT_NEAR(p.current().speed_mps, 10.0, 1e-12);
    EXPECT_EQ(p.counters().sentences_ok, 4u);
}

TEST(NmeaParser, DecodesGllGnsAndZda) {
    NmeaParser p;
    feedAll(p, nmea("GNGNS,112257.00,3844.24011,N,00908.43828,W,AN,12,0.89,7.5,52.4,,"));
    EXPECT_EQ(p.current().mode, 3);
    EXPECT_NEAR(p.current().lat_deg, 38.0 + 44.24011 / 60.0, 1e-12);
    EXPECT_DOUBLE_EQ(p.current().alt_m, 7.5);
    feedAll(p, nmea("GNZDA,112257.00,11,07,2020,00,00"));
    EXPECT_EQ(p.current().utc_days, daysFromCivil(2020, 7, 11));
    NmeaParser q;
    feedAll(q, nmea("GPGLL,4916.45,N,12311.12,W,225444,A,A"));
    EXPECT_EQ(q.current().mode, 2);
    EXPECT_NEAR(q.current().lon_deg, -(123.0 + 11.12 / 60.0), 1e-12);
    feedAll(q, nmea("GPGLL,,,,,225445,V,N"));
    EXPECT_EQ(q.current().mode, 1);
}

TEST(NmeaParser, AcceptsAnyTalker) {
    for (const char* talker : {"GP", "GN", "GL", "GA", "BD", "GB", "GQ", "QZ", "IN"}) {
        NmeaParser p;
        feedAll(p, nmea(std::string(talker) + kGga.substr(2)));
        EXPECT_EQ(p.counters().sentences_ok, 1u) << talker;
        EXPECT_EQ(p.current().mode, 3) << talker;
    }
}

TEST(NmeaParser, BadChecksumIsCountedAndDropped) {
    NmeaParser p;
    std::string s = nmea(kGga);
    s[s.size() - 3] = s[s.size() - 3] == '0' ? '1' : '0';  // wrong second digit
    feedAll(p, s);
    EXPECT_EQ(p.counters().bad_checksum, 1u);
    EXPECT_EQ(p.counters().sentences_ok, 0u);
    EXPECT_FALSE(p.current().has_position);
    // A corrupted body with the original checksum.
    std::string t = nmea(kGga);
    t[20] = t[20] == '1' ? '2' : '1';
    feedAll(p, t);
    EXPECT_EQ(p.counters().bad_checksum, 2u);
    // Not hex.
    feedAll(p, "$" + kGga + "*G1\r\n");
    EXPECT_EQ(p.counters().bad_checksum, 3u);
    // Lower-case hex is still a valid checksum.
    std::string lc = nmea(kGga);
    for (size_t i = lc.size() - 4; i < lc.size(); ++i)
        lc[i] = static_cast<char>(std::tolower(lc[i]));
    feedAll(p, lc);
    EXPECT_EQ(p.counters().sentences_ok, 1u);
    EXPECT_EQ(p.counters().bad(), 3u);
}

TEST(NmeaParser, MissingChecksumIsDroppedUnlessAllowed) {
    NmeaParser strict;
    feedAll(strict, "$" + kGga + "\r\n");
    EXPECT_EQ(strict.counters().no_checksum, 1u);
    EXPECT_EQ(strict.counters().sentences_ok, 0u);
    NmeaParserOptions o;
    o.require_checksum = false;
    NmeaParser lax(o);
    feedAll(lax, "$" + kGga + "\r\n");
    EXPECT_EQ(lax.counters().sentences_ok, 1u);
    EXPECT_EQ(lax.current().mode, 3);
}

TEST(NmeaParser, SurvivesCommentsJunkAndOddLineEndings) {
    NmeaParser p;
    std::string s = "# a comment line with $GPGGA in it\n";
    const char binary[] = "\x00\xff\xb5\x62\x01\x07\x5c\x00garbage*12\r\n";  // UBX-like, noise
    s.append(binary, sizeof binary - 1);
    s += "$GPGGA," + std::string("\x01\x02", 2) + "\r\n";  // control bytes inside a sentence
    std::string r = nmea(kRmc);
    r.insert(r.size() - 2, "\r");  // \r\r\n
    s += r;
    s += "#another comment\r\n";
    s += nmea(kGga).substr(0, 30);  // cut short by the next sentence's '$'
    s += nmea(kGsa);
    s += nmea("AIVDM,1,1,,A,13u?etPv2;0n:dDPwUM1U1Cb069D,0", '!');  // not a GPS sentence
    s += nmea("PGRME,15.0,M,45.0,M,25.0,M");                        // proprietary
    s += nmea("GPGSV,3,1,11,03,03,111,00,04,15,270,00,06,01,010,00,13,06,292,00");
    feedAll(p, s);
    const NmeaCounters& c = p.counters();
    EXPECT_EQ(c.comment_lines, 2u);
    EXPECT_EQ(c.sentences_ok, 2u);  // RMC, GSA
    EXPECT_EQ(c.unknown_type, 3u);  // GSV, AIVDM, PGRME
    EXPECT_EQ(c.truncated, 2u);     // control bytes, cut-short GGA
    EXPECT_GT(c.junk_bytes, 10u);
    EXPECT_EQ(c.bytes, s.size());
    EXPECT_EQ(p.current().mode, 3);
    EXPECT_EQ(p.current().utc_days, daysFromCivil(2011, 5, 28));
}

TEST(NmeaParser, OverlongLineIsCountedAndTheNextOneParsed) {
    NmeaParser p;
    std::string longline = "$GPGSV";
    while (longline.size() < NmeaParser::kMaxSentenceBytes + 50) longline += ",12,34,567";
    feedAll(p, longline + "*00\r\n");
    EXPECT_EQ(p.counters().too_long, 1u);
    // Many commas: more fields than the parser keeps.
    feedAll(p, "$GPXXX" + std::string(NmeaParser::kMaxFields + 5, ',') + "*00\r\n");
    EXPECT_EQ(p.counters().too_long, 2u);
    // An endless line without newline, then a sentence: the '$' resynchronises.
    feedAll(p, "$GPGGA" + std::string(1000, '7') + nmea(kGga));
    EXPECT_EQ(p.counters().too_long, 3u);
    EXPECT_EQ(p.counters().sentences_ok, 1u);
    EXPECT_EQ(p.current().mode, 3);
}

TEST(NmeaParser, BadFieldsAreCountedNotDecoded) {
    NmeaParser p;
    feedAll(p, nmea("GPGGA,25xx50.000,5321.6802,N,00630.3372,W,1,8,1.03,61.7,M,55.2,M,,"));
    feedAll(p, nmea("GPRMC,092750.000,A,5321.6802,N,00630.3372,W,0.02,31.66,28x511,,,A"));
    feedAll(p, nmea("GPZDA,092750.000,32,13,2011,00,00"));
    EXPECT_EQ(p.counters().bad_fields, 3u);
    EXPECT_EQ(p.counters().sentences_ok, 0u);
    // A position with a bad hemisphere is no fix, not a crash.
    feedAll(p, nmea("GPGGA,092750.000,5321.6802,Q,00630.3372,W,1,8,1.03,61.7,M,55.2,M,,"));
    EXPECT_EQ(p.current().mode, 1);
    EXPECT_FALSE(p.current().has_position);
}

// Reference: the whole stream in one call.
struct Decoded {
    std::vector<msg::GpsFix> fixes;
    NmeaCounters counters;
};

Decoded decodeInChunks(const std::string& s, std::mt19937& rng, bool random_chunks) {
    NmeaParser p;
    Decoded d;
    size_t i = 0;
    std::uniform_int_distribution<size_t> len(1, 40);
    while (i < s.size()) {
        const size_t n = random_chunks ? std::min(len(rng), s.size() - i) : s.size();
        p.feed(reinterpret_cast<const uint8_t*>(s.data()) + i, n, static_cast<int64_t>(i));
        if (p.takeNewFix()) d.fixes.push_back(p.latestFix());
        i += n;
    }
    d.counters = p.counters();
    return d;
}

TEST(NmeaParser, ReadsSplitAnywhereGiveTheSameFixes) {
    std::string s;
    for (int t = 0; t < 20; ++t) {
        char hms[16];
        std::snprintf(hms, sizeof hms, "0927%02d.000", t);
        s +=
            nmea("GPRMC," + std::string(hms) + ",A,5321.6802,N,00630.3372,W,0.02,31.66,280511,,,A");
        s += nmea("GPGGA," + std::string(hms) +
                  ",5321.6802,N,00630.3372,W,1,8,1.03,61.7,M,55.2,M,,");
        s += nmea(kGsa);
        if (t % 3 == 0) s += "\xb5\x62junk";
    }
    std::mt19937 rng(42);
    NmeaParser whole;
    feedAll(whole, s);
    for (int trial = 0; trial < 20; ++trial) {
        const Decoded d = decodeInChunks(s, rng, true);
        EXPECT_EQ(d.counters.sentences_ok, 60u);
        EXPECT_EQ(d.counters.fixes, whole.counters().fixes);
        ASSERT_FALSE(d.fixes.empty());
        EXPECT_EQ(d.fixes.back().utc_time_of_day_s, whole.latestFix().utc_time_of_day_s);
    }
    // Byte by byte.
    NmeaParser bytes;
    for (char c : s) bytes.feed(static_cast<uint8_t>(c), 0);
    EXPECT_EQ(bytes.counters().sentences_ok, 60u);
    EXPECT_EQ(bytes.counters().fixes, whole.counters().fixes);
}

TEST(NmeaParser, PublishesOneFixPerEpochOnceTheCycleIsLearnt) {
    NmeaParser p;
    auto epoch = [&](int sec, int64_t now_ns) {
        char hms[16];
        std::snprintf(hms, sizeof hms, "0927%02d.000", sec);
        feedAll(
            p,
            nmea("GPRMC," + std::string(hms) + ",A,5321.6802,N,00630.3372,W,0.02,31.66,280511,,,A"),
            now_ns);
        feedAll(p,
                nmea("GPGGA," + std::string(hms) +
                     ",5321.6802,N,00630.3372,W,1,8,1.03,61.7,M,55.2,M,,"),
                now_ns);
        feedAll(p, nmea("GPGSA,A,3,10,07,05,02,29,04,08,13,,,,,1.72,1.03,1.38"), now_ns);
        feedAll(p, nmea("GPGSA,A,3,82,73,,,,,,,,,,,1.72,1.03,1.38"), now_ns);
    };
    epoch(0, 100);
    EXPECT_FALSE(p.hasFix()) << "the end of the first epoch is not known yet";
    epoch(1, 200);
    ASSERT_EQ(p.counters().fixes, 2u) << "epoch 0 when epoch 1 began, epoch 1 at its 2nd GSA";
    const msg::GpsFix& f = p.latestFix();
    EXPECT_DOUBLE_EQ(f.utc_time_of_day_s, 9 * 3600 + 27 * 60 + 1.0);
    EXPECT_EQ(f.satellites, 8) << "GGA's count wins over the GSA lists";
    EXPECT_EQ(f.mode, 3);
    EXPECT_DOUBLE_EQ(f.vdop, 1.38);
    EXPECT_EQ(f.utc_days, daysFromCivil(2011, 5, 28));
    EXPECT_EQ(f.receive_time_ns, 200);
    EXPECT_TRUE(p.takeNewFix());
    EXPECT_FALSE(p.takeNewFix());
    epoch(2, 300);
    EXPECT_EQ(p.counters().fixes, 3u);
}

TEST(NmeaParser, DateRollsOverAtMidnightWithoutRmc) {
    NmeaParser p;
    feedAll(p, nmea("GPRMC,235959.000,A,5321.6802,N,00630.3372,W,0.02,31.66,311299,,,A"));
    feedAll(p, nmea("GPGGA,000000.000,5321.6802,N,00630.3372,W,1,8,1.03,61.7,M,55.2,M,,"));
    EXPECT_EQ(p.current().utc_days, daysFromCivil(2000, 1, 1));
    EXPECT_EQ(p.latestFix().utc_days, daysFromCivil(1999, 12, 31));
}

TEST(NmeaParser, ResetStreamDropsThePartialLine) {
    NmeaParser p;
    const std::string s = nmea(kGga);
    feedAll(p, s.substr(0, 20));
    p.resetStream();
    feedAll(p, s.substr(20));
    EXPECT_EQ(p.counters().sentences_ok, 0u);
    feedAll(p, s);
    EXPECT_EQ(p.counters().sentences_ok, 1u);
    EXPECT_EQ(p.lastSentence(), s.substr(0, s.size() - 2));
}

TEST(NmeaParser, HotPathDoesNotAllocate) {
    std::string s;
    for (int t = 0; t < 10; ++t) {
        char hms[16];
        std::snprintf(hms, sizeof hms, "0927%02d.000", t);
        s +=
            nmea("GPRMC," + std::string(hms) + ",A,5321.6802,N,00630.3372,W,0.02,31.66,280511,,,A");
        s += nmea("GPGGA," + std::string(hms) +
                  ",5321.6802,N,00630.3372,W,1,8,1.03,61.7,M,55.2,M,,");
        s += nmea(kGsa) + nmea("GPGST," + std::string(hms) + ",2.4,1.5,1.1,34.2,1.4,1.2,2.9");
        s += nmea(kVtg);
        s += nmea("GPGSV,3,1,11,03,03,111,00,04,15,270,00,06,01,010,00,13,06,292,00");
        s += "# comment\r\n\xb5\x62\x01junk$GPGGA,cut" + std::string(300, 'x') + "\r\r\n";
    }
    NmeaParser p;
    g_allocations = 0;
    g_count_allocations = true;
    feedAll(p, s);
    for (char c : s) p.feed(static_cast<uint8_t>(c), 1);
    g_count_allocations = false;
    EXPECT_GT(p.counters().fixes, 5u);
    EXPECT_EQ(g_allocations.load(), 0);
    // The counter works.
    g_count_allocations = true;
    auto* probe = new int(3);
    g_count_allocations = false;
    delete probe;
    EXPECT_EQ(g_allocations.load(), 1);
}

}  // namespace
}  // namespace snomote::gps
