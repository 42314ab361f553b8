#include "snomote/web/server.h"

#include <httplib.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <thread>

#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <opencv2/imgcodecs.hpp>

#include "annotate.h"
#include "page.h"
#include "snomote/core/config.h"
#include "snomote/core/log.h"
#include "snomote/web/security.h"
#include "status_json.h"

namespace snomote::web {
namespace {

constexpr const char* kLog = "web";
constexpr const char* kBoundary = "snomoteframe";
// A client that fetched a frame this recently counts as watching (framesWanted()).
constexpr int64_t kWatchingNs = 5'000'000'000;
// How often a stream re-sends the "no camera" card, and how often it is redrawn.
constexpr int64_t kCardPeriodNs = 1'000'000'000;

int64_t steadyNs() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

// The server's threads give way to the loop and the drivers (nice 10, once per thread): the
// loop never waits for them, and on a two-core board they should not take its CPU either.
void lowerThisThreadsPriority() {
    thread_local bool lowered = false;
    if (lowered) return;
    lowered = true;
    errno = 0;
    if (::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), 10) != 0)
        SNOMOTE_LOG_EVERY(3600.0, Debug, kLog, "setpriority: %s", std::strerror(errno));
}

// A number parameter ("lat", "lon"): the whole text must be a finite number.
bool numberParam(const httplib::Request& req, const char* name, double lo, double hi, double& out) {
    if (!req.has_param(name)) return false;
    const std::string text = req.get_param_value(name);
    char* end = nullptr;
    errno = 0;
    out = std::strtod(text.c_str(), &end);
    return !text.empty() && end && *end == '\0' && errno == 0 && std::isfinite(out) && out >= lo &&
           out <= hi;
}

// The token of "Authorization: Bearer TOKEN" (empty when absent or another scheme).
std::string bearerToken(const httplib::Request& req) {
    const std::string h = req.get_header_value("Authorization");
    constexpr std::string_view kScheme = "Bearer ";
    if (h.size() <= kScheme.size() || h.compare(0, kScheme.size(), kScheme) != 0) return {};
    return h.substr(kScheme.size());
}

}  // namespace

ServerOptions ServerOptions::fromConfig(const core::Config& cfg) {
    ServerOptions o;
    o.address = cfg.web.address;
    o.port = static_cast<int>(cfg.web.port);
    o.token = cfg.web.token;
    o.allowed_hosts = cfg.web.allowed_hosts;
    o.threads = static_cast<int>(cfg.web.threads);
    o.max_streams = static_cast<int>(cfg.web.max_streams);
    o.stream_fps = cfg.web.stream_fps;
    o.jpeg_quality = static_cast<int>(cfg.web.jpeg_quality);
    o.max_body_bytes = static_cast<size_t>(cfg.web.max_body_bytes);
    o.rate_limit_per_s = cfg.web.rate_limit_per_s;
    o.rate_burst = static_cast<double>(cfg.web.rate_burst);
    o.config_path = cfg.source_path;
    o.config_load_time_ns = cfg.load_time_ns;
    return o;
}

class Server::Impl {
  public:
    Impl(Server& owner, const Reserve& reserve)
        : owner_(owner),
          opt_(owner.options_),
          limiter_(opt_.rate_limit_per_s, opt_.rate_burst),
          reserve_(reserve) {
        latest_.reserve(reserve.track_points, reserve.image_width, reserve.candidates,
                        reserve.arc_points);
        info_.config_path = opt_.config_path;
        info_.config_load_time_ns = opt_.config_load_time_ns;
        info_.version = opt_.version;
        info_.commands_enabled = !opt_.token.empty();
    }

    bool bindAndStart(std::string& error);
    void stop();

    // ---- loop side ----
    bool publish(Snapshot& staging) {
        std::unique_lock<std::mutex> lock(latest_mutex_, std::try_to_lock);
        if (!lock.owns_lock()) {
            publishes_skipped_.fetch_add(1, std::memory_order_relaxed);
            return false;
        }
        staging.seq = ++seq_;
        staging.copyInto(latest_);
        have_latest_ = true;
        lock.unlock();
        publishes_.fetch_add(1, std::memory_order_relaxed);
        return true;
    }
    bool framesWanted() const {
        const int64_t last = last_frame_request_ns_.load(std::memory_order_relaxed);
        return last != 0 && steadyNs() - last < kWatchingNs;
    }

    // ---- either side ----
    void setConfigInfo(const std::string& path, int64_t load_time_ns) {
        std::lock_guard<std::mutex> lock(info_mutex_);
        info_.config_path = path;
        info_.config_load_time_ns = load_time_ns;
    }
    RequestCounters counters() const {
        RequestCounters c;
        c.requests = requests_.load();
        c.ok = ok_.load();
        c.not_found = not_found_.load();
        c.auth_refused = auth_refused_.load();
        c.host_refused = host_refused_.load();
        c.too_large = too_large_.load();
        c.rate_limited = rate_limited_.load();
        c.bad_request = bad_request_.load();
        c.unavailable = unavailable_.load();
        c.commands_queued = commands_queued_.load();
        c.streams_opened = streams_opened_.load();
        c.streams_active = static_cast<uint64_t>(std::max(0, streams_active_.load()));
        c.frames_encoded = frames_encoded_.load();
        c.publishes = publishes_.load();
        c.publishes_skipped = publishes_skipped_.load();
        return c;
    }

  private:
    struct Jpeg {
        std::string bytes;
        bool camera = false;
        uint64_t key = 0;  // frame index (camera) or publish seq (card)
    };

    void routes();
    // Copies the latest snapshot into this thread's own (false before the first publish).
    bool readLatest(Snapshot& out) {
        std::lock_guard<std::mutex> lock(latest_mutex_);
        latest_.copyInto(out);
        return have_latest_;
    }
    // The JPEG of the snapshot's frame (annotated), or of the "no camera" card when
    // `card_ok`; encoded once per new frame and shared by every client. Null when there is no
    // frame and no card was asked for.
    std::shared_ptr<const Jpeg> jpegFor(const Snapshot& s, bool card_ok);
    void countStatus(int status);
    void handleStatus(httplib::Response& res);
    void handleTrack(httplib::Response& res);
    void handleFrame(httplib::Response& res);
    void handleStream(httplib::Response& res);
    void handleCommand(const httplib::Request& req, httplib::Response& res);
    static Snapshot& threadSnapshot() {
        thread_local Snapshot s;  // one per server thread: reused, so copies rarely allocate
        return s;
    }

    Server& owner_;
    const ServerOptions& opt_;
    httplib::Server http_;
    std::thread thread_;
    std::atomic<bool> stopping_{false};
    std::atomic<bool> listen_returned_{false};
    bool started_ = false;

    std::mutex latest_mutex_;
    Snapshot latest_;
    bool have_latest_ = false;
    uint64_t seq_ = 0;

    std::mutex jpeg_mutex_;
    std::shared_ptr<const Jpeg> jpeg_;
    int64_t jpeg_time_ns_ = 0;

    std::mutex info_mutex_;
    StatusInfo info_;

    std::mutex limiter_mutex_;
    RateLimiter limiter_;
    Reserve reserve_;

    std::atomic<int64_t> last_frame_request_ns_{0};
    std::atomic<int> streams_active_{0};
    std::atomic<uint64_t> requests_{0}, ok_{0}, not_found_{0}, auth_refused_{0}, host_refused_{0},
        too_large_{0}, rate_limited_{0}, bad_request_{0}, unavailable_{0}, commands_queued_{0},
        streams_opened_{0}, frames_encoded_{0}, publishes_{0}, publishes_skipped_{0};
};

void Server::Impl::countStatus(int status) {
    requests_.fetch_add(1, std::memory_order_relaxed);
    if (status >= 200 && status < 300) ok_.fetch_add(1, std::memory_order_relaxed);
    switch (status) {
        case 400:
            bad_request_.fetch_add(1, std::memory_order_relaxed);
            break;
        case 403:
            auth_refused_.fetch_add(1, std::memory_order_relaxed);
            break;
        case 421:
            host_refused_.fetch_add(1, std::memory_order_relaxed);
            break;
        case 404:
            not_found_.fetch_add(1, std::memory_order_relaxed);
            break;
        case 413:
            too_large_.fetch_add(1, std::memory_order_relaxed);
            break;
        case 429:
            rate_limited_.fetch_add(1, std::memory_order_relaxed);
            break;
        case 503:
            unavailable_.fetch_add(1, std::memory_order_relaxed);
            break;
        default:
            break;
    }
}

std::shared_ptr<const Server::Impl::Jpeg> Server::Impl::jpegFor(const Snapshot& s, bool card_ok) {
    const bool camera = !s.vision.gray.empty();
    if (!camera && !card_ok) return nullptr;
    std::lock_guard<std::mutex> lock(jpeg_mutex_);
    const int64_t now = steadyNs();
    if (jpeg_ && jpeg_->camera == camera &&
        (camera ? jpeg_->key == s.vision.frame_index : now - jpeg_time_ns_ < kCardPeriodNs))
        return jpeg_;
    cv::Mat bgr;
    if (!camera || !annotateFrame(s, bgr))
        drawNoCamera(s, reserve_.image_width > 0 ? reserve_.image_width : 640,
                     reserve_.image_width > 0 ? reserve_.image_width * 3 / 4 : 480, bgr);
    std::vector<uchar> buf;
    if (!cv::imencode(".jpg", bgr, buf, {cv::IMWRITE_JPEG_QUALITY, opt_.jpeg_quality})) {
        SNOMOTE_LOG_EVERY(10.0, Warning, kLog, "JPEG encoding failed (%dx%d)", bgr.cols, bgr.rows);
        return nullptr;
    }
    auto j = std::make_shared<Jpeg>();
    j->bytes.assign(reinterpret_cast<const char*>(buf.data()), buf.size());
    j->camera = camera;
    j->key = camera ? s.vision.frame_index : s.seq;
    jpeg_ = j;
    jpeg_time_ns_ = now;
    frames_encoded_.fetch_add(1, std::memory_order_relaxed);
    return jpeg_;
}

void Server::Impl::handleStatus(httplib::Response& res) {
    Snapshot& s = threadSnapshot();
    StatusInfo info;
    {
        std::lock_guard<std::mutex> lock(info_mutex_);
        info = info_;
    }
    info.have_snapshot = readLatest(s);
    // The counters include this request, so a client sees its own request counted.
    RequestCounters c = counters();
    c.requests += 1;
    res.set_content(statusJson(s, info, c), "application/json");
}

void Server::Impl::handleTrack(httplib::Response& res) {
    Snapshot& s = threadSnapshot();
    readLatest(s);
    res.set_content(trackJson(s), "application/json");
}

void Server::Impl::handleFrame(httplib::Response& res) {
    last_frame_request_ns_.store(steadyNs(), std::memory_order_relaxed);
    Snapshot& s = threadSnapshot();
    readLatest(s);
    const std::shared_ptr<const Jpeg> jpeg = jpegFor(s, false);
    if (!jpeg) {
        res.status = 404;
        res.set_content("no camera frame\n", "text/plain");
        return;
    }
    res.set_content(jpeg->bytes, "image/jpeg");
}

void Server::Impl::handleStream(httplib::Response& res) {
    if (streams_active_.fetch_add(1) >= opt_.max_streams) {
        streams_active_.fetch_sub(1);
        res.status = 503;
        res.set_content("too many streams open (web.max_streams)\n", "text/plain");
        return;
    }
    streams_opened_.fetch_add(1, std::memory_order_relaxed);
    last_frame_request_ns_.store(steadyNs(), std::memory_order_relaxed);
    struct StreamState {
        bool sent = false;
        bool camera = false;
        uint64_t key = 0;
        int64_t next_ns = 0;  // the frame rate allows the next part from then
        int64_t last_sent_ns = 0;
    };
    auto state = std::make_shared<StreamState>();
    const auto period_ns = static_cast<int64_t>(1e9 / opt_.stream_fps);
    res.set_header("Cache-Control", "no-cache, no-store");
    res.set_content_provider(
        std::string("multipart/x-mixed-replace; boundary=") + kBoundary,
        [this, state, period_ns](size_t, httplib::DataSink& sink) {
            // Wait until the frame rate allows the next part and a new frame (or, without a
            // camera, the next card) is there; give up when the server stops or the client left.
            std::shared_ptr<const Jpeg> jpeg;
            for (;;) {
                if (stopping_.load() || !sink.is_writable()) return false;
                const int64_t now = steadyNs();
                if (now >= state->next_ns) {
                    last_frame_request_ns_.store(now, std::memory_order_relaxed);
                    Snapshot& s = threadSnapshot();
                    readLatest(s);
                    jpeg = jpegFor(s, true);
                    const bool fresh =
                        jpeg && (!state->sent || jpeg->camera != state->camera ||
                                 (jpeg->camera ? jpeg->key != state->key
                                               : now - state->last_sent_ns >= kCardPeriodNs));
                    if (fresh) break;
                }
                std::this_thread::sleep_for(std::chrono::milliseconds(10));
            }
            char header[128];
            const int n =
                std::snprintf(header, sizeof header,
                              "--%s\r\nContent-Type: image/jpeg\r\nContent-Length: %zu\r\n\r\n",
                              kBoundary, jpeg->bytes.size());
            if (!sink.write(header, static_cast<size_t>(n)) ||
                !sink.write(jpeg->bytes.data(), jpeg->bytes.size()) || !sink.write("\r\n", 2))
                return false;
            state->sent = true;
            state->camera = jpeg->camera;
            state->key = jpeg->key;
            state->last_sent_ns = steadyNs();
            state->next_ns = state->last_sent_ns + period_ns;
            return true;
        },
        [this](bool) { streams_active_.fetch_sub(1); });
}

void Server::Impl::handleCommand(const httplib::Request& req, httplib::Response& res) {
    if (opt_.token.empty()) {
        res.status = 403;
        res.set_content("commands are disabled: web.token is not set (read-only)\n", "text/plain");
        SNOMOTE_LOG_EVERY(10.0, Warning, kLog, "refused a command from %s: no token configured",
                          req.remote_addr.c_str());
        return;
    }
    if (!constantTimeEquals(bearerToken(req), opt_.token)) {
        res.status = 403;
        res.set_content("wrong or missing token\n", "text/plain");
        SNOMOTE_LOG_EVERY(10.0, Warning, kLog, "refused a command from %s: wrong or missing token",
                          req.remote_addr.c_str());
        return;
    }
    const std::string name = req.matches.size() > 1 ? std::string(req.matches[1]) : std::string();
    Command cmd;
    if (!parseCommandName(name.c_str(), name.size(), cmd.kind)) {
        res.status = 404;
        res.set_content("unknown command '" + name + "' (arm, disarm, hold, resume, goal)\n",
                        "text/plain");
        return;
    }
    if (cmd.kind == CommandKind::SetGoal &&
        (!numberParam(req, "lat", -90.0, 90.0, cmd.lat_deg) ||
         !numberParam(req, "lon", -180.0, 180.0, cmd.lon_deg))) {
        res.status = 400;
        res.set_content("goal needs lat=DEG&lon=DEG (WGS84, -90..90 and -180..180)\n",
                        "text/plain");
        return;
    }
    if (!owner_.commands_.push(cmd)) {
        res.status = 503;
        res.set_content("command queue full; try again\n", "text/plain");
        return;
    }
    commands_queued_.fetch_add(1, std::memory_order_relaxed);
    SNOMOTE_INFO(kLog, "command #%llu %s from %s queued", static_cast<unsigned long long>(cmd.id),
                 commandName(cmd.kind), req.remote_addr.c_str());
    res.status = 202;
    res.set_content("queued #" + std::to_string(cmd.id) + " " + commandName(cmd.kind) +
                        " (see last_command in /status.json)\n",
                    "text/plain");
}

void Server::Impl::routes() {
    // Every answer: not cached, not sniffed, not framed by another page (the command
    // buttons), and no request body beyond max_body_bytes (413 from httplib).
    http_.set_default_headers({{"Cache-Control", "no-store"},
                               {"X-Content-Type-Options", "nosniff"},
                               {"X-Frame-Options", "DENY"}});
    http_.set_payload_max_length(opt_.max_body_bytes);
    // SO_REUSEADDR only: a restart may bind while old connections linger, but (unlike httplib's
    // default, which adds SO_REUSEPORT) a second daemon cannot share the port unnoticed.
    http_.set_socket_options([](socket_t sock) {
        int yes = 1;
        ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    });
    http_.set_keep_alive_timeout(2);
    http_.set_read_timeout(5, 0);
    http_.set_write_timeout(5, 0);
    const size_t threads = static_cast<size_t>(opt_.threads);
    http_.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
    http_.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
        lowerThisThreadsPriority();
        bool allowed;
        {
            std::lock_guard<std::mutex> lock(limiter_mutex_);
            allowed = limiter_.allow(req.remote_addr, steadyNs());
        }
        if (!allowed) {
            res.status = 429;
            res.set_header("Retry-After", "1");
            res.set_content("too many requests (web.rate_limit_per_s)\n", "text/plain");
            return httplib::Server::HandlerResponse::Handled;
        }
        if (!hostAllowed(req.get_header_value("Host"), opt_.allowed_hosts)) {
            res.status = 421;
            res.set_content("this server does not answer to that Host name (web.allowed_hosts)\n",
                            "text/plain");
            SNOMOTE_LOG_EVERY(10.0, Warning, kLog, "refused a request from %s for Host '%s'",
                              req.remote_addr.c_str(), req.get_header_value("Host").c_str());
            return httplib::Server::HandlerResponse::Handled;
        }
        return httplib::Server::HandlerResponse::Unhandled;
    });
    http_.set_logger(
        [this](const httplib::Request&, const httplib::Response& res) { countStatus(res.status); });
    http_.set_error_handler([](const httplib::Request&, httplib::Response& res) {
        if (res.body.empty()) res.set_content(std::to_string(res.status) + "\n", "text/plain");
    });

    http_.Get("/", [](const httplib::Request&, httplib::Response& res) {
        // Inline script and style only; nothing may load from anywhere else.
        res.set_header("Content-Security-Policy",
                       "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; "
                       "img-src 'self'; connect-src 'self'; base-uri 'none'; form-action 'none'");
        res.set_content(kPageHtml, "text/html; charset=utf-8");
    });
    http_.Get("/status.json",
              [this](const httplib::Request&, httplib::Response& res) { handleStatus(res); });
    http_.Get("/track.json",
              [this](const httplib::Request&, httplib::Response& res) { handleTrack(res); });
    http_.Get("/frame.jpg",
              [this](const httplib::Request&, httplib::Response& res) { handleFrame(res); });
    http_.Get("/stream.mjpg",
              [this](const httplib::Request&, httplib::Response& res) { handleStream(res); });
    http_.Post(R"(/command/([a-z]+))", [this](const httplib::Request& req, httplib::Response& res) {
        handleCommand(req, res);
    });
}

bool Server::Impl::bindAndStart(std::string& error) {
    routes();
    int port = opt_.port;
    errno = 0;
    if (port == 0) {
        port = http_.bind_to_any_port(opt_.address);
    } else if (!http_.bind_to_port(opt_.address, port)) {
        port = -1;
    }
    if (port <= 0) {
        error = "web: cannot listen on " + opt_.address + ":" + std::to_string(opt_.port) +
                (errno ? std::string(": ") + std::strerror(errno) : std::string()) +
                " (web.address, web.port)";
        return false;
    }
    owner_.port_ = port;
    thread_ = std::thread([this] {
        lowerThisThreadsPriority();
        http_.listen_after_bind();
        listen_returned_.store(true);
    });
    started_ = true;
    return true;
}

void Server::Impl::stop() {
    if (!started_) return;
    started_ = false;
    stopping_.store(true);
    // httplib's stop() does nothing until the accept thread has marked itself running; a
    // server stopped right after it started would otherwise block in accept() for ever.
    while (!listen_returned_.load()) {
        if (http_.is_running()) {
            http_.stop();
            break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    thread_.join();
}

Server::Server(const ServerOptions& options) : options_(options) {}

std::unique_ptr<Server> Server::create(const ServerOptions& options, const Reserve& reserve,
                                       std::string& error) {
    if (options.threads < 2 || options.max_streams < 0 ||
        options.max_streams > options.threads - 2) {
        error = "web: web.max_streams (" + std::to_string(options.max_streams) +
                ") must leave two of web.threads (" + std::to_string(options.threads) +
                ") for the page and the commands";
        return nullptr;
    }
    if (!(options.stream_fps > 0.0) || !(options.rate_limit_per_s > 0.0)) {
        error = "web: web.stream_fps and web.rate_limit_per_s must be positive";
        return nullptr;
    }
    std::unique_ptr<Server> s(new Server(options));
    s->staging_.reserve(reserve.track_points, reserve.image_width, reserve.candidates,
                        reserve.arc_points);
    s->impl_ = std::make_unique<Impl>(*s, reserve);
    if (!s->impl_->bindAndStart(error)) return nullptr;
    SNOMOTE_INFO(kLog, "operator's view on http://%s:%d/ (%s)", options.address.c_str(), s->port_,
                 options.token.empty() ? "read-only" : "commands enabled by token");
    return s;
}

Server::~Server() {
    stop();
}

void Server::stop() {
    if (impl_) impl_->stop();
}

bool Server::publish() {
    return impl_->publish(staging_);
}

bool Server::framesWanted() const {
    return impl_->framesWanted();
}

void Server::setConfigInfo(const std::string& path, int64_t load_time_ns) {
    impl_->setConfigInfo(path, load_time_ns);
}

RequestCounters Server::counters() const {
    return impl_->counters();
}

}  // namespace snomote::web
