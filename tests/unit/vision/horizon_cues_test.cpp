#include "snomote/vision/horizon_cues.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "synthetic.h"

namespace snomote::vision {
namespace {

Segment seg(float x0, float y0, float x1, float y1) {
    Segment s;
    s.a = {x0, y0};
    s.b = {x1, y1};
    return s;
}

TEST(Quartiles, FromHistogram) {
    Histogram h;
    h.fill(0);
    for (int v = 1; v <= 100; ++v) h[static_cast<size_t>(v)] = 1;
    Quartiles q;
    ASSERT_TRUE(quartilesFromHistogram(h, q));
    EXPECT_FLOAT_EQ(q.q1, 25.0F);
    EXPECT_FLOAT_EQ(q.q2, 50.0F);
    EXPECT_FLOAT_EQ(q.q3, 75.0F);
    h.fill(0);
    EXPECT_FALSE(quartilesFromHistogram(h, q));
    h[7] = 3;
    ASSERT_TRUE(quartilesFromHistogram(h, q));
    EXPECT_FLOAT_EQ(q.q1, 7.0F);
    EXPECT_FLOAT_EQ(q.q3, 7.0F);
}

TEST(Trapezoid, HistogramCountsOnlyItsPixels) {
    cv::Mat img(100, 100, CV_8UC1, cv::Scalar(10));
    img.rowRange(80, 100).setTo(200);
    Trapezoid t;
    t.top_row = 80;
    t.bottom_row = 99;
    t.centre_x = 49.5;
    t.top_half_width = 10;
    t.bottom_half_width = 20;
    Histogram h;
    trapezoidHistogram(img, t, h);
    EXPECT_EQ(h[10], 0u);
    EXPECT_GT(h[200], 20u * 21u);
    int x0 = 0, x1 = 0;
    ASSERT_TRUE(t.rowSpan(99, 100, x0, x1));
    EXPECT_EQ(x1 - x0, 40);
    EXPECT_FALSE(t.rowSpan(79, 100, x0, x1));
}

TEST(Rdp, KeepsTheCornerOfAnL) {
    std::vector<cv::Point> pts;
    for (int x = 0; x <= 10; ++x) pts.emplace_back(x, 0);
    for (int y = 1; y <= 10; ++y) pts.emplace_back(10, y);
    std::vector<int> keep;
    std::vector<std::pair<int, int>> stack;
    simplifyRdp(pts.data(), static_cast<int>(pts.size()), 0.5, keep, stack);
    EXPECT_EQ(keep, (std::vector<int>{0, 10, 20}));
}

TEST(Rdp, DropsPointsWithinEpsilonOnly) {
    // A zigzag of amplitude 1 along a line, and one outlier of 5 at index 30.
    std::vector<cv::Point> pts;
    for (int x = 0; x <= 60; ++x) pts.emplace_back(x, x == 30 ? 5 : (x % 2));
    std::vector<int> keep;
    std::vector<std::pair<int, int>> stack;
    simplifyRdp(pts.data(), static_cast<int>(pts.size()), 1.5, keep, stack);
    ASSERT_GE(keep.size(), 3u);
    EXPECT_EQ(keep.front(), 0);
    EXPECT_EQ(keep.back(), 60);
    EXPECT_NE(std::find(keep.begin(), keep.end(), 30), keep.end());
    EXPECT_TRUE(std::is_sorted(keep.begin(), keep.end()));
    // Every dropped point is within epsilon of its simplified edge.
    for (size_t k = 1; k < keep.size(); ++k) {
        const cv::Point2d a = pts[static_cast<size_t>(keep[k - 1])];
        const cv::Point2d b = pts[static_cast<size_t>(keep[k])];
        for (int i = keep[k - 1] + 1; i < keep[k]; ++i) {
            const cv::Point2d p = pts[static_cast<size_t>(i)];
            const double d = std::abs((b - a).cross(p - a)) / cv::norm(b - a);
            EXPECT_LE(d, 1.5) << i;
        }
    }
    simplifyRdp(pts.data(), 1, 1.0, keep, stack);
    EXPECT_EQ(keep, (std::vector<int>{0}));
}

TEST(EdgeChains, TracesADrawnLineEndToEnd) {
    cv::Mat edges(60, 100, CV_8UC1, cv::Scalar(0));
    cv::line(edges, {10, 20}, {80, 40}, cv::Scalar(255), 1, cv::LINE_8);
    cv::line(edges, {10, 50}, {13, 50}, cv::Scalar(255));  // too short: dropped
    std::vector<cv::Point> pts;
    std::vector<int> ends;
    pts.reserve(6000);
    ends.reserve(100);
    ASSERT_TRUE(traceEdgeChains(edges, 8, pts, ends));
    ASSERT_EQ(ends.size(), 1u);
    EXPECT_EQ(ends[0], 71);  // one pixel per column of a shallow LINE_8 line
    const cv::Point first = pts.front();
    const cv::Point last = pts[static_cast<size_t>(ends[0] - 1)];
    EXPECT_EQ(std::min(first.x, last.x), 10);
    EXPECT_EQ(std::max(first.x, last.x), 80);
    EXPECT_EQ(cv::countNonZero(edges), 0);  // consumed
    for (size_t i = 1; i < static_cast<size_t>(ends[0]); ++i) {
        EXPECT_LE(std::abs(pts[i].x - pts[i - 1].x), 1);
        EXPECT_LE(std::abs(pts[i].y - pts[i - 1].y), 1);
    }
}

TEST(EdgeChains, StopsAtCapacity) {
    cv::Mat edges(60, 100, CV_8UC1, cv::Scalar(0));
    cv::line(edges, {10, 20}, {80, 20}, cv::Scalar(255));
    std::vector<cv::Point> pts;
    std::vector<int> ends;
    pts.reserve(16);
    ends.reserve(4);
    EXPECT_FALSE(traceEdgeChains(edges, 2, pts, ends));
    EXPECT_LE(pts.size(), 16u);
}

// Two regions: sky 200 above row 100, ground 120 below, no noise, so the weights can be
// computed by hand.
class WeightsTest : public ::testing::Test {
  protected:
    void SetUp() override {
        img_ = test::scene(
            size_, [](double) { return 99.5; }, 200, 0, 120, 0);
        params_.sigma_px = 20.0;
        seed_ = {120.0F, 120.0F, 120.0F};
        ASSERT_TRUE(scorer_.setFrame(img_, seed_, params_));
    }
    cv::Size size_{320, 240};
    cv::Mat img_;
    CueParams params_;
    Quartiles seed_;
    SegmentScorer scorer_{size_};
};

TEST_F(WeightsTest, LengthIsLengthOverImageWidth) {  // eq. 11
    EXPECT_FLOAT_EQ(scorer_.weightLength(seg(0, 10, 64, 10)), 0.2F);
    EXPECT_NEAR(scorer_.weightLength(seg(0, 0, 30, 40)), 50.0 / 320.0, 1e-6);
}

TEST_F(WeightsTest, ColourBelowMatchesTheSeedOnlyOnTheHorizon) {  // eq. 12
    EXPECT_FLOAT_EQ(scorer_.weightBelow(seg(50, 99.5F, 150, 99.5F)), 1.0F);
    // In the sky: ||(200,200,200) - (120,120,120)|| = 80 sqrt(3).
    const double expected = 1.0 - params_.alpha_below * 80.0 * std::sqrt(3.0);
    EXPECT_NEAR(scorer_.weightBelow(seg(50, 50, 150, 50)), expected, 1e-5);
    // At the bottom edge there is no area below: the floor.
    EXPECT_FLOAT_EQ(scorer_.weightBelow(seg(50, 239, 150, 239)),
                    static_cast<float>(params_.weight_floor));
}

TEST_F(WeightsTest, ColourAboveDiffersFromTheSeedOnlyOnTheHorizon) {  // eq. 13
    EXPECT_NEAR(scorer_.weightAbove(seg(50, 99.5F, 150, 99.5F)),
                params_.alpha_above * 80.0 * std::sqrt(3.0), 1e-5);
    EXPECT_FLOAT_EQ(scorer_.weightAbove(seg(50, 180, 150, 180)),
                    static_cast<float>(params_.weight_floor));
}

TEST_F(WeightsTest, ColumnCountsSeedColouredPixelsBelow) {  // eq. 14-15
    EXPECT_FLOAT_EQ(scorer_.weightColumn(seg(50, 99.5F, 150, 99.5F)), 1.0F);
    // From row 51 down: 49 sky rows (51..99), then 140 ground rows (100..239).
    EXPECT_NEAR(scorer_.weightColumn(seg(50, 50, 150, 50)), 140.0 / 189.0, 1e-6);
}

TEST_F(WeightsTest, DistanceIsAGaussianOfTheOffsetFromThePrediction) {  // eq. 16
    const HorizonLine pred{100.0, 0.0};
    EXPECT_NEAR(scorer_.weightDistance(seg(50, 100, 150, 100), pred), 1.0, 1e-6);
    EXPECT_NEAR(scorer_.weightDistance(seg(50, 120, 150, 120), pred), std::exp(-0.5), 1e-6);
    // A tilted segment: the mean of the kernel over its columns.
    const Segment t = seg(0, 100, 10, 110);
    double sum = 0.0;
    for (int x = 0; x <= 10; ++x) sum += std::exp(-0.5 * (x / 20.0) * (x / 20.0));
    EXPECT_NEAR(scorer_.weightDistance(t, pred), sum / 11.0, 1e-6);
}

// The terrain can rise above the flat-ground horizon (hills, mountains) but the land/sky
// boundary cannot lie far below it: a narrower kernel below the prediction.
TEST_F(WeightsTest, DistanceKernelIsNarrowerBelowThePrediction) {  // eq. 16
    CueParams p = params_;
    p.sigma_below_px = 5.0;
    ASSERT_TRUE(scorer_.setFrame(img_, seed_, p));
    const HorizonLine pred{100.0, 0.0};
    EXPECT_NEAR(scorer_.weightDistance(seg(50, 80, 150, 80), pred), std::exp(-0.5), 1e-6);
    EXPECT_NEAR(scorer_.weightDistance(seg(50, 105, 150, 105), pred), std::exp(-0.5), 1e-6);
    // 20 px below: exp(-8) is under the floor.
    EXPECT_FLOAT_EQ(scorer_.weightDistance(seg(50, 120, 150, 120), pred),
                    static_cast<float>(p.weight_floor));
    // A segment crossing the prediction: each column takes its own side's kernel.
    const Segment t = seg(0, 95, 10, 105);
    double sum = 0.0;
    for (int x = 0; x <= 10; ++x) {
        const double d = 5.0 - x;  // predicted row - segment row
        const double sg = d < 0.0 ? 5.0 : 20.0;
        sum += std::exp(-0.5 * (d / sg) * (d / sg));
    }
    EXPECT_NEAR(scorer_.weightDistance(t, pred), sum / 11.0, 1e-6);
    // sigma_below_px <= 0: symmetric, as before.
    p.sigma_below_px = 0.0;
    ASSERT_TRUE(scorer_.setFrame(img_, seed_, p));
    EXPECT_NEAR(scorer_.weightDistance(seg(50, 120, 150, 120), pred), std::exp(-0.5), 1e-6);
}

// The split cue: the top 24 rows (all sky, 200) are the sky model, the seed's histogram (all
// ground, 120) the ground model; the weight is the sky-like share above the segment times the
// ground-like share below it, band_gap_px (2) rows from the segment on either side.
TEST_F(WeightsTest, RegionIsSkyAboveTimesGroundBelow) {
    CueParams p = params_;
    p.sky_band_rows = 24;
    p.region_exponent = 1.0;
    ASSERT_TRUE(scorer_.setFrame(img_, seed_, p));
    // Without the models the cue is neutral.
    EXPECT_FLOAT_EQ(scorer_.weightRegion(seg(50, 50, 150, 50)), 1.0F);
    Histogram seed_hist;
    seed_hist.fill(0);
    seed_hist[120] = 1000;
    scorer_.setRegionModels(seed_hist);
    EXPECT_TRUE(scorer_.skyLike(200));
    EXPECT_FALSE(scorer_.skyLike(120));
    EXPECT_TRUE(scorer_.skyLike(199));  // same bin of 8 levels as 200
    EXPECT_TRUE(scorer_.skyLike(250));  // seen by neither: nearer the sky's median (204)
    EXPECT_FALSE(scorer_.skyLike(40));  // nearer the seed's median (120)
    // On the boundary: rows 0..97 all sky, rows 101..239 all ground.
    EXPECT_FLOAT_EQ(scorer_.weightRegion(seg(50, 99.5F, 150, 99.5F)), 1.0F);
    // In the sky (row 50): rows 52..239 below, of which 100..239 (140) are ground.
    EXPECT_NEAR(scorer_.weightRegion(seg(50, 50, 150, 50)), 140.0 / 188.0, 1e-6);
    // In the ground (row 180): rows 0..178 above, of which 0..99 (100) are sky.
    EXPECT_NEAR(scorer_.weightRegion(seg(50, 180, 150, 180)), 100.0 / 179.0, 1e-6);
    // The exponent sharpens it.
    p.region_exponent = 2.0;
    ASSERT_TRUE(scorer_.setFrame(img_, seed_, p));
    scorer_.setRegionModels(seed_hist);
    EXPECT_NEAR(scorer_.weightRegion(seg(50, 50, 150, 50)), (140.0 / 188.0) * (140.0 / 188.0),
                1e-6);
    // Off: exponent 0.
    p.region_exponent = 0.0;
    ASSERT_TRUE(scorer_.setFrame(img_, seed_, p));
    scorer_.setRegionModels(seed_hist);
    EXPECT_FLOAT_EQ(scorer_.weightRegion(seg(50, 50, 150, 50)), 1.0F);
}

// The texture cue on a hand-made edge map: no edges in rows 0..109, every pixel an edge in
// rows 110..239. Bands of 12 rows, 2 rows off the segment (rows r-13..r-2 above, r+2..r+13
// below for a segment on row r), W = ((|rho_A - rho_B| + eps) / (rho_A + rho_B + 2 eps))^g.
TEST_F(WeightsTest, TextureIsTheEdgeDensityContrastAcrossTheSegment) {
    CueParams p = params_;
    p.texture_band_px = 12;
    p.texture_eps = 0.01;
    p.texture_exponent = 1.0;
    ASSERT_TRUE(scorer_.setFrame(img_, seed_, p));
    cv::Mat edges(size_, CV_8UC1, cv::Scalar(0));
    edges.rowRange(110, 240).setTo(255);
    // Before setEdges the cue is neutral.
    Segment s = seg(50, 100, 150, 100);
    EXPECT_FLOAT_EQ(scorer_.weightTexture(s), 1.0F);
    scorer_.setEdges(edges);
    // Row 100: above rows 87..98, no edges; below rows 102..113, of which 110..113 are edges.
    EXPECT_NEAR(scorer_.weightTexture(s), (4.0 / 12.0 + 0.01) / (4.0 / 12.0 + 0.02), 1e-6);
    EXPECT_NEAR(s.rho_above, 0.0, 1e-7);
    EXPECT_NEAR(s.rho_below, 4.0 / 12.0, 1e-6);
    // Row 120: above rows 107..118 (9 of 12 edge rows), below rows 122..133 (all).
    Segment in_edge = seg(50, 120, 150, 120);
    EXPECT_NEAR(scorer_.weightTexture(in_edge), (0.25 + 0.01) / (1.75 + 0.02), 1e-6);
    // Row 180, textured on both sides (a crest): 0.01 / 2.02, under the floor (0.02); row 50,
    // smooth on both sides: 0.01 / 0.02.
    Segment crest = seg(50, 180, 150, 180);
    EXPECT_FLOAT_EQ(scorer_.weightTexture(crest), static_cast<float>(p.weight_floor));
    EXPECT_NEAR(crest.rho_above, 1.0, 1e-6);
    EXPECT_NEAR(crest.rho_below, 1.0, 1e-6);
    Segment smooth = seg(50, 50, 150, 50);
    EXPECT_NEAR(scorer_.weightTexture(smooth), 0.5, 1e-6);
    // The polarity does not matter: the same map upside down gives the same weight.
    cv::Mat flipped;
    cv::flip(edges, flipped, 0);  // edges in rows 0..129
    scorer_.setEdges(flipped);
    Segment mirrored = seg(50, 139, 150, 139);  // above rows 126..137 (4 edge rows), below none
    EXPECT_NEAR(scorer_.weightTexture(mirrored), (4.0 / 12.0 + 0.01) / (4.0 / 12.0 + 0.02), 1e-6);
    // Near the top the band is cut at the image: row 5, above rows 0..3, all edges.
    Segment top = seg(50, 5, 150, 5);
    EXPECT_FLOAT_EQ(scorer_.weightTexture(top), static_cast<float>(p.weight_floor));
    EXPECT_NEAR(top.rho_above, 1.0, 1e-6);  // rows 7..18 below: edges too
    EXPECT_NEAR(top.rho_below, 1.0, 1e-6);
    // The exponent sharpens it; the floor bounds it.
    p.texture_exponent = 0.5;
    ASSERT_TRUE(scorer_.setFrame(img_, seed_, p));
    scorer_.setEdges(edges);
    EXPECT_NEAR(scorer_.weightTexture(smooth), std::sqrt(0.5), 1e-6);
    EXPECT_NEAR(scorer_.weightTexture(crest), std::sqrt(0.01 / 2.02), 1e-6);
    p.texture_exponent = 3.0;
    ASSERT_TRUE(scorer_.setFrame(img_, seed_, p));
    scorer_.setEdges(edges);
    EXPECT_FLOAT_EQ(scorer_.weightTexture(crest), static_cast<float>(p.weight_floor));
    // Off (exponent 0) or an edge map of the wrong size: neutral.
    p.texture_exponent = 0.0;
    ASSERT_TRUE(scorer_.setFrame(img_, seed_, p));
    scorer_.setEdges(edges);
    EXPECT_FLOAT_EQ(scorer_.weightTexture(crest), 1.0F);
    p.texture_exponent = 1.0;
    ASSERT_TRUE(scorer_.setFrame(img_, seed_, p));
    scorer_.setEdges(cv::Mat(10, 10, CV_8UC1, cv::Scalar(255)));
    EXPECT_FLOAT_EQ(scorer_.weightTexture(crest), 1.0F);
}

TEST_F(WeightsTest, RiseIsHowMuchBrighterTheColumnAboveIsThanBandA) {
    // Sky 200 in rows 0..59 over terrain 100 below: a horizon at row 60 and two "crests" in
    // the terrain, with the brighter sky above their darker band A.
    cv::Mat img(size_, CV_8UC1, cv::Scalar(100));
    img.rowRange(0, 60).setTo(200);
    CueParams p = params_;
    p.rise_levels = 16.0;
    ASSERT_TRUE(scorer_.setFrame(img, seed_, p));
    // Row 100: band A rows 93..98 (100), the column rows 0..98: 60 x 200 + 39 x 100.
    Segment crest = seg(50, 100, 150, 100);
    const double rise100 = (60.0 * 200.0 + 39.0 * 100.0) / 99.0 - 100.0;
    EXPECT_NEAR(scorer_.weightRise(crest), std::exp(-rise100 / 16.0), 1e-5);
    EXPECT_NEAR(crest.rise, rise100, 1e-4);
    // Row 70: band A rows 63..68, the column rows 0..68: a larger rise, a lower weight.
    Segment near = seg(50, 70, 150, 70);
    const double rise70 = (60.0 * 200.0 + 9.0 * 100.0) / 69.0 - 100.0;
    // exp(-87 / 16) = 0.0044 is under the floor (0.02).
    EXPECT_FLOAT_EQ(scorer_.weightRise(near), static_cast<float>(p.weight_floor));
    EXPECT_NEAR(near.rise, rise70, 1e-4);
    // The horizon (row 61: band A rows 54..59) and a cloud edge in the sky (row 30): sky all
    // the way up, no rise.
    Segment horizon = seg(50, 61, 150, 61);
    EXPECT_FLOAT_EQ(scorer_.weightRise(horizon), 1.0F);
    EXPECT_NEAR(horizon.rise, 0.0, 1e-6);
    Segment cloud = seg(50, 30, 150, 30);
    EXPECT_FLOAT_EQ(scorer_.weightRise(cloud), 1.0F);
    // A tilted segment pools its columns: x 0..10 at rows 100..110, band A rows r-7..r-2.
    Segment tilted = seg(0, 100, 10, 110);
    double col = 0.0, n_col = 0.0;
    for (int r = 100; r <= 110; ++r) {
        col += 60.0 * 200.0 + (r - 1 - 60) * 100.0;
        n_col += r - 1;
    }
    EXPECT_NEAR(scorer_.weightRise(tilted), std::exp(-(col / n_col - 100.0) / 16.0), 1e-5);
    // A darker column above (clouds over the horizon, a dark sky over bright snow) costs
    // nothing: the same scene upside down.
    cv::Mat flipped;
    cv::flip(img, flipped, 0);  // terrain 100 in rows 0..179, 200 below
    ASSERT_TRUE(scorer_.setFrame(flipped, seed_, p));
    Segment dark_above = seg(50, 200, 150, 200);  // band A rows 193..198 (200)
    EXPECT_FLOAT_EQ(scorer_.weightRise(dark_above), 1.0F);
    EXPECT_LT(dark_above.rise, -50.0F);
    // At the top there is no band A: no evidence, neutral.
    Segment top = seg(50, 0, 150, 0);
    EXPECT_FLOAT_EQ(scorer_.weightRise(top), 1.0F);
    // The floor bounds it; rise_levels 0 turns it off.
    p.rise_levels = 1.0;
    ASSERT_TRUE(scorer_.setFrame(img, seed_, p));
    EXPECT_FLOAT_EQ(scorer_.weightRise(crest), static_cast<float>(p.weight_floor));
    p.rise_levels = 0.0;
    ASSERT_TRUE(scorer_.setFrame(img, seed_, p));
    EXPECT_FLOAT_EQ(scorer_.weightRise(crest), 1.0F);
    EXPECT_FLOAT_EQ(crest.rise, 0.0F);
}

// A line at row 79.5 climbed to `top` in columns 100..219 exactly.
void expectClimbedColumns100To219(const std::vector<float>& rows, float top) {
    EXPECT_FLOAT_EQ(rows[99], 79.5F);
    EXPECT_FLOAT_EQ(rows[100], top);
    EXPECT_FLOAT_EQ(rows[160], top);
    EXPECT_FLOAT_EQ(rows[219], top);
    EXPECT_FLOAT_EQ(rows[220], 79.5F);
}

TEST_F(WeightsTest, ClimbGoesToTheTopOfADarkSmoothBandAboveTheHorizon) {
    // Sky 200 in rows 0..59, terrain 220 from row 80; in columns 100..219 a distant mountain
    // 150 in rows 60..79, elsewhere sky down to row 79. HL found the terrain's edge, row 79.5.
    cv::Mat img(size_, CV_8UC1, cv::Scalar(200));
    img.rowRange(80, 240).setTo(220);
    img(cv::Rect(100, 60, 120, 20)).setTo(150);
    CueParams p = params_;
    p.gray_prefix = true;
    ASSERT_TRUE(scorer_.setFrame(img, seed_, p));
    ClimbParams c{.max_px = 30, .step_levels = 6.0, .max_edge_density = 0.05, .brighter = false,
                  .median_halfwidth_px = 8, .gap_px = 2, .band_px = 6};
    std::vector<float> rows(320, 79.5F), scratch;
    scratch.reserve(2 * 320 + 17);
    // In a mountain column (r = 79; terrain band rows 81..86, 220) the step from the sky band
    // (rows y-7..y-2) to the band between (rows y+2..77) is 200 - 150 = 50 for y = 58..61 and
    // less elsewhere (y = 62: (5 x 200 + 150) / 6 - 150 = 41.7; y = 57: 200 - (200 + 19 x 150)
    // / 20 = 47.5): the plateau's middle, 59.5, is the mountain's top. In the other columns the
    // band between is sky (no step). The median over 17 columns keeps exactly columns 100..219
    // (at x = 100 nine of the 17 climb, at x = 99 eight).
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 120);
    expectClimbedColumns100To219(rows, 59.5F);
    // max_px 0 is off.
    c.max_px = 0;
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 0);
    c.max_px = 30;
    // A band not darker than the terrain by step_levels (terrain 154): no climb.
    cv::Mat dim = img.clone();
    dim.rowRange(80, 240).setTo(154);
    ASSERT_TRUE(scorer_.setFrame(dim, seed_, p));
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 0);
    // A mountain narrower than the median's majority (8 columns of 17): no climb.
    cv::Mat narrow(size_, CV_8UC1, cv::Scalar(200));
    narrow.rowRange(80, 240).setTo(220);
    narrow(cv::Rect(100, 60, 8, 20)).setTo(150);
    ASSERT_TRUE(scorer_.setFrame(narrow, seed_, p));
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 0);
    // A textured band (edge pixels on every other row: density 0.5 > 0.05) is the clouds: no
    // climb; with the limit at 1, the climb is back.
    ASSERT_TRUE(scorer_.setFrame(img, seed_, p));
    cv::Mat edges(size_, CV_8UC1, cv::Scalar(0));
    for (int y = 60; y < 80; y += 2) edges.row(y).setTo(255);
    scorer_.setEdges(edges);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 0);
    c.max_edge_density = 1.0;
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 120);
    EXPECT_FLOAT_EQ(rows[160], 59.5F);
    // A snow-covered peak (250) over the sky (200), as white as the snow (250): only with
    // `brighter`, to the same top (step 50 for y = 58..61).
    c.max_edge_density = 0.05;
    cv::Mat peak(size_, CV_8UC1, cv::Scalar(200));
    peak.rowRange(80, 240).setTo(250);
    peak(cv::Rect(100, 60, 120, 20)).setTo(250);
    ASSERT_TRUE(scorer_.setFrame(peak, seed_, p));
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 0);
    c.brighter = true;
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 120);
    EXPECT_FLOAT_EQ(rows[160], 59.5F);
    EXPECT_FLOAT_EQ(rows[99], 79.5F);
    // Its own least step (branch horizon13): at 60 (> 50) no row qualifies; at 40 the rows next
    // to the plateau qualify too (y = 62: 250 - (5 x 200 + 250) / 6 = 41.7), but the plateau's
    // 50 still wins; the dark mountain keeps step_levels 6 whatever the brighter band's step.
    c.brighter_step_levels = 60.0;
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 0);
    c.brighter_step_levels = 40.0;
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 120);
    EXPECT_FLOAT_EQ(rows[160], 59.5F);
    ASSERT_TRUE(scorer_.setFrame(img, seed_, p));
    c.brighter_step_levels = 60.0;
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 120);
    EXPECT_FLOAT_EQ(rows[160], 59.5F);
    c.brighter_step_levels = 0.0;
    // Without the gray column sums (no rise cue, no gray_prefix) nothing moves.
    p.gray_prefix = false;
    ASSERT_TRUE(scorer_.setFrame(img, seed_, p));
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 0);
    EXPECT_FLOAT_EQ(rows[160], 79.5F);
}

TEST_F(WeightsTest, ClimbTellsAMountainStandingOnTheHorizonFromALitCloudAboveIt) {
    // Branch climb14. Sky and snow 200 (a whiteout), the snow from row 80; HL found the right
    // line, row 79.5, everywhere. Columns 20..139: a snow-covered peak 250 in rows 60..79 (on
    // the line). Columns 180..299: a lit cloud 250 in rows 50..64, sky rows 65..79 under it (the
    // sky above a right line).
    cv::Mat img(size_, CV_8UC1, cv::Scalar(200));
    img(cv::Rect(20, 60, 120, 20)).setTo(250);
    img(cv::Rect(180, 50, 120, 15)).setTo(250);
    CueParams p = params_;
    p.gray_prefix = true;
    ASSERT_TRUE(scorer_.setFrame(img, seed_, p));
    ClimbParams c{.max_px = 30, .step_levels = 6.0, .max_edge_density = 0.05, .brighter = true,
                  .brighter_step_levels = 14.0, .median_halfwidth_px = 8, .gap_px = 2, .band_px = 6};
    std::vector<float> rows(320, 79.5F), scratch;
    scratch.reserve(2 * 320 + 17);
    // Without the new tests both climb: the peak to its top (59.5, as in the test above), the
    // cloud's columns into the cloud, to y = 49 (the band between, rows 51..77, 14 rows of
    // cloud and 13 of sky, 225.9, over the sky band 200: 25.9 > 14; the most of any row).
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 240);
    EXPECT_FLOAT_EQ(rows[80], 59.5F);
    EXPECT_FLOAT_EQ(rows[240], 49.0F);
    // sit_frac 0.5: the band's lowest 6 rows (72..77) must be brighter than the sky by half the
    // band's step. The peak's are 250 (the whole step); under the cloud they are sky (none).
    c.sit_frac = 0.5;
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 120);
    EXPECT_FLOAT_EQ(rows[80], 59.5F);
    EXPECT_FLOAT_EQ(rows[240], 79.5F);
    EXPECT_FLOAT_EQ(rows[19], 79.5F);
    EXPECT_FLOAT_EQ(rows[140], 79.5F);
    // A dark ring (150) standing on the line over brighter snow (220) passes too.
    cv::Mat dark(size_, CV_8UC1, cv::Scalar(200));
    dark.rowRange(80, 240).setTo(220);
    dark(cv::Rect(20, 60, 120, 20)).setTo(150);
    ASSERT_TRUE(scorer_.setFrame(dark, seed_, p));
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 120);
    EXPECT_FLOAT_EQ(rows[80], 59.5F);
    // max_above_predicted_px: the ring stands on the far horizon. With the predicted horizon at
    // row 85 (the line 5.5 rows above it) the ring is climbed; at row 100 (20.5 above, a nearer
    // hill's crest hides the ring) not, with the limit at 10; without the predicted line or
    // with the limit 0 the gate is off.
    c.max_above_predicted_px = 10.0;
    const HorizonLine near{85.0, 0.0}, far{100.0, 0.0};
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch, &near), 120);
    EXPECT_FLOAT_EQ(rows[80], 59.5F);
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch, &far), 0);
    EXPECT_FLOAT_EQ(rows[80], 79.5F);
    // A tilted prediction gates per column: 84.75 + 0.1 x, so the line 79.5 lies more than 10
    // rows above it from x = 48 on; the ring climbs in columns 20..47 only (the median window
    // keeps x = 47, where 9 of the 17 columns 39..55 climb, not x = 48).
    const HorizonLine tilted{84.75, 0.1};
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch, &tilted), 28);
    EXPECT_FLOAT_EQ(rows[47], 59.5F);
    EXPECT_FLOAT_EQ(rows[48], 79.5F);
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 120);
    c.max_above_predicted_px = 0.0;
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch, &far), 120);
    // min_run_px: a climbed run narrower than it is dropped (a blob), a wider one kept. Both
    // runs of the first image are 120 columns wide.
    ASSERT_TRUE(scorer_.setFrame(img, seed_, p));
    c.sit_frac = 0.0;
    c.min_run_px = 121;
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 0);
    c.min_run_px = 120;
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 240);
}

TEST_F(WeightsTest, TheFarClimbReachesAPeakAboveTheNearSearchButNotTheSkyUnderALitCloud) {
    // Branch climb15. A snow-covered peak 250 in rows 30..79 of columns 100..219 (50 rows above
    // HL's line, 79.5), over a sky of 200, as white as the snow (250) in front.
    cv::Mat peak(size_, CV_8UC1, cv::Scalar(200));
    peak.rowRange(80, 240).setTo(250);
    peak(cv::Rect(100, 30, 120, 50)).setTo(250);
    CueParams p = params_;
    p.gray_prefix = true;
    ASSERT_TRUE(scorer_.setFrame(peak, seed_, p));
    ClimbParams c{.max_px = 30, .step_levels = 3.0, .max_edge_density = 0.05, .brighter = true,
                  .brighter_step_levels = 14.0, .median_halfwidth_px = 8, .gap_px = 2, .band_px = 6};
    std::vector<float> rows(320, 79.5F), scratch;
    scratch.reserve(2 * 320 + 17);
    // The near search (rows 49..74) sees peak above and below every row: no step, no climb.
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 0);
    // The far climb to 60 rows (rows 19..74): the sky band (rows y-7..y-2) is sky and the band
    // between (rows y+2..77) peak for y = 28..31, step 50 >= far_step_levels 10 and >= 14: the
    // plateau's middle, 29.5, is the top; the other columns have no step.
    c.far_px = 60;
    c.far_step_levels = 10.0;
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 120);
    expectClimbedColumns100To219(rows, 29.5F);
    // A far step above the peak's 50: no row up there qualifies.
    c.far_step_levels = 60.0;
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 0);
    // far_px not above max_px is off.
    c.far_step_levels = 10.0;
    c.far_px = 30;
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 0);
    // The sky under a lit cloud's base (whiteout's losses at a 60-row search): the cloud 206 in
    // rows 0..29, the sky 200 below it down to the line over brighter snow (220), columns
    // 100..219. For y = 28..31 the "band" (sky, 200) is darker than the "sky" (cloud, 206) by 6
    // and than the snow by 20, which passes the dark band's near step 3: with far_step_levels 0
    // it is climbed to 29.5, at 10 (6 < 10) not.
    cv::Mat lit(size_, CV_8UC1, cv::Scalar(200));
    lit.rowRange(80, 240).setTo(220);
    lit(cv::Rect(100, 0, 120, 30)).setTo(206);
    ASSERT_TRUE(scorer_.setFrame(lit, seed_, p));
    c.far_px = 60;
    c.far_step_levels = 0.0;
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 120);
    EXPECT_FLOAT_EQ(rows[160], 29.5F);
    c.far_step_levels = 10.0;
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 0);
    EXPECT_FLOAT_EQ(rows[160], 79.5F);
    // The peak's band is uniform up to its top: its highest 6 rows (30..35) differ from the sky
    // by the whole step, so far_top_frac 0.8 keeps it.
    c.far_top_frac = 0.8;
    ASSERT_TRUE(scorer_.setFrame(peak, seed_, p));
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 120);
    EXPECT_FLOAT_EQ(rows[160], 29.5F);
    // A sky brightening toward the line (the real frames' far losses): 150 + y / 2 in rows
    // 0..79 of columns 100..219 over snow 250. The step from the sky band to the band between
    // grows as the top rises, about (79 - y) / 4 + 2.25 levels: under the brighter band's 14 in
    // the near search (9.75 at y = 49), 17.25 at the far search's top, y = 19, where it
    // qualifies. The band's highest rows differ from the sky by about 4.5 levels only (a
    // gradient has no top): far_top_frac 0.8 refuses it, 0 climbs it.
    cv::Mat grad(size_, CV_8UC1, cv::Scalar(200));
    grad.rowRange(80, 240).setTo(250);
    for (int y = 0; y < 80; ++y) grad(cv::Rect(100, y, 120, 1)).setTo(150 + y / 2);
    ASSERT_TRUE(scorer_.setFrame(grad, seed_, p));
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 0);
    EXPECT_FLOAT_EQ(rows[160], 79.5F);
    c.far_top_frac = 0.0;
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 120);
    EXPECT_NEAR(rows[160], 19.0F, 1.0F);
    c.far_px = 0;
    std::fill(rows.begin(), rows.end(), 79.5F);
    EXPECT_EQ(climbToBandTop(rows, scorer_, c, scratch), 0);
}

TEST_F(WeightsTest, ScoreIsTheProduct) {
    Segment s = seg(40, 99.5F, 200, 99.5F);
    scorer_.score(s, HorizonLine{99.5, 0.0});
    EXPECT_FLOAT_EQ(s.weight, s.w_len * s.w_below * s.w_above * s.w_column * s.w_dist *
                                  s.w_region * s.w_texture * s.w_rise);
    Segment sky = seg(40, 50, 200, 50);
    scorer_.score(sky, HorizonLine{99.5, 0.0});
    EXPECT_GT(s.weight, 5.0F * sky.weight);
}

Segment weighted(float x0, float y0, float x1, float y1, float w) {
    Segment s = seg(x0, y0, x1, y1);
    s.weight = w;
    return s;
}

TEST(Extend, JoinsCollinearCandidatesAndExtendsToTheEdges) {
    std::vector<Segment> c = {weighted(100, 50, 200, 50, 1.0F), weighted(210, 51, 260, 51, 0.3F),
                              weighted(20, 49, 90, 49, 0.2F)};
    std::vector<cv::Point2f> path;
    std::vector<uint8_t> used;
    const int joined = extendHorizon(c, 0, 320, ExtendParams{}, path, used);
    EXPECT_EQ(joined, 2);
    ASSERT_GE(path.size(), 2u);
    EXPECT_FLOAT_EQ(path.front().x, 0.0F);
    EXPECT_FLOAT_EQ(path.back().x, 319.0F);
    for (size_t i = 1; i < path.size(); ++i) EXPECT_GE(path[i].x, path[i - 1].x);
    EXPECT_NEAR(path.back().y, 51.0F, 1e-4);
}

TEST(Extend, AWeakFarOffCandidateLosesToTheTrajectory) {
    std::vector<Segment> c = {weighted(100, 50, 200, 60, 1.0F),
                              weighted(210, 140, 240, 140, 0.05F)};
    std::vector<cv::Point2f> path;
    std::vector<uint8_t> used;
    EXPECT_EQ(extendHorizon(c, 0, 320, ExtendParams{}, path, used), 0);
    // Straight on along slope 0.1 to the right edge, and to the left edge.
    EXPECT_NEAR(path.back().y, 60.0F + 0.1F * 119.0F, 1e-3);
    EXPECT_NEAR(path.front().y, 40.0F, 1e-3);
}

TEST(Extend, OverTheTerrainMapTheTrajectoryFollowsThePrediction) {
    // The prediction rises steeply right of x = 240 (a mountain face, steeper than any
    // candidate may be); the seed lies 3 rows below it. Guided, the unsupported extension keeps
    // the seed's offset from the prediction to both edges; unguided, it goes straight on.
    std::vector<float> guide(320);
    for (int x = 0; x < 320; ++x) guide[static_cast<size_t>(x)] = x < 240 ? 60.0F : 60.0F - 2.0F * static_cast<float>(x - 240);
    const std::vector<Segment> c = {weighted(100, 63, 200, 63, 1.0F),
                                    weighted(250, 110, 300, 110, 0.3F)};
    std::vector<cv::Point2f> path;
    std::vector<uint8_t> used;
    ExtendParams p;
    p.guide_rows = guide.data();
    EXPECT_EQ(extendHorizon(c, 0, 320, p, path, used), 0) << "the level segment leaves the course";
    EXPECT_FLOAT_EQ(path.front().x, 0.0F);
    EXPECT_NEAR(path.front().y, 63.0F, 1e-4);
    EXPECT_FLOAT_EQ(path.back().x, 319.0F);
    EXPECT_NEAR(path.back().y, 63.0F - 2.0F * 79.0F, 1e-3);
    std::vector<float> rows(320);
    pathRows(path, rows);
    for (int x = 200; x < 320; x += 7)
        EXPECT_NEAR(rows[static_cast<size_t>(x)], guide[static_cast<size_t>(x)] + 3.0F, 4.5F) << x;
    for (size_t i = 1; i < path.size(); ++i) EXPECT_GT(path[i].x, path[i - 1].x);
    // Unguided: straight on at row 63, through the mountain face.
    EXPECT_EQ(extendHorizon(c, 0, 320, ExtendParams{}, path, used), 0);
    EXPECT_NEAR(path.back().y, 63.0F, 1e-4);
}

TEST(Extend, AStrongNearbyCandidateRedirectsThePath) {
    // The seed heads down; a strong level segment 6 px above its trajectory takes over.
    std::vector<Segment> c = {weighted(100, 50, 160, 62, 1.0F), weighted(170, 58, 300, 58, 0.9F)};
    std::vector<cv::Point2f> path;
    std::vector<uint8_t> used;
    EXPECT_EQ(extendHorizon(c, 0, 320, ExtendParams{}, path, used), 1);
    EXPECT_NEAR(path.back().y, 58.0F, 1e-4);
}


TEST(Extend, AWeakAdjacentCandidateBendingAwayCannotRedirect) {
    // Hand-computed costs (width 320, jump_penalty 2, support_gain 1) for the candidate that
    // starts 2 px after the seed's end and falls 60 px (a near crest below a far horizon):
    //   connect = (2 + 2 * (0 + 60) + (1 - 0.05) * hypot(98, 60)) / 320 - 0.05 = 0.672
    //   extend  = 100 / 320 = 0.3125: the trajectory wins.
    // With weight 0.9 relative to the seed: (2 + 120 + 0.1 * 114.9) / 320 - 0.9 < 0: joined.
    std::vector<cv::Point2f> path;
    std::vector<uint8_t> used;
    std::vector<Segment> weak = {weighted(100, 50, 200, 50, 1.0F),
                                 weighted(202, 50, 300, 110, 0.05F)};
    EXPECT_EQ(extendHorizon(weak, 0, 320, ExtendParams{}, path, used), 0);
    EXPECT_NEAR(path.back().y, 50.0F, 1e-4);
    std::vector<Segment> strong = {weighted(100, 50, 200, 50, 1.0F),
                                   weighted(202, 50, 300, 110, 0.9F)};
    EXPECT_EQ(extendHorizon(strong, 0, 320, ExtendParams{}, path, used), 1);
    EXPECT_GT(path.back().y, 100.0F);
}

TEST(Extend, TheChordSlopeCarriesTheLineFoundSoFarToTheEdges) {
    // A level seed with a short strong segment at each end that bends by 6 rows over 20
    // columns (slope 0.3). Both are joined (connect = (2 + 2 * 6 + 0.1 * hypot(20, 6)) / 320 -
    // 0.9 < 0 < extend = 22 / 320); then nothing is left and the line goes on unsupported.
    const std::vector<Segment> c = {weighted(100, 50, 200, 50, 1.0F),
                                    weighted(202, 50, 222, 56, 0.9F),
                                    weighted(78, 44, 98, 50, 0.9F)};
    std::vector<cv::Point2f> path;
    std::vector<uint8_t> used;
    // The thesis: along the last segment's slope 0.3 to both edges.
    EXPECT_EQ(extendHorizon(c, 0, 320, ExtendParams{}, path, used), 2);
    EXPECT_NEAR(path.front().y, 44.0F - 0.3F * 78.0F, 1e-3);    // 20.6
    EXPECT_NEAR(path.back().y, 56.0F + 0.3F * 97.0F, 1e-3);     // 85.1
    // The chord: on the left walk (first) from the seed's right end (200, 50) through (78, 44),
    // slope 6 / 122; on the right walk from the line's left end (0, 40.164) through (222, 56).
    ExtendParams p;
    p.chord_slope = true;
    EXPECT_EQ(extendHorizon(c, 0, 320, p, path, used), 2);
    const float left = 44.0F - 78.0F * 6.0F / 122.0F;  // 40.164
    EXPECT_FLOAT_EQ(path.front().x, 0.0F);
    EXPECT_NEAR(path.front().y, left, 1e-3);
    EXPECT_FLOAT_EQ(path.back().x, 319.0F);
    EXPECT_NEAR(path.back().y, 56.0F + 97.0F * (56.0F - left) / 222.0F, 1e-3);  // 62.919
    for (size_t i = 1; i < path.size(); ++i) EXPECT_GE(path[i].x, path[i - 1].x);
    // A seed alone: its chord is its own slope, so the line is the thesis' straight one.
    const std::vector<Segment> alone = {weighted(100, 50, 200, 60, 1.0F)};
    EXPECT_EQ(extendHorizon(alone, 0, 320, p, path, used), 0);
    EXPECT_NEAR(path.front().y, 40.0F, 1e-3);
    EXPECT_NEAR(path.back().y, 60.0F + 0.1F * 119.0F, 1e-3);
}

// The shortest-path extension on constructed candidate sets. Without a texture table the
// texture term is constant, so only support and smoothness decide.
class PathTest : public ::testing::Test {
  protected:
    void SetUp() override {
        img_ = cv::Mat(size_, CV_8UC1, cv::Scalar(128));
        ASSERT_TRUE(scorer_.setFrame(img_, Quartiles{128, 128, 128}, CueParams{}));
        rows_.assign(320, -1.0F);
    }
    cv::Size size_{320, 240};
    cv::Mat img_;
    SegmentScorer scorer_{size_};
    HorizonPath path_{size_};
    std::vector<float> rows_;
    std::vector<uint8_t> used_;
};

TEST_F(PathTest, HoldsTheSeedAndRunsLevelWithoutSupport) {
    std::vector<Segment> c = {weighted(100, 50.4F, 200, 60.4F, 1.0F)};
    EXPECT_EQ(path_.solve(c, 0, scorer_, PathParams{}, rows_, used_), 0);
    // On the seed its own sub-pixel rows; beyond it level at the seed's end rows (any step
    // costs, nothing pays for it).
    EXPECT_FLOAT_EQ(rows_[150], 55.4F);
    for (int x : {0, 50, 99}) EXPECT_FLOAT_EQ(rows_[static_cast<size_t>(x)], 50.0F) << x;
    for (int x : {201, 260, 319}) EXPECT_FLOAT_EQ(rows_[static_cast<size_t>(x)], 60.0F) << x;
    EXPECT_EQ(used_[0], 1);
}

TEST_F(PathTest, AStrongBendWinsOverAWeakCollinearCandidate) {
    // Where the horizon bends up (a strong candidate rising 29 rows) and a weak edge carries
    // the trajectory on into the terrain, the path follows the bend: 96 columns at 0.8
    // against 0.05, for one row of step at 0.5 (steps along a candidate are free).
    std::vector<Segment> c = {weighted(100, 50, 200, 50, 1.0F), weighted(203, 49, 300, 20, 0.8F),
                              weighted(203, 51, 319, 75, 0.05F)};
    EXPECT_EQ(path_.solve(c, 0, scorer_, PathParams{}, rows_, used_), 1);
    EXPECT_EQ(used_[1], 1);
    EXPECT_EQ(used_[2], 0);
    EXPECT_NEAR(rows_[250], c[1].rowAt(250), 1e-4);
    EXPECT_NEAR(rows_[300], 20.0F, 1e-4);
    EXPECT_FLOAT_EQ(rows_[319], 20.0F);  // level after the last support
    // Without the reward for support the bend does not pay and the path stays level.
    PathParams no_gain;
    no_gain.support_gain = 0.0;
    EXPECT_EQ(path_.solve(c, 0, scorer_, no_gain, rows_, used_), 0);
    EXPECT_FLOAT_EQ(rows_[300], 50.0F);
}

TEST_F(PathTest, AWeakFarOffCandidateDoesNotPullThePath) {
    // 70 rows down (35 at 0.5 per row) for 80 columns at 0.05 (4): not worth it; at 0.9
    // (72) it is.
    std::vector<Segment> c = {weighted(100, 50, 200, 50, 1.0F),
                              weighted(240, 120, 319, 120, 0.05F)};
    EXPECT_EQ(path_.solve(c, 0, scorer_, PathParams{}, rows_, used_), 0);
    EXPECT_FLOAT_EQ(rows_[280], 50.0F);
    c[1].weight = 0.9F;
    EXPECT_EQ(path_.solve(c, 0, scorer_, PathParams{}, rows_, used_), 1);
    EXPECT_FLOAT_EQ(rows_[280], 120.0F);
    EXPECT_FLOAT_EQ(rows_[319], 120.0F);
    // A corridor of 10 rows around a level prior at row 50 keeps it out of reach.
    std::vector<float> prior(320, 50.0F);
    EXPECT_EQ(path_.solve(c, 0, scorer_, PathParams{}, rows_, used_, &prior), 0);
    EXPECT_FLOAT_EQ(rows_[280], 50.0F);
}

TEST_F(PathTest, SteeperSeedThanTheStepLimitIsRejected) {
    std::vector<Segment> c = {weighted(100, 50, 150, 130, 1.0F)};  // slope 1.6, steps of 2
    PathParams p;
    p.max_step_px = 1;
    EXPECT_EQ(path_.solve(c, 0, scorer_, p, rows_, used_), -1);
    EXPECT_FLOAT_EQ(rows_[0], -1.0F);  // untouched
    EXPECT_EQ(path_.solve(c, 5, scorer_, PathParams{}, rows_, used_), -1);  // no such seed
    p.max_step_px = 2;
    EXPECT_EQ(path_.solve(c, 0, scorer_, p, rows_, used_), 0);
}

// A texture table by hand: edges in every pixel of rows 110..239 from column 160 on.
TEST_F(PathTest, TextureRatioUsesTheSegmentCuesBandsOverAColumnWindow) {
    CueParams cp;  // bands of 12 rows, 2 rows off, eps 0.01
    ASSERT_TRUE(scorer_.setFrame(img_, Quartiles{128, 128, 128}, cp));
    cv::Mat edges(size_, CV_8UC1, cv::Scalar(0));
    edges(cv::Rect(160, 110, 160, 130)).setTo(255);
    scorer_.setEdges(edges);
    std::vector<Segment> c = {weighted(10, 20, 40, 20, 1.0F)};
    PathParams p;  // window of 9 columns
    ASSERT_EQ(path_.solve(c, 0, scorer_, p, rows_, used_), 0);
    // Row 100 at column 200: above (rows 87..98) bare, below (102..113) 4 of 12 rows edges.
    EXPECT_NEAR(path_.ratioAt(scorer_, p, 200, 100), (4.0 / 12.0 + 0.01) / (4.0 / 12.0 + 0.02),
                1e-5);
    // Column 158: 3 of the 9 columns 154..162 are edges.
    const double rb = 4.0 * 3.0 / (12.0 * 9.0);
    EXPECT_NEAR(path_.ratioAt(scorer_, p, 158, 100), (rb + 0.01) / (rb + 0.02), 1e-5);
    // Inside the texture both bands are full: 0.01 / 2.02; on the bare side 0.5.
    EXPECT_NEAR(path_.ratioAt(scorer_, p, 250, 180), 0.01 / 2.02, 1e-5);
    EXPECT_NEAR(path_.ratioAt(scorer_, p, 60, 180), 0.5, 1e-5);
    // The image edge (column 319): the window is cut to 315..319, all edges.
    EXPECT_NEAR(path_.ratioAt(scorer_, p, 319, 100), (4.0 / 12.0 + 0.01) / (4.0 / 12.0 + 0.02),
                1e-5);
    // A band cut at the image counts what is left (row 236: rows 238..239 below, edges); no
    // band at all (the first and the last rows) costs as much as texture.
    EXPECT_NEAR(path_.ratioAt(scorer_, p, 250, 236), 0.01 / 2.02, 1e-5);
    EXPECT_NEAR(path_.ratioAt(scorer_, p, 250, 3), 0.5, 1e-5);  // rows 0..1 above, bare
    EXPECT_FLOAT_EQ(path_.ratioAt(scorer_, p, 250, 1), 0.0F);
    EXPECT_FLOAT_EQ(path_.ratioAt(scorer_, p, 250, 238), 0.0F);
}

TEST_F(PathTest, AnUnsupportedStretchFollowsTheTextureBoundary) {
    // Textured terrain below a boundary at row 100 that rises from column 200 with slope -0.5
    // (row 41 at column 319), bare sky above; no candidate but the seed on the level part.
    // Free are the rows from 2 above the boundary to 5 below it (r >= 0.5: the band above
    // still holds at most 4 of 12 textured rows); deeper the texture on both sides costs.
    cv::Mat edges(size_, CV_8UC1, cv::Scalar(0));
    auto boundary = [](int x) { return x < 200 ? 100 : 100 - (x - 200) / 2; };
    for (int x = 0; x < 320; ++x) edges(cv::Rect(x, boundary(x), 1, 240 - boundary(x))).setTo(255);
    scorer_.setEdges(edges);
    std::vector<Segment> c = {weighted(100, 100, 190, 100, 1.0F)};
    ASSERT_EQ(path_.solve(c, 0, scorer_, PathParams{}, rows_, used_), 0);
    for (int x : {220, 260, 300, 319}) {
        EXPECT_GE(rows_[static_cast<size_t>(x)], boundary(x) - 2) << x;
        EXPECT_LE(rows_[static_cast<size_t>(x)], boundary(x) + 6) << x;
    }
    // Without the texture term it runs on level into the terrain.
    PathParams flat;
    flat.texture_cost = 0.0;
    ASSERT_EQ(path_.solve(c, 0, scorer_, flat, rows_, used_), 0);
    EXPECT_FLOAT_EQ(rows_[300], 100.0F);
}

TEST(PathRows, InterpolatesThePolylineAndHoldsItsEnds) {
    const std::vector<cv::Point2f> path = {{2, 10}, {6, 14}, {6, 20}, {8, 20}};
    std::vector<float> rows(11, -1.0F);
    pathRows(path, rows);
    EXPECT_FLOAT_EQ(rows[0], 10.0F);  // held before the first point
    EXPECT_FLOAT_EQ(rows[2], 10.0F);
    EXPECT_FLOAT_EQ(rows[4], 12.0F);
    EXPECT_FLOAT_EQ(rows[5], 13.0F);
    EXPECT_FLOAT_EQ(rows[7], 20.0F);  // after the vertical step at x = 6
    EXPECT_FLOAT_EQ(rows[10], 20.0F);  // held after the last point
    std::vector<float> empty_path_rows(3, 5.0F);
    pathRows({}, empty_path_rows);
    EXPECT_FLOAT_EQ(empty_path_rows[1], 0.0F);
}

TEST(PathTextureContrast, IsTheTextureRatioOfTheWholeLineOverColumnWindows) {
    // Edges on every other column of rows 20..39 (density 0.5 there), bare rows 0..19.
    const cv::Size size(40, 40);
    cv::Mat gray(size, CV_8UC1, cv::Scalar(128));
    SegmentScorer scorer(size);
    CueParams cp;
    ASSERT_TRUE(scorer.setFrame(gray, Quartiles{128, 128, 128}, cp));
    cv::Mat edges(size, CV_8UC1, cv::Scalar(0));
    for (int x = 0; x < 40; x += 2) edges(cv::Rect(x, 20, 1, 20)).setTo(255);
    scorer.setEdges(edges);
    ASSERT_TRUE(scorer.hasEdges());
    const cv::Mat& pre = scorer.edgePrefix();
    const double eps = 0.01;
    // gap 2, bands of 4 rows. Row 18: above rows 13..16 bare, below 20..23 at 0.5.
    std::vector<float> rows(40, 18.0F);
    const double boundary = (0.5 + eps) / (0.5 + 2 * eps);
    EXPECT_NEAR(pathTextureContrast(rows, pre, 2, 4, eps, 20), boundary, 1e-6);
    // Row 30, inside the texture: both bands at 0.5.
    std::fill(rows.begin(), rows.end(), 30.0F);
    const double inside = eps / (1.0 + 2 * eps);
    EXPECT_NEAR(pathTextureContrast(rows, pre, 2, 4, eps, 20), inside, 1e-6);
    // Row 8, smooth on both sides: 0.5.
    std::fill(rows.begin(), rows.end(), 8.0F);
    EXPECT_NEAR(pathTextureContrast(rows, pre, 2, 4, eps, 20), 0.5, 1e-6);
    // Half on the boundary, half inside: the mean of the two windows of 20 columns.
    for (int x = 0; x < 40; ++x) rows[static_cast<size_t>(x)] = x < 20 ? 18.0F : 30.0F;
    EXPECT_NEAR(pathTextureContrast(rows, pre, 2, 4, eps, 20), 0.5 * (boundary + inside), 1e-6);
    // One window over both halves pools the counts: above 0 + 0.5, below 0.5 + 0.5 (per pixel
    // 0.25 and 0.5).
    EXPECT_NEAR(pathTextureContrast(rows, pre, 2, 4, eps, 40),
                (0.25 + eps) / (0.75 + 2 * eps), 1e-6);
    // Above the image: both bands clipped away, as smooth.
    std::fill(rows.begin(), rows.end(), -10.0F);
    EXPECT_NEAR(pathTextureContrast(rows, pre, 2, 4, eps, 20), 0.5, 1e-6);
    // No rows, no table.
    EXPECT_FLOAT_EQ(pathTextureContrast({}, pre, 2, 4, eps, 20), 0.0F);
    EXPECT_FLOAT_EQ(pathTextureContrast(rows, cv::Mat(), 2, 4, eps, 20), 0.0F);
}

}  // namespace
}  // namespace snomote::vision
