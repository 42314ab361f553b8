#include "snomote/capture/mjpeg_stream.h"

#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "snomote/core/clock.h"
#include "snomote/core/log.h"

namespace snomote::capture {

namespace {

constexpr size_t kHeaderSlack = 64 * 1024;

bool startsWithNoCase(const std::string& s, const char* prefix) {
    const size_t n = std::strlen(prefix);
    return s.size() >= n && strncasecmp(s.c_str(), prefix, n) == 0;
}

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return s;
}

// A complete baseline JPEG starts with SOI (FF D8) and ends with EOI (FF D9), possibly
// followed by line breaks; a truncated one lacks the EOI (libjpeg would decode it partially).
bool looksLikeCompleteJpeg(const uint8_t* p, size_t n) {
    while (n > 0 && (p[n - 1] == '\r' || p[n - 1] == '\n' || p[n - 1] == ' ')) --n;
    return n >= 4 && p[0] == 0xFF && p[1] == 0xD8 && p[n - 2] == 0xFF && p[n - 1] == 0xD9;
}

}  // namespace

MjpegStreamParser::MjpegStreamParser(size_t max_part_bytes) : max_part_(max_part_bytes) {
    buf_.reserve(max_part_ + kHeaderSlack);
    part_.reserve(max_part_);
    line_.reserve(4096);
    boundary_.reserve(256);
}

void MjpegStreamParser::reset() {
    state_ = State::StatusLine;
    buf_.clear();
    part_ready_ = false;
    boundary_.clear();
    content_length_ = -1;
    skipping_ = false;
    error_.clear();
    pos_ = 0;
}

const std::vector<uint8_t>& MjpegStreamParser::takePart() {
    part_ready_ = false;
    return part_;
}

bool MjpegStreamParser::takeLine(std::string& line) {
    const auto begin = buf_.begin() + static_cast<std::ptrdiff_t>(pos_);
    const auto nl = std::find(begin, buf_.end(), static_cast<uint8_t>('\n'));
    if (nl == buf_.end()) return false;
    auto end = nl;
    if (end != begin && *(end - 1) == '\r') --end;
    line.assign(begin, end);
    pos_ = static_cast<size_t>(nl - buf_.begin()) + 1;
    return true;
}

void MjpegStreamParser::finishPart(const uint8_t* data, size_t n) {
    if (skipping_) {
        skipping_ = false;
        return;
    }
    if (part_ready_) ++overwritten_;
    part_.assign(data, data + n);
    part_ready_ = true;
    ++parts_;
}

bool MjpegStreamParser::step() {
    switch (state_) {
        case State::StatusLine:
            if (!takeLine(line_)) return false;
            if (line_.empty()) return true;
            if (!startsWithNoCase(line_, "HTTP/1.") || line_.size() < 12 ||
                line_.compare(8, 4, " 200") != 0) {
                error_ = "HTTP status: " + line_;
                state_ = State::Failed;
                return false;
            }
            state_ = State::Headers;
            return true;
        case State::Headers: {
            if (!takeLine(line_)) return false;
            if (line_.empty()) {
                if (boundary_.empty()) {
                    error_ = "not a multipart/x-mixed-replace stream with a boundary";
                    state_ = State::Failed;
                    return false;
                }
                state_ = State::Boundary;
                return true;
            }
            if (!startsWithNoCase(line_, "content-type:")) return true;
            const std::string v = lower(line_);
            const size_t b = v.find("boundary=");
            if (v.find("multipart/x-mixed-replace") == std::string::npos || b == std::string::npos)
                return true;
            std::string value = line_.substr(b + 9);
            value = value.substr(0, value.find(';'));
            value.erase(std::remove_if(value.begin(), value.end(),
                                       [](char c) { return c == '"' || c == ' ' || c == '\t'; }),
                        value.end());
            // Parts are delimited by "--" + boundary; some servers put the dashes in the
            // header already.
            boundary_ = value.rfind("--", 0) == 0 ? value : "--" + value;
            return true;
        }
        case State::Boundary:
            if (!takeLine(line_)) return false;
            if (line_.rfind(boundary_, 0) == 0 ||
                (boundary_.size() > 2 && line_.rfind(boundary_.substr(2), 0) == 0)) {
                state_ = State::PartHeaders;
                content_length_ = -1;
            }
            return true;
        case State::PartHeaders:
            if (!takeLine(line_)) return false;
            if (line_.empty()) {
                state_ = State::Body;
                if (content_length_ > static_cast<int64_t>(max_part_)) {
                    ++oversized_;
                    skipping_ = true;
                }
                return true;
            }
            if (startsWithNoCase(line_, "content-length:")) {
                char* end = nullptr;
                const long long v = std::strtoll(line_.c_str() + 15, &end, 10);
                content_length_ = (end != line_.c_str() + 15 && v >= 0) ? v : -1;
            }
            return true;
        case State::Body: {
            const size_t avail = buf_.size() - pos_;
            if (content_length_ >= 0) {
                const auto len = static_cast<size_t>(content_length_);
                if (skipping_) {
                    const size_t drop = std::min(avail, len);
                    pos_ += drop;
                    content_length_ -= static_cast<int64_t>(drop);
                    if (content_length_ > 0) return false;
                    skipping_ = false;
                    state_ = State::Boundary;
                    return true;
                }
                if (avail < len) return false;
                finishPart(buf_.data() + pos_, len);
                pos_ += len;
                state_ = State::Boundary;
                return true;
            }
            // No Content-Length: the part ends at CRLF + boundary.
            const std::string delim = "\r\n" + boundary_;
            const auto begin = buf_.begin() + static_cast<std::ptrdiff_t>(pos_);
            const auto it = std::search(begin, buf_.end(), delim.begin(), delim.end());
            if (it != buf_.end()) {
                const auto n = static_cast<size_t>(it - begin);
                if (n > max_part_ && !skipping_) {
                    ++oversized_;
                    skipping_ = true;
                }
                finishPart(buf_.data() + pos_, n);
                pos_ += n + 2;  // the boundary line is read by State::Boundary
                state_ = State::Boundary;
                return true;
            }
            if (avail > max_part_) {
                // Too large: skip it, keeping the tail where the delimiter may begin.
                if (!skipping_) ++oversized_;
                skipping_ = true;
                pos_ = buf_.size() - delim.size();
            }
            return false;
        }
        case State::Failed:
            return false;
    }
    return false;
}

bool MjpegStreamParser::feed(const uint8_t* data, size_t n) {
    while (n > 0) {
        if (state_ == State::Failed) return false;
        const size_t space = buf_.capacity() - buf_.size();
        const size_t take = std::min(space, n);
        buf_.insert(buf_.end(), data, data + take);
        data += take;
        n -= take;
        while (step()) {
        }
        if (state_ == State::Failed) return false;
        if (pos_ > 0) {
            buf_.erase(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(pos_));
            pos_ = 0;
        }
        if (buf_.size() == buf_.capacity()) {
            // Nothing parsable in a full buffer: a header line longer than the buffer.
            error_ = "header line too long";
            state_ = State::Failed;
            return false;
        }
    }
    return state_ != State::Failed;
}

std::string base64Encode(const std::string& in) {
    static const char* kTable = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    size_t i = 0;
    for (; i + 2 < in.size(); i += 3) {
        const uint32_t v = (static_cast<uint8_t>(in[i]) << 16) |
                           (static_cast<uint8_t>(in[i + 1]) << 8) | static_cast<uint8_t>(in[i + 2]);
        out += kTable[(v >> 18) & 63];
        out += kTable[(v >> 12) & 63];
        out += kTable[(v >> 6) & 63];
        out += kTable[v & 63];
    }
    if (i + 1 == in.size()) {
        const uint32_t v = static_cast<uint8_t>(in[i]) << 16;
        out += kTable[(v >> 18) & 63];
        out += kTable[(v >> 12) & 63];
        out += "==";
    } else if (i + 2 == in.size()) {
        const uint32_t v =
            (static_cast<uint8_t>(in[i]) << 16) | (static_cast<uint8_t>(in[i + 1]) << 8);
        out += kTable[(v >> 18) & 63];
        out += kTable[(v >> 12) & 63];
        out += kTable[(v >> 6) & 63];
        out += '=';
    }
    return out;
}

std::unique_ptr<MjpegHttpCamera> MjpegHttpCamera::open(const MjpegHttpOptions& options,
                                                       core::Clock& clock, std::string& error) {
    if (options.size.width < 1 || options.size.height < 1 || options.max_part_bytes < 1024 ||
        !(options.reconnect_min_s > 0.0) || options.reconnect_max_s < options.reconnect_min_s) {
        error = "bad MJPEG camera options";
        return nullptr;
    }
    const std::string& url = options.url;
    if (url.rfind("http://", 0) != 0) {
        error = url + ": only http:// URLs are supported";
        return nullptr;
    }
    const std::string rest = url.substr(7);
    const size_t slash = rest.find('/');
    std::string authority = rest.substr(0, slash);
    const std::string path = slash == std::string::npos ? "/" : rest.substr(slash);
    std::string userinfo;
    const size_t at = authority.rfind('@');
    if (at != std::string::npos) {
        userinfo = authority.substr(0, at);
        authority = authority.substr(at + 1);
    }
    std::string host = authority;
    std::string port = "80";
    const size_t colon = authority.rfind(':');
    if (colon != std::string::npos) {
        host = authority.substr(0, colon);
        port = authority.substr(colon + 1);
    }
    if (host.empty() || host.find('[') != std::string::npos || port.empty() ||
        port.find_first_not_of("0123456789") != std::string::npos) {
        error = url + ": expected http://[user:password@]host[:port]/path";
        return nullptr;
    }
    std::unique_ptr<MjpegHttpCamera> cam(new MjpegHttpCamera(options, clock));
    cam->host_ = host;
    cam->port_ = port;
    cam->request_ = "GET " + path + " HTTP/1.0\r\nHost: " + host + "\r\nUser-Agent: snomoted\r\n";
    if (!userinfo.empty())
        cam->request_ += "Authorization: Basic " + base64Encode(userinfo) + "\r\n";
    cam->request_ += "\r\n";
    return cam;
}

MjpegHttpCamera::MjpegHttpCamera(const MjpegHttpOptions& options, core::Clock& clock)
    : options_(options),
      clock_(clock),
      parser_(options.max_part_bytes),
      rx_(64 * 1024),
      backoff_s_(options.reconnect_min_s) {}

MjpegHttpCamera::~MjpegHttpCamera() {
    if (fd_ >= 0) ::close(fd_);
}

void MjpegHttpCamera::fail(int64_t now_ns, const char* what) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
    state_ = Conn::Idle;
    next_attempt_ns_ = now_ns + static_cast<int64_t>(backoff_s_ * 1e9);
    SNOMOTE_LOG_EVERY(10.0, Warning, "capture", "mjpeg %s:%s: %s; retrying in %.1f s",
                      host_.c_str(), port_.c_str(), what, backoff_s_);
    backoff_s_ = std::min(2.0 * backoff_s_, options_.reconnect_max_s);
}

void MjpegHttpCamera::startConnect(int64_t now_ns) {
    ++connects_;
    addrinfo hints{};
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    addrinfo* res = nullptr;
    if (getaddrinfo(host_.c_str(), port_.c_str(), &hints, &res) != 0 || res == nullptr) {
        fail(now_ns, "cannot resolve host");
        return;
    }
    fd_ =
        ::socket(res->ai_family, res->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, res->ai_protocol);
    if (fd_ < 0) {
        freeaddrinfo(res);
        fail(now_ns, "socket() failed");
        return;
    }
    const int rc = ::connect(fd_, res->ai_addr, res->ai_addrlen);
    freeaddrinfo(res);
    if (rc != 0 && errno != EINPROGRESS) {
        fail(now_ns, std::strerror(errno));
        return;
    }
    state_ = Conn::Connecting;
}

void MjpegHttpCamera::pump(int64_t now_ns) {
    if (state_ == Conn::Idle) {
        if (now_ns < next_attempt_ns_) return;
        startConnect(now_ns);
        if (state_ == Conn::Idle) return;
    }
    if (state_ == Conn::Connecting) {
        pollfd p{fd_, POLLOUT, 0};
        if (::poll(&p, 1, 0) <= 0) return;  // still connecting
        int err = 0;
        socklen_t len = sizeof(err);
        if (::getsockopt(fd_, SOL_SOCKET, SO_ERROR, &err, &len) != 0 || err != 0) {
            fail(now_ns, err ? std::strerror(err) : "connect failed");
            return;
        }
        const ssize_t sent = ::send(fd_, request_.data(), request_.size(), MSG_NOSIGNAL);
        if (sent != static_cast<ssize_t>(request_.size())) {
            fail(now_ns, "cannot send the request");
            return;
        }
        parser_.reset();
        state_ = Conn::Streaming;
    }
    for (;;) {
        const ssize_t n = ::recv(fd_, rx_.data(), rx_.size(), MSG_DONTWAIT);
        if (n > 0) {
            if (!parser_.feed(rx_.data(), static_cast<size_t>(n))) {
                fail(now_ns, parser_.error().c_str());
                return;
            }
            continue;
        }
        if (n == 0) {
            fail(now_ns, "stream closed by the camera");
            return;
        }
        if (errno == EINTR) continue;
        if (errno != EAGAIN && errno != EWOULDBLOCK) fail(now_ns, std::strerror(errno));
        return;
    }
}

bool MjpegHttpCamera::grab(cv::Mat& gray, int64_t& capture_time_ns) {
    if (gray.type() != CV_8UC1 || gray.size() != options_.size) return false;
    const int64_t now = clock_.nowNs();
    pump(now);
    dropped_ += parser_.partsOverwritten() - seen_overwritten_;
    seen_overwritten_ = parser_.partsOverwritten();
    if (!parser_.hasPart()) return false;
    const std::vector<uint8_t>& part = parser_.takePart();
    if (looksLikeCompleteJpeg(part.data(), part.size())) {
        const cv::Mat bytes(1, static_cast<int>(part.size()), CV_8UC1,
                            const_cast<uint8_t*>(part.data()));
        decoded_ = cv::imdecode(bytes, cv::IMREAD_GRAYSCALE);
    } else {
        decoded_.release();
    }
    if (decoded_.empty()) {
        ++corrupt_;
        ++dropped_;
        SNOMOTE_LOG_EVERY(10.0, Warning, "capture", "mjpeg: corrupt or truncated JPEG skipped");
        return false;
    }
    if (decoded_.size() == options_.size)
        decoded_.copyTo(gray);
    else
        cv::resize(decoded_, gray, options_.size, 0.0, 0.0, cv::INTER_AREA);
    capture_time_ns = now;
    ++delivered_;
    backoff_s_ = options_.reconnect_min_s;
    return true;
}

}  // namespace snomote::capture
