#pragma once
// Frame-to-frame matching and the essential-matrix consistency check of thesis 4.2.1 (tables 4
// and 5): descriptor matches between two frames, then the matches a RANSAC essential matrix
// explains ("inliers"). Used by `snomote-bench features` to compare detectors; not on the hot
// path (OpenCV allocates per call).

#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

namespace snomote::features {

struct MatchParams {
    double ratio = 0.8;       // Lowe's ratio test: best distance < ratio * second best
    bool cross_check = true;  // keep a match only when each is the other's best
};

// Matches every row of `query` against `train` (CV_8U rows: Hamming; CV_32F: L2). Writes the
// accepted matches (queryIdx into query, trainIdx into train) to `out` and returns their
// number; 0 when either set is empty or the types differ.
int matchDescriptors(const cv::Mat& query, const cv::Mat& train, const MatchParams& params,
                     std::vector<cv::DMatch>& out);

struct EssentialParams {
    double threshold_px = 1.0;   // RANSAC: Sampson distance in pixels
    double confidence = 0.999;
};

struct EssentialResult {
    int inliers = 0;                                 // matches consistent with the best E
    cv::Matx33d rotation = cv::Matx33d::eye();       // camera 1 -> camera 2 (recoverPose)
    cv::Vec3d translation_dir{0.0, 0.0, 0.0};        // unit, in camera 2, up to sign/scale
    bool pose_valid = false;                         // recoverPose found the motion
};

// Estimates E from the point pairs p1[i] <-> p2[i] (pixels of the same pinhole camera `k`,
// five-point RANSAC, cv::findEssentialMat) and counts the inliers; with `inlier_mask` non-null
// also writes one byte per pair (1 = inlier). Fewer than five pairs give 0 inliers.
EssentialResult essentialInliers(const std::vector<cv::Point2f>& p1,
                                 const std::vector<cv::Point2f>& p2, const cv::Matx33d& k,
                                 const EssentialParams& params,
                                 std::vector<uint8_t>* inlier_mask = nullptr);

// Both steps on two described keypoint sets (from FeatureExtractor::detectAndDescribe).
struct PairResult {
    int matches = 0;
    EssentialResult essential;
};
PairResult matchPair(const std::vector<cv::KeyPoint>& kp1, const cv::Mat& d1,
                     const std::vector<cv::KeyPoint>& kp2, const cv::Mat& d2, const cv::Matx33d& k,
                     const MatchParams& match = {}, const EssentialParams& essential = {});

}  // namespace snomote::features
