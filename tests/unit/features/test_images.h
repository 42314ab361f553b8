#pragma once
// Frames and checks shared by the feature extractors' tests.

#include <cstdint>
#include <span>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "snomote/slam/types.h"

namespace snomote::features::test {

// Random blobs 8 px across (like sastrugi after CLAHE), smooth enough for well-placed corners.
inline cv::Mat blobTexture(int w, int h, uint64_t seed = 7) {
    cv::Mat noise(h / 8, w / 8, CV_8U);
    cv::RNG rng(seed);
    rng.fill(noise, cv::RNG::UNIFORM, 0, 255);
    cv::Mat img;
    cv::resize(noise, img, cv::Size(w, h), 0, 0, cv::INTER_LINEAR);
    return img;
}

// Every feature at or below `first_row`, and each half of a `width`-wide image holding at least
// a quarter of them (bucketing spreads them).
inline void expectBelowAndSpread(std::span<const slam::Observation> features, float first_row,
                                 int width) {
    int left = 0, right = 0;
    for (const slam::Observation& o : features) {
        EXPECT_GE(o.v_px, first_row);
        (o.u_px < static_cast<float>(width) / 2 ? left : right)++;
    }
    EXPECT_GT(left, static_cast<int>(features.size()) / 4);
    EXPECT_GT(right, static_cast<int>(features.size()) / 4);
}

}  // namespace snomote::features::test
