// The horizon detector's own front end (src/vision/edge_front.h) against the OpenCV calls it
// replaces: cv::resize INTER_AREA, cv::GaussianBlur and cv::Canny.
#include "edge_front.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "synthetic.h"

namespace snomote::vision::detail {
namespace {

cv::Mat texturedScene(cv::Size size, uint64_t seed) {
    cv::Mat img = test::scene(
        size, [](double x) { return 0.4 * 480 - 0.08 * x; }, 205, 3, 120, 10, seed);
    // Some structure: a blurred disc and a bright bar, so edges run in every direction.
    cv::circle(img, cv::Point(size.width / 3, size.height * 2 / 3), size.height / 6,
               cv::Scalar(60), -1);
    cv::rectangle(img, cv::Rect(size.width / 2, size.height / 2, size.width / 5, 12),
                  cv::Scalar(250), -1);
    cv::GaussianBlur(img, img, cv::Size(0, 0), 0.8);
    return img;
}

int maxAbsDiff(const cv::Mat& a, const cv::Mat& b) {
    double m = 0.0;
    cv::minMaxLoc(cv::abs(a - b) + cv::abs(b - a), nullptr, &m);
    return static_cast<int>(m);
}

TEST(AreaReducer, MatchesOpenCvInterAreaForIntegerAndFractionalScales) {
    const cv::Mat src = texturedScene(cv::Size(640, 480), 3);
    for (const cv::Size dst_size : {cv::Size(320, 240), cv::Size(320, 320), cv::Size(213, 160)}) {
        cv::Mat ours(dst_size, CV_8UC1), ref;
        AreaReducer r(src.size(), dst_size);
        ASSERT_TRUE(r.apply(src, ours));
        cv::resize(src, ref, dst_size, 0, 0, cv::INTER_AREA);
        // Exact for an integer factor; OpenCV's fractional path rounds its weights.
        const bool integer = src.cols % dst_size.width == 0 && src.rows % dst_size.height == 0;
        EXPECT_LE(maxAbsDiff(ours, ref), integer ? 1 : 2) << dst_size;
        cv::Mat diff;
        cv::absdiff(ours, ref, diff);
        EXPECT_LT(cv::mean(diff)[0], 0.3) << dst_size;
    }
}

TEST(AreaReducer, AveragesTwoByTwoBlocks) {
    cv::Mat src = (cv::Mat_<uint8_t>(2, 4) << 0, 4, 10, 10, 8, 4, 30, 50);
    cv::Mat dst(1, 2, CV_8UC1);
    AreaReducer r(src.size(), dst.size());
    ASSERT_TRUE(r.apply(src, dst));
    EXPECT_EQ(dst.at<uint8_t>(0, 0), 4);   // (0 + 4 + 8 + 4) / 4
    EXPECT_EQ(dst.at<uint8_t>(0, 1), 25);  // (10 + 10 + 30 + 50) / 4
    cv::Mat wrong(2, 2, CV_8UC1);
    EXPECT_FALSE(r.apply(src, wrong));
}

TEST(GaussianSmoother, MatchesOpenCvGaussianBlur) {
    const cv::Mat src = texturedScene(cv::Size(320, 240), 5);
    for (const double sigma : {0.8, 1.2, 2.5}) {
        GaussianSmoother g(src.size(), sigma);
        cv::Mat ours(src.size(), CV_8UC1), ref;
        ASSERT_TRUE(g.apply(src, ours));
        cv::GaussianBlur(src, ref, cv::Size(0, 0), sigma);
        EXPECT_LE(maxAbsDiff(ours, ref), 1) << "sigma " << sigma;
    }
    EXPECT_EQ(GaussianSmoother(src.size(), 1.2).kernelSize(), 9);
}

TEST(GaussianSmoother, KeepsAConstantImage) {
    const cv::Mat src(40, 30, CV_8UC1, cv::Scalar(173));
    GaussianSmoother g(src.size(), 1.5);
    cv::Mat out(src.size(), CV_8UC1);
    ASSERT_TRUE(g.apply(src, out));
    EXPECT_EQ(cv::countNonZero(out != 173), 0);
}

TEST(CannyDetector, MatchesOpenCvCanny) {
    const cv::Mat raw = texturedScene(cv::Size(320, 240), 7);
    cv::Mat src;
    cv::GaussianBlur(raw, src, cv::Size(0, 0), 1.2);
    CannyDetector c(src.size());
    for (const auto& [lo, hi] : {std::pair{12.0, 36.0}, std::pair{30.0, 90.0}}) {
        cv::Mat ours(src.size(), CV_8UC1), ref;
        ASSERT_TRUE(c.apply(src, ours, lo, hi));
        cv::Canny(src, ref, lo, hi, 3, false);
        const int n_ref = cv::countNonZero(ref);
        const int n_diff = cv::countNonZero(ours != ref);
        ASSERT_GT(n_ref, 500);
        // The same algorithm; tolerate a handful of pixels where tie-breaking differs.
        EXPECT_LE(n_diff, n_ref / 100 + 5) << lo << "/" << hi << ": " << n_diff << " of " << n_ref;
    }
}

TEST(CannyDetector, FindsAStepEdgeAndNothingOnAFlatImage) {
    cv::Mat flat(60, 80, CV_8UC1, cv::Scalar(200));
    CannyDetector c(flat.size());
    cv::Mat e(flat.size(), CV_8UC1);
    ASSERT_TRUE(c.apply(flat, e, 12, 36));
    EXPECT_EQ(cv::countNonZero(e), 0);
    cv::Mat step = flat.clone();
    step.rowRange(30, 60).setTo(100);
    ASSERT_TRUE(c.apply(step, e, 12, 36));
    // One edge row along the step (on the bright or the dark side), spanning the width.
    const int on29 = cv::countNonZero(e.row(29));
    const int on30 = cv::countNonZero(e.row(30));
    EXPECT_EQ(on29 + on30, 80);
    EXPECT_EQ(cv::countNonZero(e), 80);
}

}  // namespace
}  // namespace snomote::vision::detail
