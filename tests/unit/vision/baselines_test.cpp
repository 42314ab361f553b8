#include "snomote/vision/baselines.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "synthetic.h"

namespace snomote::vision {
namespace {

const cv::Size kSize(320, 240);

double errorPct(const cv::Mat& mask, double horizon_row) {
    int wrong = 0;
    for (int y = 0; y < mask.rows; ++y)
        for (int x = 0; x < mask.cols; ++x)
            wrong += (mask.at<uint8_t>(y, x) != 0) != (y > horizon_row);
    return 100.0 * wrong / static_cast<double>(mask.total());
}

TEST(HistogramPeak, BoundsOfTheLargestPeak) {
    Histogram h;
    h.fill(0);
    for (int v = 100; v <= 140; ++v) h[static_cast<size_t>(v)] = 1000;
    for (int v = 200; v <= 210; ++v) h[static_cast<size_t>(v)] = 300;
    int lo = 0, hi = 0;
    ASSERT_TRUE(histogramPeakBounds(h, 0.05, lo, hi));
    EXPECT_NEAR(lo, 98, 1);
    EXPECT_NEAR(hi, 142, 1);
    h.fill(0);
    EXPECT_FALSE(histogramPeakBounds(h, 0.05, lo, hi));
}

TEST(Baselines, TwoRegionImage) {
    // Equally smooth regions, ground the larger: its histogram peak is the largest.
    const cv::Mat img = test::scene(
        kSize, [](double) { return 100.0; }, 210, 2, 120, 2);
    GroundBaselines b(BaselineParams{}, kSize);
    ASSERT_TRUE(b.aht(img));
    EXPECT_LT(errorPct(b.mask(), 100.0), 2.0);  // ground is the majority here
    ASSERT_TRUE(b.ahtSeed(img));
    EXPECT_LT(errorPct(b.mask(), 100.0), 2.0);
    ASSERT_TRUE(b.regionGrow(img));
    EXPECT_LT(errorPct(b.mask(), 100.0), 5.0);
}

TEST(Baselines, AhtFailsWhenSkyIsTheMajorityButTheSeedVariantsDoNot) {
    // The thesis' Figure 16a: pitched up, mostly sky. AHT keeps the sky; AHT-S and RG do not.
    const cv::Mat img = test::scene(
        kSize, [](double) { return 170.0; }, 210, 2, 120, 6);
    GroundBaselines b(BaselineParams{}, kSize);
    ASSERT_TRUE(b.aht(img));
    EXPECT_GT(errorPct(b.mask(), 170.0), 50.0);
    ASSERT_TRUE(b.ahtSeed(img));
    EXPECT_LT(errorPct(b.mask(), 170.0), 2.0);
    ASSERT_TRUE(b.regionGrow(img));
    EXPECT_LT(errorPct(b.mask(), 170.0), 5.0);
}

TEST(Baselines, RegionGrowingStaysConnected) {
    // A patch of ground colour in the sky, not touching the ground, is not grown into.
    cv::Mat img = test::scene(
        kSize, [](double) { return 100.0; }, 210, 2, 120, 6);
    img(cv::Rect(20, 20, 40, 30)).setTo(120);
    GroundBaselines b(BaselineParams{}, kSize);
    ASSERT_TRUE(b.regionGrow(img));
    EXPECT_EQ(cv::countNonZero(b.mask()(cv::Rect(20, 20, 40, 30))), 0);
    ASSERT_TRUE(b.ahtSeed(img));  // a per-pixel threshold takes it
    EXPECT_GT(cv::countNonZero(b.mask()(cv::Rect(20, 20, 40, 30))), 1000);
}

TEST(Baselines, RejectWrongFrames) {
    GroundBaselines b(BaselineParams{}, kSize);
    const cv::Mat bad(10, 10, CV_8UC1, cv::Scalar(0));
    EXPECT_FALSE(b.aht(bad));
    EXPECT_FALSE(b.ahtSeed(bad));
    EXPECT_FALSE(b.regionGrow(bad));
}

}  // namespace
}  // namespace snomote::vision
