#include "snomote/capture/mjpeg_stream.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "snomote/core/clock.h"

namespace snomote::capture {
namespace {

std::string jpeg(int value, cv::Size size = {32, 24}) {
    std::vector<uchar> buf;
    cv::imencode(".jpg", cv::Mat(size, CV_8UC1, cv::Scalar(value)), buf);
    return std::string(buf.begin(), buf.end());
}

const char* kHeader =
    "HTTP/1.0 200 OK\r\nContent-Type: multipart/x-mixed-replace; boundary=myboundary\r\n\r\n";

std::string part(const std::string& body, bool with_length) {
    std::string s = "--myboundary\r\nContent-Type: image/jpeg\r\n";
    if (with_length) s += "Content-Length: " + std::to_string(body.size()) + "\r\n";
    return s + "\r\n" + body + "\r\n";
}

bool feedAll(MjpegStreamParser& p, const std::string& s, size_t chunk) {
    for (size_t i = 0; i < s.size(); i += chunk) {
        const size_t n = std::min(chunk, s.size() - i);
        if (!p.feed(reinterpret_cast<const uint8_t*>(s.data() + i), n)) return false;
    }
    return true;
}

TEST(MjpegStreamParser, PartsWithAndWithoutLengthInAnySplit) {
    const std::string a = jpeg(50), b = jpeg(100);
    const std::string stream = kHeader + part(a, true) + part(b, false) + "--myboundary\r\n";
    for (const size_t chunk : {size_t{1}, size_t{7}, size_t{1} << 20}) {
        MjpegStreamParser p(1 << 20);
        std::vector<std::string> got;
        for (size_t i = 0; i < stream.size(); i += chunk) {
            const size_t n = std::min(chunk, stream.size() - i);
            ASSERT_TRUE(p.feed(reinterpret_cast<const uint8_t*>(stream.data() + i), n));
            if (p.hasPart()) {
                const auto& v = p.takePart();
                got.emplace_back(v.begin(), v.end());
            }
        }
        if (chunk < stream.size()) {
            ASSERT_EQ(got.size(), 2u) << chunk;
            EXPECT_EQ(got[0], a);
            EXPECT_EQ(got[1], b);
        } else {  // both parts arrived in one feed: only the newest is handed out
            ASSERT_EQ(got.size(), 1u);
            EXPECT_EQ(got[0], b);
            EXPECT_EQ(p.partsOverwritten(), 1u);
        }
    }
}

TEST(MjpegStreamParser, KeepsTheNewestAndCountsOverwrittenAndOversized) {
    MjpegStreamParser p(2048);
    const std::string big(5000, 'x');
    ASSERT_TRUE(feedAll(p,
                        kHeader + part(jpeg(1), true) + part(big, true) + part(big, false) +
                            part(jpeg(2), true) + "--myboundary\r\n",
                        100000));
    EXPECT_EQ(p.partsOversized(), 2u);
    EXPECT_EQ(p.partsComplete(), 2u);
    EXPECT_EQ(p.partsOverwritten(), 1u);
    ASSERT_TRUE(p.hasPart());
    const auto& v = p.takePart();
    EXPECT_EQ(std::string(v.begin(), v.end()), jpeg(2));
}

TEST(MjpegStreamParser, RejectsNonStreams) {
    MjpegStreamParser p(4096);
    EXPECT_FALSE(feedAll(p, "HTTP/1.1 401 Unauthorized\r\n\r\n", 1000));
    EXPECT_NE(p.error().find("401"), std::string::npos);
    p.reset();
    EXPECT_FALSE(feedAll(p, "HTTP/1.0 200 OK\r\nContent-Type: image/jpeg\r\n\r\n", 1000));
    p.reset();
    EXPECT_FALSE(feedAll(p, std::string(200000, 'a'), 1000));  // no line end at all
}

TEST(Base64, Rfc4648Vectors) {
    EXPECT_EQ(base64Encode(""), "");
    EXPECT_EQ(base64Encode("f"), "Zg==");
    EXPECT_EQ(base64Encode("fo"), "Zm8=");
    EXPECT_EQ(base64Encode("foo"), "Zm9v");
    EXPECT_EQ(base64Encode("foobar"), "Zm9vYmFy");
    EXPECT_EQ(base64Encode("root:pass"), "cm9vdDpwYXNz");
}

// A camera stand-in on 127.0.0.1: the first connection serves a good JPEG, a corrupt one and
// a truncated one, then drops the stream; the second serves one more good JPEG. Each part is
// sent once the client has dealt with the previous one, so nothing is merged by timing.
class FakeAxisServer {
  public:
    FakeAxisServer() {
        fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
        sockaddr_in a{};
        a.sin_family = AF_INET;
        a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        a.sin_port = 0;
        const int one = 1;
        ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
        ok_ = ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0 && ::listen(fd_, 4) == 0;
        socklen_t len = sizeof(a);
        ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
        port_ = ntohs(a.sin_port);
        thread_ = std::thread([this] { run(); });
    }
    ~FakeAxisServer() {
        stop_ = true;
        ::shutdown(fd_, SHUT_RDWR);
        ::close(fd_);
        thread_.join();
    }
    bool ok() const { return ok_; }
    int port() const { return port_; }
    std::string request() const { return request_; }
    std::atomic<int> client_events{0};  // frames delivered + corrupt, set by the test

  private:
    bool waitEvents(int n) {
        for (int i = 0; i < 1000 && !stop_; ++i) {
            if (client_events.load() >= n) return true;
            std::this_thread::sleep_for(std::chrono::milliseconds(5));
        }
        return false;
    }
    static void sendAll(int c, const std::string& s) {
        size_t off = 0;
        while (off < s.size()) {
            const ssize_t n = ::send(c, s.data() + off, s.size() - off, MSG_NOSIGNAL);
            if (n <= 0) return;
            off += static_cast<size_t>(n);
        }
    }
    void run() {
        for (int conn = 0; conn < 2 && !stop_; ++conn) {
            const int c = ::accept(fd_, nullptr, nullptr);
            if (c < 0) return;
            std::string req;
            char buf[1024];
            while (req.find("\r\n\r\n") == std::string::npos) {
                const ssize_t n = ::recv(c, buf, sizeof(buf), 0);
                if (n <= 0) break;
                req.append(buf, static_cast<size_t>(n));
            }
            if (conn == 0) request_ = req;
            sendAll(c, kHeader);
            if (conn == 0) {
                sendAll(c, part(jpeg(50), true));
                waitEvents(1);
                sendAll(c, part("this is not a jpeg", true));
                waitEvents(2);
                const std::string good = jpeg(70);
                sendAll(c, part(good.substr(0, good.size() / 2), false));
                sendAll(c, "--myboundary\r\n");
                waitEvents(3);
                ::close(c);  // the dropped stream
            } else {
                sendAll(c, part(jpeg(150), true));
                waitEvents(4);
                ::close(c);
            }
        }
    }
    int fd_ = -1;
    int port_ = 0;
    bool ok_ = false;
    std::atomic<bool> stop_{false};
    std::string request_;
    std::thread thread_;
};

TEST(MjpegHttpCamera, ReconnectsAfterADroppedStreamAndSkipsCorruptJpegs) {
    FakeAxisServer server;
    ASSERT_TRUE(server.ok());
    core::SimClock clock(1'000'000'000);
    MjpegHttpOptions o;
    o.url =
        "http://root:pass@127.0.0.1:" + std::to_string(server.port()) + "/axis-cgi/mjpg/video.cgi";
    o.size = cv::Size(64, 48);
    std::string err;
    auto cam = MjpegHttpCamera::open(o, clock, err);
    ASSERT_TRUE(cam) << err;
    cv::Mat gray(48, 64, CV_8UC1);
    int64_t t = 0;
    std::vector<int> values;
    for (int i = 0; i < 2000 && server.client_events.load() < 4; ++i) {
        if (cam->grab(gray, t)) values.push_back(gray.at<uint8_t>(20, 30));
        server.client_events = static_cast<int>(cam->framesDelivered() + cam->framesCorrupt());
        clock.advanceNs(50'000'000);  // back-off runs on the injected clock
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    ASSERT_EQ(values.size(), 2u);
    EXPECT_NEAR(values[0], 50, 2);
    EXPECT_NEAR(values[1], 150, 2);
    EXPECT_EQ(cam->framesCorrupt(), 2u);  // garbage and truncated
    EXPECT_GE(cam->reconnects(), 1u);
    EXPECT_NE(server.request().find("GET /axis-cgi/mjpg/video.cgi HTTP/1.0\r\n"),
              std::string::npos);
    EXPECT_NE(server.request().find("Authorization: Basic cm9vdDpwYXNz\r\n"), std::string::npos);
}

TEST(MjpegHttpCamera, RefusedConnectionBacksOffWithoutBlocking) {
    // A port nobody listens on: bind one, close it, connect to it.
    const int s = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof(a));
    socklen_t len = sizeof(a);
    ::getsockname(s, reinterpret_cast<sockaddr*>(&a), &len);
    ::close(s);
    core::SimClock clock(0);
    MjpegHttpOptions o;
    o.url = "http://127.0.0.1:" + std::to_string(ntohs(a.sin_port)) + "/";
    std::string err;
    auto cam = MjpegHttpCamera::open(o, clock, err);
    ASSERT_TRUE(cam) << err;
    cv::Mat gray(o.size, CV_8UC1);
    int64_t t = 0;
    for (int i = 0; i < 50; ++i) {
        EXPECT_FALSE(cam->grab(gray, t));
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    EXPECT_FALSE(cam->connected());
    // Without clock progress the back-off holds further attempts.
    const uint64_t before = cam->reconnects();
    for (int i = 0; i < 20; ++i) cam->grab(gray, t);
    EXPECT_EQ(cam->reconnects(), before);
}

TEST(MjpegHttpCamera, RejectsBadUrls) {
    core::SimClock clock;
    std::string err;
    MjpegHttpOptions o;
    for (const char* url : {"rtsp://cam/", "http://", "http://cam:port/", "http://[::1]:80/"}) {
        o.url = url;
        EXPECT_FALSE(MjpegHttpCamera::open(o, clock, err)) << url;
    }
}

}  // namespace
}  // namespace snomote::capture
