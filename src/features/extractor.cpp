#include "snomote/features/extractor.h"

#include "bucketing.h"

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
constexpr std::array<DetectorName, 7> kNames = {{{Detector::Orb, "orb"},
                                                 {Detector::Gftt, "gftt"},
                                                 {Detector::Harris, "harris"},
                                                 {Detector::Sift, "sift"},
                                                 {Detector::Akaze, "akaze"},
                                                 {Detector::Mser, "mser"},
                                                 {Detector::HarrisBrief, "harris-brief"}}};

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
        case Detector::HarrisBrief:
            break;  // CornerExtractor, made for the first frame's size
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
    detail::bucketStrongest(
        order_, [this](int i) { return candidates_[static_cast<size_t>(i)].pt; }, size,
        p_.grid_cols, p_.grid_rows, cap, per_cell_, taken_, kept_idx_);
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
    if (p_.detector == Detector::HarrisBrief) {
        const size_t n = runCorners(image, mask, cap);
        descriptors.create(static_cast<int>(n), static_cast<int>(slam::Descriptor{}.size()), CV_8U);
        for (size_t i = 0; i < n; ++i) {
            const slam::Observation& o = corner_out_[i];
            keypoints.emplace_back(cv::Point2f(o.u_px, o.v_px), 31.0f, 0.0f);
            std::memcpy(descriptors.ptr(static_cast<int>(i)), o.descriptor.data(), o.descriptor.size());
        }
        return n;
    }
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

size_t FeatureExtractor::runCorners(const cv::Mat& image, const cv::Mat& mask, size_t cap) {
    if (!corners_ || corners_->frameSize() != image.size()) {
        CornerParams cp;
        cp.capacity = p_.capacity;
        cp.grid_cols = p_.grid_cols;
        cp.grid_rows = p_.grid_rows;
        cp.oversample = p_.oversample;
        cp.quality = p_.gftt_quality;
        cp.min_distance_px = p_.gftt_min_distance_px;
        cp.noise_gray = p_.noise_gray;
        cp.noise_false_alarm = p_.noise_false_alarm;
        cp.noise_from_frame = p_.noise_from_frame;
        corners_ = std::make_unique<CornerExtractor>(cp, image.size());
        corner_out_.resize(static_cast<size_t>(std::max(0, p_.capacity)));
    }
    return corners_->extract(image, mask, std::span<slam::Observation>(corner_out_.data(), cap));
}

size_t FeatureExtractor::extract(const cv::Mat& image, const cv::Mat& mask,
                                 std::span<slam::Observation> out) {
    if (!binaryDescriptor(p_.detector)) return 0;
    const size_t cap = std::min(static_cast<size_t>(std::max(0, p_.capacity)), out.size());
    if (p_.detector == Detector::HarrisBrief) {
        const size_t n = image.empty() || cap == 0 ? 0 : runCorners(image, mask, cap);
        std::copy_n(corner_out_.begin(), n, out.begin());
        return n;
    }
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
