#pragma once
// The daemon's side of the operator's view (src/web): owns the web::Server, fills its snapshot
// from the pipeline, the scheduler and the actuate stage in the "web" stage, and applies the
// operator's commands to the mission between ticks. Built only when [web] enabled = true.

#include <cstdint>
#include <memory>
#include <string>

#include "web_vision.h"

namespace snomote::core {
struct Config;
class Scheduler;
}  // namespace snomote::core
namespace snomote::web {
class Server;
}

namespace snomote::daemon {

class Pipeline;
class ActuateStage;

class WebLink {
  public:
    // Starts the server. nullptr with `error` when it cannot listen (the daemon runs on
    // without it: the view must never stop the rover).
    static std::unique_ptr<WebLink> create(const core::Config& cfg, const Pipeline& pipeline,
                                           std::string& error);
    ~WebLink();

    // The "web" stage: fills the snapshot and hands it to the server without waiting.
    // Hot path: no allocation after warm-up.
    void publish(int64_t now_ns, const Pipeline& pipeline, const core::Scheduler& scheduler,
                 const ActuateStage& actuate);
    // Between ticks: applies the queued commands (arm, disarm, hold, resume, goal).
    void applyCommands(Pipeline& pipeline);
    // After a config reload: the path and load time the page shows.
    void configReloaded(const core::Config& cfg);
    // The stage's rate divisor for the loop rate (web.publish_rate_hz, at least 1).
    uint32_t rateDivisor() const { return divisor_; }
    web::Server& server() { return *server_; }
    void stop();

  private:
    WebLink(const core::Config& cfg);
    void addTrackPoint(double east_m, double north_m);

    const core::Config& cfg_;
    std::unique_ptr<web::Server> server_;
    uint32_t divisor_ = 1;
    double track_spacing_m_ = 0.5;  // doubles each time the track is thinned
    VisionScratch vision_;
};

}  // namespace snomote::daemon
