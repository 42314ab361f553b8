#pragma once
// MJPEG over HTTP, as the rover's Axis network camera serves it: an HTTP response of type
// multipart/x-mixed-replace whose parts are JPEG images.
//
// MjpegStreamParser takes the response bytes as they arrive (any split) and hands out each
// complete JPEG part; MjpegHttpCamera owns a non-blocking socket, feeds the parser from grab(),
// decodes the newest part and reconnects with back-off after a dropped stream.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "snomote/hal/camera.h"

namespace snomote::core {
class Clock;
}

namespace snomote::capture {

class MjpegStreamParser {
  public:
    // `max_part_bytes`: the largest JPEG accepted (the buffer is allocated once, here).
    explicit MjpegStreamParser(size_t max_part_bytes);

    // Starts a new response (after a reconnect).
    void reset();

    // Consumes bytes. Returns false when the stream is unusable (not HTTP 200, not multipart,
    // no boundary); the caller should drop the connection. A part larger than max_part_bytes
    // is skipped and counted.
    bool feed(const uint8_t* data, size_t n);

    // Complete parts since the last takePart(); the newest one is kept.
    bool hasPart() const { return part_ready_; }
    // The newest complete part (valid until the next feed()); clears hasPart().
    const std::vector<uint8_t>& takePart();
    uint64_t partsComplete() const { return parts_; }
    uint64_t partsOversized() const { return oversized_; }
    // Parts completed but replaced by a newer one before takePart().
    uint64_t partsOverwritten() const { return overwritten_; }
    const std::string& error() const { return error_; }

  private:
    enum class State { StatusLine, Headers, Boundary, PartHeaders, Body, Failed };
    bool step();  // one parse step on buf_; false when more bytes are needed
    bool takeLine(std::string& line);
    void finishPart(const uint8_t* data, size_t n);

    size_t max_part_;
    State state_ = State::StatusLine;
    std::vector<uint8_t> buf_;   // unparsed bytes, bounded
    size_t pos_ = 0;             // parse position in buf_
    std::vector<uint8_t> part_;  // the newest complete part
    bool part_ready_ = false;
    std::string boundary_;  // "--" + boundary
    std::string line_;
    int64_t content_length_ = -1;
    bool skipping_ = false;  // inside an oversized part
    uint64_t parts_ = 0;
    uint64_t oversized_ = 0;
    uint64_t overwritten_ = 0;
    std::string error_;
};

struct MjpegHttpOptions {
    std::string url;          // http://[user:password@]host[:port]/path
    cv::Size size{640, 480};  // delivered frame size (resized with INTER_AREA)
    size_t max_part_bytes = 2 * 1024 * 1024;
    double reconnect_min_s = 0.5;  // back-off after a failure, doubling up to the max
    double reconnect_max_s = 10.0;
};

class MjpegHttpCamera final : public hal::Camera {
  public:
    // Checks the URL and allocates; does not connect yet (grab() does, without blocking).
    // Returns nullptr with `error` set on a bad URL or options.
    static std::unique_ptr<MjpegHttpCamera> open(const MjpegHttpOptions& options,
                                                 core::Clock& clock, std::string& error);
    ~MjpegHttpCamera() override;
    MjpegHttpCamera(const MjpegHttpCamera&) = delete;
    MjpegHttpCamera& operator=(const MjpegHttpCamera&) = delete;

    // hal::Camera: pumps the socket without blocking; on a new complete JPEG decodes the
    // newest one into `gray` (CV_8UC1, the configured size) with its arrival time. Older parts
    // that arrived in the same call count as dropped; a corrupt JPEG counts as dropped and
    // corrupt. A closed or failed connection is reopened with back-off.
    bool grab(cv::Mat& gray, int64_t& capture_time_ns) override;
    uint64_t framesDropped() const override { return dropped_; }

    uint64_t framesDelivered() const { return delivered_; }
    uint64_t framesCorrupt() const { return corrupt_; }
    uint64_t reconnects() const { return connects_ > 0 ? connects_ - 1 : 0; }
    bool connected() const { return state_ == Conn::Streaming; }

  private:
    enum class Conn { Idle, Connecting, Streaming };
    MjpegHttpCamera(const MjpegHttpOptions& options, core::Clock& clock);
    void startConnect(int64_t now_ns);
    void fail(int64_t now_ns, const char* what);
    void pump(int64_t now_ns);

    MjpegHttpOptions options_;
    core::Clock& clock_;
    std::string host_;
    std::string port_;
    std::string request_;
    MjpegStreamParser parser_;
    std::vector<uint8_t> rx_;
    cv::Mat decoded_;
    int fd_ = -1;
    Conn state_ = Conn::Idle;
    int64_t next_attempt_ns_ = 0;
    double backoff_s_;
    uint64_t connects_ = 0;
    uint64_t delivered_ = 0;
    uint64_t dropped_ = 0;
    uint64_t corrupt_ = 0;
    uint64_t seen_overwritten_ = 0;
};

// Base64 of `in` (RFC 4648), for HTTP basic authentication.
std::string base64Encode(const std::string& in);

}  // namespace snomote::capture
