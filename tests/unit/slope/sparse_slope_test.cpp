// Sparse per-block Hough slope estimates (thesis 3.2.2) and the line fit.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include <opencv2/imgproc.hpp>

#include "snomote/slope/slope_map.h"

namespace snomote::slope {
namespace {

// Dark straight lines at `deg` (clockwise on screen, image axes) on a bright background.
cv::Mat lines(int w, int h, double deg, double spacing) {
    cv::Mat img(h, w, CV_8U, cv::Scalar(220));
    const double a = -deg * std::numbers::pi / 180.0;  // clockwise on screen
    const cv::Point2d dir(std::cos(a), -std::sin(a));
    const cv::Point2d normal(std::sin(a), std::cos(a));
    const double reach = w + h;
    for (double o = -reach; o <= reach; o += spacing) {
        const cv::Point2d c = cv::Point2d(w / 2.0, h / 2.0) + normal * o;
        cv::line(img, c - dir * reach, c + dir * reach, cv::Scalar(60), 2, cv::LINE_AA);
    }
    return img;
}

TEST(SparseSlope, DominantLinePerBlock) {
    SparseSlopeEstimator est;
    SparseParams p;
    ASSERT_TRUE(est.init(320, 256, p));
    std::vector<SparseEstimate> out;
    for (const double deg : {-35.0, -10.0, 0.0, 15.0, 40.0}) {
        ASSERT_TRUE(est.estimate(lines(320, 256, deg, 16.0), cv::Mat(), out));
        EXPECT_EQ(out.size(), 20u) << deg;
        for (const SparseEstimate& e : out) {
            double d = e.orientation_deg - deg;
            while (d > 90.0) d -= 180.0;
            while (d <= -90.0) d += 180.0;
            EXPECT_LE(std::abs(d), 1.01) << deg;  // Hough bins are 1 degree wide
            EXPECT_GE(e.votes, p.min_votes);
        }
    }
}

TEST(SparseSlope, MaskedBlocksAreSkipped) {
    SparseSlopeEstimator est;
    ASSERT_TRUE(est.init(320, 256, SparseParams{}));
    cv::Mat mask(256, 320, CV_8U, cv::Scalar(0));
    mask.rowRange(128, 256).setTo(255);
    std::vector<SparseEstimate> out;
    ASSERT_TRUE(est.estimate(lines(320, 256, 10.0, 16.0), mask, out));
    EXPECT_EQ(out.size(), 10u);
    for (const SparseEstimate& e : out) EXPECT_GE(e.center_y, 128);
}

TEST(LinearFit, RecoversLine) {
    std::vector<double> x, y;
    for (int i = 0; i < 50; ++i) {
        x.push_back(i * 0.5 - 10.0);
        y.push_back(0.86 * x.back() + 1.5 + ((i % 2) ? 0.1 : -0.1));
    }
    const LinearFit f = fitLine(x, y);
    EXPECT_NEAR(f.slope, 0.86, 1e-2);
    EXPECT_NEAR(f.intercept, 1.5, 1e-2);
    EXPECT_GT(f.r, 0.999);
    EXPECT_EQ(f.n, 50);
    EXPECT_EQ(fitLine({1.0}, {2.0}).n, 1);
    EXPECT_DOUBLE_EQ(fitLine({1.0, 1.0}, {2.0, 3.0}).slope, 0.0);
}

}  // namespace
}  // namespace snomote::slope
