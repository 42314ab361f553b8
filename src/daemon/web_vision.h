#pragma once
// The camera part of the operator's view: the one place that fills web::VisionSnapshot from
// the loop (called by WebLink::publish on the loop thread; no allocation after warm-up).
//
// Until the camera stages are in the loop, the frame comes from the simulator, rendered for
// the view by a SimViewRenderer on a low-priority thread of its own, from the camera
// pose the loop hands it while someone watches (the loop itself never renders: a 640x480
// render takes tens of milliseconds). On the rover there is no frame and the page says
// "no camera". The DAMN votes, the chosen yaw rate and the chosen arc come from the control
// stage already. When the vision stage lands, its outputs (gray frame, horizon row per
// column, slope grid) replace the simulator render here.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <thread>

#include <opencv2/core/mat.hpp>

#include "snomote/sim/camera_model.h"
#include "snomote/sim/renderer.h"

namespace snomote::core {
struct Config;
}
namespace snomote::sim {
class World;
}
namespace snomote::control {
class Controller;
}
namespace snomote::web {
struct VisionSnapshot;
}

namespace snomote::daemon {

// Renders simulator frames for the view on a low-priority thread of its own (nice 10), with a
// renderer of its own (built on the first request, about a second), never shared with the loop.
class SimViewRenderer {
  public:
    SimViewRenderer(const core::Config& cfg, const sim::World& world);
    ~SimViewRenderer();  // stops and joins the thread
    SimViewRenderer(const SimViewRenderer&) = delete;
    SimViewRenderer& operator=(const SimViewRenderer&) = delete;

    // Loop side, never blocks: asks for a frame from this camera pose (the newest request
    // wins). False when the renderer holds the lock right now (ask again later).
    bool request(const sim::CameraPose& cam, uint64_t frame_index, int64_t time_ns);
    // Loop side, never blocks: copies the newest finished frame into `gray` when it is newer
    // than `index` (and updates index and time_ns). No allocation once `gray` has its size.
    bool take(cv::Mat& gray, uint64_t& index, int64_t& time_ns);
    uint64_t rendered() const { return rendered_.load(std::memory_order_relaxed); }

  private:
    void run();

    const sim::Terrain& terrain_;
    sim::CameraIntrinsics intrinsics_;
    sim::AppearanceParams appearance_;
    std::mutex mutex_;
    std::condition_variable wake_;
    bool stop_ = false;
    bool pending_ = false;
    sim::CameraPose pending_cam_;
    uint64_t pending_index_ = 0;
    int64_t pending_time_ns_ = 0;
    cv::Mat done_;  // newest finished frame (swapped in by the thread)
    uint64_t done_index_ = 0;
    int64_t done_time_ns_ = 0;
    std::atomic<uint64_t> rendered_{0};
    std::thread thread_;
};

struct VisionFeed {
    int64_t now_ns = 0;
    bool frames_wanted = false;           // a client looks at frames (Server::framesWanted)
    sim::World* world = nullptr;          // the simulator, or null on the rover
    SimViewRenderer* sim_view = nullptr;  // with world: renders the view's frames
    const control::Controller* controller = nullptr;
    bool controlling = false;  // the control stage ran this tick (driving)
};

// State kept between calls.
struct VisionScratch {
    static constexpr double kSimViewRateHz = 2.0;  // loop time
    int64_t next_request_ns = 0;
    uint64_t requests = 0;
};

void fillVisionSnapshot(const VisionFeed& feed, VisionScratch& scratch, web::VisionSnapshot& out);

}  // namespace snomote::daemon
