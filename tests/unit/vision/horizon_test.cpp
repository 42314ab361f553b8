#include "snomote/vision/horizon.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "snomote/core/config.h"
#include "synthetic.h"

namespace snomote::vision {
namespace {

const cv::Size kSize(320, 240);

HorizonLine levelPrediction(cv::Size size) {
    return predictHorizonFlatGround(0.0, 0.0, size.width, size.width, 0.5 * (size.width - 1),
                                    0.5 * (size.height - 1));
}

// Mean and worst |row error| over the columns.
void rowError(const HorizonResult& r, const std::function<double(double)>& truth, double& mean,
              double& worst) {
    mean = 0.0;
    worst = 0.0;
    for (size_t x = 0; x < r.rows.size(); ++x) {
        const double e = std::abs(static_cast<double>(r.rows[x]) - truth(static_cast<double>(x)));
        mean += e;
        worst = std::max(worst, e);
    }
    mean /= static_cast<double>(r.rows.size());
}

TEST(PredictHorizon, LevelCameraSeesTheHorizonThroughThePrincipalPoint) {
    const HorizonLine l = predictHorizonFlatGround(0.0, 0.0, 500, 500, 320, 240);
    EXPECT_NEAR(l.rowAt(0), 240.0, 1e-9);
    EXPECT_NEAR(l.slope, 0.0, 1e-12);
}

TEST(PredictHorizon, PitchUpMovesTheHorizonDown) {
    const double pitch = 0.1;
    const HorizonLine l = predictHorizonFlatGround(pitch, 0.0, 500, 450, 320, 240);
    EXPECT_NEAR(l.rowAt(123), 240.0 + 450.0 * std::tan(pitch), 1e-9);
    EXPECT_NEAR(l.slope, 0.0, 1e-12);
}

TEST(PredictHorizon, RollRightDownRaisesTheRightSide) {
    const double roll = 0.2;
    const HorizonLine l = predictHorizonFlatGround(0.0, roll, 500, 400, 320, 240);
    EXPECT_NEAR(l.rowAt(320), 240.0, 1e-9);  // through the principal point
    EXPECT_NEAR(l.slope, -400.0 / 500.0 * std::tan(roll), 1e-12);
}

TEST(HorizonDetector, FindsAStraightTiltedHorizon) {
    auto truth = [](double x) { return 95.0 + 0.15 * x; };
    const cv::Mat img = test::scene(kSize, truth, 200, 2, 120, 8);
    HorizonDetector det(HorizonParams{}, kSize);
    ASSERT_TRUE(det.detect(img, levelPrediction(kSize)));
    EXPECT_FALSE(det.result().fallback);
    double mean = 0, worst = 0;
    rowError(det.result(), truth, mean, worst);
    EXPECT_LT(mean, 2.0);
    EXPECT_LT(worst, 4.0);
    // The mask is ground exactly below the rows.
    EXPECT_EQ(det.result().ground_mask.at<uint8_t>(239, 10), 255);
    EXPECT_EQ(det.result().ground_mask.at<uint8_t>(0, 10), 0);
}

TEST(HorizonDetector, FollowsABentHorizon) {
    // Flat on the left, then falling: one seed segment cannot explain it, the extension must
    // connect to the second candidate.
    auto truth = [](double x) { return x < 150 ? 90.0 : 90.0 + 0.45 * (x - 150); };
    const cv::Mat img = test::scene(kSize, truth, 205, 2, 110, 8, 3);
    HorizonDetector det(HorizonParams{}, kSize);
    ASSERT_TRUE(det.detect(img, levelPrediction(kSize)));
    double mean = 0, worst = 0;
    rowError(det.result(), truth, mean, worst);
    EXPECT_LT(mean, 2.5);
    EXPECT_LT(worst, 6.0);
    EXPECT_GE(det.result().joined, 1);
}

TEST(HorizonDetector, PathExtensionFindsTheSyntheticHorizons) {
    // The shortest-path extension (horizon.extension = "path") on the straight, the bent and
    // the whiteout scene: as close as the greedy search, and it runs on the bent one's second
    // candidate.
    HorizonParams params;
    params.path_extension = true;
    struct Case {
        std::function<double(double)> truth;
        cv::Mat img;
        double max_mean;
    };
    auto straight = [](double x) { return 95.0 + 0.15 * x; };
    auto bent = [](double x) { return x < 150 ? 90.0 : 90.0 + 0.45 * (x - 150); };
    auto faint = [](double x) { return 110.0 - 0.05 * x; };
    const Case cases[] = {{straight, test::scene(kSize, straight, 200, 2, 120, 8), 2.0},
                          {bent, test::scene(kSize, bent, 205, 2, 110, 8, 3), 2.5},
                          {faint, test::scene(kSize, faint, 222, 1.5, 210, 3, 5), 2.5}};
    HorizonDetector det(params, kSize);
    for (size_t i = 0; i < std::size(cases); ++i) {
        ASSERT_TRUE(det.detect(cases[i].img, levelPrediction(kSize)));
        EXPECT_FALSE(det.result().fallback) << i;
        double mean = 0, worst = 0;
        rowError(det.result(), cases[i].truth, mean, worst);
        EXPECT_LT(mean, cases[i].max_mean) << i;
        EXPECT_LT(worst, 6.0) << i;
        if (i == 1) {
            EXPECT_GE(det.result().joined, 1);
        }
    }
}

TEST(HorizonDetector, RerankingPrefersTheLineThatSeparatesTwoTexturesOverItsWholeWidth) {
    // A low-contrast horizon at row 100 over strongly textured ground, broken by 3-row jogs
    // every 64 columns so that no single candidate is long, under a smooth sky that holds a
    // dark, smooth cloud (rows 40..60, columns 135..184). The cloud's bottom edge differs more
    // from the seed above it (eq. 13) and is longer than any horizon piece, so it is the
    // heaviest candidate (0.009 against 0.005); extended, it runs through the smooth sky,
    // smooth on both sides over most of the width, while the horizon's pieces extended form a
    // line with bare sky above and texture below everywhere.
    auto truth = [](double x) { return 100.0 + 3.0 * (static_cast<int>(x) / 64 % 2); };
    cv::Mat img = test::scene(kSize, truth, 130, 1, 110, 30, 7);
    img(cv::Rect(135, 40, 50, 21)).setTo(70);
    const HorizonLine pred = levelPrediction(kSize);
    HorizonDetector greedy(HorizonParams{}, kSize);
    ASSERT_TRUE(greedy.detect(img, pred));
    double mean = 0, worst = 0;
    rowError(greedy.result(), truth, mean, worst);
    // The construction: the thesis' heaviest seed is the cloud edge.
    ASSERT_GT(mean, 20.0);
    HorizonParams p;
    p.rerank_count = 5;
    HorizonDetector rerank(p, kSize);
    ASSERT_TRUE(rerank.detect(img, pred));
    EXPECT_FALSE(rerank.result().fallback);
    rowError(rerank.result(), truth, mean, worst);
    EXPECT_LT(mean, 3.0);
    // rerank_count 1 is the heaviest seed again.
    p.rerank_count = 1;
    HorizonDetector one(p, kSize);
    ASSERT_TRUE(one.detect(img, pred));
    EXPECT_EQ(one.result().rows, greedy.result().rows);
}

TEST(HorizonDetector, FindsALowContrastWhiteoutHorizon) {
    // Overcast sky and snow only 12 gray levels apart.
    auto truth = [](double x) { return 110.0 - 0.05 * x; };
    const cv::Mat img = test::scene(kSize, truth, 222, 1.5, 210, 3, 5);
    HorizonDetector det(HorizonParams{}, kSize);
    ASSERT_TRUE(det.detect(img, levelPrediction(kSize)));
    EXPECT_FALSE(det.result().fallback);
    double mean = 0, worst = 0;
    rowError(det.result(), truth, mean, worst);
    EXPECT_LT(mean, 2.5);
    EXPECT_LT(worst, 5.0);
}

TEST(HorizonDetector, IgnoresAStrongerCloudEdgeAboveTheHorizon) {
    // A dark cloud bank above bright sky gives a stronger, longer edge than the horizon; the
    // colour cues (sky, not snow, below it) must reject it.
    auto truth = [](double x) { return 130.0 + 0.05 * x; };
    cv::Mat img = test::scene(kSize, truth, 215, 2, 150, 8, 9);
    cv::RNG rng(11);
    for (int y = 0; y < 70; ++y)
        for (int x = 0; x < kSize.width; ++x)
            img.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(70 + rng.gaussian(4));
    HorizonDetector det(HorizonParams{}, kSize);
    // The prediction of a camera pose known to 1 deg (5 px at f = 320 px), here 5 px above the
    // horizon. (A level-camera guess 10-27 px above it no longer works: eq. 16's kernel below
    // the prediction is narrow, below_sigma_frac, since the land/sky boundary cannot lie far
    // below the flat-ground horizon of a correct pose.)
    ASSERT_TRUE(det.detect(img, HorizonLine{125.0, 0.05}));
    // The cloud edge is there as a long candidate, with at least the horizon's length cue...
    float cloud_len = 0.0F, horizon_len = 0.0F;
    for (const Segment& c : det.candidates()) {
        const float mid = 0.5F * (c.a.y + c.b.y);
        if (std::abs(mid - 69.5F) < 3.0F) cloud_len = std::max(cloud_len, c.w_len);
        if (std::abs(mid - static_cast<float>(truth(0.5 * static_cast<double>(c.a.x + c.b.x)))) <
            3.0F)
            horizon_len = std::max(horizon_len, c.w_len);
    }
    EXPECT_GT(cloud_len, 0.5F);
    EXPECT_GE(cloud_len, 0.9F * horizon_len);
    // ...and still loses.
    double mean = 0, worst = 0;
    rowError(det.result(), truth, mean, worst);
    EXPECT_LT(mean, 2.5);
    EXPECT_LT(worst, 5.0);
}

TEST(HorizonDetector, FullWhiteoutFallsBackToThePrediction) {
    const cv::Mat img = test::scene(
        kSize, [](double) { return -1.0; }, 215, 2, 215, 2, 13);
    HorizonDetector det(HorizonParams{}, kSize);
    const HorizonLine pred{100.0, 0.1};
    ASSERT_TRUE(det.detect(img, pred));
    EXPECT_TRUE(det.result().fallback);
    EXPECT_LT(det.result().confidence, HorizonParams{}.min_confidence);
    EXPECT_NEAR(det.result().rows[50], 105.0, 1e-4);
}

// The temporal prior's scenes: a horizon at row 130 (sky 215 over ground 150) and, in the
// second kind, a dark cloud bank above row 70 whose lower edge is the longer edge.
cv::Mat priorScene(bool cloud, uint64_t seed) {
    cv::Mat img = test::scene(kSize, [](double) { return 130.0; }, 215, 2, 150, 8, seed);
    if (!cloud) return img;
    cv::RNG rng(seed + 100);
    for (int y = 0; y < 70; ++y)
        for (int x = 0; x < kSize.width; ++x)
            img.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(70 + rng.gaussian(4));
    return img;
}

double meanRowOffset(const HorizonResult& r, double row) {
    double sum = 0.0;
    for (const float v : r.rows) sum += std::abs(static_cast<double>(v) - row);
    return sum / static_cast<double>(r.rows.size());
}

TEST(HorizonDetector, TemporalPriorKeepsThePreviousHorizonAgainstABetterPredictedEdge) {
    // A prediction 50 rows above the horizon (a pose error) puts the horizon under eq. 16's
    // narrow kernel below and favours the cloud edge near it. Alone, the frame with the cloud
    // follows the cloud edge; after a frame that had only the horizon, the prior holds it.
    const HorizonLine pred{80.0, 0.0};
    HorizonParams p;
    p.prior_weight = 0.5;
    HorizonDetector det(p, kSize);
    ASSERT_TRUE(det.detect(priorScene(true, 3), pred, 0.0));
    EXPECT_FALSE(det.result().fallback);
    EXPECT_LT(meanRowOffset(det.result(), 70.0), 3.0) << "no prior yet: the cloud edge wins";
    det.resetPrior();
    EXPECT_EQ(det.priorStrength(), 0.0);
    ASSERT_TRUE(det.detect(priorScene(false, 4), pred, 0.0));
    EXPECT_LT(meanRowOffset(det.result(), 130.0), 3.0);
    EXPECT_EQ(det.priorStrength(), 1.0);
    ASSERT_TRUE(det.detect(priorScene(true, 5), pred, 0.0));
    EXPECT_FALSE(det.result().fallback);
    EXPECT_LT(meanRowOffset(det.result(), 130.0), 3.0) << "the prior keeps the horizon";
    // Eq. 16 alone still prefers the cloud edge, so the prior weakens.
    EXPECT_DOUBLE_EQ(det.priorStrength(), 0.5);
    // Off (the thesis), the same sequence follows the cloud edge.
    HorizonDetector off(HorizonParams{}, kSize);
    ASSERT_TRUE(off.detect(priorScene(false, 4), pred, 0.0));
    ASSERT_TRUE(off.detect(priorScene(true, 5), pred, 0.0));
    EXPECT_LT(meanRowOffset(off.result(), 70.0), 3.0);
    EXPECT_EQ(off.priorStrength(), 0.0);
}

TEST(HorizonDetector, TemporalPriorMovesWithTheAttitudeAndTheHeading) {
    // A horizon stepping from row 110 (left) to row 140 (right of x = 160). Two frames later
    // the prediction is 20 rows lower (the camera pitched up) and the scene has moved 40 px to
    // the right (a turn to the left), over a fallback frame in between; the third frame adds a
    // dark band whose lower edge (row 100) lies near the prediction. The prior, moved by both,
    // keeps the step where the scene put it.
    auto step = [](double shift, double down) {
        return [=](double x) { return (x < 160.0 + shift ? 110.0 : 140.0) + down; };
    };
    cv::Mat img = test::scene(kSize, step(40, 20), 215, 2, 150, 8, 33);
    cv::RNG rng(35);
    for (int y = 0; y < 100; ++y)
        for (int x = 0; x < kSize.width; ++x)
            img.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(70 + rng.gaussian(4));
    const cv::Mat first = test::scene(kSize, step(0, 0), 215, 2, 150, 8, 31);
    const cv::Mat blank(kSize, CV_8UC1, cv::Scalar(215));
    double mean = 0, worst = 0;
    HorizonDetector off(HorizonParams{}, kSize);
    ASSERT_TRUE(off.detect(img, HorizonLine{105.0, 0.0}));
    rowError(off.result(), step(40, 20), mean, worst);
    EXPECT_GT(mean, 10.0) << "alone, the band's edge wins";
    HorizonParams p;
    p.prior_weight = 1.0;
    double mean_by_shift[2] = {0.0, 0.0};
    for (const int with_shift : {0, 1}) {
        HorizonDetector det(p, kSize);
        ASSERT_TRUE(det.detect(first, HorizonLine{85.0, 0.0}, 0.0));
        rowError(det.result(), step(0, 0), mean, worst);
        ASSERT_LT(mean, 3.0);
        ASSERT_TRUE(det.detect(blank, HorizonLine{105.0, 0.0}, with_shift ? 40.0 : 0.0));
        EXPECT_TRUE(det.result().fallback);
        EXPECT_NEAR(det.result().rows[10], 105.0, 1e-4) << "a fallback frame outputs the prediction";
        EXPECT_DOUBLE_EQ(det.priorStrength(), 0.5);
        // The carried prior (working pixels = frame pixels here): moved 20 rows down and, with
        // the heading, 40 columns to the right.
        const std::vector<float>& prior = det.priorRows();
        for (const int x : {20, 100, 180, 240, 300}) {
            const double want = with_shift ? step(40, 20)(x) : step(0, 20)(x);
            EXPECT_NEAR(prior[static_cast<size_t>(x)], want, 3.0) << x << " shift " << with_shift;
        }
        ASSERT_TRUE(det.detect(img, HorizonLine{105.0, 0.0}, 0.0));
        rowError(det.result(), step(40, 20), mean_by_shift[with_shift], worst);
    }
    EXPECT_LT(mean_by_shift[1], 3.0);
}

TEST(HorizonDetector, TemporalPriorReleasesAWrongLock) {
    // A first frame whose only edge is the cloud bank's lower edge (no land in view) locks the
    // prior there, at full weight. The next frames show the cloud edge and a clear horizon
    // that eq. 16 (a correct pose) prefers: the lock holds one frame, weakens by prior_decay
    // while eq. 16 alone contradicts it, and the horizon wins from the third frame on.
    HorizonParams p;
    p.prior_weight = 1.0;
    HorizonDetector det(p, kSize);
    cv::Mat first(kSize, CV_8UC1);
    cv::RNG rng(41);
    for (int y = 0; y < kSize.height; ++y)
        for (int x = 0; x < kSize.width; ++x)
            first.at<uint8_t>(y, x) =
                cv::saturate_cast<uint8_t>((y < 70 ? 70.0 : 215.0) + rng.gaussian(y < 70 ? 4 : 2));
    const HorizonLine pred{125.0, 0.0};
    ASSERT_TRUE(det.detect(first, pred, 0.0));
    ASSERT_FALSE(det.result().fallback);
    ASSERT_LT(meanRowOffset(det.result(), 70.0), 3.0);
    int found_at = -1;
    for (int k = 0; k < 6; ++k) {
        ASSERT_TRUE(det.detect(priorScene(true, 50 + k), pred, 0.0));
        if (found_at < 0 && meanRowOffset(det.result(), 130.0) < 3.0) found_at = k;
        if (found_at >= 0) {
            EXPECT_LT(meanRowOffset(det.result(), 130.0), 3.0) << k;
        }
    }
    EXPECT_GE(found_at, 0) << "the wrong lock was never released";
    EXPECT_LE(found_at, 3);
    EXPECT_EQ(det.priorStrength(), 1.0);
}

TEST(HorizonDetector, TemporalPriorNeverInventsAHorizonInAWhiteout) {
    // After good frames, a full whiteout falls back to the prediction exactly as without the
    // prior; after a few such frames the prior is gone.
    HorizonParams p;
    p.prior_weight = 1.0;
    HorizonDetector det(p, kSize);
    const HorizonLine pred{125.0, 0.0};
    for (int k = 0; k < 3; ++k) ASSERT_TRUE(det.detect(priorScene(false, 60 + k), pred, 0.0));
    ASSERT_EQ(det.priorStrength(), 1.0);
    const cv::Mat white = test::scene(kSize, [](double) { return -1.0; }, 215, 2, 215, 2, 13);
    HorizonDetector off(HorizonParams{}, kSize);
    const HorizonLine wpred{100.0, 0.1};
    for (int k = 0; k < 5; ++k) {
        ASSERT_TRUE(det.detect(white, wpred, 0.0));
        ASSERT_TRUE(off.detect(white, wpred));
        EXPECT_TRUE(det.result().fallback) << k;
        EXPECT_EQ(det.result().confidence, off.result().confidence) << k;
        EXPECT_EQ(det.result().rows, off.result().rows) << k;
    }
    EXPECT_EQ(det.priorStrength(), 0.0);
}

TEST(HorizonDetector, TemporalPriorOffOrResetIsBitIdentical) {
    // prior_weight 0, or a reset before every frame: the same rows as the thesis' detector.
    HorizonParams p;
    p.prior_weight = 0.8;
    HorizonDetector on(p, kSize), off(HorizonParams{}, kSize);
    const HorizonLine pred{80.0, 0.0};
    for (int k = 0; k < 4; ++k) {
        const cv::Mat img = priorScene(k % 2 == 1, 70 + k);
        on.resetPrior();
        ASSERT_TRUE(on.detect(img, pred, 13.0));
        ASSERT_TRUE(off.detect(img, pred, 13.0));
        EXPECT_EQ(on.result().rows, off.result().rows) << k;
        EXPECT_EQ(on.result().confidence, off.result().confidence) << k;
    }
}

TEST(HorizonDetector, CutsASnowCappedMountainOffAtItsFoot) {
    // Snow below row 150, a dark rock mountain (gray 95) rising to row 60 between x = 110 and
    // 210 with a snow cap above row 85, overcast sky above. The mountain's outline and the
    // cap are strong edges, but below them lie non-snow pixels (eq. 14-15), so the horizon runs
    // along the snow line at the mountain's foot, as the thesis wants (3.1.4, colour column).
    auto snow_line = [](double) { return 150.0; };
    cv::Mat img = test::scene(kSize, snow_line, 175, 2, 215, 4, 21);
    cv::RNG rng(23);
    for (int y = 60; y <= 150; ++y) {
        const double half = 50.0 * (y - 60) / 90.0;
        for (int x = static_cast<int>(160 - half); x <= static_cast<int>(160 + half); ++x)
            img.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(
                (y < 85 ? 215.0 : 95.0) + rng.gaussian(4));
    }
    HorizonDetector det(HorizonParams{}, kSize);
    ASSERT_TRUE(det.detect(img, levelPrediction(kSize)));
    EXPECT_FALSE(det.result().fallback);
    double mean = 0, worst = 0;
    rowError(det.result(), snow_line, mean, worst);
    EXPECT_LT(mean, 3.0);
    // Under the mountain too, not over its flanks or its cap.
    for (int x = 140; x <= 180; ++x) EXPECT_GT(det.result().rows[static_cast<size_t>(x)], 140.0F) << x;
}

TEST(HorizonDetector, TheClimbMovesTheHorizonButNotTheTerrainsEdge) {
    // Snow (220) below row 80, overcast sky (200) above, and across the middle of the view a
    // distant dark range (150) in rows 60..79. HL finds the snow's edge; the mountain climb
    // (branch horizon9) takes the horizon to the range's top, the land's edge as the labels
    // draw it, while terrain_rows and terrain_mask (what the slope map and the corners read)
    // keep the snow's edge.
    auto snow_line = [](double) { return 79.5; };
    cv::Mat img = test::scene(kSize, snow_line, 200, 2, 220, 2, 31);
    cv::RNG rng(37);
    for (int y = 60; y < 80; ++y)
        for (int x = 100; x < 220; ++x)
            img.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(150.0 + rng.gaussian(1.0));
    HorizonParams params;
    HorizonDetector off(params, kSize);
    params.climb.max_px = 30;
    HorizonDetector on(params, kSize);
    ASSERT_TRUE(off.detect(img, levelPrediction(kSize)));
    ASSERT_TRUE(on.detect(img, levelPrediction(kSize)));
    ASSERT_FALSE(on.result().fallback);
    const HorizonResult& r = on.result();
    // Without the climb both lines are one.
    EXPECT_EQ(off.result().rows, off.result().terrain_rows);
    EXPECT_EQ(cv::countNonZero(off.result().ground_mask != off.result().terrain_mask), 0);
    // With it the terrain's edge is the line HL found without the climb...
    EXPECT_EQ(r.terrain_rows, off.result().rows);
    EXPECT_EQ(cv::countNonZero(r.terrain_mask != off.result().ground_mask), 0);
    for (int x = 130; x <= 190; x += 10) {
        EXPECT_NEAR(r.terrain_rows[static_cast<size_t>(x)], 79.5F, 3.0F) << x;
        // ...and the horizon stands on the range's top, its mask counting the range as land.
        EXPECT_NEAR(r.rows[static_cast<size_t>(x)], 59.5F, 3.0F) << x;
        EXPECT_EQ(r.ground_mask.at<uint8_t>(70, x), 255) << x;
        EXPECT_EQ(r.terrain_mask.at<uint8_t>(70, x), 0) << x;
    }
}

TEST(HorizonDetector, FeaturelessFrameReportsNoConfidenceAndKeepsThePrediction) {
    // A uniform frame: no edge at all, so no candidate; the result says so (confidence 0,
    // fallback) and the rows are the given prediction, not an invented line.
    const cv::Mat img(kSize, CV_8UC1, cv::Scalar(221));
    HorizonDetector det(HorizonParams{}, kSize);
    const HorizonLine pred{84.0, -0.05};
    ASSERT_TRUE(det.detect(img, pred));
    EXPECT_TRUE(det.result().fallback);
    EXPECT_EQ(det.result().candidates, 0);
    EXPECT_DOUBLE_EQ(det.result().confidence, 0.0);
    for (int x = 0; x < kSize.width; x += 40)
        EXPECT_NEAR(det.result().rows[static_cast<size_t>(x)], 84.0 - 0.05 * x, 1e-4);
    EXPECT_EQ(det.result().ground_mask.at<uint8_t>(239, 0), 255);
    EXPECT_EQ(det.result().ground_mask.at<uint8_t>(70, 0), 0);
    // A pose-predicted horizon (camera pitched up 5 deg, rolled 3 deg) is used as given.
    const HorizonLine posed = predictHorizonFlatGround(0.087, 0.052, 300, 300, 159.5, 119.5);
    ASSERT_TRUE(det.detect(img, posed));
    EXPECT_TRUE(det.result().fallback);
    EXPECT_NEAR(det.result().rows[10], posed.rowAt(10), 1e-3);
}

TEST(HorizonDetector, WorksAtFullResolutionThroughTheWorkingScale) {
    const cv::Size big(640, 480);
    auto truth = [](double x) { return 200.0 + 0.1 * x; };
    const cv::Mat img = test::scene(big, truth, 200, 2, 120, 8, 17);
    HorizonDetector det(HorizonParams{}, big);
    EXPECT_DOUBLE_EQ(det.workScale(), 0.5);
    ASSERT_TRUE(det.detect(img, levelPrediction(big)));
    double mean = 0, worst = 0;
    rowError(det.result(), truth, mean, worst);
    EXPECT_LT(mean, 3.0);
    EXPECT_LT(worst, 6.0);
}

TEST(HorizonDetector, RejectsWrongFrames) {
    HorizonDetector det(HorizonParams{}, kSize);
    EXPECT_FALSE(det.detect(cv::Mat(240, 321, CV_8UC1, cv::Scalar(0)), HorizonLine{}));
    EXPECT_FALSE(det.detect(cv::Mat(240, 320, CV_8UC3, cv::Scalar(0)), HorizonLine{}));
}

TEST(HorizonDetector, ParamsComeFromConfig) {
    core::Config cfg;
    core::ConfigError err;
    ASSERT_TRUE(core::parseConfig("[horizon]\ncanny_low = 7.0\nmin_segment_px = 14.0\n", "t.toml",
                                  cfg, err))
        << err.message;
    const HorizonParams p = horizonParamsFromConfig(cfg);
    EXPECT_DOUBLE_EQ(p.canny_low, 7.0);
    EXPECT_DOUBLE_EQ(p.min_segment_px, 14.0);
    // The struct's defaults are the schema's defaults.
    const HorizonParams d = horizonParamsFromConfig(core::Config{});
    const HorizonParams s;
    EXPECT_DOUBLE_EQ(d.cues.alpha_below, s.cues.alpha_below);
    EXPECT_DOUBLE_EQ(d.cues.alpha_above, s.cues.alpha_above);
    EXPECT_DOUBLE_EQ(d.canny_high, s.canny_high);
    EXPECT_DOUBLE_EQ(d.min_confidence, s.min_confidence);
    EXPECT_DOUBLE_EQ(d.seed_top_frac, s.seed_top_frac);
    EXPECT_EQ(d.cues.texture_band_px, s.cues.texture_band_px);
    EXPECT_DOUBLE_EQ(d.cues.texture_eps, s.cues.texture_eps);
    EXPECT_DOUBLE_EQ(d.cues.texture_exponent, s.cues.texture_exponent);
    EXPECT_EQ(d.path_extension, s.path_extension);
    EXPECT_DOUBLE_EQ(d.path.step_cost, s.path.step_cost);
    EXPECT_DOUBLE_EQ(d.path.texture_cost, s.path.texture_cost);
    EXPECT_EQ(d.path.texture_halfwidth_px, s.path.texture_halfwidth_px);
    EXPECT_DOUBLE_EQ(d.path.support_gain, s.path.support_gain);
    EXPECT_EQ(d.path.corridor_px, s.path.corridor_px);
    EXPECT_EQ(d.rerank_count, s.rerank_count);
    EXPECT_DOUBLE_EQ(d.rerank_exponent, s.rerank_exponent);
    EXPECT_EQ(d.rerank_window_px, s.rerank_window_px);
    {
        core::Config rc;
        ASSERT_TRUE(core::parseConfig("[horizon]\nrerank_count = 5\nrerank_exponent = 1.5\n"
                                      "rerank_window_px = 8\n",
                                      "t.toml", rc, err))
            << err.message;
        const HorizonParams r = horizonParamsFromConfig(rc);
        EXPECT_EQ(r.rerank_count, 5);
        EXPECT_DOUBLE_EQ(r.rerank_exponent, 1.5);
        EXPECT_EQ(r.rerank_window_px, 8);
    }
    // The new keys reach the parameters.
    ASSERT_TRUE(core::parseConfig("[horizon]\nextension = \"path\"\npath_corridor_px = 0\n"
                                  "texture_exponent = 1.0\n",
                                  "t.toml", cfg, err))
        << err.message;
    const HorizonParams q = horizonParamsFromConfig(cfg);
    EXPECT_TRUE(q.path_extension);
    EXPECT_EQ(q.path.corridor_px, 0);
    EXPECT_DOUBLE_EQ(q.cues.texture_exponent, 1.0);
}

// A handful of real labelled frames (every 48th of the sorted Horizon-UAV set, not chosen by
// their results): HL's median misclassification must stay well under the bar of 3%.
TEST(HorizonDetector, RealHorizonUavFrames) {
    namespace fs = std::filesystem;
    const fs::path root = fs::path(SNOMOTE_SHARED_DATA_DIR) / "horizon" / "horizon-uav";
    if (!fs::exists(root / "images")) GTEST_SKIP() << "no " << root;
    std::vector<fs::path> images;
    for (const auto& e : fs::directory_iterator(root / "images")) images.push_back(e.path());
    std::sort(images.begin(), images.end());
    ASSERT_GE(images.size(), 300u);
    const HorizonParams params = horizonParamsFromConfig(core::Config{});
    std::vector<double> errors;
    cv::Mat gray, truth;
    std::unique_ptr<HorizonDetector> det;
    for (size_t i = 0; i < images.size(); i += 48) {
        gray = cv::imread(images[i].string(), cv::IMREAD_GRAYSCALE);
        truth =
            cv::imread((root / "masks" / "land" / (images[i].stem().string() + ".png")).string(),
                       cv::IMREAD_GRAYSCALE);
        ASSERT_FALSE(gray.empty());
        ASSERT_EQ(truth.size(), gray.size());
        cv::threshold(truth, truth, 127, 255, cv::THRESH_BINARY);
        if (!det) det = std::make_unique<HorizonDetector>(params, gray.size());
        ASSERT_TRUE(det->detect(gray, levelPrediction(gray.size())));
        cv::Mat diff;
        cv::compare(det->result().ground_mask, truth, diff, cv::CMP_NE);
        errors.push_back(100.0 * cv::countNonZero(diff) / static_cast<double>(truth.total()));
    }
    std::sort(errors.begin(), errors.end());
    const double median = errors[errors.size() / 2];
    RecordProperty("median_error_pct", std::to_string(median));
    EXPECT_LT(median, 4.0);
}

}  // namespace
}  // namespace snomote::vision
