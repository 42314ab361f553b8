// Corners on a pyramid level, returned in frame pixels (include/snomote/features/level_corners.h).
#include "snomote/features/level_corners.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "snomote/slam/fast_slam.h"
#include "support/alloc_counter.h"
#include "test_images.h"

namespace snomote::features {
namespace {

double nearest(std::span<const slam::Observation> obs, float u, float v) {
    double best = 1e9;
    for (const slam::Observation& o : obs)
        best = std::min(best, static_cast<double>(std::hypot(o.u_px - u, o.v_px - v)));
    return best;
}

TEST(HalveImage, AveragesBlocksLikeInterAreaAndKeepsMaskPixelsFullyInside) {
    cv::Mat src(6, 7, CV_8U);
    cv::RNG rng(3);
    rng.fill(src, cv::RNG::UNIFORM, 0, 256);
    cv::Mat dst(3, 3, CV_8U), ref;
    halveImage(src, dst);
    cv::resize(src(cv::Rect(0, 0, 6, 6)), ref, cv::Size(3, 3), 0, 0, cv::INTER_AREA);
    for (int y = 0; y < 3; ++y)
        for (int x = 0; x < 3; ++x) EXPECT_NEAR(dst.at<uint8_t>(y, x), ref.at<uint8_t>(y, x), 1);
    cv::Mat mask(4, 4, CV_8U, cv::Scalar(255)), half(2, 2, CV_8U);
    mask.at<uint8_t>(1, 1) = 0;  // one pixel off: its block is out
    halveImage(mask, half, true);
    EXPECT_EQ(half.at<uint8_t>(0, 0), 0);
    EXPECT_EQ(half.at<uint8_t>(0, 1), 255);
    EXPECT_EQ(half.at<uint8_t>(1, 0), 255);
    EXPECT_EQ(half.at<uint8_t>(1, 1), 255);
    EXPECT_EQ(pyramidLevelSize(cv::Size(641, 481), 1), cv::Size(320, 240));
    EXPECT_EQ(pyramidLevelSize(cv::Size(640, 480), 2), cv::Size(160, 120));
}

// The eight corners of two squares at full resolution: level 1 finds them at their frame
// positions (the level's own coordinates would be half of them).
TEST(LevelCornerExtractor, ReturnsCornersInFramePixels) {
    cv::Mat img(480, 640, CV_8U, cv::Scalar(40));
    cv::rectangle(img, cv::Rect(120, 120, 100, 80), cv::Scalar(220), cv::FILLED);
    cv::rectangle(img, cv::Rect(380, 240, 120, 120), cv::Scalar(200), cv::FILLED);
    // The corner of a bright block at rows/cols [a, b) lies between pixels a - 1 and a.
    const std::vector<cv::Point2f> truth = {{119.5f, 119.5f}, {219.5f, 119.5f}, {119.5f, 199.5f},
                                            {219.5f, 199.5f}, {379.5f, 239.5f}, {499.5f, 239.5f},
                                            {379.5f, 359.5f}, {499.5f, 359.5f}};
    CornerParams p;
    p.quality = 0.1;
    std::vector<slam::Observation> out(50);
    for (int level : {0, 1, 2}) {
        LevelCornerExtractor lx(p, img.size(), level);
        EXPECT_EQ(lx.level(), level);
        EXPECT_EQ(lx.extractor().frameSize(), pyramidLevelSize(img.size(), level));
        const size_t n = lx.extract(img, cv::Mat(), out);
        ASSERT_EQ(n, truth.size()) << "level " << level;
        const std::span<const slam::Observation> obs(out.data(), n);
        // Harris puts a step corner about 1.2 px of its own grid inside the bright block, so
        // 2^L times that in frame pixels; the centre of each square's four corners cancels it
        // and checks the level's pixel centres, (2^L - 1) / 2.
        for (const cv::Point2f& t : truth)
            EXPECT_LE(nearest(obs, t.x, t.y), 1.75 * (1 << level))
                << "level " << level << ": no corner near (" << t.x << ", " << t.y << ")";
        for (const cv::Point2f& c : {cv::Point2f(169.5f, 159.5f), cv::Point2f(439.5f, 299.5f)}) {
            double su = 0.0, sv = 0.0;
            int k = 0;
            for (const slam::Observation& o : obs)
                if (std::abs(o.u_px - c.x) < 80.0f && std::abs(o.v_px - c.y) < 80.0f) {
                    su += static_cast<double>(o.u_px);
                    sv += static_cast<double>(o.v_px);
                    ++k;
                }
            ASSERT_EQ(k, 4) << "level " << level;
            EXPECT_NEAR(su / k, c.x, 0.2) << "level " << level;
            EXPECT_NEAR(sv / k, c.y, 0.2) << "level " << level;
        }
    }
}

TEST(LevelCornerExtractor, LevelZeroIsTheExtractorAndTheMaskHoldsOnEveryLevel) {
    const cv::Mat img = test::blobTexture(640, 480);
    cv::Mat mask(img.size(), CV_8U, cv::Scalar(0));
    mask.rowRange(200, 480).setTo(255);
    CornerParams p;
    CornerExtractor plain(p, img.size());
    LevelCornerExtractor level0(p, img.size(), 0);
    std::vector<slam::Observation> a(300), b(300);
    const size_t na = plain.extract(img, mask, a);
    ASSERT_EQ(level0.extract(img, mask, b), na);
    for (size_t i = 0; i < na; ++i) {
        EXPECT_EQ(a[i].u_px, b[i].u_px);
        EXPECT_EQ(a[i].v_px, b[i].v_px);
        EXPECT_EQ(a[i].descriptor, b[i].descriptor);
    }
    LevelCornerExtractor level1(p, img.size(), 1);
    const size_t n1 = level1.extract(img, mask, b);
    ASSERT_GT(n1, 100u);
    float max_u = 0.0f;
    for (size_t i = 0; i < n1; ++i) {
        EXPECT_GE(b[i].v_px, 200.0f);  // inside the mask, in frame rows
        max_u = std::max(max_u, b[i].u_px);
    }
    EXPECT_GT(max_u, 500.0f);  // spread over the whole frame width
    // Wrong sizes are refused.
    EXPECT_EQ(level1.extract(cv::Mat(240, 320, CV_8U, cv::Scalar(0)), cv::Mat(), b), 0u);
    EXPECT_EQ(level1.extract(img, cv::Mat(240, 320, CV_8U, cv::Scalar(255)), b), 0u);
}

TEST(LevelCornerExtractor, DoesNotAllocate) {
    const cv::Mat img = test::blobTexture(640, 480);
    cv::Mat mask(img.size(), CV_8U, cv::Scalar(255));
    LevelCornerExtractor lx(CornerParams{}, img.size(), 1);
    std::vector<slam::Observation> out(300);
    ASSERT_GT(lx.extract(img, mask, out), 100u);
    uint64_t allocations = 0;
    size_t n = 0;
    {
        snomote::test::AllocCounter counter;
        n = lx.extract(img, mask, out);
        allocations = counter.count();
    }
    EXPECT_GT(n, 100u);
    EXPECT_EQ(allocations, 0u);
}

// The filter's pixel sigma counts the level's pixels: in frame pixels it doubles per level.
TEST(LevelCornerExtractor, ConfigScalesTheFiltersPixelSigmaWithTheLevel) {
    core::Config cfg;
    cfg.slam.pixel_sigma_px = 1.5;
    cfg.features.pyramid_level = 0;
    EXPECT_EQ(pyramidLevelFromConfig(cfg), 0);
    EXPECT_DOUBLE_EQ(slam::FastSlamParams::fromConfig(cfg).pixel_sigma_px, 1.5);
    cfg.features.pyramid_level = 1;
    EXPECT_EQ(pyramidLevelFromConfig(cfg), 1);
    EXPECT_DOUBLE_EQ(slam::FastSlamParams::fromConfig(cfg).pixel_sigma_px, 3.0);
}

}  // namespace
}  // namespace snomote::features
