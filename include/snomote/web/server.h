#pragma once
// The operator's view: a small HTTP server (cpp-httplib) with its own threads, fed by the loop
// through a snapshot it never waits for. Endpoints, config keys and the security model:
// src/web/README.md.
//
//   loop thread                               server threads
//   server.staging() <- fill (no allocation)
//   server.publish()  --try_lock, copy-->     latest snapshot --copy--> JSON, annotated JPEG
//   server.commands().tryPop() <--try_lock--  POST /command/... (token checked)
//
// Drawing the annotations and encoding JPEG happen on the server's threads, never in the loop.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "snomote/web/command.h"
#include "snomote/web/snapshot.h"

namespace snomote::core {
struct Config;
}

namespace snomote::web {

struct ServerOptions {
    std::string address = "127.0.0.1";
    int port = 8080;            // 0 = any free port
    std::string token;          // empty = read-only (every POST is refused)
    std::string allowed_hosts;  // Host names accepted besides literals and localhost (hostAllowed)
    int threads = 6;
    int max_streams = 2;
    double stream_fps = 5.0;
    int jpeg_quality = 80;
    size_t max_body_bytes = 1024;
    double rate_limit_per_s = 20.0;
    double rate_burst = 40.0;
    // Shown in /status.json (the daemon updates them on a reload with setConfigInfo).
    std::string config_path;
    int64_t config_load_time_ns = 0;  // CLOCK_REALTIME
    std::string version;

    static ServerOptions fromConfig(const core::Config& cfg);
};

// What the server counted since it started; the page shows them and tests check them.
struct RequestCounters {
    uint64_t requests = 0;      // every request answered, whatever its status
    uint64_t ok = 0;            // 2xx
    uint64_t not_found = 0;     // 404
    uint64_t auth_refused = 0;  // 403: POST without the right token (or none configured)
    uint64_t host_refused = 0;  // 421: a Host header that is not ours (DNS rebinding)
    uint64_t too_large = 0;     // 413: body over max_body_bytes
    uint64_t rate_limited = 0;  // 429
    uint64_t bad_request = 0;   // 400: e.g. a goal that is not a position
    uint64_t unavailable = 0;   // 503: streams or the command queue full
    uint64_t commands_queued = 0;
    uint64_t streams_opened = 0;
    uint64_t streams_active = 0;
    uint64_t frames_encoded = 0;     // JPEG encodings (one per new frame, shared by clients)
    uint64_t publishes = 0;          // snapshots the loop handed over
    uint64_t publishes_skipped = 0;  // publish() found the server reading: not handed over
};

class Server {
  public:
    // Binds `options.address:port` and starts serving on its own threads. nullptr with
    // `error` set when the address cannot be bound or an option is inconsistent. `reserve`
    // sizes the snapshot buffers (see Snapshot::reserve) so publishing never allocates.
    struct Reserve {
        size_t track_points = 2000;
        int image_width = 640;
        size_t candidates = 64;
        size_t arc_points = 64;
    };
    static std::unique_ptr<Server> create(const ServerOptions& options, const Reserve& reserve,
                                          std::string& error);
    ~Server();  // stop()
    Server(const Server&) = delete;
    Server& operator=(const Server&) = delete;

    // Ends open streams, stops accepting and joins the threads. Idempotent.
    void stop();
    // The bound port (the chosen one when options.port was 0).
    int port() const { return port_; }
    const ServerOptions& options() const { return options_; }

    // ---- loop side: never blocks, allocates nothing after warm-up ----
    // The loop's own snapshot: fill it, then publish(). Only the loop touches it.
    Snapshot& staging() { return staging_; }
    // Hands staging() to the server by a deep copy, unless a server thread is reading the
    // latest snapshot right now (try_lock): then nothing is handed over, the skip is counted
    // and the next publish brings it up to date. Returns true when handed over.
    bool publish();
    // Commands from POST /command/...; the loop pops them between ticks.
    CommandQueue& commands() { return commands_; }
    // True while a client fetched a frame or watched the stream in the last few seconds:
    // the loop may skip producing frames nobody looks at.
    bool framesWanted() const;

    // ---- either side ----
    // After a config reload: the path and load time shown in /status.json.
    void setConfigInfo(const std::string& path, int64_t load_time_ns);
    RequestCounters counters() const;

    class Impl;  // the httplib server and the handlers (src/web/server.cpp)

  private:
    explicit Server(const ServerOptions& options);

    ServerOptions options_;
    int port_ = 0;
    Snapshot staging_;
    CommandQueue commands_;
    std::unique_ptr<Impl> impl_;
};

}  // namespace snomote::web
