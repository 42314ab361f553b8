#pragma once
// The realism check of thesis table 4: SIFT features on the ground of a raw frame, and after
// CLAHE enhancement (the thesis finds few on raw glacier images and five to ten times more
// after CLAHE). Used by snomote-sim render and snomote-bench render.

#include <opencv2/core/mat.hpp>

namespace snomote::sim {

struct FeatureCounts {
    int raw = 0;
    int clahe = 0;
};

// Counts cv::SIFT keypoints inside `mask` (255 = count) on `gray` and on its CLAHE enhancement
// (clip limit 2, 8 x 8 tiles). Not for the hot path (allocates).
FeatureCounts countSiftFeatures(const cv::Mat& gray, const cv::Mat& mask);

}  // namespace snomote::sim
