#include "web_vision.h"

#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <algorithm>
#include <chrono>

#include "snomote/control/controller.h"
#include "snomote/core/log.h"
#include "snomote/sim/world.h"
#include "snomote/web/snapshot.h"

namespace snomote::daemon {

SimViewRenderer::SimViewRenderer(const core::Config& cfg, const sim::World& world)
    : terrain_(world.terrain()),
      intrinsics_(world.intrinsics()),
      appearance_(sim::AppearanceParams::fromConfig(cfg)) {
    thread_ = std::thread([this] { run(); });
}

SimViewRenderer::~SimViewRenderer() {
    {
        std::lock_guard<std::mutex> lock(mutex_);
        stop_ = true;
    }
    wake_.notify_one();
    thread_.join();
}

bool SimViewRenderer::request(const sim::CameraPose& cam, uint64_t frame_index, int64_t time_ns) {
    std::unique_lock<std::mutex> lock(mutex_, std::try_to_lock);
    if (!lock.owns_lock()) return false;
    pending_ = true;
    pending_cam_ = cam;
    pending_index_ = frame_index;
    pending_time_ns_ = time_ns;
    lock.unlock();
    wake_.notify_one();
    return true;
}

bool SimViewRenderer::take(cv::Mat& gray, uint64_t& index, int64_t& time_ns) {
    std::unique_lock<std::mutex> lock(mutex_, std::try_to_lock);
    if (!lock.owns_lock() || done_.empty() || done_index_ <= index) return false;
    done_.copyTo(gray);
    index = done_index_;
    time_ns = done_time_ns_;
    return true;
}

void SimViewRenderer::run() {
    // Low priority (nice 10, like the server's threads): the view gets what the loop leaves
    // over. Not SCHED_IDLE: on a busy laptop that starves the view completely.
    errno = 0;
    if (::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), 10) != 0)
        SNOMOTE_DEBUG("web", "simulator view renderer: setpriority: %s", std::strerror(errno));
    std::unique_ptr<sim::Renderer> renderer;
    cv::Mat work;
    for (;;) {
        sim::CameraPose cam;
        uint64_t index = 0;
        int64_t time_ns = 0;
        {
            std::unique_lock<std::mutex> lock(mutex_);
            wake_.wait(lock, [this] { return stop_ || pending_; });
            if (stop_) return;
            pending_ = false;
            cam = pending_cam_;
            index = pending_index_;
            time_ns = pending_time_ns_;
        }
        if (!renderer)
            renderer = std::make_unique<sim::Renderer>(terrain_, intrinsics_, appearance_, 1);
        renderer->render(cam, index, work, nullptr);
        {
            std::lock_guard<std::mutex> lock(mutex_);
            cv::swap(work, done_);
            done_index_ = index;
            done_time_ns_ = time_ns;
        }
        rendered_.fetch_add(1, std::memory_order_relaxed);
    }
}

void fillVisionSnapshot(const VisionFeed& feed, VisionScratch& scratch, web::VisionSnapshot& out) {
    // Frame: the simulator's view renderer, asked only while someone watches.
    if (feed.world && feed.sim_view) {
        if (feed.frames_wanted && feed.now_ns >= scratch.next_request_ns &&
            feed.sim_view->request(feed.world->cameraPoseNow(), scratch.requests + 1,
                                   feed.world->timeNs())) {
            ++scratch.requests;  // the frame's index (and its sensor-noise seed)
            scratch.next_request_ns =
                feed.now_ns + static_cast<int64_t>(1e9 / VisionScratch::kSimViewRateHz);
        }
        feed.sim_view->take(out.gray, out.frame_index, out.frame_time_ns);
    }
    // No horizon line or slope map without the vision stage.
    out.horizon_row.clear();
    out.slope_deg.release();
    out.slope_confidence.release();

    // DAMN votes and the chosen arc from the control stage.
    out.votes.clear();
    out.candidate_yaw_rps.clear();
    out.arc_px.clear();
    out.has_choice = false;
    if (!feed.controller) return;
    const control::Arbiter& arbiter = feed.controller->arbiter();
    const std::vector<float>& smoothed = arbiter.smoothed();
    const size_t n =
        std::min({smoothed.size(), static_cast<size_t>(std::max(0, arbiter.candidates())),
                  out.votes.capacity()});
    for (size_t i = 0; i < n; ++i) {
        out.votes.push_back(feed.controlling ? smoothed[i] : 0.0f);
        out.candidate_yaw_rps.push_back(static_cast<float>(arbiter.yawRate(static_cast<int>(i))));
    }
    const control::Decision& d = feed.controller->decision();
    if (!feed.controlling || d.index < 0) return;
    out.has_choice = true;
    out.chosen_yaw_rps = static_cast<float>(d.yaw_rate_rps);
    const control::SlopeAvoidance& slope = feed.controller->slopeAvoidance();
    if (d.index >= slope.arcs()) return;
    const int count = slope.arcPixelCount(d.index);
    const control::SlopeAvoidance::ArcPixel* px = slope.arcPixels(d.index);
    const size_t cap = out.arc_px.capacity();
    if (count <= 0 || cap < 2) return;
    // Evenly spaced samples of the arc's trajectory pixels, both ends included.
    const size_t samples = std::min(cap, static_cast<size_t>(count));
    for (size_t k = 0; k < samples; ++k) {
        const size_t i = samples == 1 ? 0 : k * static_cast<size_t>(count - 1) / (samples - 1);
        out.arc_px.emplace_back(static_cast<float>(px[i].u), static_cast<float>(px[i].v));
    }
}

}  // namespace snomote::daemon
