#include "snomote/sim/gps.h"

#include <GeographicLib/LocalCartesian.hpp>
#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <ctime>

#include "rng.h"
#include "snomote/core/config.h"

namespace snomote::sim {

struct EnuFrame::Impl {
    GeographicLib::LocalCartesian lc;
};

EnuFrame::EnuFrame(double lat0_deg, double lon0_deg, double h0_m)
    : impl_(std::make_unique<Impl>(Impl{GeographicLib::LocalCartesian(lat0_deg, lon0_deg, h0_m)})) {}
EnuFrame::~EnuFrame() = default;

void EnuFrame::toGeodetic(const Eigen::Vector3d& enu, double& lat_deg, double& lon_deg,
                          double& h_m) const {
    impl_->lc.Reverse(enu.x(), enu.y(), enu.z(), lat_deg, lon_deg, h_m);
}

Eigen::Vector3d EnuFrame::toEnu(double lat_deg, double lon_deg, double h_m) const {
    double x = 0, y = 0, z = 0;
    impl_->lc.Forward(lat_deg, lon_deg, h_m, x, y, z);
    return {x, y, z};
}

GpsParams GpsParams::fromConfig(const core::Config& cfg) {
    GpsParams p;
    p.seed = static_cast<uint64_t>(cfg.sim.seed);
    p.realistic = cfg.sim.gps_model == "realistic";
    p.rate_hz = cfg.sim.gps_rate_hz;
    p.sigma_m = cfg.sim.gps_sigma_m;
    p.bias_sd_m = cfg.sim.gps_bias_sd_m;
    p.bias_tau_s = cfg.sim.gps_bias_tau_s;
    p.uere_m = cfg.sim.gps_uere_m;
    p.dropouts_per_hour = cfg.sim.gps_dropouts_per_hour;
    p.dropout_mean_s = cfg.sim.gps_dropout_mean_s;
    p.utc_start_s = cfg.sim.utc_start_s;
    return p;
}

uint8_t nmeaChecksum(const char* body, size_t n) {
    uint8_t c = 0;
    for (size_t i = 0; i < n; ++i) c ^= static_cast<uint8_t>(body[i]);
    return c;
}

namespace {

// Appends "$<body>*HH\r\n" built from printf arguments; returns the new length.
__attribute__((format(printf, 4, 5))) size_t sentence(char* out, size_t len, size_t cap,
                                                      const char* fmt, ...) {
    if (len + 8 >= cap) return len;
    char body[200];
    va_list ap;
    va_start(ap, fmt);
    const int n = std::vsnprintf(body, sizeof body, fmt, ap);
    va_end(ap);
    if (n <= 0 || static_cast<size_t>(n) >= sizeof body) return len;
    const int w = std::snprintf(out + len, cap - len, "$%s*%02X\r\n", body,
                                nmeaChecksum(body, static_cast<size_t>(n)));
    if (w <= 0 || static_cast<size_t>(w) >= cap - len) return len;
    return len + static_cast<size_t>(w);
}

// "ddmm.mmmmm,N" / "dddmm.mmmmm,E".
void formatAngle(double deg, bool lat, char* buf, size_t cap) {
    const char hemi = lat ? (deg >= 0 ? 'N' : 'S') : (deg >= 0 ? 'E' : 'W');
    double a = std::abs(deg);
    int d = static_cast<int>(a);
    double minutes = (a - d) * 60.0;
    // Round to the written precision first so 59.999995 carries into the degrees.
    minutes = std::round(minutes * 1e5) / 1e5;
    if (minutes >= 60.0) {
        minutes -= 60.0;
        ++d;
    }
    std::snprintf(buf, cap, lat ? "%02d%08.5f,%c" : "%03d%08.5f,%c", d, minutes, hemi);
}

}  // namespace

GpsModel::GpsModel(const GpsParams& params, const EnuFrame& frame)
    : p_(params), frame_(frame), rng_state_(subSeed(params.seed, 4)) {}

size_t GpsModel::update(int64_t time_ns, const Eigen::Vector3d& true_enu, double speed_mps,
                        double course_deg, char* out, GpsRecord& rec) {
    if (time_ns < next_fix_ns_) return 0;
    const double dt = 1.0 / p_.rate_hz;
    next_fix_ns_ += static_cast<int64_t>(std::llround(1e9 * dt));
    if (next_fix_ns_ <= time_ns) next_fix_ns_ = time_ns + static_cast<int64_t>(std::llround(1e9 * dt));
    Rng rng(rng_state_);
    rng_state_ = rng.next();
    ++fixes_;

    rec = GpsRecord{};
    rec.time_ns = time_ns;
    rec.true_enu = true_enu;
    // UTC on the receiver's 1/rate grid, like a real receiver's time tags.
    rec.utc_s = static_cast<double>(p_.utc_start_s) + std::round(time_ns * 1e-9 * p_.rate_hz) / p_.rate_hz;
    bool valid = true;
    if (p_.realistic) {
        const double phi = std::exp(-dt / p_.bias_tau_s);
        const double q = p_.bias_sd_m * std::sqrt(1.0 - phi * phi);
        bias_ = phi * bias_ + Eigen::Vector3d(q * rng.normal(), q * rng.normal(), 1.5 * q * rng.normal());
        const double phd = std::exp(-dt / 120.0);
        dop_state_ = phd * dop_state_ + std::sqrt(1.0 - phd * phd) * rng.normal();
        rec.hdop = std::clamp(1.4 + 0.5 * dop_state_, 0.8, 6.0);
        rec.vdop = 1.6 * rec.hdop;
        rec.satellites = std::clamp(static_cast<int>(std::lround(9.0 - 2.0 * dop_state_)), 4, 12);
        const double sh = p_.uere_m * rec.hdop / std::sqrt(2.0), sv = p_.uere_m * rec.vdop;
        rec.error_enu = bias_ + Eigen::Vector3d(sh * rng.normal(), sh * rng.normal(), sv * rng.normal());
        rec.sigma_east_m = rec.sigma_north_m = std::sqrt(p_.bias_sd_m * p_.bias_sd_m + sh * sh);
        rec.sigma_up_m = std::sqrt(2.25 * p_.bias_sd_m * p_.bias_sd_m + sv * sv);
        if (dropout_left_s_ > 0.0) {
            dropout_left_s_ -= dt;
            valid = false;
        } else if (rng.uniform() < 1.0 - std::exp(-p_.dropouts_per_hour / 3600.0 * dt)) {
            dropout_left_s_ = -p_.dropout_mean_s * std::log(1.0 - rng.uniform()) - dt;
            valid = false;
        }
    } else {
        rec.hdop = 1.0;
        rec.vdop = 1.5;
        rec.satellites = 8;
        rec.error_enu = Eigen::Vector3d(p_.sigma_m * rng.normal(), p_.sigma_m * rng.normal(),
                                        1.5 * p_.sigma_m * rng.normal());
        rec.sigma_east_m = rec.sigma_north_m = p_.sigma_m;
        rec.sigma_up_m = 1.5 * p_.sigma_m;
    }
    rec.pdop = std::hypot(rec.hdop, rec.vdop);
    rec.valid = valid;
    frame_.toGeodetic(true_enu + rec.error_enu, rec.lat_deg, rec.lon_deg, rec.h_ellipsoid_m);

    const auto whole = static_cast<time_t>(std::floor(rec.utc_s));
    const double frac = rec.utc_s - static_cast<double>(whole);
    std::tm tm{};
    gmtime_r(&whole, &tm);
    char hms[32], date[32], lat[32], lon[32];
    std::snprintf(hms, sizeof hms, "%02d%02d%05.2f", tm.tm_hour, tm.tm_min, tm.tm_sec + frac);
    std::snprintf(date, sizeof date, "%02d%02d%02d", tm.tm_mday, tm.tm_mon + 1, tm.tm_year % 100);
    formatAngle(rec.lat_deg, true, lat, sizeof lat);
    formatAngle(rec.lon_deg, false, lon, sizeof lon);
    const size_t cap = kMaxBurst;
    size_t len = 0;
    if (valid) {
        len = sentence(out, len, cap, "GPGGA,%s,%s,%s,1,%02d,%.1f,%.1f,M,%.1f,M,,", hms, lat, lon,
                       rec.satellites, rec.hdop, rec.h_ellipsoid_m - kSimGeoidSeparationM,
                       kSimGeoidSeparationM);
        char prns[64];
        size_t pl = 0;
        for (int i = 0; i < 12; ++i) {
            const int w = i < rec.satellites ? std::snprintf(prns + pl, sizeof prns - pl, "%02d,", 2 + 3 * i)
                                             : std::snprintf(prns + pl, sizeof prns - pl, ",");
            pl += static_cast<size_t>(std::max(w, 0));
        }
        prns[pl > 0 ? pl - 1 : 0] = '\0';  // drop the trailing comma
        len = sentence(out, len, cap, "GPGSA,A,3,%s,%.1f,%.1f,%.1f", prns, rec.pdop, rec.hdop, rec.vdop);
        len = sentence(out, len, cap, "GPRMC,%s,A,%s,%s,%.2f,%.1f,%s,,,A", hms, lat, lon,
                       speed_mps * 1.943844, course_deg, date);
        const double rms = p_.realistic ? p_.uere_m : p_.sigma_m;
        len = sentence(out, len, cap, "GPGST,%s,%.1f,%.1f,%.1f,0.0,%.1f,%.1f,%.1f", hms, rms,
                       rec.sigma_north_m, rec.sigma_east_m, rec.sigma_north_m, rec.sigma_east_m,
                       rec.sigma_up_m);
    } else {
        len = sentence(out, len, cap, "GPGGA,%s,,,,,0,%02d,,,M,,M,,", hms, 0);
        len = sentence(out, len, cap, "GPGSA,A,1,,,,,,,,,,,,,,,");
        len = sentence(out, len, cap, "GPRMC,%s,V,,,,,,,%s,,,N", hms, date);
    }
    return len;
}

SimSerialPort::SimSerialPort() : ring_(64 * 1024) {}

void SimSerialPort::push(const char* data, size_t n) {
    for (size_t i = 0; i < n; ++i) {
        if (size_ == ring_.size()) {
            head_ = (head_ + 1) % ring_.size();
            --size_;
            ++dropped_;
        }
        ring_[(head_ + size_) % ring_.size()] = static_cast<uint8_t>(data[i]);
        ++size_;
    }
}

long SimSerialPort::read(uint8_t* buf, size_t size) {
    if (!open_) return -1;
    const size_t n = std::min(size, size_);
    for (size_t i = 0; i < n; ++i) buf[i] = ring_[(head_ + i) % ring_.size()];
    head_ = (head_ + n) % ring_.size();
    size_ -= n;
    return static_cast<long>(n);
}

}  // namespace snomote::sim
