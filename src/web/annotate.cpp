#include "annotate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

namespace snomote::web {
namespace {

const cv::Scalar kHorizon(0, 255, 255);  // BGR
const cv::Scalar kArc(60, 220, 60);
const cv::Scalar kVote(230, 200, 120);
const cv::Scalar kText(255, 255, 255);

// Green (level) through yellow to red (steep) over 0..20 degrees of slope.
cv::Scalar slopeColour(float slope_deg) {
    const double t = std::clamp(std::fabs(static_cast<double>(slope_deg)) / 20.0, 0.0, 1.0);
    return t < 0.5 ? cv::Scalar(0, 255, 510.0 * t) : cv::Scalar(0, 255.0 * (2.0 - 2.0 * t), 255);
}

void drawSlope(const VisionSnapshot& v, cv::Mat& bgr) {
    if (v.slope_deg.empty() || v.slope_deg.type() != CV_32F || v.slope_cell_x_px <= 0.0f ||
        v.slope_cell_y_px <= 0.0f)
        return;
    const bool have_conf =
        v.slope_confidence.size() == v.slope_deg.size() && v.slope_confidence.type() == CV_32F;
    const cv::Rect image(0, 0, bgr.cols, bgr.rows);
    for (int r = 0; r < v.slope_deg.rows; ++r) {
        for (int c = 0; c < v.slope_deg.cols; ++c) {
            const float slope = v.slope_deg.at<float>(r, c);
            const float conf = have_conf ? v.slope_confidence.at<float>(r, c) : 1.0f;
            if (!std::isfinite(slope) || !(conf > 0.05f)) continue;
            const float cx = v.slope_origin_x_px + static_cast<float>(c) * v.slope_cell_x_px;
            const float cy = v.slope_origin_y_px + static_cast<float>(r) * v.slope_cell_y_px;
            const cv::Rect cell =
                cv::Rect(static_cast<int>(std::lround(cx - v.slope_cell_x_px / 2)),
                         static_cast<int>(std::lround(cy - v.slope_cell_y_px / 2)),
                         static_cast<int>(std::lround(v.slope_cell_x_px)),
                         static_cast<int>(std::lround(v.slope_cell_y_px))) &
                image;
            if (cell.empty()) continue;
            const double alpha = 0.5 * static_cast<double>(std::min(1.0f, conf));
            cv::Mat roi = bgr(cell);
            const cv::Mat colour(roi.size(), roi.type(), slopeColour(slope));
            cv::addWeighted(roi, 1.0 - alpha, colour, alpha, 0.0, roi);
        }
    }
}

void drawHorizon(const VisionSnapshot& v, cv::Mat& bgr) {
    const int n = std::min(static_cast<int>(v.horizon_row.size()), bgr.cols);
    for (int u = 1; u < n; ++u) {
        const int a = v.horizon_row[static_cast<size_t>(u - 1)],
                  b = v.horizon_row[static_cast<size_t>(u)];
        if (a < 0 || b < 0) continue;
        cv::line(bgr, {u - 1, a}, {u, b}, kHorizon, 1, cv::LINE_AA);
    }
}

void drawArc(const VisionSnapshot& v, cv::Mat& bgr) {
    for (size_t i = 1; i < v.arc_px.size(); ++i) {
        const cv::Point2f a = v.arc_px[i - 1], b = v.arc_px[i];
        cv::line(bgr,
                 cv::Point(static_cast<int>(std::lround(a.x)), static_cast<int>(std::lround(a.y))),
                 cv::Point(static_cast<int>(std::lround(b.x)), static_cast<int>(std::lround(b.y))),
                 kArc, 2, cv::LINE_AA);
    }
}

void drawVotes(const VisionSnapshot& v, cv::Mat& bgr) {
    const size_t n = std::min(v.votes.size(), v.candidate_yaw_rps.size());
    if (n < 2) return;
    float max_rate = 0.0f;
    for (size_t i = 0; i < n; ++i) max_rate = std::max(max_rate, std::fabs(v.candidate_yaw_rps[i]));
    if (!(max_rate > 0.0f)) return;
    const int strip_h = std::max(16, bgr.rows / 6);
    const cv::Rect strip(0, bgr.rows - strip_h, bgr.cols, strip_h);
    cv::Mat roi = bgr(strip);
    roi *= 0.35;  // darken under the bars so they read on snow
    const double half = (bgr.cols - 8) / 2.0;
    // Counter-clockwise (left) turns are positive: they go on the left of the strip.
    auto xOf = [&](float rate) {
        return static_cast<int>(
            std::lround(bgr.cols / 2.0 - static_cast<double>(rate / max_rate) * half));
    };
    const int bar_w = std::max(1, static_cast<int>(2.0 * half / static_cast<double>(n)) - 1);
    // The arbiter's votes are often all close to 1 (a broad goal preference, no slope veto):
    // bars span the votes' own range so their shape shows, and the caption gives the range.
    float lo = 1.0f, hi = 0.0f;
    for (size_t i = 0; i < n; ++i) {
        lo = std::min(lo, std::clamp(v.votes[i], 0.0f, 1.0f));
        hi = std::max(hi, std::clamp(v.votes[i], 0.0f, 1.0f));
    }
    const float span = std::max(hi - lo, 0.02f);
    for (size_t i = 0; i < n; ++i) {
        const float t = (std::clamp(v.votes[i], 0.0f, 1.0f) - lo) / span;
        const int x = xOf(v.candidate_yaw_rps[i]);
        const int h =
            static_cast<int>(std::lround((0.15f + 0.85f * t) * static_cast<float>(strip_h - 4)));
        cv::rectangle(bgr, cv::Rect(x - bar_w / 2, bgr.rows - 2 - h, bar_w, std::max(1, h)), kVote,
                      cv::FILLED);
    }
    char label[48];
    std::snprintf(label, sizeof label, "DAMN votes %.2f..%.2f", static_cast<double>(lo),
                  static_cast<double>(hi));
    const double scale = std::max(0.3, bgr.cols / 1100.0);
    cv::putText(bgr, label, {4, bgr.rows - strip_h - 4}, cv::FONT_HERSHEY_SIMPLEX, scale,
                cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
    cv::putText(bgr, label, {4, bgr.rows - strip_h - 4}, cv::FONT_HERSHEY_SIMPLEX, scale, kText, 1,
                cv::LINE_AA);
    if (v.has_choice) {
        const int x = xOf(std::clamp(v.chosen_yaw_rps, -max_rate, max_rate));
        cv::line(bgr, {x, bgr.rows - strip_h}, {x, bgr.rows - 1}, kArc, 2);
    }
}

void drawCaption(const Snapshot& s, cv::Mat& bgr, const char* what) {
    char text[96];
    const int64_t day_s = (s.wall_ns / 1'000'000'000) % 86400;
    std::snprintf(text, sizeof text, "%s  %s  t=%.1fs  %02d:%02d:%02dZ", what, s.state,
                  static_cast<double>(s.mono_ns - s.start_ns) * 1e-9,
                  static_cast<int>(day_s / 3600), static_cast<int>(day_s / 60 % 60),
                  static_cast<int>(day_s % 60));
    const double scale = std::max(0.35, bgr.cols / 900.0);
    cv::putText(bgr, text, {4, static_cast<int>(14 * scale / 0.35)}, cv::FONT_HERSHEY_SIMPLEX,
                scale, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
    cv::putText(bgr, text, {4, static_cast<int>(14 * scale / 0.35)}, cv::FONT_HERSHEY_SIMPLEX,
                scale, kText, 1, cv::LINE_AA);
}

}  // namespace

bool annotateFrame(const Snapshot& s, cv::Mat& bgr) {
    const VisionSnapshot& v = s.vision;
    if (v.gray.empty() || v.gray.type() != CV_8U) return false;
    cv::cvtColor(v.gray, bgr, cv::COLOR_GRAY2BGR);
    drawSlope(v, bgr);
    drawHorizon(v, bgr);
    drawArc(v, bgr);
    drawVotes(v, bgr);
    char what[32];
    std::snprintf(what, sizeof what, "frame %llu", static_cast<unsigned long long>(v.frame_index));
    drawCaption(s, bgr, what);
    return true;
}

void drawNoCamera(const Snapshot& s, int width, int height, cv::Mat& bgr) {
    bgr.create(height, width, CV_8UC3);
    bgr.setTo(cv::Scalar(60, 50, 40));
    drawCaption(s, bgr, "no camera");
}

}  // namespace snomote::web
