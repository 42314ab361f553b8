#include "replay.h"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include <opencv2/core.hpp>
#include <opencv2/core/persistence.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "snomote/core/clock.h"
#include "snomote/core/config.h"

namespace snomote::daemon::replay {
namespace {

bool readWhole(const std::string& path, std::string& out) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return false;
    std::ostringstream ss;
    ss << in.rdbuf();
    out = ss.str();
    return true;
}

bool isFile(const std::string& path) {
    struct stat st{};
    return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

// Calls `row(line)` for each complete data line of a CSV file (the header, a first line not
// starting with a digit, is passed over). A last line without its newline was torn by a power
// cut or a copy in progress: skipped and counted. `row` returns false for an unusable row.
template <typename RowFn>
void forEachRow(const std::string& text, FileStats& stats, RowFn row) {
    size_t pos = 0;
    bool first = true;
    while (pos < text.size()) {
        const size_t nl = text.find('\n', pos);
        if (nl == std::string::npos) {
            ++stats.skipped;  // torn last line
            break;
        }
        std::string_view line(text.data() + pos, nl - pos);
        pos = nl + 1;
        if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
        const bool header = first && !line.empty() && !(line[0] >= '0' && line[0] <= '9');
        first = false;
        if (header || line.empty()) continue;
        if (row(line))
            ++stats.rows;
        else
            ++stats.skipped;
    }
}

// Splits a row at commas into at most `max` fields; returns the count.
size_t splitFields(std::string_view line, std::string_view* fields, size_t max) {
    size_t n = 0, start = 0;
    while (n < max) {
        const size_t comma = line.find(',', start);
        fields[n++] = line.substr(start, comma == std::string_view::npos ? std::string_view::npos
                                                                          : comma - start);
        if (comma == std::string_view::npos) return n;
        start = comma + 1;
    }
    return n + 1;  // more fields than expected
}

bool parseInt(std::string_view f, int64_t& v) {
    if (f.empty() || f.size() > 24) return false;
    char buf[32];
    std::memcpy(buf, f.data(), f.size());
    buf[f.size()] = '\0';
    char* end = nullptr;
    errno = 0;
    const long long x = std::strtoll(buf, &end, 10);
    if (end != buf + f.size() || errno != 0) return false;
    v = x;
    return true;
}

bool parseUint32(std::string_view f, uint32_t& v) {
    int64_t x = 0;
    if (!parseInt(f, x) || x < 0 || x > std::numeric_limits<uint32_t>::max()) return false;
    v = static_cast<uint32_t>(x);
    return true;
}

bool parseBool(std::string_view f, bool& v) {
    if (f == "0" || f == "1") {
        v = f == "1";
        return true;
    }
    return false;
}

// A double; an empty field is NaN when `empty_nan` (a failed ADC reading).
bool parseDouble(std::string_view f, double& v, bool empty_nan = false) {
    if (f.empty()) {
        v = std::numeric_limits<double>::quiet_NaN();
        return empty_nan;
    }
    if (f.size() > 40) return false;
    char buf[48];
    std::memcpy(buf, f.data(), f.size());
    buf[f.size()] = '\0';
    char* end = nullptr;
    v = std::strtod(buf, &end);
    return end == buf + f.size() && std::isfinite(v);
}

// Rows must come in time order (a replay cannot go back in time): later-than-previous kept.
template <typename Row>
bool inOrder(const std::vector<Row>& rows, int64_t t) {
    return t >= 0 && (rows.empty() || t >= rows.back().time_ns);
}

}  // namespace

std::shared_ptr<const Dataset> Dataset::open(const std::string& dir_in, std::string& error) {
    std::string dir = dir_in;
    while (dir.size() > 1 && dir.back() == '/') dir.pop_back();
    auto d = std::make_shared<Dataset>();
    d->dir_ = dir;
    const std::string yaml = dir + "/dataset.yaml";
    if (!isFile(yaml)) {
        error = "replay: " + yaml + ": missing (not a snomote dataset directory)";
        return nullptr;
    }
    try {
        cv::FileStorage fs(yaml, cv::FileStorage::READ);
        if (!fs.isOpened() || static_cast<std::string>(fs["format"]) != "snomote-dataset-1") {
            error = "replay: " + yaml + ": not 'format: snomote-dataset-1'";
            return nullptr;
        }
        if (!fs["base_lat_deg"].empty() && !fs["base_lon_deg"].empty()) {
            d->has_base = true;
            d->base_lat_deg = static_cast<double>(fs["base_lat_deg"]);
            d->base_lon_deg = static_cast<double>(fs["base_lon_deg"]);
            d->base_alt_m = fs["base_alt_m"].empty() ? 0.0 : static_cast<double>(fs["base_alt_m"]);
        }
        if (!fs["goal_east_m"].empty() && !fs["goal_north_m"].empty()) {
            d->has_goal = true;
            d->goal_east_m = static_cast<double>(fs["goal_east_m"]);
            d->goal_north_m = static_cast<double>(fs["goal_north_m"]);
        }
        const std::string cam = dir + "/camera.yaml";
        if (isFile(cam)) {
            cv::FileStorage cs(cam, cv::FileStorage::READ);
            if (cs.isOpened()) {
                d->camera_width = static_cast<int>(cs["width"]);
                d->camera_height = static_cast<int>(cs["height"]);
            }
        }
    } catch (const cv::Exception& e) {
        // OpenCV reports a torn YAML file by exception: start-up only, turned into a message.
        error = "replay: " + yaml + ": unreadable YAML (" + e.what() + ")";
        return nullptr;
    }

    std::string text;
    DatasetStats& st = d->stats_;
    std::string_view f[16];

    // GPS: byte-exact chunks when recorded, else one sentence per row.
    const bool have_log = readWhole(dir + "/nmea.log", d->nmea_bytes);
    if (have_log && readWhole(dir + "/nmea_chunks.csv", text)) {
        st.nmea.present = true;
        forEachRow(text, st.nmea, [&](std::string_view line) {
            int64_t t = 0, off = 0, len = 0;
            if (splitFields(line, f, 3) != 3 || !parseInt(f[0], t) || !parseInt(f[1], off) ||
                !parseInt(f[2], len) || off < 0 || len <= 0 || !inOrder(d->nmea, t) ||
                static_cast<uint64_t>(off + len) > d->nmea_bytes.size())
                return false;  // beyond the end: nmea.log was truncated
            d->nmea.push_back({t, static_cast<uint64_t>(off), static_cast<uint64_t>(len)});
            return true;
        });
    } else if (readWhole(dir + "/nmea.csv", text)) {
        st.nmea.present = true;
        d->nmea_bytes.clear();
        forEachRow(text, st.nmea, [&](std::string_view line) {
            const size_t comma = line.find(',');
            int64_t t = 0;
            if (comma == std::string_view::npos || !parseInt(line.substr(0, comma), t) ||
                !inOrder(d->nmea, t))
                return false;
            const std::string_view sentence = line.substr(comma + 1);
            d->nmea.push_back({t, d->nmea_bytes.size(), sentence.size() + 2});
            d->nmea_bytes.append(sentence.data(), sentence.size());
            d->nmea_bytes.append("\r\n");
            return true;
        });
    }
    for (const NmeaChunk& c : d->nmea) st.nmea_bytes += c.length;

    if (readWhole(dir + "/adc.csv", text)) {
        st.adc.present = true;
        forEachRow(text, st.adc, [&](std::string_view line) {
            AdcRow r{};
            if (splitFields(line, f, 1 + kAdcColumns) != 1 + kAdcColumns || !parseInt(f[0], r.time_ns) ||
                !inOrder(d->adc, r.time_ns))
                return false;
            for (int c = 0; c < kAdcColumns; ++c)
                if (!parseDouble(f[1 + c], r.volts[c], true)) return false;
            d->adc.push_back(r);
            return true;
        });
    }

    if (readWhole(dir + "/frames.csv", text)) {
        st.frames.present = true;
        forEachRow(text, st.frames, [&](std::string_view line) {
            int64_t index = 0, t = 0;
            if (splitFields(line, f, 3) != 3 || !parseInt(f[0], index) || !parseInt(f[1], t) ||
                f[2].empty() || !inOrder(d->frames, t))
                return false;
            const std::string file(f[2]);
            d->frames.push_back({t, file[0] == '/' ? file : dir + "/" + file});
            return true;
        });
    }

    if (readWhole(dir + "/actuators.csv", text)) {
        st.actuators.present = true;
        forEachRow(text, st.actuators, [&](std::string_view line) {
            ActuatorRow r{};
            if (splitFields(line, f, 8) != 8 || !parseInt(f[0], r.time_ns) ||
                !parseUint32(f[1], r.motor_period_ns) || !parseUint32(f[2], r.motor_duty_ns) ||
                !parseBool(f[3], r.motor_enabled) || !parseBool(f[4], r.motor_forward) ||
                !parseUint32(f[5], r.servo_period_ns) || !parseUint32(f[6], r.servo_duty_ns) ||
                !parseBool(f[7], r.servo_enabled) || !inOrder(d->actuators, r.time_ns))
                return false;
            d->actuators.push_back(r);
            return true;
        });
    }

    if (readWhole(dir + "/commands.csv", text)) {
        st.commands.present = true;
        forEachRow(text, st.commands, [&](std::string_view line) {
            CommandRow r{};
            if (splitFields(line, f, 6) != 6 || !parseInt(f[0], r.time_ns) ||
                !parseDouble(f[1], r.speed_mps) || !parseDouble(f[2], r.yaw_rate_rps) ||
                !parseDouble(f[3], r.steering_deg) || !parseDouble(f[4], r.motor_duty) ||
                !parseBool(f[5], r.brake) || !inOrder(d->commands, r.time_ns))
                return false;
            d->commands.push_back(r);
            return true;
        });
    }

    bool any = false;
    int64_t first = std::numeric_limits<int64_t>::max(), last = std::numeric_limits<int64_t>::min();
    auto span = [&](int64_t a, int64_t b) {
        any = true;
        first = std::min(first, a);
        last = std::max(last, b);
    };
    if (!d->nmea.empty()) span(d->nmea.front().time_ns, d->nmea.back().time_ns);
    if (!d->adc.empty()) span(d->adc.front().time_ns, d->adc.back().time_ns);
    if (!d->frames.empty()) span(d->frames.front().time_ns, d->frames.back().time_ns);
    if (!d->actuators.empty()) span(d->actuators.front().time_ns, d->actuators.back().time_ns);
    if (!d->commands.empty()) span(d->commands.front().time_ns, d->commands.back().time_ns);
    if (!any) {
        error = "replay: " + dir + ": no usable rows in nmea, adc, frames, actuators or commands (" +
                d->summary() + ")";
        return nullptr;
    }
    d->first_ns_ = first;
    d->last_ns_ = last;
    return d;
}

std::string Dataset::summary() const {
    char buf[512];
    auto file = [](const FileStats& s) {
        char b[64];
        if (!s.present)
            std::snprintf(b, sizeof b, "absent");
        else
            std::snprintf(b, sizeof b, "%llu rows, %llu skipped", static_cast<unsigned long long>(s.rows),
                          static_cast<unsigned long long>(s.skipped));
        return std::string(b);
    };
    std::snprintf(buf, sizeof buf, "nmea %s (%llu bytes); adc %s; frames %s; actuators %s; commands %s",
                  file(stats_.nmea).c_str(), static_cast<unsigned long long>(stats_.nmea_bytes),
                  file(stats_.adc).c_str(), file(stats_.frames).c_str(), file(stats_.actuators).c_str(),
                  file(stats_.commands).c_str());
    return buf;
}

long ReplaySerialPort::read(uint8_t* buf, size_t size) {
    const int64_t now = clock_.nowNs();
    size_t n = 0;
    while (n < size && next_ < data_->nmea.size() && data_->nmea[next_].time_ns <= now) {
        const Dataset::NmeaChunk& c = data_->nmea[next_];
        const uint64_t take = std::min<uint64_t>(c.length - in_chunk_, size - n);
        std::memcpy(buf + n, data_->nmea_bytes.data() + c.offset + in_chunk_, take);
        n += take;
        in_chunk_ += take;
        if (in_chunk_ == c.length) {
            ++next_;
            in_chunk_ = 0;
        }
    }
    delivered_ += n;
    return static_cast<long>(n);
}

bool ReplayAdcChannel::readVolts(double& volts) {
    const int64_t now = clock_.nowNs();
    const std::vector<Dataset::AdcRow>& rows = data_->adc;
    while (next_ < rows.size() && rows[next_].time_ns <= now) ++next_;
    if (next_ == 0) return false;
    const double v = rows[next_ - 1].volts[column_];
    if (!std::isfinite(v)) return false;
    volts = v;
    return true;
}

bool ReplayCamera::grab(cv::Mat& gray, int64_t& capture_time_ns) {
    const int64_t now = clock_.nowNs();
    const std::vector<Dataset::FrameRow>& rows = data_->frames;
    size_t newest = next_;
    while (newest < rows.size() && rows[newest].time_ns <= now) ++newest;
    if (newest == next_) return false;
    dropped_ += newest - next_ - 1;  // due but superseded before this grab
    next_ = newest;
    const Dataset::FrameRow& row = rows[newest - 1];
    decoded_ = cv::imread(row.path, cv::IMREAD_GRAYSCALE);
    if (decoded_.empty()) {
        ++corrupt_;
        ++dropped_;
        return false;
    }
    if (gray.empty() || gray.type() != CV_8UC1) gray.create(decoded_.size(), CV_8UC1);
    if (decoded_.size() == gray.size())
        decoded_.copyTo(gray);
    else
        cv::resize(decoded_, gray, gray.size(), 0, 0, cv::INTER_AREA);
    capture_time_ns = row.time_ns;
    ++delivered_;
    return true;
}

ReplayMotion::ReplayMotion(DatasetPtr data, const core::Config& cfg)
    : data_(std::move(data)),
      servo_mid_us_(0.5 * (cfg.servo.min_pulse_us + cfg.servo.max_pulse_us) + cfg.servo.trim_us),
      servo_half_us_(0.5 * (cfg.servo.max_pulse_us - cfg.servo.min_pulse_us)),
      max_angle_deg_(cfg.servo.max_angle_deg),
      wheelbase_m_(cfg.control.wheelbase_m),
      speed_at_full_duty_mps_(cfg.control.speed_at_full_duty_mps),
      duty_deadband_(cfg.control.duty_deadband) {}

bool ReplayMotion::commandAt(int64_t now_ns, msg::DriveCommand& out) {
    if (!data_->commands.empty()) {
        // The live loop's motion model uses the previous tick's command (the pipeline records
        // each command in the tick that computed it), hence strictly before now.
        const auto& rows = data_->commands;
        while (next_ < rows.size() && rows[next_].time_ns < now_ns) ++next_;
        if (next_ == 0) return false;
        const Dataset::CommandRow& r = rows[next_ - 1];
        out.speed_mps = r.speed_mps;
        out.yaw_rate_rps = r.yaw_rate_rps;
        out.steering_deg = r.steering_deg;
        out.motor_duty = r.motor_duty;
        out.brake = r.brake;
        return true;
    }
    const auto& rows = data_->actuators;
    while (next_ < rows.size() && rows[next_].time_ns <= now_ns) ++next_;
    if (next_ == 0) return false;
    const Dataset::ActuatorRow& r = rows[next_ - 1];
    // The inverse of control::dutyForSpeed and the servo's linear calibration (a
    // servo.calibration table is not inverted: its endpoints are used).
    double duty = 0.0;
    if (r.motor_enabled && r.motor_period_ns > 0)
        duty = std::clamp(static_cast<double>(r.motor_duty_ns) / r.motor_period_ns, 0.0, 1.0);
    double speed = 0.0;
    if (duty > duty_deadband_)
        speed = (duty - duty_deadband_) / (1.0 - duty_deadband_) * speed_at_full_duty_mps_;
    if (!r.motor_forward) speed = -speed;
    double steering = 0.0;
    if (r.servo_enabled && r.servo_period_ns > 0 && servo_half_us_ > 0.0)
        steering = std::clamp((r.servo_duty_ns / 1000.0 - servo_mid_us_) / servo_half_us_, -1.0, 1.0) *
                   max_angle_deg_;
    out = msg::DriveCommand{};
    out.speed_mps = speed;
    out.steering_deg = steering;
    out.motor_duty = r.motor_forward ? duty : -duty;
    out.yaw_rate_rps = speed * std::tan(steering * M_PI / 180.0) / wheelbase_m_;
    return true;
}

}  // namespace snomote::daemon::replay
