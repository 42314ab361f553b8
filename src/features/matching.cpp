#include "snomote/features/matching.h"

#include <opencv2/calib3d.hpp>

namespace snomote::features {

int matchDescriptors(const cv::Mat& query, const cv::Mat& train, const MatchParams& params,
                     std::vector<cv::DMatch>& out) {
    out.clear();
    if (query.empty() || train.empty() || query.type() != train.type() ||
        query.cols != train.cols)
        return 0;
    const int norm = query.type() == CV_8U ? cv::NORM_HAMMING : cv::NORM_L2;
    cv::BFMatcher matcher(norm, false);
    std::vector<std::vector<cv::DMatch>> knn;
    matcher.knnMatch(query, train, knn, 2);
    std::vector<int> back;  // best query row for each train row
    if (params.cross_check) {
        std::vector<std::vector<cv::DMatch>> rev;
        matcher.knnMatch(train, query, rev, 1);
        back.assign(static_cast<size_t>(train.rows), -1);
        for (const auto& r : rev)
            if (!r.empty()) back[static_cast<size_t>(r[0].queryIdx)] = r[0].trainIdx;
    }
    for (const auto& m : knn) {
        if (m.empty()) continue;
        // A lone candidate (train has one row) passes the ratio test.
        if (m.size() > 1 &&
            !(static_cast<double>(m[0].distance) < params.ratio * static_cast<double>(m[1].distance)))
            continue;
        if (params.cross_check && back[static_cast<size_t>(m[0].trainIdx)] != m[0].queryIdx)
            continue;
        out.push_back(m[0]);
    }
    return static_cast<int>(out.size());
}

EssentialResult essentialInliers(const std::vector<cv::Point2f>& p1,
                                 const std::vector<cv::Point2f>& p2, const cv::Matx33d& k,
                                 const EssentialParams& params,
                                 std::vector<uint8_t>* inlier_mask) {
    EssentialResult r;
    if (inlier_mask) inlier_mask->assign(p1.size(), 0);
    if (p1.size() != p2.size() || p1.size() < 5) return r;
    cv::Mat mask;
    const cv::Mat e = cv::findEssentialMat(p1, p2, cv::Mat(k), cv::RANSAC, params.confidence,
                                           params.threshold_px, mask);
    if (e.rows < 3 || mask.empty()) return r;
    r.inliers = cv::countNonZero(mask);
    if (inlier_mask)
        for (size_t i = 0; i < p1.size(); ++i) (*inlier_mask)[i] = mask.at<uint8_t>(static_cast<int>(i)) ? 1 : 0;
    // findEssentialMat may stack several solutions; the mask belongs to the first.
    cv::Mat rot, t;
    const int good = cv::recoverPose(e.rowRange(0, 3), p1, p2, cv::Mat(k), rot, t, mask.clone());
    if (good > 0) {
        r.rotation = cv::Matx33d(rot);
        r.translation_dir = cv::Vec3d(t.at<double>(0), t.at<double>(1), t.at<double>(2));
        r.pose_valid = true;
    }
    return r;
}

PairResult matchPair(const std::vector<cv::KeyPoint>& kp1, const cv::Mat& d1,
                     const std::vector<cv::KeyPoint>& kp2, const cv::Mat& d2, const cv::Matx33d& k,
                     const MatchParams& match, const EssentialParams& essential) {
    PairResult r;
    std::vector<cv::DMatch> m;
    r.matches = matchDescriptors(d1, d2, match, m);
    std::vector<cv::Point2f> p1, p2;
    p1.reserve(m.size());
    p2.reserve(m.size());
    for (const cv::DMatch& x : m) {
        p1.push_back(kp1[static_cast<size_t>(x.queryIdx)].pt);
        p2.push_back(kp2[static_cast<size_t>(x.trainIdx)].pt);
    }
    r.essential = essentialInliers(p1, p2, k, essential);
    return r;
}

}  // namespace snomote::features
