#pragma once
// The GPS receiver as the daemon owns it: a serial port, the NMEA parser and "GPS lost".
//
//   auto gps = gps::GpsReceiver::fromConfig(cfg);   // start-up, may allocate
//   gps->poll(now_ns);                              // every tick: never blocks, no allocation
//   if (gps->hasFix()) use(gps->latestFix());
//   if (gps->lost(now_ns)) react();
//
// poll() reads what the port has (at most max_read_bytes_per_tick), feeds the parser and
// returns. The port reopens itself after a hang-up (TermiosSerialPort); the receiver then drops
// the partial line and epoch so that bytes from two connections are never mixed.

#include <cstdint>
#include <memory>

#include "snomote/gps/nmea_parser.h"
#include "snomote/hal/serial.h"
#include "snomote/msg/gps_fix.h"

namespace snomote::core {
struct Config;
class Clock;
}  // namespace snomote::core

namespace snomote::gps {

struct GpsReceiverOptions {
    NmeaParserOptions parser;
    double lost_timeout_s = 3.0;
    size_t max_read_bytes_per_tick = 4096;
};

struct GpsReceiverCounters {
    uint64_t polls = 0;
    uint64_t bytes = 0;
    uint64_t link_down_polls = 0;  // polls that found the port closed
    uint64_t reconnects = 0;       // the port came back after being down
    uint64_t lost_events = 0;      // transitions to "GPS lost"
};

class GpsReceiver {
  public:
    // Owns `port`.
    GpsReceiver(std::unique_ptr<hal::SerialPort> port, const GpsReceiverOptions& options);

    // A receiver on a TermiosSerialPort for cfg.gps (device, baud, back-off, UERE, timeouts),
    // or null (with a logged error) when cfg.gps.baud is not a termios rate. It does not look
    // at cfg.gps.enabled: the daemon decides whether to build one. The port opens on the first
    // poll(), so a missing device is not an error here. `clock` (borrowed, may be null for
    // CLOCK_MONOTONIC) times the port's back-off.
    static std::unique_ptr<GpsReceiver> fromConfig(const core::Config& cfg,
                                                   core::Clock* clock = nullptr);
    // The options cfg.gps describes.
    static GpsReceiverOptions optionsFromConfig(const core::Config& cfg);

    // Reads and parses what has arrived. `now_ns` is monotonic time. Returns the number of
    // fixes published during the call. Hot path: no blocking, allocation or per-call logging.
    size_t poll(int64_t now_ns);

    bool hasFix() const { return parser_.hasFix(); }
    // The latest published fix (meaningful when hasFix()).
    const msg::GpsFix& latestFix() const { return parser_.latestFix(); }
    // Age of the latest fix at `now_ns` (s); infinity when there is none.
    double fixAgeS(int64_t now_ns) const;
    // True when no valid sentence arrived for lost_timeout_s (counted from the first poll when
    // none ever arrived).
    bool lost(int64_t now_ns) const;

    // Applies the reloadable keys (gps.uere_m, gps.lost_timeout_s) of a reloaded config.
    void applyReload(const core::Config& cfg);

    const NmeaCounters& parserCounters() const { return parser_.counters(); }
    const GpsReceiverCounters& counters() const { return counters_; }
    const NmeaParser& parser() const { return parser_; }
    hal::SerialPort& port() { return *port_; }

  private:
    std::unique_ptr<hal::SerialPort> port_;
    GpsReceiverOptions options_;
    NmeaParser parser_;
    GpsReceiverCounters counters_;
    uint8_t buf_[512] = {};
    int64_t first_poll_ns_ = -1;
    bool was_down_ = false;
    bool was_lost_ = false;
};

}  // namespace snomote::gps
