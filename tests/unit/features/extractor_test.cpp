#include "snomote/features/extractor.h"

#include <vector>

#include <gtest/gtest.h>

#include "test_images.h"

namespace snomote::features {
namespace {

using test::blobTexture;

TEST(FeatureExtractor, KeepsCapacityMaskAndSpread) {
    ExtractorParams p;
    p.capacity = 120;
    FeatureExtractor fx(p);
    const cv::Mat img = blobTexture(640, 480);
    cv::Mat mask(480, 640, CV_8U, cv::Scalar(0));
    mask.rowRange(160, 480).setTo(255);  // ground below row 160
    cv::Mat enhanced;
    fx.enhance(img, enhanced);
    ASSERT_EQ(enhanced.size(), img.size());
    std::vector<slam::Observation> out(500);
    const size_t n = fx.extract(enhanced, mask, out);
    EXPECT_GT(n, 60u);
    EXPECT_LE(n, 120u);
    test::expectBelowAndSpread(std::span<const slam::Observation>(out.data(), n), 159.0f, 640);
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
