#include "snomote/features/extractor.h"

#include <vector>

#include <gtest/gtest.h>

namespace snomote::features {
namespace {

// Random texture (like sastrugi after CLAHE) with a flat sky band over the top third.
cv::Mat texture(int w, int h) {
    cv::Mat noise(h / 8, w / 8, CV_8U);
    cv::RNG rng(7);
    rng.fill(noise, cv::RNG::UNIFORM, 0, 255);
    cv::Mat img;
    cv::resize(noise, img, cv::Size(w, h), 0, 0, cv::INTER_LINEAR);
    return img;
}

TEST(FeatureExtractor, KeepsCapacityMaskAndSpread) {
    ExtractorParams p;
    p.capacity = 120;
    FeatureExtractor fx(p);
    const cv::Mat img = texture(640, 480);
    cv::Mat mask(480, 640, CV_8U, cv::Scalar(0));
    mask.rowRange(160, 480).setTo(255);  // ground below row 160
    cv::Mat enhanced;
    fx.enhance(img, enhanced);
    ASSERT_EQ(enhanced.size(), img.size());
    std::vector<slam::Observation> out(500);
    const size_t n = fx.extract(enhanced, mask, out);
    EXPECT_GT(n, 60u);
    EXPECT_LE(n, 120u);
    int left = 0, right = 0;
    for (size_t i = 0; i < n; ++i) {
        EXPECT_GE(out[i].v_px, 160.0f - 1.0f);
        (out[i].u_px < 320 ? left : right)++;
    }
    // Bucketing spreads them over the image.
    EXPECT_GT(left, static_cast<int>(n) / 4);
    EXPECT_GT(right, static_cast<int>(n) / 4);
    // A smaller output span bounds the count, and descriptors are not all zero.
    std::vector<slam::Observation> small(10);
    EXPECT_EQ(fx.extract(enhanced, mask, small), 10u);
    int nonzero = 0;
    for (uint8_t b : small[0].descriptor) nonzero += b != 0;
    EXPECT_GT(nonzero, 0);
}

TEST(FeatureExtractor, FlatImageGivesNothing) {
    FeatureExtractor fx(ExtractorParams{});
    const cv::Mat flat(240, 320, CV_8U, cv::Scalar(200));
    std::vector<slam::Observation> out(100);
    EXPECT_EQ(fx.extract(flat, cv::Mat(), out), 0u);
}

}  // namespace
}  // namespace snomote::features
