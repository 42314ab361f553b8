#include "snomote/features/matching.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "snomote/features/extractor.h"

namespace snomote::features {
namespace {

const cv::Matx33d kK(560.0, 0.0, 319.5, 0.0, 560.0, 239.5, 0.0, 0.0, 1.0);

bool projectPoint(const cv::Vec3d& x_cam, cv::Point2f& px) {
    if (x_cam[2] < 0.1) return false;
    px.x = static_cast<float>(kK(0, 0) * x_cam[0] / x_cam[2] + kK(0, 2));
    px.y = static_cast<float>(kK(1, 1) * x_cam[1] / x_cam[2] + kK(1, 2));
    return px.x >= 0 && px.x < 640 && px.y >= 0 && px.y < 480;
}

// A scene of points at 4-20 m seen from two cameras with a known motion, 256-bit descriptors
// that differ by a few bits between the views, geometric outliers (right descriptor, wrong
// place) and distractors (random descriptors) in the second view.
struct SyntheticPair {
    std::vector<cv::KeyPoint> kp1, kp2;
    cv::Mat d1, d2;
    int true_pairs = 0;          // rows 0..true_pairs-1 of view 1 match the same rows of view 2
    int geometric_outliers = 0;  // the next rows: same descriptor, random position in view 2
    cv::Matx33d r;               // x2 = r * x1 + t
    cv::Vec3d t;
};

SyntheticPair makePair(int points, int outliers, int distractors) {
    SyntheticPair s;
    std::mt19937 rng(42);
    std::uniform_real_distribution<double> ux(-6.0, 6.0), uy(-1.0, 2.0), uz(4.0, 20.0);
    std::uniform_int_distribution<int> byte(0, 255), bit(0, 255);
    std::normal_distribution<double> noise(0.0, 0.3);
    // Camera 2: 0.5 m forward, 0.15 m right, yawed 3 degrees (about the camera's y axis).
    const double a = 3.0 * CV_PI / 180.0;
    s.r = cv::Matx33d(std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a));
    const cv::Vec3d c2(0.15, 0.0, 0.5);  // centre of camera 2 in camera 1
    s.t = -(s.r * c2);
    auto randomDescriptor = [&](cv::Mat row) {
        for (int j = 0; j < 32; ++j) row.at<uint8_t>(j) = static_cast<uint8_t>(byte(rng));
    };
    std::vector<cv::Mat> rows1, rows2;
    auto addPoint = [&](bool outlier) {
        for (;;) {
            const cv::Vec3d x1(ux(rng), uy(rng), uz(rng));
            const cv::Vec3d x2 = s.r * x1 + s.t;
            cv::Point2f p1, p2;
            if (!projectPoint(x1, p1) || !projectPoint(x2, p2)) continue;
            if (outlier) p2 = cv::Point2f(static_cast<float>(std::uniform_real_distribution<>(0, 639)(rng)),
                                          static_cast<float>(std::uniform_real_distribution<>(0, 479)(rng)));
            p2.x += static_cast<float>(noise(rng));
            p2.y += static_cast<float>(noise(rng));
            cv::Mat d(1, 32, CV_8U);
            randomDescriptor(d);
            cv::Mat e = d.clone();
            for (int f = 0; f < 12; ++f) {  // 12 of 256 bits differ between the views
                const int b = bit(rng);
                e.at<uint8_t>(b / 8) ^= static_cast<uint8_t>(1u << (b % 8));
            }
            s.kp1.emplace_back(p1, 7.0f);
            s.kp2.emplace_back(p2, 7.0f);
            rows1.push_back(d);
            rows2.push_back(e);
            return;
        }
    };
    for (int i = 0; i < points; ++i) addPoint(false);
    for (int i = 0; i < outliers; ++i) addPoint(true);
    s.true_pairs = points;
    s.geometric_outliers = outliers;
    for (int i = 0; i < distractors; ++i) {
        cv::Mat d(1, 32, CV_8U);
        randomDescriptor(d);
        s.kp2.emplace_back(cv::Point2f(static_cast<float>(i % 640), static_cast<float>((i * 7) % 480)), 7.0f);
        rows2.push_back(d);
    }
    cv::vconcat(rows1, s.d1);
    cv::vconcat(rows2, s.d2);
    return s;
}

double angleDeg(const cv::Vec3d& a, const cv::Vec3d& b) {
    const double c = std::abs(a.dot(b)) / (cv::norm(a) * cv::norm(b));
    return std::acos(std::min(1.0, c)) * 180.0 / CV_PI;
}

TEST(MatchDescriptors, FindsTheTrueCorrespondences) {
    const SyntheticPair s = makePair(200, 20, 100);
    std::vector<cv::DMatch> m;
    const int n = matchDescriptors(s.d1, s.d2, MatchParams{}, m);
    // Every view-1 feature has its counterpart 12 bits away; random descriptors are ~128 away.
    EXPECT_EQ(n, s.true_pairs + s.geometric_outliers);
    for (const cv::DMatch& x : m) EXPECT_EQ(x.queryIdx, x.trainIdx);
}

TEST(MatchDescriptors, RatioTestAndCrossCheckRejectAmbiguity) {
    SyntheticPair s = makePair(50, 0, 0);
    // View 2 gets a copy of feature 0's descriptor: two equally good candidates.
    cv::Mat d2;
    cv::vconcat(s.d2, s.d2.row(0), d2);
    std::vector<cv::DMatch> m;
    EXPECT_EQ(matchDescriptors(s.d1, d2, MatchParams{}, m), 49);
    for (const cv::DMatch& x : m) EXPECT_NE(x.queryIdx, 0);
    // Without the ratio test feature 0 matches one of the two identical rows: the cross-check
    // alone cannot tell them apart.
    MatchParams loose;
    loose.ratio = 1.01;
    EXPECT_EQ(matchDescriptors(s.d1, d2, loose, m), 50);
    // Mismatched descriptor types give nothing.
    cv::Mat f;
    s.d1.convertTo(f, CV_32F);
    EXPECT_EQ(matchDescriptors(f, d2, MatchParams{}, m), 0);
    EXPECT_TRUE(m.empty());
}

TEST(EssentialInliers, KnownMotionInliersAndPose) {
    const SyntheticPair s = makePair(200, 40, 0);
    const PairResult r = matchPair(s.kp1, s.d1, s.kp2, s.d2, kK);
    ASSERT_EQ(r.matches, 240);
    // The 200 consistent pairs (0.3 px noise under the 1 px threshold) and almost none of the
    // 40 misplaced ones, which lie on their epipolar line only by chance.
    EXPECT_GE(r.essential.inliers, 196);
    EXPECT_LE(r.essential.inliers, 204);
    ASSERT_TRUE(r.essential.pose_valid);
    cv::Vec3d rvec_err;
    cv::Rodrigues(cv::Mat(r.essential.rotation * s.r.t()), rvec_err);
    EXPECT_LT(cv::norm(rvec_err) * 180.0 / CV_PI, 0.3);
    EXPECT_LT(angleDeg(r.essential.translation_dir, s.t), 3.0);

    // Per-pair mask: the misplaced pairs are (nearly all) outliers.
    std::vector<cv::Point2f> p1, p2;
    for (size_t i = 0; i < s.kp1.size(); ++i) {
        p1.push_back(s.kp1[i].pt);
        p2.push_back(s.kp2[i].pt);
    }
    std::vector<uint8_t> mask;
    const EssentialResult e = essentialInliers(p1, p2, kK, EssentialParams{}, &mask);
    ASSERT_EQ(mask.size(), p1.size());
    int true_in = 0, outlier_in = 0;
    for (int i = 0; i < s.true_pairs; ++i) true_in += mask[static_cast<size_t>(i)];
    for (size_t i = static_cast<size_t>(s.true_pairs); i < mask.size(); ++i) outlier_in += mask[i];
    EXPECT_GE(true_in, 196);
    EXPECT_LE(outlier_in, 4);
    EXPECT_EQ(e.inliers, true_in + outlier_in);
}

TEST(EssentialInliers, TooFewPairsGiveNothing) {
    const std::vector<cv::Point2f> p(4, cv::Point2f(10, 10));
    std::vector<uint8_t> mask;
    const EssentialResult e = essentialInliers(p, p, kK, EssentialParams{}, &mask);
    EXPECT_EQ(e.inliers, 0);
    EXPECT_FALSE(e.pose_valid);
    EXPECT_EQ(mask, std::vector<uint8_t>(4, 0));
}

// Random blobs at two scales, like snow relief after CLAHE.
cv::Mat texture(int w, int h, int seed) {
    cv::RNG rng(static_cast<uint64_t>(seed));
    cv::Mat coarse(h / 12, w / 12, CV_8U), fine(h / 3, w / 3, CV_8U), a, b, img;
    rng.fill(coarse, cv::RNG::UNIFORM, 0, 255);
    rng.fill(fine, cv::RNG::UNIFORM, 0, 255);
    cv::resize(coarse, a, cv::Size(w, h), 0, 0, cv::INTER_CUBIC);
    cv::resize(fine, b, cv::Size(w, h), 0, 0, cv::INTER_CUBIC);
    cv::addWeighted(a, 0.6, b, 0.4, 0.0, img);
    return img;
}

// End to end on images: a textured wall seen by a camera that moves sideways (the image shifts
// by 4.5 px), through every detector of the extractor. Almost every match is an inlier.
TEST(MatchPair, ShiftedImageThroughEveryDetector) {
    const cv::Mat img1 = texture(320, 240, 3);
    cv::Mat img2;
    const cv::Matx23d shift(1, 0, -4.5, 0, 1, 0);
    cv::warpAffine(img1, img2, shift, img1.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
    const cv::Matx33d k(280.0, 0.0, 159.5, 0.0, 280.0, 119.5, 0.0, 0.0, 1.0);
    for (Detector d : {Detector::Orb, Detector::Gftt, Detector::Harris, Detector::Sift,
                       Detector::Akaze, Detector::Mser}) {
        SCOPED_TRACE(std::string(detectorName(d)));
        ExtractorParams p;
        p.detector = d;
        p.capacity = 200;
        FeatureExtractor fx(p);
        std::vector<cv::KeyPoint> k1, k2;
        cv::Mat d1, d2;
        const size_t n1 = fx.detectAndDescribe(img1, cv::Mat(), k1, d1);
        fx.detectAndDescribe(img2, cv::Mat(), k2, d2);
        ASSERT_EQ(static_cast<size_t>(d1.rows), n1);
        EXPECT_EQ(d1.type(), binaryDescriptor(d) ? CV_8U : CV_32F);
        if (binaryDescriptor(d)) {
            EXPECT_EQ(d1.cols, 32);
        }
        const PairResult r = matchPair(k1, d1, k2, d2, k);
        // MSER finds few regions on blobs; the corner detectors fill the capacity.
        EXPECT_GE(r.matches, d == Detector::Mser ? 10 : 60);
        EXPECT_GE(r.essential.inliers, 0.8 * r.matches);
        EXPECT_LE(n1, 200u);
    }
}

}  // namespace
}  // namespace snomote::features
