#pragma once
// Formats text into a caller's fixed buffer: no heap, no locale (std::to_chars), so a row is
// the same bytes on every machine. Private to snomote::record.

#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

namespace snomote::record {

class TextWriter {
  public:
    TextWriter(char* buf, size_t capacity) : buf_(buf), cap_(capacity) {}
    void put(char c) {
        if (len_ < cap_)
            buf_[len_++] = c;
        else
            overflow_ = true;
    }
    void put(const char* s, size_t n) {
        if (cap_ - len_ < n) {
            overflow_ = true;
            return;
        }
        std::memcpy(buf_ + len_, s, n);
        len_ += n;
    }
    void put(const char* s) { put(s, std::strlen(s)); }
    void putInt(int64_t v) {
        auto r = std::to_chars(buf_ + len_, buf_ + cap_, v);
        if (r.ec != std::errc())
            overflow_ = true;
        else
            len_ = static_cast<size_t>(r.ptr - buf_);
    }
    // Fixed notation with `precision` decimals; NaN and infinities write nothing (an empty
    // CSV field), or `null_text` if given (JSON wants null).
    void putDouble(double v, int precision, const char* null_text = nullptr) {
        if (!std::isfinite(v)) {
            if (null_text) put(null_text);
            return;
        }
        if (v == 0.0) v = 0.0;  // no "-0.000"
        auto r = std::to_chars(buf_ + len_, buf_ + cap_, v, std::chars_format::fixed, precision);
        if (r.ec != std::errc())
            overflow_ = true;
        else
            len_ = static_cast<size_t>(r.ptr - buf_);
    }
    size_t size() const { return len_; }
    bool overflowed() const { return overflow_; }
    const char* data() const { return buf_; }

  private:
    char* buf_;
    size_t cap_;
    size_t len_ = 0;
    bool overflow_ = false;
};

}  // namespace snomote::record
