// Heap allocations per frame of the horizon detector and the CLAHE enhancer after warm-up,
// counted by tests/unit/support/alloc_counter.h (operator new and, outside sanitizer builds,
// every malloc-family call, OpenCV's included).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "snomote/vision/enhance.h"
#include "snomote/vision/horizon.h"
#include "snomote/vision/terrain_horizon.h"
#include "support/alloc_counter.h"
#include "synthetic.h"

namespace snomote::vision {
namespace {

class AllocTest : public ::testing::Test {
  protected:
    void SetUp() override { cv::setNumThreads(1); }  // the pool's own bookkeeping aside
};

// HL's per-frame call allocates nothing: its front end (area reduction, Gaussian, Canny) is
// hand-written into buffers the constructor allocates; so is everything after it.
TEST_F(AllocTest, HorizonDetectorAllocatesNothingPerFrame) {
    // The greedy search, the shortest path after it, the greedy search with the seed
    // re-ranking (five trial extensions per frame), with the rise cue, and with the mountain
    // climb.
    for (const int mode : {0, 1, 2, 3, 4, 5})
    for (const cv::Size size : {cv::Size(640, 480), cv::Size(480, 480), cv::Size(320, 240)}) {
        const cv::Mat a = test::scene(
            size, [&](double x) { return 0.42 * size.height + 0.1 * x; }, 200, 2, 120, 8, 1);
        const cv::Mat b = test::scene(
            size, [&](double x) { return 0.38 * size.height - 0.2 * x; }, 210, 2, 110, 9, 2);
        const cv::Mat white(size, CV_8UC1, cv::Scalar(214));  // the fallback path
        HorizonParams params;
        params.path_extension = mode == 1;
        params.rerank_count = mode == 2 ? 5 : 0;
        params.cues.rise_levels = mode == 3 ? 16.0 : 0.0;
        params.climb.max_px = mode == 4 ? 30 : 0;
        // The climb's gates of branch climb14 (no buffer of their own).
        params.climb_max_above_predicted_frac = mode == 4 ? 0.08 : 0.0;
        params.climb.sit_frac = mode == 4 ? 0.5 : 0.0;
        params.climb.min_run_px = mode == 4 ? 16 : 0;
        params.climb.far_px = mode == 4 ? 60 : 0;
        params.climb.far_step_levels = 10.0;
        params.climb.far_top_frac = 0.8;
        params.prior_weight = mode == 5 ? 0.5 : 0.0;  // the temporal prior, frame to frame
        HorizonDetector det(params, size);
        const HorizonLine pred{0.5 * size.height, 0.0};
        det.detect(b, pred, 3.0);
        det.detect(a, pred, -2.0);
        det.detect(white, pred);
        snomote::test::AllocCounter counter;
        ASSERT_TRUE(det.detect(a, pred, 5.0));
        ASSERT_TRUE(det.detect(b, pred, -4.0));
        ASSERT_TRUE(det.detect(white, pred));
        det.resetPrior();
        const uint64_t n = counter.count();
        EXPECT_EQ(n, 0u) << size << (mode == 1 ? " path" : mode == 2 ? " rerank" : mode == 4 ? " climb" : mode == 5 ? " prior" : " greedy") << ": largest "
                         << counter.largest() << " bytes";
        EXPECT_TRUE(det.result().fallback);
        std::printf("HorizonDetector::detect %dx%d: %llu allocations in 3 frames (malloc %s)\n",
                    size.width, size.height, static_cast<unsigned long long>(n),
                    snomote::test::countsMalloc() ? "counted" : "not counted");
    }
}

// Eq. 16 over the terrain map: the prediction from the elevation grid and HL over it.
TEST_F(AllocTest, TerrainPredictionAndHorizonOverItAllocateNothingPerFrame) {
    const cv::Size size(640, 480);
    cv::Mat h(201, 201, CV_32FC1);
    for (int j = 0; j < h.rows; ++j)
        for (int i = 0; i < h.cols; ++i)
            h.at<float>(j, i) = static_cast<float>(20.0 * std::sin(0.05 * i) * std::cos(0.07 * j));
    const ElevationGrid grid(h, -3000.0, -3000.0, 30.0);
    TerrainHorizonPredictor pred(grid, TerrainHorizonParams{}, size);
    HorizonDetector det(HorizonParams{}, size);
    std::vector<float> rows(static_cast<size_t>(size.width));
    const cv::Mat a = test::scene(
        size, [&](double x) { return 0.42 * size.height + 0.1 * x; }, 200, 2, 120, 8, 1);
    const cv::Mat white(size, CV_8UC1, cv::Scalar(214));
    const cv::Matx33d r(1, 0, 0, 0, 0, 1, 0, -1, 0);  // level, looking north
    const HorizonLine flat{0.5 * size.height, 0.0};
    ASSERT_TRUE(pred.predict(r, cv::Vec3d(0, 0, 25), 500, 500, 319.5, 239.5, rows));
    det.detectOverTerrain(a, flat, rows);
    det.detectOverTerrain(white, flat, rows);
    snomote::test::AllocCounter counter;
    ASSERT_TRUE(pred.predict(r, cv::Vec3d(10, -5, 24), 500, 500, 319.5, 239.5, rows));
    ASSERT_TRUE(det.detectOverTerrain(a, flat, rows));
    ASSERT_TRUE(det.detectOverTerrain(white, flat, rows));
    EXPECT_EQ(counter.count(), 0u) << "largest " << counter.largest() << " bytes";
}

TEST_F(AllocTest, EnhancerAllocatesOnlyInsideOpenCv) {
    const cv::Size size(640, 480);
    const cv::Mat a = test::scene(
        size, [](double) { return 200; }, 200, 2, 120, 8, 1);
    Enhancer enh(EnhanceParams{}, size);
    enh.apply(a);
    enh.apply(a);
    uint64_t ours = 0;
    {
        snomote::test::AllocCounter counter;
        enh.apply(a);
        ours = counter.count();
    }
    cv::Ptr<cv::CLAHE> clahe = cv::createCLAHE(EnhanceParams{}.clip_limit, cv::Size(8, 8));
    cv::Mat out(size, CV_8UC1);
    clahe->apply(a, out);
    uint64_t base = 0;
    {
        snomote::test::AllocCounter counter;
        clahe->apply(a, out);
        base = counter.count();
    }
    EXPECT_EQ(ours, base);
    std::printf("Enhancer::apply: %llu allocations, all inside cv::CLAHE::apply\n",
                static_cast<unsigned long long>(ours));
}

}  // namespace
}  // namespace snomote::vision
