#include "web_vision.h"

#include <algorithm>
#include <cmath>

#include "snomote/control/controller.h"
#include "snomote/web/snapshot.h"
#include "vision_stage.h"

namespace snomote::daemon {

void fillVisionSnapshot(const VisionFeed& feed, VisionScratch& scratch, web::VisionSnapshot& out) {
    // The camera stages' newest frame, copied once per frame (copyTo reuses the buffers).
    const VisionStage* v = feed.vision;
    if (v && v->frames() > 0 && v->frames() != scratch.frames_copied) {
        scratch.frames_copied = v->frames();
        v->frame().copyTo(out.gray);
        out.frame_index = v->frames();
        out.frame_time_ns = v->frameProcessedNs();
        // Horizon row per column, -1 where it lies outside the image.
        const std::vector<float>& rows = v->horizonResult().rows;
        out.horizon_row.clear();
        const size_t n = std::min(rows.size(), out.horizon_row.capacity());
        for (size_t c = 0; c < n; ++c) {
            const float r = rows[c];
            out.horizon_row.push_back(std::isfinite(r) && r >= 0.0f && r < out.gray.rows
                                          ? static_cast<int16_t>(std::lround(r))
                                          : int16_t{-1});
        }
        // The slope grid; invalid cells have confidence 0 (slope_map.h).
        const slope::SlopeGrid& g = v->slopes();
        g.slope_deg.copyTo(out.slope_deg);
        g.confidence.copyTo(out.slope_confidence);
        out.slope_origin_x_px = static_cast<float>(g.centerX(0));
        out.slope_origin_y_px = static_cast<float>(g.centerY(0));
        out.slope_cell_x_px = out.slope_cell_y_px = static_cast<float>(g.spacing_px);
    }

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
