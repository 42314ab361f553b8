#include "web_vision.h"

#include <algorithm>

#include "snomote/control/controller.h"
#include "snomote/sim/world.h"
#include "snomote/web/snapshot.h"

namespace snomote::daemon {

void fillVisionSnapshot(const VisionFeed& feed, VisionScratch& scratch, web::VisionSnapshot& out) {
    // Frame: rendered by the simulator for the view, and only for someone watching (a render
    // costs milliseconds of the loop's time).
    sim::World* world = feed.world;
    if (world && feed.frames_wanted && world->framesDue() > scratch.rendered_index &&
        feed.now_ns >= scratch.next_render_ns) {
        world->renderDueFrame(out.gray, nullptr);  // into the snapshot's own buffer
        out.frame_time_ns = world->frameTimeNs();
        out.frame_index = world->framesDue();
        scratch.rendered_index = out.frame_index;
        scratch.next_render_ns =
            feed.now_ns + static_cast<int64_t>(1e9 / VisionScratch::kSimViewRateHz);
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
    const size_t n = std::min({smoothed.size(), static_cast<size_t>(std::max(0, arbiter.candidates())),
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
