#include "snomote/gps/gps_receiver.h"

#include <algorithm>
#include <limits>

#include "snomote/core/config.h"
#include "snomote/core/log.h"
#include "snomote/gps/termios_serial_port.h"

namespace snomote::gps {

GpsReceiver::GpsReceiver(std::unique_ptr<hal::SerialPort> port, const GpsReceiverOptions& options)
    : port_(std::move(port)), options_(options), parser_(options.parser) {}

GpsReceiverOptions GpsReceiver::optionsFromConfig(const core::Config& cfg) {
    GpsReceiverOptions o;
    o.parser.uere_m = cfg.gps.uere_m;
    o.parser.require_checksum = cfg.gps.require_checksum;
    o.lost_timeout_s = cfg.gps.lost_timeout_s;
    o.max_read_bytes_per_tick = static_cast<size_t>(cfg.gps.max_read_bytes_per_tick);
    return o;
}

std::unique_ptr<GpsReceiver> GpsReceiver::fromConfig(const core::Config& cfg, core::Clock* clock) {
    TermiosSerialPortOptions p;
    p.device = cfg.gps.device;
    p.baud = static_cast<int>(cfg.gps.baud);
    p.reopen_initial_s = cfg.gps.reopen_initial_s;
    p.reopen_max_s = std::max(cfg.gps.reopen_max_s, cfg.gps.reopen_initial_s);
    if (TermiosSerialPort::baudConstant(p.baud) == 0) {
        SNOMOTE_ERROR("gps", "gps.baud = %d is not a standard termios rate", p.baud);
        return nullptr;
    }
    return std::make_unique<GpsReceiver>(std::make_unique<TermiosSerialPort>(p, clock),
                                         optionsFromConfig(cfg));
}

void GpsReceiver::applyReload(const core::Config& cfg) {
    options_.parser.uere_m = cfg.gps.uere_m;
    options_.lost_timeout_s = cfg.gps.lost_timeout_s;
    parser_.setUereM(cfg.gps.uere_m);
}

size_t GpsReceiver::poll(int64_t now_ns) {
    ++counters_.polls;
    if (first_poll_ns_ < 0) first_poll_ns_ = now_ns;
    const uint64_t fixes_before = parser_.counters().fixes;
    size_t budget = options_.max_read_bytes_per_tick;
    while (budget > 0) {
        const long n = port_->read(buf_, std::min(sizeof buf_, budget));
        if (n < 0) {
            if (!was_down_) parser_.resetStream();  // never splice two connections' bytes
            was_down_ = true;
            ++counters_.link_down_polls;
            break;
        }
        if (was_down_) {
            was_down_ = false;
            ++counters_.reconnects;
        }
        if (n == 0) break;
        const auto got = static_cast<size_t>(n);
        counters_.bytes += got;
        parser_.feed(buf_, got, now_ns);
        budget -= std::min(budget, got);
    }
    const bool is_lost = lost(now_ns);
    if (is_lost && !was_lost_) {
        ++counters_.lost_events;
        SNOMOTE_WARN("gps", "GPS lost: no valid NMEA sentence for %.1f s", options_.lost_timeout_s);
    } else if (!is_lost && was_lost_) {
        SNOMOTE_INFO("gps", "GPS back");
    }
    was_lost_ = is_lost;
    return static_cast<size_t>(parser_.counters().fixes - fixes_before);
}

double GpsReceiver::fixAgeS(int64_t now_ns) const {
    if (!parser_.hasFix()) return std::numeric_limits<double>::infinity();
    return static_cast<double>(now_ns - parser_.latestFix().receive_time_ns) * 1e-9;
}

bool GpsReceiver::lost(int64_t now_ns) const {
    const int64_t last = parser_.counters().valid() > 0 ? parser_.lastSentenceNs() : first_poll_ns_;
    if (last < 0) return true;
    return static_cast<double>(now_ns - last) * 1e-9 > options_.lost_timeout_s;
}

}  // namespace snomote::gps
