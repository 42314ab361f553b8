#include "snomote/vision/skyline_compass.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include <opencv2/core.hpp>

#include "support/alloc_counter.h"

namespace snomote::vision {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

// A rugged mountain ring at infinity: its top's elevation per ENU azimuth (rad). (The
// simulator's ring is smoother and mostly hidden behind the near hills: README, compass13.)
double ringEl(double az) {
    return (2.0 + 1.0 * std::sin(5.0 * az) + 0.8 * std::sin(13.0 * az + 1.0) + 0.5 * std::sin(31.0 * az + 2.0) +
            0.3 * std::sin(57.0 * az + 3.0)) *
           kDeg;
}

SkylineCompassParams cameraParams() {
    SkylineCompassParams p;
    p.fx_px = p.fy_px = 560.0;  // the daemon's camera: 0.1 degree a pixel
    p.cx_px = 319.5;
    p.cy_px = 239.5;
    p.width_px = 640;
    p.height_px = 480;
    p.tilt_down_rad = 8.0 * kDeg;
    return p;
}

// A frame of the level camera (roll, pitch 0) at ENU yaw `yaw`: sky 235, the mountains 150
// under the ring's top, snow 225 under the level horizon. contrast 0 = a whiteout (all 230).
cv::Mat frame(const SkylineCompassParams& p, double yaw, double contrast = 1.0) {
    cv::Mat img(p.height_px, p.width_px, CV_8UC1);
    const double c = std::cos(p.tilt_down_rad), s = std::sin(p.tilt_down_rad);
    for (int v = 0; v < p.height_px; ++v)
        for (int u = 0; u < p.width_px; ++u) {
            const double x = (u - p.cx_px) / p.fx_px, y = (v - p.cy_px) / p.fy_px;
            // Camera (x right, y down, z optical) to body (x forward, y left, z up).
            const double bx = -s * y + c, by = -x, bz = -c * y - s;
            const double el = std::atan2(bz, std::hypot(bx, by)), az = yaw + std::atan2(by, bx);
            double g = el > ringEl(az) ? 235.0 : (el > -0.2 * kDeg ? 150.0 : 225.0);
            g = 230.0 + contrast * (g - 230.0);
            img.at<uint8_t>(v, u) = static_cast<uint8_t>(std::lround(g));
        }
    return img;
}

// The first frame only writes the panorama; a frame of the same ring seen 1.3 degrees further
// left while the filter still believes the old heading gives a fix of the true heading; the
// fix's sigma is small and honest.
TEST(SkylineCompass, MatchesTheRecordedPanoramaAndMeasuresTheHeading) {
    const SkylineCompassParams p = cameraParams();
    SkylineCompass compass(p);
    const Eigen::Vector2d here(0.0, 0.0);
    const CompassFix& f0 = compass.update(frame(p, 0.3), 0.0, 0.0, 0.3, here);
    EXPECT_FALSE(f0.valid);  // nothing to match yet
    EXPECT_GT(f0.columns, 250);
    EXPECT_GT(f0.written, 450);  // ~59 degrees of 0.1-degree bins
    const double truth = 0.3 + 1.3 * kDeg;
    const CompassFix f1 = compass.update(frame(p, truth), 0.0, 0.0, 0.3, here);
    ASSERT_TRUE(f1.valid);
    EXPECT_NEAR(f1.yaw_rad, truth, 0.05 * kDeg);
    EXPECT_NEAR(f1.offset_deg, 1.3, 0.05);
    EXPECT_GT(f1.matched, 200);
    EXPECT_LT(f1.sigma_rad, 0.1 * kDeg);
    EXPECT_LT(std::abs(f1.yaw_rad - truth), 4.0 * f1.sigma_rad);
    EXPECT_GT(f1.written, 5);  // the 1.3 degrees the first frame had not seen
    // Every profile point is the ring's top (within a pixel, 0.1 degree).
    int checked = 0;
    for (size_t i = 0; i < compass.profileElevation().size(); ++i) {
        if (!std::isfinite(compass.profileElevation()[i])) continue;
        const double az = truth + static_cast<double>(compass.profileAzimuth()[i]);
        EXPECT_NEAR(static_cast<double>(compass.profileElevation()[i]), ringEl(az), 0.1 * kDeg) << i;
        ++checked;
    }
    EXPECT_GT(checked, 250);
}

// A whiteout (no contrast) finds no skyline: no fix, nothing written; the compass is then
// still matching the panorama it had.
TEST(SkylineCompass, WhiteoutGivesNoFix) {
    const SkylineCompassParams p = cameraParams();
    SkylineCompass compass(p);
    const Eigen::Vector2d here(0.0, 0.0);
    compass.update(frame(p, 0.0), 0.0, 0.0, 0.0, here);
    const int filled = compass.filledBins();
    const CompassFix& w = compass.update(frame(p, 0.0, 0.05), 0.0, 0.0, 0.0, here);
    EXPECT_FALSE(w.valid);
    EXPECT_EQ(w.columns, 0);
    EXPECT_EQ(compass.filledBins(), filled);
    EXPECT_TRUE(compass.update(frame(p, 0.01), 0.0, 0.0, 0.0, here).valid);
}

// A turn in 10-degree steps (the filter's heading 0.5 degrees off at each frame): each frame
// matches what the panorama holds and writes the rest; after 120 degrees the heading is still
// that of the first frame's panorama, within the chain's few hundredths of a degree per step.
TEST(SkylineCompass, ATurnExtendsThePanoramaFromWhatItHolds) {
    const SkylineCompassParams p = cameraParams();
    SkylineCompass compass(p);
    const Eigen::Vector2d here(0.0, 0.0);
    compass.update(frame(p, 0.0), 0.0, 0.0, 0.0, here);
    for (int k = 1; k <= 12; ++k) {
        const double truth = 10.0 * k * kDeg;
        const CompassFix& f = compass.update(frame(p, truth), 0.0, 0.0, truth + 0.5 * kDeg, here);
        ASSERT_TRUE(f.valid) << k;
        EXPECT_NEAR(f.yaw_rad, truth, 0.15 * kDeg) << k;
    }
    EXPECT_GT(compass.filledBins(), 1700);  // 59 + 120 degrees
}

// The parallax bound: bins written more than max_baseline_m away are neither matched nor kept;
// 100 m on with a 50 m bound there is no fix, and the frame rewrites the panorama there, which
// the next frame (here) matches again. The update allocates nothing.
TEST(SkylineCompass, BinsBeyondTheBaselineAreRewrittenAndUpdateDoesNotAllocate) {
    SkylineCompassParams p = cameraParams();
    p.max_baseline_m = 50.0;
    SkylineCompass compass(p);
    const cv::Mat a = frame(p, 0.0), b = frame(p, 0.2 * kDeg);
    compass.update(a, 0.0, 0.0, 0.0, Eigen::Vector2d(0.0, 0.0));
    EXPECT_TRUE(compass.update(b, 0.0, 0.0, 0.0, Eigen::Vector2d(30.0, 0.0)).valid);
    const CompassFix& far = compass.update(a, 0.0, 0.0, 0.0, Eigen::Vector2d(100.0, 0.0));
    EXPECT_FALSE(far.valid);
    EXPECT_GT(far.written, 450);
    test::AllocCounter counter;
    const CompassFix& again = compass.update(b, 0.0, 0.0, 0.0, Eigen::Vector2d(101.0, 0.0));
    EXPECT_EQ(counter.count(), 0u);
    ASSERT_TRUE(again.valid);
    EXPECT_NEAR(again.yaw_rad, 0.2 * kDeg, 0.05 * kDeg);
}

}  // namespace
}  // namespace snomote::vision
