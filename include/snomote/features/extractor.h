#pragma once
// Keypoints and binary descriptors for the localizer (thesis 4.2): ORB on the CLAHE-enhanced
// frame, only inside the ground mask (sky, mountains and clouds excluded as in the thesis),
// spread over the image by bucketing, at most `capacity` per frame.
//
// OpenCV's detectors allocate internally on every call; the extractor's own buffers are
// reused, so its steady-state allocations are OpenCV's alone.

#include <memory>
#include <span>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "snomote/slam/types.h"

namespace snomote::features {

struct ExtractorParams {
    int capacity = 300;        // features per frame, at most
    int grid_cols = 8;         // bucketing grid
    int grid_rows = 6;
    int oversample = 4;        // ORB is asked for capacity * oversample candidates
    double clahe_clip = 2.0;   // CLAHE clip limit (thesis 4.2.1)
    int clahe_tiles = 8;       // CLAHE tiles per side
    int fast_threshold = 10;   // ORB's FAST threshold (low-contrast snow needs a low one)
};

class FeatureExtractor {
public:
    explicit FeatureExtractor(const ExtractorParams& params);

    // CLAHE enhancement of a gray frame into `out` (reused).
    void enhance(const cv::Mat& gray, cv::Mat& out);
    // Detects on `image` (normally the enhanced frame) where `mask` is non-zero (empty mask =
    // everywhere), keeps the strongest per grid cell (capacity / cells each, then the
    // strongest of the rest up to capacity), and writes pixel + 256-bit descriptor into out.
    // Returns how many were written (<= min(capacity, out.size())).
    size_t extract(const cv::Mat& image, const cv::Mat& mask, std::span<slam::Observation> out);

private:
    ExtractorParams p_;
    cv::Ptr<cv::ORB> orb_;
    cv::Ptr<cv::CLAHE> clahe_;
    std::vector<cv::KeyPoint> candidates_, kept_;
    std::vector<int> per_cell_;
    cv::Mat descriptors_;
};

}  // namespace snomote::features
