#include "snomote/sim/gps.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

using namespace snomote::sim;

namespace {

// A tiny NMEA checker and field splitter, independent of the simulator's writer (the real
// parser lives in drivers/gps on another branch).
struct Sentence {
    std::string type;               // "GPGGA"
    std::vector<std::string> fields;  // after the type
};

bool checkAndSplit(const std::string& line, Sentence& out) {
    if (line.size() < 9 || line[0] != '$') return false;
    const size_t star = line.find('*');
    if (star == std::string::npos || star + 3 > line.size()) return false;
    uint8_t sum = 0;
    for (size_t i = 1; i < star; ++i) sum ^= static_cast<uint8_t>(line[i]);
    const unsigned given = static_cast<unsigned>(std::strtoul(line.substr(star + 1, 2).c_str(), nullptr, 16));
    if (given != sum) return false;
    std::stringstream body(line.substr(1, star - 1));
    std::string f;
    out.fields.clear();
    std::getline(body, out.type, ',');
    while (std::getline(body, f, ',')) out.fields.push_back(f);
    if (!line.empty() && line[star - 1] == ',') out.fields.push_back("");
    return true;
}

double angle(const std::string& v, const std::string& hemi, int deg_digits) {
    const double d = std::atof(v.substr(0, static_cast<size_t>(deg_digits)).c_str());
    const double m = std::atof(v.substr(static_cast<size_t>(deg_digits)).c_str());
    const double a = d + m / 60.0;
    return (hemi == "S" || hemi == "W") ? -a : a;
}

std::vector<std::string> lines(const char* buf, size_t n) {
    std::vector<std::string> out;
    std::string cur;
    for (size_t i = 0; i < n; ++i) {
        if (buf[i] == '\n') {
            EXPECT_FALSE(cur.empty());
            EXPECT_EQ(cur.back(), '\r');
            cur.pop_back();
            out.push_back(cur);
            cur.clear();
        } else {
            cur.push_back(buf[i]);
        }
    }
    EXPECT_TRUE(cur.empty()) << "burst must end with CRLF";
    return out;
}

void checkModel(GpsParams params) {
    const EnuFrame frame(58.4306, -134.556, 450.0);
    GpsModel gps(params, frame);
    char buf[GpsModel::kMaxBurst];
    int fixes = 0, valid = 0;
    double sum_e = 0, sum_e2 = 0;
    for (int64_t t = 0; t <= 600'000'000'000LL; t += 100'000'000) {
        const Eigen::Vector3d truth(0.5 * t * 1e-9, -0.2 * t * 1e-9, 10.0);
        GpsRecord rec;
        const size_t n = gps.update(t, truth, 0.54, 111.8, buf, rec);
        if (n == 0) continue;
        ++fixes;
        EXPECT_EQ(rec.true_enu, truth);
        const std::vector<std::string> ls = lines(buf, n);
        bool have_gga = false, have_rmc = false;
        for (const std::string& l : ls) {
            Sentence s;
            ASSERT_TRUE(checkAndSplit(l, s)) << l;
            if (s.type == "GPGGA") {
                have_gga = true;
                ASSERT_GE(s.fields.size(), 14u) << l;
                if (!rec.valid) {
                    EXPECT_EQ(s.fields[5], "0");
                    continue;
                }
                EXPECT_EQ(s.fields[5], "1");
                const double lat = angle(s.fields[1], s.fields[2], 2);
                const double lon = angle(s.fields[3], s.fields[4], 3);
                const double alt = std::atof(s.fields[8].c_str()) + std::atof(s.fields[10].c_str());
                // Decodes to the true position plus the modelled error (to the written
                // precision: 1e-5 arc minutes, 0.1 m in height).
                const Eigen::Vector3d decoded = frame.toEnu(lat, lon, alt);
                const Eigen::Vector3d expected = truth + rec.error_enu;
                EXPECT_NEAR(decoded.x(), expected.x(), 0.02);
                EXPECT_NEAR(decoded.y(), expected.y(), 0.02);
                EXPECT_NEAR(decoded.z(), expected.z(), 0.06);
                EXPECT_NEAR(std::atof(s.fields[7].c_str()), rec.hdop, 0.051);
                ++valid;
                sum_e += rec.error_enu.x();
                sum_e2 += rec.error_enu.x() * rec.error_enu.x();
            } else if (s.type == "GPRMC") {
                have_rmc = true;
                ASSERT_GE(s.fields.size(), 9u);
                EXPECT_EQ(s.fields[1], rec.valid ? "A" : "V");
                EXPECT_EQ(s.fields[8], "200509");  // default UTC start 2009-05-20
                if (rec.valid) {
                    EXPECT_NEAR(std::atof(s.fields[6].c_str()), 0.54 * 1.943844, 0.006);
                }
            } else {
                EXPECT_TRUE(s.type == "GPGSA" || s.type == "GPGST") << s.type;
            }
        }
        EXPECT_TRUE(have_gga && have_rmc);
    }
    EXPECT_EQ(fixes, 601);  // 1 Hz over 600 s, fence posts included
    if (params.realistic) {
        EXPECT_GT(fixes - valid, 10);  // 60 dropouts per hour of 8 s: some fixes are missing
        ASSERT_GT(valid, 400);
    } else {
        ASSERT_EQ(valid, fixes);
    }
    const double mean = sum_e / valid, sd = std::sqrt(sum_e2 / valid - mean * mean);
    if (!params.realistic) {
        EXPECT_LT(std::abs(mean), 0.6);  // zero-mean (4.1 m sigma, 600 samples)
        EXPECT_NEAR(sd, params.sigma_m, 0.5);
    } else {
        EXPECT_GT(sd, 0.5);
    }
}

TEST(GpsTest, ThesisModelNmeaDecodesToTruthPlusError) { checkModel(GpsParams{}); }

TEST(GpsTest, RealisticModelNmeaDecodesAndDropsOut) {
    GpsParams p;
    p.realistic = true;
    p.dropouts_per_hour = 60.0;
    checkModel(p);
}

TEST(GpsTest, SerialPortDeliversBytesInOrder) {
    SimSerialPort port;
    port.push("abc", 3);
    port.push("de", 2);
    uint8_t buf[4];
    EXPECT_EQ(port.read(buf, 4), 4);
    EXPECT_EQ(std::string(reinterpret_cast<char*>(buf), 4), "abcd");
    EXPECT_EQ(port.read(buf, 4), 1);
    EXPECT_EQ(port.read(buf, 4), 0);
    port.setOpen(false);
    EXPECT_EQ(port.read(buf, 4), -1);
}

TEST(GpsTest, Checksum) {
    // A real Globalsat sentence.
    const char* body = "GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,";
    EXPECT_EQ(nmeaChecksum(body, std::strlen(body)), 0x47);
}

}  // namespace
