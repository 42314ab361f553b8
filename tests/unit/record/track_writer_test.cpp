// GPX validated against the GPX 1.1 schema with xmllint, GeoJSON checked by parsing, both
// after every sync (as a crash would leave them) and after close.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>

#include "record_test_util.h"
#include "snomote/msg/weather.h"
#include "snomote/record/track_writer.h"
#include "snomote/record/utc.h"

namespace snomote::record {
namespace {

using test::readFile;
using test::TempDir;

constexpr int64_t kUtc2009 = 1242820800LL * kNsPerSecond;

// ---- a small strict JSON parser (RFC 8259 grammar; enough to check GeoJSON structure) ----
struct Json {
    enum Type { Null, Bool, Number, String, Array, Object } type = Null;
    bool boolean = false;
    double number = 0.0;
    std::string string;
    std::vector<Json> array;
    std::vector<std::pair<std::string, Json>> object;
    // The member `key`, or a null value when there is none.
    const Json& at(const std::string& key) const {
        static const Json kMissing;
        for (const auto& [k, v] : object)
            if (k == key) return v;
        return kMissing;
    }
};

class JsonParser {
  public:
    explicit JsonParser(const std::string& text) : s_(text) {}
    bool parse(Json& out) {
        if (!value(out)) return false;
        ws();
        return i_ == s_.size();
    }
    size_t position() const { return i_; }

  private:
    void ws() {
        while (i_ < s_.size() &&
               (s_[i_] == ' ' || s_[i_] == '\n' || s_[i_] == '\r' || s_[i_] == '\t'))
            ++i_;
    }
    bool lit(const char* word) {
        size_t n = std::strlen(word);
        if (s_.compare(i_, n, word) != 0) return false;
        i_ += n;
        return true;
    }
    bool str(std::string& out) {
        if (s_[i_] != '"') return false;
        for (++i_; i_ < s_.size(); ++i_) {
            char c = s_[i_];
            if (c == '"') {
                ++i_;
                return true;
            }
            if (static_cast<unsigned char>(c) < 0x20) return false;
            if (c == '\\') {
                if (++i_ >= s_.size()) return false;
                char e = s_[i_];
                if (e == 'u') {
                    if (i_ + 4 >= s_.size()) return false;
                    i_ += 4;
                    out += '?';
                    continue;
                }
                if (!std::strchr("\"\\/bfnrt", e)) return false;
                out += e;
                continue;
            }
            out += c;
        }
        return false;
    }
    bool num(double& out) {
        size_t start = i_;
        if (s_[i_] == '-') ++i_;
        if (i_ >= s_.size() || !std::isdigit(static_cast<unsigned char>(s_[i_]))) return false;
        if (s_[i_] == '0' && i_ + 1 < s_.size() &&
            std::isdigit(static_cast<unsigned char>(s_[i_ + 1])))
            return false;
        while (i_ < s_.size() && std::isdigit(static_cast<unsigned char>(s_[i_]))) ++i_;
        if (i_ < s_.size() && s_[i_] == '.') {
            ++i_;
            if (i_ >= s_.size() || !std::isdigit(static_cast<unsigned char>(s_[i_]))) return false;
            while (i_ < s_.size() && std::isdigit(static_cast<unsigned char>(s_[i_]))) ++i_;
        }
        if (i_ < s_.size() && (s_[i_] == 'e' || s_[i_] == 'E')) {
            ++i_;
            if (i_ < s_.size() && (s_[i_] == '+' || s_[i_] == '-')) ++i_;
            if (i_ >= s_.size() || !std::isdigit(static_cast<unsigned char>(s_[i_]))) return false;
            while (i_ < s_.size() && std::isdigit(static_cast<unsigned char>(s_[i_]))) ++i_;
        }
        out = std::strtod(s_.substr(start, i_ - start).c_str(), nullptr);
        return true;
    }
    bool value(Json& v) {
        ws();
        if (i_ >= s_.size()) return false;
        char c = s_[i_];
        if (c == '{') {
            v.type = Json::Object;
            ++i_;
            ws();
            if (i_ < s_.size() && s_[i_] == '}') return ++i_, true;
            for (;;) {
                ws();
                std::string key;
                if (i_ >= s_.size() || !str(key)) return false;
                ws();
                if (i_ >= s_.size() || s_[i_++] != ':') return false;
                Json member;
                if (!value(member)) return false;
                v.object.emplace_back(std::move(key), std::move(member));
                ws();
                if (i_ >= s_.size()) return false;
                if (s_[i_] == ',') {
                    ++i_;
                    continue;
                }
                if (s_[i_] == '}') return ++i_, true;
                return false;
            }
        }
        if (c == '[') {
            v.type = Json::Array;
            ++i_;
            ws();
            if (i_ < s_.size() && s_[i_] == ']') return ++i_, true;
            for (;;) {
                Json item;
                if (!value(item)) return false;
                v.array.push_back(std::move(item));
                ws();
                if (i_ >= s_.size()) return false;
                if (s_[i_] == ',') {
                    ++i_;
                    continue;
                }
                if (s_[i_] == ']') return ++i_, true;
                return false;
            }
        }
        if (c == '"') return v.type = Json::String, str(v.string);
        if (lit("true")) return v.type = Json::Bool, v.boolean = true, true;
        if (lit("false")) return v.type = Json::Bool, true;
        if (lit("null")) return v.type = Json::Null, true;
        return v.type = Json::Number, num(v.number);
    }
    const std::string& s_;
    size_t i_ = 0;
};

TEST(JsonParserTest, RejectsWhatIsNotJson) {
    Json j;
    EXPECT_TRUE(JsonParser(R"({"a":[1,2.5e3,-0.1,true,null,"x\"y"]})").parse(j));
    for (const char* bad : {"{\"a\":1,}", "[1,2", "{\"a\" 1}", "[01]", "[1.]", "{} x", "[nan]", ""})
        EXPECT_FALSE(JsonParser(bad).parse(j)) << bad;
}

// ---- helpers ----

bool haveXmllint() {
    return std::system("xmllint --version >/dev/null 2>&1") == 0;
}

// Validates against tests/unit/record/gpx11.xsd; returns xmllint's output on failure.
bool validGpx(const std::string& path, std::string& output) {
    const std::string xsd = std::string(SNOMOTE_SOURCE_DIR) + "/tests/unit/record/gpx11.xsd";
    const std::string cmd = "xmllint --noout --nonet --schema '" + xsd + "' '" + path + "' 2>&1";
    output.clear();
    FILE* p = ::popen(cmd.c_str(), "r");
    if (!p) return false;
    char buf[512];
    while (std::fgets(buf, sizeof buf, p)) output += buf;
    return ::pclose(p) == 0;
}

GeoPosition pos(int i) {
    GeoPosition p;
    p.valid = true;
    p.lat_deg = 58.4306 + 1e-5 * i;
    p.lon_deg = -134.556 + 2e-5 * i;
    p.alt_m = 450.0 + 0.1 * i;
    p.lat_sigma_m = p.lon_sigma_m = 3.0;
    p.alt_sigma_m = 5.0;
    return p;
}

msg::WeatherSample sample(int i) {
    msg::WeatherSample s;
    s.time_ns = i * 500'000'000LL;
    s.temperature_c = -5.0 + 0.01 * i;
    s.humidity_pct = 80.0;
    s.pressure_kpa = 95.0;
    s.accel_g[2] = 1.0;
    s.battery_v = 12.5;
    return s;
}

size_t count(const std::string& text, const std::string& what) {
    size_t n = 0;
    for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
    return n;
}

// ---- GPX ----

TEST(GpxWriterTest, ValidAgainstGpx11AfterEverySyncAndAtClose) {
    if (!haveXmllint()) GTEST_SKIP() << "xmllint (Debian libxml2-utils) is not installed";
    TempDir dir;
    std::string error;
    auto gpx = GpxWriter::open(dir / "track.gpx", PosixFileSystem::instance(), error);
    ASSERT_TRUE(gpx) << error;
    std::string out;
    EXPECT_TRUE(validGpx(gpx->path(), out)) << out;  // empty track
    gpx->add(pos(0), kUnknownUtc);                   // before the GPS gave a date: no <time>
    GeoPosition invalid;
    EXPECT_FALSE(gpx->add(invalid, kUtc2009));
    for (int i = 1; i < 30; ++i) {
        ASSERT_TRUE(gpx->add(pos(i), kUtc2009 + i * kNsPerSecond));
        if (i % 7 == 0) {
            ASSERT_TRUE(gpx->sync());
            ASSERT_TRUE(validGpx(gpx->path(), out)) << "after sync " << i << ": " << out;
        }
    }
    ASSERT_TRUE(gpx->close());
    ASSERT_TRUE(validGpx(dir / "track.gpx", out)) << out;
    const std::string text = readFile(dir / "track.gpx");
    EXPECT_EQ(count(text, "<trkpt "), 30u);
    EXPECT_EQ(count(text, "<ele>"), 30u);
    EXPECT_EQ(count(text, "<time>"), 29u);
    EXPECT_NE(text.find("<trkpt lat=\"58.43065000\" lon=\"-134.55590000\"><ele>450.50</ele>"
                        "<time>2009-05-20T12:00:05.000Z</time></trkpt>"),
              std::string::npos);
}

TEST(GpxWriterTest, SchemaRejectsABrokenTrack) {
    // The check above can fail: a point out of range and elements out of order are refused.
    if (!haveXmllint()) GTEST_SKIP() << "xmllint (Debian libxml2-utils) is not installed";
    TempDir dir;
    test::writeFile(dir / "bad.gpx",
                    "<?xml version=\"1.0\"?><gpx version=\"1.1\" creator=\"t\" "
                    "xmlns=\"http://www.topografix.com/GPX/1/1\"><trk><trkseg><trkpt lat=\"91\" "
                    "lon=\"0\"><time>2009-05-20T12:00:00Z</time><ele>1</ele></trkpt></trkseg>"
                    "</trk></gpx>");
    std::string out;
    EXPECT_FALSE(validGpx(dir / "bad.gpx", out));
}

TEST(GpxWriterTest, ValidAfterTheProcessDiesWithoutClosing) {
    if (!haveXmllint()) GTEST_SKIP() << "xmllint (Debian libxml2-utils) is not installed";
    TempDir dir;
    const std::string path = dir / "crash.gpx";
    pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
        std::string error;
        auto gpx = GpxWriter::open(path, PosixFileSystem::instance(), error);
        if (!gpx) _exit(2);
        for (int i = 0; i < 10; ++i) gpx->add(pos(i), kUtc2009 + i * kNsPerSecond);
        gpx->sync();
        for (int i = 10; i < 15; ++i) gpx->add(pos(i), kUtc2009 + i * kNsPerSecond);  // unsynced
        _exit(0);  // no destructor, no close: as a crash
    }
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
    std::string out;
    EXPECT_TRUE(validGpx(path, out)) << out;
    EXPECT_EQ(count(readFile(path), "<trkpt "), 10u);
}

// ---- GeoJSON ----

// Checks a parsed document is a FeatureCollection of Features with valid geometries; returns
// the LineStrings' positions and the number of Point (or unlocated) sample features.
void checkGeoJson(const std::string& text, std::vector<std::vector<const Json*>>& lines,
                  size_t& samples, Json& root) {
    JsonParser parser(text);
    ASSERT_TRUE(parser.parse(root)) << "not JSON near byte " << parser.position();
    ASSERT_EQ(root.type, Json::Object);
    ASSERT_EQ(root.at("type").string, "FeatureCollection");
    const Json* features = &root.at("features");
    ASSERT_EQ(features->type, Json::Array);
    lines.clear();
    samples = 0;
    for (const Json& f : features->array) {
        ASSERT_EQ(f.type, Json::Object);
        ASSERT_EQ(f.at("type").string, "Feature");
        ASSERT_EQ(f.at("properties").type, Json::Object);
        const Json* g = &f.at("geometry");
        if (g->type == Json::Null) {
            ++samples;
            continue;
        }
        const std::string& type = g->at("type").string;
        const Json* coords = &g->at("coordinates");
        ASSERT_EQ(coords->type, Json::Array);
        auto checkPosition = [](const Json& p) {
            ASSERT_EQ(p.type, Json::Array);
            ASSERT_GE(p.array.size(), 2u);
            ASSERT_LE(p.array.size(), 3u);
            EXPECT_GE(p.array[0].number, -180.0);
            EXPECT_LE(p.array[0].number, 180.0);
            EXPECT_GE(p.array[1].number, -90.0);
            EXPECT_LE(p.array[1].number, 90.0);
        };
        if (type == "Point") {
            checkPosition(*coords);
            ASSERT_EQ(f.at("properties").at("temperature_degC").type, Json::Number);
            ++samples;
        } else {
            ASSERT_EQ(type, "LineString");
            ASSERT_GE(coords->array.size(), 2u);  // RFC 7946 3.1.4
            lines.emplace_back();
            for (const Json& p : coords->array) {
                checkPosition(p);
                lines.back().push_back(&p);
            }
        }
    }
}

TEST(GeoJsonWriterTest, ValidAfterEverySyncAndOneLineStringAtClose) {
    TempDir dir;
    std::string error;
    auto gj = GeoJsonWriter::open(dir / "track.geojson", PosixFileSystem::instance(), 1000, error);
    ASSERT_TRUE(gj) << error;
    std::vector<std::vector<const Json*>> lines;
    size_t samples = 0;
    {
        Json root;
        checkGeoJson(readFile(gj->path()), lines, samples, root);  // empty collection
        EXPECT_TRUE(lines.empty());
    }
    const int n = 40;
    for (int i = 0; i < n; ++i) {
        ASSERT_TRUE(gj->addTrackPoint(pos(i), kUtc2009 + i * kNsPerSecond));
        ASSERT_TRUE(gj->addSample(sample(i), pos(i), kUtc2009 + i * kNsPerSecond));
        if (i % 9 == 0) {
            ASSERT_TRUE(gj->sync());
            Json root;
            checkGeoJson(readFile(gj->path()), lines, samples, root);
            if (HasFatalFailure()) return;
            EXPECT_EQ(samples, static_cast<size_t>(i + 1));
            // Segments join end to start and together hold every point so far.
            size_t positions = 0;
            for (size_t k = 0; k < lines.size(); ++k) {
                positions += lines[k].size() - (k > 0 ? 1 : 0);
                if (k > 0) {
                    EXPECT_EQ(lines[k].front()->array[0].number,
                              lines[k - 1].back()->array[0].number);
                    EXPECT_EQ(lines[k].front()->array[1].number,
                              lines[k - 1].back()->array[1].number);
                }
            }
            EXPECT_EQ(positions, i == 0 ? 0u : static_cast<size_t>(i + 1));  // a lone point waits
        }
    }
    GeoPosition unlocated;
    ASSERT_TRUE(gj->addSample(sample(n), unlocated, kUnknownUtc));  // geometry null
    ASSERT_TRUE(gj->close());
    Json root;
    checkGeoJson(readFile(dir / "track.geojson"), lines, samples, root);
    if (HasFatalFailure()) return;
    ASSERT_EQ(lines.size(), 1u);
    ASSERT_EQ(lines[0].size(), static_cast<size_t>(n));
    EXPECT_DOUBLE_EQ(lines[0][5]->array[0].number, pos(5).lon_deg);
    EXPECT_DOUBLE_EQ(lines[0][5]->array[1].number, pos(5).lat_deg);
    EXPECT_DOUBLE_EQ(lines[0][5]->array[2].number, 450.5);
    EXPECT_EQ(samples, static_cast<size_t>(n + 1));
    // Sample properties survive the final rewrite.
    const Json& f = root.at("features").array[1];
    EXPECT_EQ(f.at("properties").at("time").string, "2009-05-20T12:00:00.000Z");
    EXPECT_DOUBLE_EQ(f.at("properties").at("temperature_degC").number, -5.0);
    EXPECT_EQ(root.at("features").array.back().at("properties").at("time").type, Json::Null);
    EXPECT_FALSE(std::filesystem::exists(dir / "track.geojson.tmp"));
}

TEST(GeoJsonWriterTest, ValidAfterTheProcessDiesWithoutClosing) {
    TempDir dir;
    const std::string path = dir / "crash.geojson";
    pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
        std::string error;
        auto gj = GeoJsonWriter::open(path, PosixFileSystem::instance(), 100, error);
        if (!gj) _exit(2);
        for (int i = 0; i < 10; ++i) {
            gj->addTrackPoint(pos(i), 0);
            gj->addSample(sample(i), pos(i), kUtc2009);
            if (i % 4 == 3) gj->sync();
        }
        _exit(0);
    }
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
    std::vector<std::vector<const Json*>> lines;
    size_t samples = 0;
    Json root;
    checkGeoJson(readFile(path), lines, samples, root);
    EXPECT_EQ(samples, 8u);  // synced at i = 3 and 7
    EXPECT_EQ(lines.size(), 2u);
}

}  // namespace
}  // namespace snomote::record
