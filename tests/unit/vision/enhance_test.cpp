#include "snomote/vision/enhance.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "snomote/core/config.h"

namespace snomote::vision {
namespace {

// A near-white, low-contrast texture, like snow under overcast sky.
cv::Mat snowTexture(cv::Size size) {
    cv::Mat img(size, CV_8UC1);
    cv::RNG rng(7);
    rng.fill(img, cv::RNG::NORMAL, 230, 3);
    return img;
}

TEST(Enhancer, StretchesLowContrastTexture) {
    const cv::Size size(320, 240);
    Enhancer enh(EnhanceParams{}, size);
    const cv::Mat in = snowTexture(size);
    ASSERT_TRUE(enh.apply(in));
    cv::Scalar mean_in, sd_in, mean_out, sd_out;
    cv::meanStdDev(in, mean_in, sd_in);
    cv::meanStdDev(enh.output(), mean_out, sd_out);
    EXPECT_GT(sd_out[0], 2.0 * sd_in[0]);
}

TEST(Enhancer, MatchesOpenCvClaheAndKeepsItsBuffer) {
    const cv::Size size(160, 120);
    EnhanceParams p;
    p.clip_limit = 3.0;
    p.tile_grid_cols = 4;
    p.tile_grid_rows = 3;
    Enhancer enh(p, size);
    const uchar* buffer = enh.output().data;
    const cv::Mat in = snowTexture(size);
    ASSERT_TRUE(enh.apply(in));
    ASSERT_TRUE(enh.apply(in));
    EXPECT_EQ(enh.output().data, buffer);
    cv::Mat expected;
    cv::createCLAHE(3.0, cv::Size(4, 3))->apply(in, expected);
    EXPECT_EQ(cv::norm(expected, enh.output(), cv::NORM_INF), 0.0);
}

TEST(Enhancer, ClipLimitBoundsTheContrastGain) {
    const cv::Size size(160, 120);
    const cv::Mat in = snowTexture(size);
    EnhanceParams low;
    low.clip_limit = 1.5;
    EnhanceParams high;
    high.clip_limit = 8.0;
    Enhancer a(low, size), b(high, size);
    ASSERT_TRUE(a.apply(in));
    ASSERT_TRUE(b.apply(in));
    cv::Scalar m, sd_low, sd_high;
    cv::meanStdDev(a.output(), m, sd_low);
    cv::meanStdDev(b.output(), m, sd_high);
    EXPECT_LT(sd_low[0], sd_high[0]);
}

TEST(Enhancer, RejectsWrongFrames) {
    Enhancer enh(EnhanceParams{}, cv::Size(64, 48));
    EXPECT_FALSE(enh.apply(cv::Mat(48, 63, CV_8UC1, cv::Scalar(1))));
    EXPECT_FALSE(enh.apply(cv::Mat(48, 64, CV_8UC3, cv::Scalar(1, 2, 3))));
    EXPECT_FALSE(enh.apply(cv::Mat()));
}

TEST(Enhancer, ParamsComeFromConfig) {
    core::Config cfg;
    core::ConfigError err;
    ASSERT_TRUE(
        core::parseConfig("[enhance]\nclip_limit = 4.5\ntile_grid_cols = 6\n", "t.toml", cfg, err))
        << err.message;
    const EnhanceParams p = enhanceParamsFromConfig(cfg);
    EXPECT_DOUBLE_EQ(p.clip_limit, 4.5);
    EXPECT_EQ(p.tile_grid_cols, 6);
    EXPECT_EQ(p.tile_grid_rows, 8);
}

}  // namespace
}  // namespace snomote::vision
