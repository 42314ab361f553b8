#include "snomote/gps/nmea_parser.h"

#include <charconv>
#include <cmath>
#include <cstring>

namespace snomote::gps {
namespace {

constexpr double kKnotToMps = 1852.0 / 3600.0;
constexpr double kKmhToMps = 1.0 / 3.6;
constexpr int64_t kDayMs = 86'400'000;

// The three letters of a sentence type as a number (s.size() >= 3).
constexpr uint32_t code3(std::string_view s) {
    return (static_cast<uint32_t>(static_cast<uint8_t>(s[0])) << 16) |
           (static_cast<uint32_t>(static_cast<uint8_t>(s[1])) << 8) |
           static_cast<uint32_t>(static_cast<uint8_t>(s[2]));
}
constexpr uint32_t kGga = code3("GGA"), kRmc = code3("RMC"), kGsa = code3("GSA"),
                   kGst = code3("GST"), kVtg = code3("VTG"), kGll = code3("GLL"),
                   kGns = code3("GNS"), kZda = code3("ZDA");

int hexValue(uint8_t c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    return -1;
}

bool parseDouble(std::string_view s, double& out) {
    if (s.empty()) return false;
    const char* b = s.data();
    const char* e = b + s.size();
    if (*b == '+') ++b;  // from_chars rejects a leading '+', some receivers send one
    double v = 0.0;
    const auto r = std::from_chars(b, e, v);
    if (r.ec != std::errc() || r.ptr != e || !std::isfinite(v)) return false;
    out = v;
    return true;
}

bool parseInt(std::string_view s, int& out) {
    if (s.empty()) return false;
    int v = 0;
    const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
    if (r.ec != std::errc() || r.ptr != s.data() + s.size()) return false;
    out = v;
    return true;
}

bool twoDigits(const char* p, int& out) {
    if (p[0] < '0' || p[0] > '9' || p[1] < '0' || p[1] > '9') return false;
    out = (p[0] - '0') * 10 + (p[1] - '0');
    return true;
}

// "hhmmss[.s...]" to milliseconds of the day.
bool parseTimeOfDay(std::string_view s, int64_t& tod_ms) {
    if (s.size() < 6) return false;
    int hh = 0, mm = 0, ss = 0;
    if (!twoDigits(s.data(), hh) || !twoDigits(s.data() + 2, mm) || !twoDigits(s.data() + 4, ss))
        return false;
    if (hh > 23 || mm > 59 || ss > 60) return false;
    double frac = 0.0;
    if (s.size() > 6) {
        if (s[6] != '.') return false;
        if (s.size() > 7 && !parseDouble(s.substr(6), frac)) return false;
        if (s.size() > 7 && (s[7] < '0' || s[7] > '9')) return false;
    }
    tod_ms = ((hh * 60 + mm) * 60 + ss) * int64_t{1000} + std::llround(frac * 1000.0);
    return true;
}

// "ddmm.mmm" / "dddmm.mmm" with hemisphere to signed degrees.
bool parseAngle(std::string_view value, std::string_view hemi, double max_deg, double& out) {
    double v = 0.0;
    if (!parseDouble(value, v) || v < 0.0 || hemi.size() != 1) return false;
    const double deg = std::floor(v / 100.0);
    const double min = v - deg * 100.0;
    if (min >= 60.0) return false;
    double a = deg + min / 60.0;
    if (a > max_deg) return false;
    switch (hemi[0]) {
        case 'N':
        case 'E':
            break;
        case 'S':
        case 'W':
            a = -a;
            break;
        default:
            return false;
    }
    out = a;
    return true;
}

}  // namespace

int32_t daysFromCivil(int year, int month, int day) {
    // Proleptic Gregorian calendar, eras of 400 years (146097 days) starting on 1 March.
    year -= month <= 2 ? 1 : 0;
    const int era = (year >= 0 ? year : year - 399) / 400;
    const int yoe = year - era * 400;
    const int doy = (153 * (month + (month > 2 ? -3 : 9)) + 2) / 5 + day - 1;
    const int doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    return era * 146097 + doe - 719468;
}

NmeaParser::NmeaParser(const NmeaParserOptions& options) : options_(options) {}

void NmeaParser::resetStream() {
    state_ = State::Idle;
    len_ = 0;
    if (epoch_open_ && epoch_dirty_ && cur_.has_time) publish();
    epoch_open_ = false;
    epoch_dirty_ = false;
    epoch_tod_ms_ = -1;
    epoch_last_type_ = 0;
    cycle_end_type_ = 0;
}

size_t NmeaParser::feed(const uint8_t* data, size_t size, int64_t now_ns) {
    const uint64_t before = counters_.fixes;
    for (size_t i = 0; i < size; ++i) feed(data[i], now_ns);
    return static_cast<size_t>(counters_.fixes - before);
}

NmeaParser::Event NmeaParser::reject(uint64_t& counter, State next) {
    ++counter;
    state_ = next;
    len_ = 0;
    return Event::Rejected;
}

NmeaParser::Event NmeaParser::feed(uint8_t c, int64_t now_ns) {
    ++counters_.bytes;
    const bool line_start = at_line_start_;
    at_line_start_ = c == '\n' || c == '\r';
    Event ev = Event::None;
    switch (state_) {
        case State::Idle:
            if (c == '$' || c == '!') break;  // start below
            if (c == '#' && line_start) {
                state_ = State::Comment;
            } else if (c != '\r' && c != '\n') {
                ++counters_.junk_bytes;
            }
            return Event::None;
        case State::Comment:
            if (c == '\n' || c == '\r') {
                ++counters_.comment_lines;
                state_ = State::Idle;
            }
            return Event::None;
        case State::Skip:
            if (c == '$' || c == '!') break;
            if (c == '\n' || c == '\r') state_ = State::Idle;
            return Event::None;
        case State::Body:
            if (c == '*') {
                if (len_ >= kMaxSentenceBytes - 2) return reject(counters_.too_long, State::Skip);
                body_len_ = len_;
                line_[len_++] = '*';
                state_ = State::Checksum1;
                return Event::None;
            }
            if (c == '\r' || c == '\n') {
                body_len_ = len_;
                if (options_.require_checksum) return reject(counters_.no_checksum, State::Idle);
                now_ns_ = now_ns;
                return endLine();
            }
            if (c == '$' || c == '!') {
                ++counters_.truncated;
                ev = Event::Rejected;
                break;  // a new sentence starts here
            }
            if (c < 0x20 || c > 0x7e) {
                ++counters_.junk_bytes;
                return reject(counters_.truncated, State::Idle);
            }
            if (len_ >= kMaxSentenceBytes - 3) return reject(counters_.too_long, State::Skip);
            if (c == ',') {
                if (nfields_ >= kMaxFields) return reject(counters_.too_long, State::Skip);
                field_start_[nfields_++] = static_cast<uint16_t>(len_ + 1);
            }
            line_[len_++] = static_cast<char>(c);
            sum_ ^= c;
            return Event::None;
        case State::Checksum1:
        case State::Checksum2: {
            const int h = hexValue(c);
            if (h < 0) {
                if (c == '$' || c == '!') {
                    ++counters_.bad_checksum;
                    ev = Event::Rejected;
                    break;
                }
                // A line without its digits is as bad as a wrong checksum.
                return reject(counters_.bad_checksum,
                              c == '\r' || c == '\n' ? State::Idle : State::Skip);
            }
            line_[len_++] = static_cast<char>(c);
            if (state_ == State::Checksum1) {
                given_sum_ = static_cast<uint8_t>(h << 4);
                state_ = State::Checksum2;
                return Event::None;
            }
            given_sum_ = static_cast<uint8_t>(given_sum_ | h);
            // Complete now rather than at CR LF: one less dependency on line endings.
            state_ = State::Idle;
            if (given_sum_ != sum_) return reject(counters_.bad_checksum, State::Idle);
            now_ns_ = now_ns;
            return endLine();
        }
    }
    // Start of a sentence ('$' or '!').
    line_[0] = static_cast<char>(c);
    len_ = 1;
    sum_ = 0;
    nfields_ = 1;
    field_start_[0] = 1;
    state_ = State::Body;
    return ev;
}

std::string_view NmeaParser::field(size_t i) const {
    if (i >= nfields_) return {};
    const size_t b = field_start_[i];
    const size_t e = i + 1 < nfields_ ? field_start_[i + 1] - 1u : body_len_;
    return {line_ + b, e - b};
}

NmeaParser::Event NmeaParser::endLine() {
    state_ = State::Idle;
    const size_t len = len_;
    len_ = 0;
    line_[len] = '\0';
    if (!dispatch()) {
        ++counters_.bad_fields;
        return Event::Rejected;
    }
    last_len_ = len;
    last_sentence_ns_ = now_ns_;
    return Event::Sentence;
}

bool NmeaParser::dispatch() {
    const std::string_view addr = field(0);
    uint32_t type = 0;
    bool known = false;
    // An address is upper-case letters and digits ("GPGGA", "PGRME", "AIVDM"); anything else is
    // a corrupted header that happens to carry a matching checksum.
    if (addr.size() < 2) return false;
    for (char c : addr)
        if (!((c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9'))) return false;
    if (line_[0] == '$' && addr.size() == 5 && addr[0] != 'P') {
        type = code3(addr.substr(2));
        known = type == kGga || type == kRmc || type == kGsa || type == kGst || type == kVtg ||
                type == kGll || type == kGns || type == kZda;
    } else if (addr.size() >= 3) {
        // Proprietary ($Pmmm...) and encapsulated (!AIVDM) sentences: only the cycle learns them.
        type = code3(addr) | 0x8000'0000u;
    }
    if (!known) {
        ++counters_.unknown_type;
        if (epoch_open_) {
            last_type_count_ = type == epoch_last_type_ ? last_type_count_ + 1 : 1;
            epoch_last_type_ = type;
            if (type == cycle_end_type_ && last_type_count_ == cycle_end_count_ && epoch_dirty_ &&
                cur_.has_time && !epoch_published_)
                publish();
        }
        return true;
    }
    bool ok = false;
    if (type == kGga)
        ok = parseGga();
    else if (type == kRmc)
        ok = parseRmc();
    else if (type == kGsa)
        ok = parseGsa();
    else if (type == kGst)
        ok = parseGst();
    else if (type == kVtg)
        ok = parseVtg();
    else if (type == kGll)
        ok = parseGll();
    else if (type == kGns)
        ok = parseGns();
    else
        ok = parseZda();
    if (!ok) return false;
    ++counters_.sentences_ok;
    finishSentence(type);
    return true;
}

void NmeaParser::beginSentence(std::string_view time_field, bool& bad) {
    bad = false;
    if (time_field.empty()) {
        if (!epoch_open_) enterEpoch(-1);
        return;
    }
    int64_t tod_ms = 0;
    if (!parseTimeOfDay(time_field, tod_ms)) {
        bad = true;
        return;
    }
    enterEpoch(tod_ms);
}

void NmeaParser::enterEpoch(int64_t tod_ms) {
    if (epoch_open_ && tod_ms == epoch_tod_ms_) return;
    if (epoch_open_ && tod_ms < 0) return;  // an untimed sentence joins the epoch in progress
    if (epoch_open_) {
        if (epoch_dirty_ && cur_.has_time) publish();
        if (cur_.has_time && epoch_last_type_ != 0) {
            cycle_end_type_ = epoch_last_type_;
            cycle_end_count_ = last_type_count_;
        }
    }
    // The mode carries over (as in gpsd) until a sentence of the new epoch says otherwise; a
    // valid RMC or GLL alone then does not turn a 3D fix into 2D.
    const int carried_mode = cur_.mode;
    cur_ = msg::GpsFix{};
    cur_.mode = carried_mode;
    epoch_open_ = true;
    epoch_dirty_ = false;
    epoch_published_ = false;
    epoch_tod_ms_ = tod_ms;
    epoch_last_type_ = 0;
    last_type_count_ = 0;
    mode_source_ = kFromNone;
    gsa_sats_ = 0;
    gga_sats_ = false;
    if (tod_ms < 0) return;
    cur_.has_time = true;
    cur_.utc_time_of_day_s = static_cast<double>(tod_ms) / 1000.0;
    if (last_days_ >= 0) {
        // Carry the last date forward, across midnight when the time of day wrapped.
        if (last_days_tod_ms_ - tod_ms > kDayMs / 2) {
            ++last_days_;
            last_days_tod_ms_ = tod_ms;
        }
        cur_.utc_days = last_days_;
    }
}

void NmeaParser::setDate(int year, int month, int day) {
    last_days_ = daysFromCivil(year, month, day);
    last_days_tod_ms_ = epoch_tod_ms_ < 0 ? 0 : epoch_tod_ms_;
    cur_.utc_days = last_days_;
}

void NmeaParser::finishSentence(uint32_t type) {
    last_type_count_ = type == epoch_last_type_ ? last_type_count_ + 1 : 1;
    epoch_last_type_ = type;
    epoch_dirty_ = true;
    cur_.receive_time_ns = now_ns_;
    updateSigma();
    if (type == cycle_end_type_ && last_type_count_ == cycle_end_count_ && cur_.has_time &&
        !epoch_published_)
        publish();
}

void NmeaParser::publish() {
    latest_ = cur_;
    ++counters_.fixes;
    new_fix_ = true;
    epoch_dirty_ = false;
    epoch_published_ = true;
}

void NmeaParser::setMode(int mode, ModeSource source) {
    // "Data not valid" overrides everything before it in the epoch, and a later GGA overrides it.
    if (source == kFromStatus && mode <= 1) source = kFromGga;
    if (source < mode_source_) return;
    if (source == kFromStatus && mode == 2 && cur_.mode == 3) {
        mode_source_ = source;
        return;
    }
    mode_source_ = source;
    cur_.mode = mode;
}

void NmeaParser::updateSigma() {
    if (cur_.sigma_from_gst) return;
    // HDOP x UERE is the horizontal RMS radius (DRMS); split it equally between the axes.
    if (cur_.hdop > 0.0)
        cur_.sigma_east_m = cur_.sigma_north_m = cur_.hdop * options_.uere_m / std::sqrt(2.0);
    if (cur_.vdop > 0.0) cur_.sigma_up_m = cur_.vdop * options_.uere_m;
}

void NmeaParser::setPosition(double lat_deg, double lon_deg) {
    cur_.lat_deg = lat_deg;
    cur_.lon_deg = lon_deg;
    cur_.has_position = true;
}

// $--GGA,hhmmss.ss,llll.ll,a,yyyyy.yy,a,q,nn,hdop,alt,M,sep,M,age,station
bool NmeaParser::parseGga() {
    bool bad = false;
    beginSentence(field(1), bad);
    if (bad) return false;
    int quality = 0;
    if (!field(6).empty() && !parseInt(field(6), quality)) return false;
    cur_.quality = quality;
    int sats = -1;
    if (parseInt(field(7), sats) && sats >= 0) {
        cur_.satellites = sats;
        gga_sats_ = true;
    } else {
        sats = -1;
    }
    double hdop = 0.0;
    if (parseDouble(field(8), hdop) && hdop > 0.0) cur_.hdop = hdop;
    // No fix: quality 0 ("invalid") or, as gpsd has it, no satellite used.
    if (quality == 0 || sats == 0) {
        setMode(1, kFromGga);
        return true;
    }
    double lat = 0.0, lon = 0.0;
    if (!parseAngle(field(2), field(3), 90.0, lat) || !parseAngle(field(4), field(5), 180.0, lon)) {
        // A fix without a position: seen while receivers start up; treat as no fix.
        setMode(1, kFromGga);
        return true;
    }
    setPosition(lat, lon);
    double alt = 0.0;
    if (parseDouble(field(9), alt)) {
        cur_.has_alt = true;
        cur_.alt_m = alt;
    }
    // SiRF chips before 2.2 leave the altitude empty with a 2D fix (gpsd's rule).
    setMode(cur_.has_alt ? 3 : 2, kFromGga);
    double sep = 0.0;
    if (parseDouble(field(11), sep)) cur_.geoid_sep_m = sep;
    return true;
}

// $--RMC,hhmmss.ss,A,llll.ll,a,yyyyy.yy,a,speed_kn,course,ddmmyy,magvar,E,mode[,navstatus]
bool NmeaParser::parseRmc() {
    bool bad = false;
    beginSentence(field(1), bad);
    if (bad) return false;
    const std::string_view date = field(9);
    if (date.size() == 6) {
        int dd = 0, mm = 0, yy = 0;
        if (!twoDigits(date.data(), dd) || !twoDigits(date.data() + 2, mm) ||
            !twoDigits(date.data() + 4, yy))
            return false;
        // Two-digit year: NMEA receivers appeared in the 1980s.
        if (dd >= 1 && dd <= 31 && mm >= 1 && mm <= 12)
            setDate(yy < 80 ? 2000 + yy : 1900 + yy, mm, dd);
    }
    const std::string_view status = field(2);
    const std::string_view mode_ind = field(12);
    const bool valid = status == "A" && !(mode_ind.size() == 1 && mode_ind[0] == 'N');
    if (!valid) {
        setMode(1, kFromStatus);
        return true;
    }
    double lat = 0.0, lon = 0.0;
    if (!parseAngle(field(3), field(4), 90.0, lat) || !parseAngle(field(5), field(6), 180.0, lon)) {
        setMode(1, kFromStatus);
        return true;
    }
    setPosition(lat, lon);
    setMode(2, kFromStatus);
    double speed_kn = 0.0;
    if (parseDouble(field(7), speed_kn)) {
        cur_.has_velocity = true;
        cur_.speed_mps = speed_kn * kKnotToMps;
    }
    double course = 0.0;
    if (parseDouble(field(8), course)) {
        cur_.course_deg = course;
        cur_.has_course = true;
    }
    return true;
}

// $--GSA,A,m,prn x12,pdop,hdop,vdop[,system]
bool NmeaParser::parseGsa() {
    bool bad = false;
    beginSentence({}, bad);
    int mode = 0;
    if (parseInt(field(2), mode) && mode >= 1 && mode <= 3) setMode(mode, kFromGsa);
    int used = 0;
    for (size_t i = 3; i <= 14; ++i) used += field(i).empty() ? 0 : 1;
    gsa_sats_ += used;
    if (!gga_sats_) cur_.satellites = gsa_sats_;
    double v = 0.0;
    if (parseDouble(field(15), v) && v > 0.0) cur_.pdop = v;
    if (parseDouble(field(16), v) && v > 0.0) cur_.hdop = v;
    if (parseDouble(field(17), v) && v > 0.0) cur_.vdop = v;
    return true;
}

// $--GST,hhmmss.ss,rms,major,minor,orient,sigma_lat,sigma_lon,sigma_alt
bool NmeaParser::parseGst() {
    bool bad = false;
    beginSentence(field(1), bad);
    if (bad) return false;
    double lat_m = 0.0, lon_m = 0.0;
    if (parseDouble(field(6), lat_m) && parseDouble(field(7), lon_m) && lat_m >= 0.0 &&
        lon_m >= 0.0) {
        cur_.sigma_north_m = lat_m;
        cur_.sigma_east_m = lon_m;
        cur_.sigma_from_gst = true;
        double alt_m = 0.0;
        if (parseDouble(field(8), alt_m) && alt_m >= 0.0)
            cur_.sigma_up_m = alt_m;
        else if (cur_.vdop > 0.0)
            cur_.sigma_up_m = cur_.vdop * options_.uere_m;
    }
    return true;
}

// $--VTG,course,T,course_mag,M,speed_kn,N,speed_kmh,K[,mode]; before NMEA 2.3 some receivers
// sent $--VTG,course,course_mag,speed_kn,speed_kmh.
bool NmeaParser::parseVtg() {
    bool bad = false;
    beginSentence({}, bad);
    const bool tagged = field(2) == "T";
    const std::string_view mode_ind = field(9);
    if (tagged && mode_ind.size() == 1 && mode_ind[0] == 'N') return true;
    double course = 0.0;
    if (parseDouble(field(1), course)) {
        cur_.course_deg = course;
        cur_.has_course = true;
    }
    double v = 0.0;
    if (parseDouble(field(tagged ? 5 : 3), v)) {
        cur_.has_velocity = true;
        cur_.speed_mps = v * kKnotToMps;
    } else if (parseDouble(field(tagged ? 7 : 4), v)) {
        cur_.has_velocity = true;
        cur_.speed_mps = v * kKmhToMps;
    }
    return true;
}

// $--GLL,llll.ll,a,yyyyy.yy,a,hhmmss.ss,A[,mode]
bool NmeaParser::parseGll() {
    bool bad = false;
    beginSentence(field(5), bad);
    if (bad) return false;
    const std::string_view mode_ind = field(7);
    const bool valid = field(6) == "A" && !(mode_ind.size() == 1 && mode_ind[0] == 'N');
    double lat = 0.0, lon = 0.0;
    if (!valid || !parseAngle(field(1), field(2), 90.0, lat) ||
        !parseAngle(field(3), field(4), 180.0, lon)) {
        setMode(1, kFromStatus);
        return true;
    }
    setPosition(lat, lon);
    setMode(2, kFromStatus);
    return true;
}

// $--GNS,hhmmss.ss,llll.ll,a,yyyyy.yy,a,modes,nn,hdop,alt,sep,age,station[,navstatus]
bool NmeaParser::parseGns() {
    bool bad = false;
    beginSentence(field(1), bad);
    if (bad) return false;
    const std::string_view modes = field(6);
    bool valid = false;
    for (char m : modes) valid = valid || m != 'N';
    double lat = 0.0, lon = 0.0;
    if (!valid || !parseAngle(field(2), field(3), 90.0, lat) ||
        !parseAngle(field(4), field(5), 180.0, lon)) {
        setMode(1, kFromGns);
        return true;
    }
    setPosition(lat, lon);
    int sats = 0;
    if (parseInt(field(7), sats) && sats >= 0 && !gga_sats_) cur_.satellites = sats;
    double v = 0.0;
    if (parseDouble(field(8), v) && v > 0.0) cur_.hdop = v;
    if (parseDouble(field(9), v)) {
        cur_.has_alt = true;
        cur_.alt_m = v;
        setMode(3, kFromGns);
    } else {
        setMode(2, kFromGns);
    }
    if (parseDouble(field(10), v)) cur_.geoid_sep_m = v;
    return true;
}

// $--ZDA,hhmmss.ss,dd,mm,yyyy,zone_h,zone_m
bool NmeaParser::parseZda() {
    bool bad = false;
    beginSentence(field(1), bad);
    if (bad) return false;
    int dd = 0, mm = 0, yyyy = 0;
    if (field(2).empty() && field(3).empty() && field(4).empty()) return true;  // no date yet
    if (!parseInt(field(2), dd) || !parseInt(field(3), mm) || !parseInt(field(4), yyyy))
        return false;
    if (dd < 1 || dd > 31 || mm < 1 || mm > 12 || yyyy < 1980 || yyyy > 2200) return false;
    if (cur_.has_time) setDate(yyyy, mm, dd);
    return true;
}

}  // namespace snomote::gps
