#pragma once
// NMEA 0183 parser: a byte-at-a-time state machine (STYLE.md 8) that assembles GPS fixes.
//
// Any talker (GP, GN, GL, GA, BD, GB, QZ, ...) is accepted. Decoded sentences: GGA, RMC, GSA,
// GST, VTG, GLL, GNS and ZDA; every other well-formed sentence (GSV, proprietary $P..., AIS
// !..VDM, ...) is counted as unknown and ignored. A line is accepted only when its checksum
// matches (lines without one are counted and dropped unless `require_checksum` is off); bad
// lines are counted and dropped. Bytes outside sentences (binary protocols, noise), `#` comment
// lines and `\r\r\n` endings are skipped. The line buffer is bounded (kMaxSentenceBytes); a longer
// line is counted and dropped.
//
// Fixes are assembled per epoch, the set of sentences that carry one UTC time of day
// (sentences without a time, GSA and VTG, join the epoch in progress). The epoch is published
// when a sentence with another time arrives, or as soon as the sentence type that ended the
// previous epoch arrives again (the receiver's cycle is learnt, as gpsd does), so a fix is not
// held back a whole second.
//
// Fix mode follows gpsd: the last of GGA (quality 0 or no satellite = no fix, an altitude =
// 3D, else 2D) and an RMC or GLL saying "not valid" (V, or mode indicator N: no fix); without
// those, GSA's mode field, else GNS's, else a valid RMC/GLL (2D, or the previous epoch's 3D:
// the mode carries over until contradicted).
//
// Hot path: feed() never allocates, never logs and never throws.

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "snomote/msg/gps_fix.h"

namespace snomote::gps {

struct NmeaCounters {
    uint64_t bytes = 0;
    uint64_t sentences_ok = 0;   // checksum verified and decoded (GGA, RMC, GSA, ...)
    uint64_t unknown_type = 0;   // checksum verified, type not decoded (GSV, $P..., !AIVDM)
    uint64_t bad_checksum = 0;   // checksum mismatch or not two hex digits
    uint64_t no_checksum = 0;    // no '*hh' (dropped when require_checksum)
    uint64_t too_long = 0;       // longer than kMaxSentenceBytes
    uint64_t truncated = 0;      // cut short by a new '$', a control or binary byte
    uint64_t bad_fields = 0;     // checksum fine but the address or a field is malformed
    uint64_t comment_lines = 0;  // lines starting with '#'
    uint64_t junk_bytes = 0;     // bytes outside any sentence (binary protocols, noise)
    uint64_t fixes = 0;          // epochs published

    // All lines rejected (bad checksum, no checksum, too long, truncated, bad fields).
    uint64_t bad() const { return bad_checksum + no_checksum + too_long + truncated + bad_fields; }
    // All lines with a verified checksum.
    uint64_t valid() const { return sentences_ok + unknown_type; }
};

struct NmeaParserOptions {
    // User equivalent range error, 1 sigma (m): sigma = DOP x UERE when no GST is received.
    double uere_m = 5.0;
    // Drop sentences without a '*hh' checksum (NMEA 0183 makes it optional before 2.3; every
    // receiver we know sends it, and a line cut short looks just like one without).
    bool require_checksum = true;
};

class NmeaParser {
  public:
    // Longest line accepted, from '$' to the last checksum digit. NMEA 0183 allows 82 bytes
    // with CR LF; real receivers exceed it (u-blox GSV/PUBX, Septentrio, Unicore), so allow more.
    static constexpr size_t kMaxSentenceBytes = 160;
    static constexpr size_t kMaxFields = 48;

    enum class Event : uint8_t {
        None,      // byte consumed, nothing completed
        Sentence,  // a sentence was accepted (decoded or unknown); see lastSentence()
        Rejected,  // a line was dropped (counted)
    };

    explicit NmeaParser(const NmeaParserOptions& options = {});

    // Feeds one byte received at monotonic time `now_ns`. Returns what completed.
    Event feed(uint8_t byte, int64_t now_ns);
    // Feeds `size` bytes; returns the number of fixes published while doing so.
    size_t feed(const uint8_t* data, size_t size, int64_t now_ns);

    // Fixes published so far (counters().fixes) and the latest one. A fix is published once per
    // epoch, and again if more sentences of the same epoch arrive after it was published.
    const msg::GpsFix& latestFix() const { return latest_; }
    bool hasFix() const { return counters_.fixes > 0; }
    // True once after each publication (cleared by the call).
    bool takeNewFix() {
        const bool n = new_fix_;
        new_fix_ = false;
        return n;
    }

    // The epoch being assembled, including the sentence just accepted (what gpsd would
    // report after that sentence).
    const msg::GpsFix& current() const { return cur_; }
    // The text of the last accepted sentence, from '$' or '!' up to the checksum digits; valid
    // until the next feed().
    std::string_view lastSentence() const { return {line_, last_len_}; }
    // Monotonic time of the last accepted sentence (0 = none yet).
    int64_t lastSentenceNs() const { return last_sentence_ns_; }

    const NmeaCounters& counters() const { return counters_; }
    const NmeaParserOptions& options() const { return options_; }

    // Publishes the epoch in progress if it holds unpublished data, then forgets it, the learnt
    // cycle and any partial line (after the link was reopened, or at the end of a file).
    // Counters and the latest fix are kept.
    void resetStream();
    // Changes the UERE used for later sigmas (config reload).
    void setUereM(double uere_m) { options_.uere_m = uere_m; }

  private:
    enum class State : uint8_t { Idle, Comment, Body, Checksum1, Checksum2, Skip };
    // Why an epoch field was set, for the mode priority.
    enum ModeSource : uint8_t { kFromNone, kFromStatus, kFromGns, kFromGsa, kFromGga };

    Event endLine();
    Event reject(uint64_t& counter, State next);
    bool dispatch();
    bool parseGga();
    bool parseRmc();
    bool parseGsa();
    bool parseGst();
    bool parseVtg();
    bool parseGll();
    bool parseGns();
    bool parseZda();

    // Joins the sentence with time field `time_field` (may be empty) to its epoch; sets `bad`
    // when the field is malformed.
    void beginSentence(std::string_view time_field, bool& bad);
    // Starts a new epoch for time of day `tod_ms` (-1 = unknown), publishing the previous one,
    // unless it is the epoch in progress.
    void enterEpoch(int64_t tod_ms);
    void setDate(int year, int month, int day);
    void setPosition(double lat_deg, double lon_deg);
    void publish();
    void finishSentence(uint32_t type);
    void setMode(int mode, ModeSource source);
    void updateSigma();

    std::string_view field(size_t i) const;

    NmeaParserOptions options_;
    NmeaCounters counters_;
    State state_ = State::Idle;
    char line_[kMaxSentenceBytes + 1] = {};
    size_t len_ = 0;
    size_t body_len_ = 0;  // up to '*' (or the end of a line without checksum)
    size_t last_len_ = 0;
    bool at_line_start_ = true;
    uint8_t sum_ = 0;  // running XOR of the body
    uint8_t given_sum_ = 0;
    bool has_sum_ = false;
    uint16_t field_start_[kMaxFields] = {};
    size_t nfields_ = 0;
    int64_t now_ns_ = 0;
    int64_t last_sentence_ns_ = 0;

    // Epoch assembly.
    msg::GpsFix cur_;
    msg::GpsFix latest_;
    bool new_fix_ = false;
    bool epoch_open_ = false;   // cur_ holds data not yet published
    bool epoch_dirty_ = false;  // cur_ changed since it was last published
    bool epoch_published_ = false;
    int64_t epoch_tod_ms_ = -1;
    uint32_t epoch_last_type_ = 0;  // type of the last sentence of the epoch in progress
    int last_type_count_ = 0;       // how often it came in a row
    uint32_t cycle_end_type_ = 0;   // learnt type that ends the receiver's cycle...
    int cycle_end_count_ = 0;       // ...after this many in a row (GNGSA x4)
    ModeSource mode_source_ = kFromNone;
    int gsa_sats_ = 0;
    bool gga_sats_ = false;
    int32_t last_days_ = -1;        // last date received (RMC or ZDA)
    int64_t last_days_tod_ms_ = 0;  // time of day it was received with
};

// Days since 1970-01-01 of a proleptic Gregorian date (no validation).
int32_t daysFromCivil(int year, int month, int day);

}  // namespace snomote::gps
