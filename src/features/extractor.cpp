#include "snomote/features/extractor.h"

#include <algorithm>
#include <cstring>

namespace snomote::features {

FeatureExtractor::FeatureExtractor(const ExtractorParams& params) : p_(params) {
    orb_ = cv::ORB::create(p_.capacity * p_.oversample, 1.2f, 8, 31, 0, 2, cv::ORB::HARRIS_SCORE,
                           31, p_.fast_threshold);
    clahe_ = cv::createCLAHE(p_.clahe_clip, cv::Size(p_.clahe_tiles, p_.clahe_tiles));
    candidates_.reserve(static_cast<size_t>(p_.capacity * p_.oversample) * 2);
    kept_.reserve(static_cast<size_t>(p_.capacity));
    per_cell_.assign(static_cast<size_t>(p_.grid_cols * p_.grid_rows), 0);
}

void FeatureExtractor::enhance(const cv::Mat& gray, cv::Mat& out) { clahe_->apply(gray, out); }

size_t FeatureExtractor::extract(const cv::Mat& image, const cv::Mat& mask,
                                 std::span<slam::Observation> out) {
    candidates_.clear();
    orb_->detect(image, candidates_, mask);
    std::sort(candidates_.begin(), candidates_.end(),
              [](const cv::KeyPoint& a, const cv::KeyPoint& b) { return a.response > b.response; });
    const size_t cap = std::min(static_cast<size_t>(p_.capacity), out.size());
    const int cells = p_.grid_cols * p_.grid_rows;
    const int per_cell = std::max(1, static_cast<int>(cap) / cells);
    std::fill(per_cell_.begin(), per_cell_.end(), 0);
    kept_.clear();
    // First pass: the strongest few per cell, so texture-poor parts of the image still give
    // measurements; second pass: the strongest of the rest.
    for (int pass = 0; pass < 2 && kept_.size() < cap; ++pass) {
        for (cv::KeyPoint& k : candidates_) {
            if (kept_.size() >= cap) break;
            if (k.class_id == -2) continue;  // taken in the first pass
            const int cx = std::clamp(static_cast<int>(k.pt.x * p_.grid_cols / image.cols), 0,
                                      p_.grid_cols - 1);
            const int cy = std::clamp(static_cast<int>(k.pt.y * p_.grid_rows / image.rows), 0,
                                      p_.grid_rows - 1);
            int& n = per_cell_[static_cast<size_t>(cy * p_.grid_cols + cx)];
            if (pass == 0 && n >= per_cell) continue;
            ++n;
            kept_.push_back(k);
            k.class_id = -2;
        }
    }
    if (kept_.empty()) return 0;
    orb_->compute(image, kept_, descriptors_);  // may drop keypoints near the border
    const size_t n = std::min(kept_.size(), static_cast<size_t>(descriptors_.rows));
    for (size_t i = 0; i < n; ++i) {
        out[i].u_px = kept_[i].pt.x;
        out[i].v_px = kept_[i].pt.y;
        std::memcpy(out[i].descriptor.data(), descriptors_.ptr(static_cast<int>(i)),
                    out[i].descriptor.size());
    }
    return n;
}

}  // namespace snomote::features
