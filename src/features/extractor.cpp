#include "snomote/features/extractor.h"

#include <algorithm>
#include <array>
#include <cstring>
#include <numeric>

namespace snomote::features {

namespace {

struct DetectorName {
    Detector detector;
    std::string_view name;
};
constexpr std::array<DetectorName, 6> kNames = {{{Detector::Orb, "orb"},
                                                 {Detector::Gftt, "gftt"},
                                                 {Detector::Harris, "harris"},
                                                 {Detector::Sift, "sift"},
                                                 {Detector::Akaze, "akaze"},
                                                 {Detector::Mser, "mser"}}};

// ORB's border: its detector ignores this margin, and its descriptor drops keypoints inside it.
constexpr int kOrbEdgePx = 31;

}  // namespace

std::string_view detectorName(Detector d) {
    for (const DetectorName& n : kNames)
        if (n.detector == d) return n.name;
    return "?";
}

bool detectorFromName(std::string_view name, Detector& out) {
    for (const DetectorName& n : kNames) {
        if (n.name == name) {
            out = n.detector;
            return true;
        }
    }
    return false;
}

bool binaryDescriptor(Detector d) { return d != Detector::Sift; }

FeatureExtractor::FeatureExtractor(const ExtractorParams& params) : p_(params) {
    const int n = p_.capacity * p_.oversample;
    switch (p_.detector) {
        case Detector::Orb:
            detector_ = cv::ORB::create(n, 1.2f, 8, kOrbEdgePx, 0, 2, cv::ORB::HARRIS_SCORE, 31,
                                        p_.fast_threshold);
            break;
        case Detector::Gftt:
        case Detector::Harris:
            detector_ = cv::GFTTDetector::create(n, p_.gftt_quality, p_.gftt_min_distance_px, 3,
                                                 p_.detector == Detector::Harris, 0.04);
            break;
        case Detector::Sift:
            detector_ = cv::SIFT::create(n);  // OpenCV's defaults otherwise, as the thesis
            break;
        case Detector::Akaze:
            // 256-bit MLDB so the descriptor fits slam::Descriptor.
            detector_ = cv::AKAZE::create(cv::AKAZE::DESCRIPTOR_MLDB, 256, 3);
            break;
        case Detector::Mser:
            detector_ = cv::MSER::create();
            break;
    }
    if (p_.detector == Detector::Gftt || p_.detector == Detector::Harris ||
        p_.detector == Detector::Mser) {
        // Descriptor only: one pyramid level (the detectors find corners at scale 1), upright
        // (the rover stays nearly level, so orientation would only cost distinctiveness).
        describer_ = cv::ORB::create(n, 1.2f, 1, kOrbEdgePx, 0, 2, cv::ORB::HARRIS_SCORE, 31, 20);
    }
    clahe_ = cv::createCLAHE(p_.clahe_clip, cv::Size(p_.clahe_tiles, p_.clahe_tiles));
    candidates_.reserve(static_cast<size_t>(n) * 2);
    order_.reserve(static_cast<size_t>(n) * 2);
    taken_.reserve(static_cast<size_t>(n) * 2);
    kept_idx_.reserve(static_cast<size_t>(p_.capacity));
    kept_.reserve(static_cast<size_t>(p_.capacity));
    per_cell_.assign(static_cast<size_t>(p_.grid_cols * p_.grid_rows), 0);
}

void FeatureExtractor::enhance(const cv::Mat& gray, cv::Mat& out) { clahe_->apply(gray, out); }

void FeatureExtractor::bucket(const cv::Size& size, size_t cap) {
    order_.resize(candidates_.size());
    std::iota(order_.begin(), order_.end(), 0);
    // Stable: detectors without a response (MSER) keep their own order.
    std::stable_sort(order_.begin(), order_.end(), [this](int a, int b) {
        return candidates_[static_cast<size_t>(a)].response >
               candidates_[static_cast<size_t>(b)].response;
    });
    taken_.assign(candidates_.size(), 0);
    const int cells = p_.grid_cols * p_.grid_rows;
    const int per_cell = std::max(1, static_cast<int>(cap) / cells);
    std::fill(per_cell_.begin(), per_cell_.end(), 0);
    kept_idx_.clear();
    // First pass: the strongest few per cell, so texture-poor parts of the image still give
    // measurements; second pass: the strongest of the rest.
    for (int pass = 0; pass < 2 && kept_idx_.size() < cap; ++pass) {
        for (int i : order_) {
            if (kept_idx_.size() >= cap) break;
            const size_t ui = static_cast<size_t>(i);
            if (taken_[ui]) continue;
            const cv::KeyPoint& k = candidates_[ui];
            const int cx = std::clamp(static_cast<int>(k.pt.x * static_cast<float>(p_.grid_cols) /
                                                       static_cast<float>(size.width)),
                                      0, p_.grid_cols - 1);
            const int cy = std::clamp(static_cast<int>(k.pt.y * static_cast<float>(p_.grid_rows) /
                                                       static_cast<float>(size.height)),
                                      0, p_.grid_rows - 1);
            int& n = per_cell_[static_cast<size_t>(cy * p_.grid_cols + cx)];
            if (pass == 0 && n >= per_cell) continue;
            ++n;
            kept_idx_.push_back(i);
            taken_[ui] = 1;
        }
    }
}

size_t FeatureExtractor::detectAndDescribe(const cv::Mat& image, const cv::Mat& mask,
                                           std::vector<cv::KeyPoint>& keypoints,
                                           cv::Mat& descriptors) {
    return run(image, mask, static_cast<size_t>(std::max(0, p_.capacity)), keypoints, descriptors);
}

size_t FeatureExtractor::run(const cv::Mat& image, const cv::Mat& mask, size_t cap,
                             std::vector<cv::KeyPoint>& keypoints, cv::Mat& descriptors) {
    keypoints.clear();
    candidates_.clear();
    if (image.empty() || cap == 0) return 0;
    if (describer_) {
        detector_->detect(image, candidates_, mask);
        // Upright descriptors; drop what the descriptor would drop, so bucketing counts only
        // keypoints that will be described.
        cv::KeyPointsFilter::runByImageBorder(candidates_, image.size(), kOrbEdgePx);
        for (cv::KeyPoint& k : candidates_) {
            k.angle = 0.0f;
            k.octave = 0;
        }
        bucket(image.size(), cap);
        for (int i : kept_idx_) keypoints.push_back(candidates_[static_cast<size_t>(i)]);
        if (keypoints.empty()) return 0;
        describer_->compute(image, keypoints, descriptors);
    } else {
        // These detectors build their scale space once for detection and description, so
        // describing every candidate and keeping the bucketed rows is cheaper than describing
        // the kept ones in a second pass.
        detector_->detectAndCompute(image, mask, candidates_, all_descriptors_);
        bucket(image.size(), cap);
        if (kept_idx_.empty()) return 0;
        descriptors.create(static_cast<int>(kept_idx_.size()), all_descriptors_.cols,
                           all_descriptors_.type());
        for (size_t r = 0; r < kept_idx_.size(); ++r) {
            keypoints.push_back(candidates_[static_cast<size_t>(kept_idx_[r])]);
            all_descriptors_.row(kept_idx_[r]).copyTo(descriptors.row(static_cast<int>(r)));
        }
    }
    return std::min(keypoints.size(), static_cast<size_t>(descriptors.rows));
}

size_t FeatureExtractor::extract(const cv::Mat& image, const cv::Mat& mask,
                                 std::span<slam::Observation> out) {
    if (!binaryDescriptor(p_.detector)) return 0;
    const size_t cap = std::min(static_cast<size_t>(std::max(0, p_.capacity)), out.size());
    const size_t found = run(image, mask, cap, kept_, descriptors_);
    if (found == 0 || descriptors_.type() != CV_8U ||
        static_cast<size_t>(descriptors_.cols) != slam::Descriptor{}.size())
        return 0;
    const size_t n = std::min(found, out.size());
    for (size_t i = 0; i < n; ++i) {
        out[i].u_px = kept_[i].pt.x;
        out[i].v_px = kept_[i].pt.y;
        std::memcpy(out[i].descriptor.data(), descriptors_.ptr(static_cast<int>(i)),
                    out[i].descriptor.size());
    }
    return n;
}

}  // namespace snomote::features
