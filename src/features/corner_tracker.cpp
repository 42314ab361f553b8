#include "snomote/features/corner_tracker.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core/types.hpp>

namespace snomote::features {

bool trackerParamsFromConfig(const core::Config& cfg, TrackerParams& out, std::string& error) {
    const auto& f = cfg.features;
    if (f.tracker != "none" && f.tracker != "klt") {
        error = "features.tracker: '" + f.tracker + "' is not none or klt";
        return false;
    }
    out = TrackerParams{};
    out.enabled = f.tracker == "klt";
    out.window_px = static_cast<int>(f.tracker_window_px) | 1;
    out.levels = static_cast<int>(f.tracker_levels);
    out.fb_threshold_px = f.tracker_fb_px;
    out.min_distance_px = f.tracker_min_distance_px;
    return true;
}

CornerTracker::CornerTracker(const CornerParams& corners, const TrackerParams& params,
                             cv::Size frame_size, int level)
    : p_(params),
      size_(frame_size),
      corners_(corners, frame_size, level),
      capacity_(static_cast<size_t>(std::max(corners.capacity, 1))) {
    if (!p_.enabled) return;
    p_.window_px = std::max(p_.window_px | 1, 3);
    p_.levels = std::clamp(p_.levels, 0, 8);
    const cv::Size win(p_.window_px, p_.window_px);
    const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, p_.max_iterations,
                                p_.epsilon_px);
    forward_ = cv::SparsePyrLKOpticalFlow::create(win, p_.levels, crit, 0);
    backward_ = cv::SparsePyrLKOpticalFlow::create(win, p_.levels, crit, 0);
    // Warm the pyramids once at the frame's size: later builds reuse the buffers.
    const cv::Mat blank(frame_size, CV_8UC1, cv::Scalar(0));
    cv::buildOpticalFlowPyramid(blank, pyr_prev_, win, p_.levels, true);
    cv::buildOpticalFlowPyramid(blank, pyr_cur_, win, p_.levels, true);
    pts_.reserve(capacity_);
    next_.reserve(capacity_);
    back_.reserve(capacity_);
    status_.reserve(capacity_);
    back_status_.reserve(capacity_);
    err_.reserve(capacity_);
    back_err_.reserve(capacity_);
    ids_.reserve(capacity_);
    desc_.reserve(capacity_);
    candidates_.resize(capacity_);
    occ_cell_ = static_cast<float>(std::max(p_.min_distance_px, 1.0));
    occ_cols_ = static_cast<int>(std::ceil(static_cast<float>(frame_size.width) / occ_cell_));
    occ_rows_ = static_cast<int>(std::ceil(static_cast<float>(frame_size.height) / occ_cell_));
    occupied_.assign(static_cast<size_t>(occ_cols_ * occ_rows_), 0);
    bucket_count_.assign(static_cast<size_t>(corners.grid_cols * corners.grid_rows), 0);
}

void CornerTracker::reset() {
    has_prev_ = false;
    pts_.clear();
    ids_.clear();
    desc_.clear();
}

bool CornerTracker::inside(const cv::Point2f& p, const cv::Mat& mask) const {
    const float b = static_cast<float>(p_.window_px / 2 + 1);
    if (!(p.x >= b && p.y >= b && p.x <= static_cast<float>(size_.width - 1) - b &&
          p.y <= static_cast<float>(size_.height - 1) - b))
        return false;
    if (mask.empty()) return true;
    return mask.at<uint8_t>(static_cast<int>(std::lround(p.y)), static_cast<int>(std::lround(p.x))) != 0;
}

size_t CornerTracker::track(const cv::Mat& image, const cv::Mat& mask, std::span<slam::Observation> out) {
    stats_ = Stats{};
    if (!p_.enabled) return corners_.extract(image, mask, out);
    if (image.type() != CV_8UC1 || image.size() != size_) return 0;
    const bool has_mask = !mask.empty();
    if (has_mask && (mask.type() != CV_8UC1 || mask.size() != size_)) return 0;
    const size_t cap = std::min(capacity_, out.size());
    const cv::Size win(p_.window_px, p_.window_px);
    cv::buildOpticalFlowPyramid(image, pyr_cur_, win, p_.levels, true);
    size_t n = 0;
    if (has_prev_ && !pts_.empty()) {
        stats_.offered = pts_.size();
        forward_->calc(pyr_prev_, pyr_cur_, pts_, next_, status_, err_);
        if (p_.fb_threshold_px > 0.0) backward_->calc(pyr_cur_, pyr_prev_, next_, back_, back_status_, back_err_);
        const float fb2 = static_cast<float>(p_.fb_threshold_px * p_.fb_threshold_px);
        // Survivors, compacted in order (oldest tracks first).
        for (size_t i = 0; i < pts_.size() && n < cap; ++i) {
            if (!status_[i]) {
                ++stats_.lost_status;
                continue;
            }
            if (p_.fb_threshold_px > 0.0) {
                const cv::Point2f d = back_[i] - pts_[i];
                if (!back_status_[i] || !(d.x * d.x + d.y * d.y <= fb2)) {
                    ++stats_.lost_fb;
                    continue;
                }
            }
            if (!inside(next_[i], mask)) {
                ++stats_.lost_mask;
                continue;
            }
            pts_[n] = next_[i];
            ids_[n] = ids_[i];
            desc_[n] = desc_[i];
            ++n;
        }
        stats_.survived = n;
    }
    pts_.resize(n);
    ids_.resize(n);
    desc_.resize(n);
    // Top up: the extractor's corners, in its bucketing order, where the cells have room.
    if (n < cap) {
        const int cols = corners_.extractor().params().grid_cols;
        const int rows = corners_.extractor().params().grid_rows;
        const int per_bucket = std::max(1, static_cast<int>(capacity_) / (cols * rows));
        std::fill(occupied_.begin(), occupied_.end(), 0);
        std::fill(bucket_count_.begin(), bucket_count_.end(), 0);
        auto occ = [&](const cv::Point2f& p, int& cx, int& cy) {
            cx = std::clamp(static_cast<int>(p.x / occ_cell_), 0, occ_cols_ - 1);
            cy = std::clamp(static_cast<int>(p.y / occ_cell_), 0, occ_rows_ - 1);
        };
        auto bucket = [&](const cv::Point2f& p) {
            const int bx = std::clamp(static_cast<int>(p.x * static_cast<float>(cols) / static_cast<float>(size_.width)), 0, cols - 1);
            const int by = std::clamp(static_cast<int>(p.y * static_cast<float>(rows) / static_cast<float>(size_.height)), 0, rows - 1);
            return static_cast<size_t>(by * cols + bx);
        };
        auto mark = [&](const cv::Point2f& p) {
            int cx = 0, cy = 0;
            occ(p, cx, cy);
            occupied_[static_cast<size_t>(cy * occ_cols_ + cx)] = 1;
            ++bucket_count_[bucket(p)];
        };
        for (size_t i = 0; i < n; ++i) mark(pts_[i]);
        const size_t found = corners_.extract(image, mask, std::span<slam::Observation>(candidates_.data(), capacity_));
        for (size_t k = 0; k < found && n < cap; ++k) {
            const cv::Point2f p(candidates_[k].u_px, candidates_[k].v_px);
            if (bucket_count_[bucket(p)] >= per_bucket) continue;
            int cx = 0, cy = 0;
            occ(p, cx, cy);
            bool near = false;
            if (p_.min_distance_px > 0.0)
                for (int y = std::max(cy - 1, 0); y <= std::min(cy + 1, occ_rows_ - 1) && !near; ++y)
                    for (int x = std::max(cx - 1, 0); x <= std::min(cx + 1, occ_cols_ - 1); ++x)
                        if (occupied_[static_cast<size_t>(y * occ_cols_ + x)]) {
                            near = true;
                            break;
                        }
            if (near || !inside(p, mask)) continue;
            mark(p);
            pts_.push_back(p);
            ids_.push_back(next_id_);
            desc_.push_back(candidates_[k].descriptor);
            next_id_ = next_id_ == UINT32_MAX ? 1u : next_id_ + 1u;
            ++stats_.born;
            ++n;
        }
    }
    for (size_t i = 0; i < n; ++i) {
        slam::Observation& o = out[i];
        o.u_px = pts_[i].x;
        o.v_px = pts_[i].y;
        o.descriptor = desc_[i];
        o.track_id = ids_[i];
    }
    std::swap(pyr_prev_, pyr_cur_);
    has_prev_ = true;
    return n;
}

}  // namespace snomote::features
