// Slope avoidance: the arc projection against hand-computed pixels, roll prediction on planes
// of known slope, the vote of equation 27, the roll/path knob and the vetoes. Goal pursuit.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "snomote/control/behaviours.h"
#include "snomote/slope/slope_map.h"

namespace snomote::control {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// fx = fy = 500, principal point (320, 240), 1 m high, 0.5 m ahead of the axle, 10 deg down.
CameraGeometry testCamera() {
    CameraGeometry c;
    c.width = 640;
    c.height = 480;
    c.fx = c.fy = 500.0;
    c.cx = 320.0;
    c.cy = 240.0;
    c.height_m = 1.0;
    c.forward_m = 0.5;
    c.tilt_down_deg = 10.0;
    return c;
}

// Every cell valid with the slope given by f(u, v).
template <typename F>
slope::SlopeGrid gridOf(int spacing, F f) {
    slope::SlopeGrid g;
    g.allocate(640, 480, spacing);
    for (int r = 0; r < g.rows; ++r) {
        for (int c = 0; c < g.cols; ++c) {
            g.valid.at<uint8_t>(r, c) = 1;
            g.confidence.at<float>(r, c) = 1.0f;
            g.slope_deg.at<float>(r, c) = static_cast<float>(f(g.centerX(c), g.centerY(r)));
        }
    }
    return g;
}

TEST(CameraGeometry, ProjectsHandComputedPoints) {
    const CameraGeometry cam = testCamera();
    double u = 0.0, v = 0.0;
    // 5 m ahead of the camera on the ground: 11.31 deg below the horizon, 1.31 below the axis:
    // v = 240 + 500 tan(atan(1/5) - 10 deg).
    ASSERT_TRUE(cam.project({5.5, 0.0, 0.0}, u, v));
    EXPECT_NEAR(u, 320.0, 1e-9);
    EXPECT_NEAR(v, 240.0 + 500.0 * std::tan(std::atan(0.2) - 10.0 * kDeg), 1e-9);
    EXPECT_NEAR(v, 251.4333, 1e-3);
    // The arc w = 0.2 rad/s, v = 1 m/s at t = 5 s: (sin 1, 1 - cos 1) / 0.2 = (4.2074, 2.2985).
    // Camera frame by hand: d = (3.7074, 2.2985, -1); forward = 3.7074 cos10 + sin10 = 3.8244,
    // right = -2.2985, down = -3.7074 sin10 + cos10 = 0.3411.
    ASSERT_TRUE(cam.project({std::sin(1.0) / 0.2, (1.0 - std::cos(1.0)) / 0.2, 0.0}, u, v));
    EXPECT_NEAR(u, 320.0 - 500.0 * 2.2985 / 3.8244, 0.05);
    EXPECT_NEAR(v, 240.0 + 500.0 * 0.3411 / 3.8244, 0.05);
    // Behind the camera, and above the image.
    EXPECT_FALSE(cam.project({0.0, 0.0, 0.0}, u, v));
    EXPECT_FALSE(cam.project({100.0, 0.0, 60.0}, u, v));
    // ray() inverts project().
    const Eigen::Vector3d p(6.0, -1.5, 0.0);
    ASSERT_TRUE(cam.project(p, u, v));
    EXPECT_LT((cam.ray(u, v) - (p - cam.center()).normalized()).norm(), 1e-12);
}

TEST(SlopeAvoidance, ArcsProjectOntoHandComputedPixels) {
    const CameraGeometry cam = testCamera();
    Arbiter arb;
    ASSERT_TRUE(arb.init(3, 0.2));  // -0.2, 0, 0.2 rad/s
    SlopeAvoidanceParams p;
    p.speed_mps = 1.0;
    p.arc_time_min_s = 1.0;
    p.arc_time_max_s = 20.0;
    SlopeAvoidance sa;
    ASSERT_TRUE(sa.init(cam, arb, p));
    // The extreme arcs leave the image's side just after t = 5 s (u = 19.5 at t = 5, falling
    // 60 px per second): that is the common time.
    EXPECT_GT(sa.arcTime(), 5.0);
    EXPECT_LT(sa.arcTime(), 5.6);
    // Straight arc: column 320, from the bottom row (ground 1.897 m ahead of the axle:
    // 0.5 + 1 / tan(10 deg + atan(239.5 / 500))) to t = T.
    const int straight = 1;
    ASSERT_GT(sa.arcPixelCount(straight), 30);
    const SlopeAvoidance::ArcPixel* px = sa.arcPixels(straight);
    double length = 0.0;
    for (int k = 0; k < sa.arcPixelCount(straight); ++k) {
        EXPECT_DOUBLE_EQ(px[k].u, 320.5);
        EXPECT_DOUBLE_EQ(px[k].yaw_rad, 0.0);
        length += px[k].length_m;
    }
    EXPECT_GE(px[0].v, 477.0);  // 2 cm steps may skip the very last row
    EXPECT_NEAR(length, sa.arcTime() * 1.0 - 1.897, 0.05);
    // Left arc (w = +0.2): passes pixel (19, 284) at t = 5 s with the rover's yaw 1 rad.
    const SlopeAvoidance::ArcPixel* left = sa.arcPixels(2);
    bool found = false;
    for (int k = 0; k < sa.arcPixelCount(2); ++k) {
        if (left[k].u == 19.5 && left[k].v == 284.5) {
            found = true;
            EXPECT_NEAR(left[k].yaw_rad, 1.0, 0.02);
            const Eigen::Vector3d d = cam.ray(19.5, 284.5);
            EXPECT_NEAR(left[k].cos_rel, std::cos(std::atan2(d.y(), d.x()) - left[k].yaw_rad), 0.02);
        }
    }
    EXPECT_TRUE(found);
    // The right arc mirrors it.
    EXPECT_EQ(sa.arcPixelCount(0), sa.arcPixelCount(2));
}

class SlopeAvoidancePlane : public ::testing::Test {
protected:
    void SetUp() override {
        ASSERT_TRUE(arb.init(21, 0.2618));
        params.arc_time_min_s = 2.0;
        params.arc_time_max_s = 12.0;
        ASSERT_TRUE(sa.init(testCamera(), arb, params));
        votes.value.assign(21, 0.0f);
        votes.veto.assign(21, 0);
    }
    Arbiter arb;
    SlopeAvoidanceParams params;
    SlopeAvoidance sa;
    Votes votes;
};

TEST_F(SlopeAvoidancePlane, RollOnAPlaneOfKnownCrossSlope) {
    // A plane rising to the rover's right by 10 degrees: z = -tan(10 deg) y. Its inclination
    // across the line of sight of the pixel with ray azimuth gamma is atan(tan 10 cos gamma):
    // that is the ground truth the slope map estimates.
    const CameraGeometry cam = testCamera();
    const double alpha = 10.0 * kDeg;
    const slope::SlopeGrid g = gridOf(4, [&](int u, int v) {
        const Eigen::Vector3d d = cam.ray(u, v);
        return std::atan(std::tan(alpha) * std::cos(std::atan2(d.y(), d.x()))) / kDeg;
    });
    sa.vote(g, 0.0, votes);
    // Straight ahead the rover's roll on the plane is the plane's slope.
    EXPECT_NEAR(sa.avgRollDeg(10), 10.0, 0.05);
    EXPECT_NEAR(sa.maxRollDeg(10), 10.0, 0.05);
    // Along a turning arc the chassis heading psi changes; on this plane the true roll at
    // heading psi is asin(sin 10 cos psi). The prediction sees the slope only across each
    // pixel's line of sight (the along-sight component is unobservable from texture), so it
    // overestimates the roll of the sharpest turns, by 1.45 degrees here for the extreme arcs.
    for (int i = 0; i < 21; ++i) {
        const SlopeAvoidance::ArcPixel* px = sa.arcPixels(i);
        double sum = 0.0, len = 0.0;
        for (int k = 0; k < sa.arcPixelCount(i); ++k) {
            sum += px[k].length_m * std::asin(std::sin(alpha) * std::cos(px[k].yaw_rad)) / kDeg;
            len += px[k].length_m;
        }
        ASSERT_GT(len, 0.5);
        EXPECT_NEAR(sa.avgRollDeg(i), sum / len, 0.15 * std::abs(i - 10) + 0.05) << i;
        EXPECT_NEAR(votes.value[static_cast<size_t>(i)],
                    1.0 - static_cast<double>(sa.avgRollDeg(i)) / 15.0, 1e-5)
            << i;
        EXPECT_EQ(votes.veto[static_cast<size_t>(i)], 0);
        EXPECT_NEAR(sa.coverage(i), 1.0, 1e-6);
    }
    // Turning either way lowers the roll: the straight candidate gets the lowest vote.
    for (int i = 0; i < 21; ++i) {
        if (i == 10) continue;
        EXPECT_GT(votes.value[static_cast<size_t>(i)], votes.value[10]);
    }
}

TEST_F(SlopeAvoidancePlane, RollOffsetAndSign) {
    // The sign of the slope does not matter to |roll|; an offset shifts every estimate.
    const slope::SlopeGrid g = gridOf(8, [](int, int) { return -6.0; });
    sa.vote(g, 0.0, votes);
    EXPECT_NEAR(sa.avgRollDeg(10), 6.0, 0.05);
    sa.vote(g, 6.0, votes);
    EXPECT_NEAR(sa.avgRollDeg(10), 0.0, 0.05);
}

TEST_F(SlopeAvoidancePlane, RollFreeKnob) {
    const slope::SlopeGrid g = gridOf(8, [](int, int) { return 4.0; });
    sa.vote(g, 0.0, votes);
    EXPECT_NEAR(votes.value[10], 1.0 - 4.0 / 15.0, 1e-3);
    SlopeAvoidanceParams knob = params;
    knob.roll_free_deg = 3.0;
    sa.setTuning(knob);
    sa.vote(g, 0.0, votes);
    EXPECT_NEAR(votes.value[10], 1.0 - 1.0 / 12.0, 1e-3);
    knob.roll_free_deg = 5.0;
    sa.setTuning(knob);
    sa.vote(g, 0.0, votes);
    for (const float v : votes.value) EXPECT_FLOAT_EQ(v, 1.0f);
}

TEST_F(SlopeAvoidancePlane, VetoBeyondThePlatformLimit) {
    SlopeAvoidanceParams limits = params;
    limits.veto_roll_deg = 20.0;
    sa.setTuning(limits);
    const slope::SlopeGrid steep = gridOf(8, [](int, int) { return 30.0; });
    sa.vote(steep, 0.0, votes);
    EXPECT_EQ(votes.veto[10], 1);
    EXPECT_FLOAT_EQ(votes.value[10], 0.0f);
    // A lone steep estimate shorter than veto_length_m does not veto.
    slope::SlopeGrid g = gridOf(8, [](int, int) { return 2.0; });
    const SlopeAvoidance::ArcPixel& mid = sa.arcPixels(10)[sa.arcPixelCount(10) / 2];
    g.slope_deg.at<float>(static_cast<int>(mid.v) / 8, static_cast<int>(mid.u) / 8) = 40.0f;
    sa.vote(g, 0.0, votes);
    EXPECT_EQ(votes.veto[10], 0);
}

TEST_F(SlopeAvoidancePlane, MissingEstimatesAbstain) {
    slope::SlopeGrid g;
    g.allocate(640, 480, 8);  // all invalid
    sa.vote(g, 0.0, votes);
    for (int i = 0; i < 21; ++i) {
        EXPECT_FLOAT_EQ(votes.value[static_cast<size_t>(i)], 1.0f);
        EXPECT_EQ(sa.coverage(i), 0.0f);
    }
    // Only the left half of the image known (3 degrees): arcs seen there vote, the others get
    // their mean.
    g = gridOf(8, [](int, int) { return 3.0; });
    g.valid.colRange(g.cols / 2, g.cols).setTo(0);
    sa.vote(g, 0.0, votes);
    EXPECT_NEAR(votes.value[20], 1.0 - 3.0 / 15.0, 0.02);
    EXPECT_NEAR(votes.value[0], votes.value[20], 0.02);
}

TEST(GoalPursuit, GaussianVoteAroundTheDesiredRate) {
    Arbiter arb;
    ASSERT_TRUE(arb.init(21, 15.0 * kDeg));  // 1.5 deg/s apart
    Votes v;
    v.value.assign(21, 0.0f);
    v.veto.assign(21, 0);
    GoalPursuit gp;
    gp.setParams({0.5, 0.01});  // sigma = 0.1 of the range = 1.5 deg/s
    gp.vote({0.0, 0.0, 0.0}, 100.0, 0.0, arb, v);
    EXPECT_NEAR(gp.errorRad(), 0.0, 1e-12);
    EXPECT_FLOAT_EQ(v.value[10], 1.0f);
    // Eq. 26: one candidate (one sigma) away is exp(-1/2).
    EXPECT_NEAR(v.value[11], std::exp(-0.5), 1e-6);
    EXPECT_NEAR(v.value[9], v.value[11], 1e-7);
    // Goal 10 degrees to the left: desired 0.5 * 10 deg = 5 deg/s.
    gp.vote({0.0, 0.0, 0.0}, 100.0 * std::cos(10 * kDeg), 100.0 * std::sin(10 * kDeg), arb, v);
    EXPECT_NEAR(gp.desiredYawRate(), 5.0 * kDeg, 1e-9);
    EXPECT_NEAR(v.value[13], std::exp(-0.5 * (0.5 / 1.5) * (0.5 / 1.5)), 1e-6);  // 4.5 deg/s
    // Behind: the error wraps to (-pi, pi] and the rate saturates at the range.
    gp.vote({0.0, 0.0, 3.0}, 100.0 * std::cos(-3.0), 100.0 * std::sin(-3.0), arb, v);
    EXPECT_NEAR(gp.errorRad(), 2.0 * std::numbers::pi - 6.0, 1e-9);
    gp.vote({0.0, 0.0, 0.0}, 0.0, 100.0, arb, v);
    EXPECT_NEAR(gp.desiredYawRate(), 15.0 * kDeg, 1e-12);
    EXPECT_FLOAT_EQ(v.value[20], 1.0f);
}

// The cross-ray slope a plane z = gx x + gy y (rover frame) shows at every pixel of `cam`.
slope::SlopeGrid planeGrid(const CameraGeometry& cam, double gx, double gy) {
    return gridOf(8, [&](int u, int v) {
        const Eigen::Vector3d d = cam.ray(u + 0.5, v + 0.5);
        const double h = std::hypot(d.x(), d.y());
        return std::atan(-gx * d.y() / h + gy * d.x() / h) / kDeg;
    });
}

TEST(SlopeAvoidance, PlaneModelRecoversTheGradientAndTurnsTowardsTheFallLine) {
    const CameraGeometry cam = testCamera();
    Arbiter arb;
    ASSERT_TRUE(arb.init(21, 0.25));
    SlopeAvoidanceParams p;
    p.model = SlopeModel::Plane;
    p.plane_range_m = 12.0;
    p.heading_horizon_s = 6.0;
    p.roll_max_deg = 20.0;
    p.roll_free_deg = 0.0;
    SlopeAvoidance sa;
    ASSERT_TRUE(sa.init(cam, arb, p));
    // 10 deg of slope rising towards 45 deg left of ahead: straight on rolls the rover by
    // about 7 deg, a turn of 45 deg to the left would put it on the fall line.
    const double g = std::tan(10.0 * kDeg);
    const double gx = g * std::cos(45.0 * kDeg), gy = g * std::sin(45.0 * kDeg);
    const slope::SlopeGrid grid = planeGrid(cam, gx, gy);
    Votes v;
    v.value.assign(21, 0.0f);
    v.veto.assign(21, 0);
    sa.vote(grid, 0.0, v);
    EXPECT_GT(sa.planeCells(), 100);
    // The slope along the line of sight comes only from the azimuth spread: recovered to the
    // 1% the fit's ridge takes off.
    EXPECT_NEAR(sa.planeGradX(), gx, 2e-3);
    EXPECT_NEAR(sa.planeGradY(), gy, 5e-4);
    // Holding straight on, the roll is the plane's cross slope.
    EXPECT_NEAR(static_cast<double>(sa.avgRollDeg(10)), std::atan(gy / std::sqrt(1.0 + gx * gx)) / kDeg, 0.05);
    // Left turns (positive yaw rates) reduce the roll, right turns increase it; the best is
    // a left turn, and equation 27 orders the votes the same way.
    EXPECT_LT(sa.avgRollDeg(20), sa.avgRollDeg(10));
    EXPECT_GT(sa.avgRollDeg(0), sa.avgRollDeg(10));
    int best = 0;
    for (int i = 1; i < 21; ++i) best = v.value[static_cast<size_t>(i)] > v.value[static_cast<size_t>(best)] ? i : best;
    EXPECT_GT(best, 10);
    EXPECT_NEAR(v.value[10], 1.0 - static_cast<double>(sa.avgRollDeg(10)) / 20.0, 1e-5);
    for (int i = 0; i < 21; ++i) EXPECT_EQ(v.veto[static_cast<size_t>(i)], 0);
}

TEST(SlopeAvoidance, PlaneModelVetoesSteepHeadingsAndAbstainsWithoutCells) {
    const CameraGeometry cam = testCamera();
    Arbiter arb;
    ASSERT_TRUE(arb.init(21, 0.25));
    SlopeAvoidanceParams p;
    p.model = SlopeModel::Plane;
    p.heading_horizon_s = 6.0;
    p.veto_roll_deg = 25.0;
    p.veto_pitch_deg = 25.0;
    SlopeAvoidance sa;
    ASSERT_TRUE(sa.init(cam, arb, p));
    // 30 deg rising to the left: every candidate starts on today's heading (roll 30), so all
    // are vetoed (the controller then creeps along the least bad one).
    Votes v;
    v.value.assign(21, 0.0f);
    v.veto.assign(21, 0);
    sa.vote(planeGrid(cam, 0.0, std::tan(30.0 * kDeg)), 0.0, v);
    for (int i = 0; i < 21; ++i) EXPECT_EQ(v.veto[static_cast<size_t>(i)], 1) << i;
    EXPECT_NEAR(static_cast<double>(sa.maxRollDeg(10)), 30.0, 0.1);
    // 20 deg: within the roll limit everywhere; uphill at the end of the hardest turns
    // (1.5 rad) the pitch reaches 19.9 deg, below the pitch limit.
    sa.vote(planeGrid(cam, 0.0, std::tan(20.0 * kDeg)), 0.0, v);
    for (int i = 0; i < 21; ++i) EXPECT_EQ(v.veto[static_cast<size_t>(i)], 0) << i;
    // Nothing within range (every cell beyond plane_range_m, or invalid): every candidate 1.
    slope::SlopeGrid far = planeGrid(cam, 0.0, std::tan(20.0 * kDeg));
    far.valid.setTo(0);
    sa.vote(far, 0.0, v);
    EXPECT_EQ(sa.planeCells(), 0);
    for (int i = 0; i < 21; ++i) EXPECT_FLOAT_EQ(v.value[static_cast<size_t>(i)], 1.0f);
}

TEST(SlopeAvoidance, PredictsRollOnlyUpToTheGoal) {
    const CameraGeometry cam = testCamera();
    Arbiter arb;
    ASSERT_TRUE(arb.init(21, 0.25));
    SlopeAvoidanceParams p;
    p.model = SlopeModel::Plane;
    p.plane_range_m = 12.0;
    p.heading_horizon_s = 6.0;
    p.speed_mps = 0.8;
    p.roll_max_deg = 20.0;
    p.roll_free_deg = 0.0;
    // 12 deg rising straight ahead: on the fall line today (no roll); the hard turns end
    // across the slope.
    const slope::SlopeGrid grid = planeGrid(cam, std::tan(12.0 * kDeg), 0.0);
    Votes v;
    v.value.assign(21, 0.0f);
    v.veto.assign(21, 0);
    SlopeAvoidance full;
    ASSERT_TRUE(full.init(cam, arb, p));
    full.vote(grid, 0.0, v);
    ASSERT_GT(full.avgRollDeg(20), 5.0f);
    ASSERT_LT(full.avgRollDeg(10), 0.1f);
    // Further to go than the horizon covers (6 s at 0.8 m/s = 4.8 m): nothing changes.
    SlopeAvoidance sa;
    ASSERT_TRUE(sa.init(cam, arb, p));
    sa.setDistanceLeftM(10.0);
    sa.vote(grid, 0.0, v);
    for (int i = 0; i < 21; ++i) EXPECT_FLOAT_EQ(sa.avgRollDeg(i), full.avgRollDeg(i)) << i;
    // 2.4 m left: the prediction is that of a 3 s horizon.
    p.heading_horizon_s = 3.0;
    SlopeAvoidance three;
    ASSERT_TRUE(three.init(cam, arb, p));
    three.vote(grid, 0.0, v);
    sa.setDistanceLeftM(2.4);
    sa.vote(grid, 0.0, v);
    for (int i = 0; i < 21; ++i) EXPECT_NEAR(sa.avgRollDeg(i), three.avgRollDeg(i), 1e-4) << i;
    EXPECT_LT(sa.avgRollDeg(20), 0.6f * full.avgRollDeg(20));
    // At the goal every candidate predicts today's roll: all votes equal.
    sa.setDistanceLeftM(0.0);
    sa.vote(grid, 0.0, v);
    for (int i = 0; i < 21; ++i) EXPECT_FLOAT_EQ(v.value[static_cast<size_t>(i)], v.value[10]) << i;
    // The arc-pixel model sums each arc only up to the distance left: none at the goal, so
    // every arc abstains (vote 1); unlimited again (< 0) it votes as before.
    p.model = SlopeModel::ArcPixels;
    p.heading_horizon_s = 6.0;
    SlopeAvoidance arcs;
    ASSERT_TRUE(arcs.init(cam, arb, p));
    const slope::SlopeGrid steep = gridOf(8, [](int, int) { return 10.0; });
    arcs.vote(steep, 0.0, v);
    const float unlimited = v.value[10];
    EXPECT_LT(unlimited, 0.9f);
    arcs.setDistanceLeftM(0.0);
    arcs.vote(steep, 0.0, v);
    for (int i = 0; i < 21; ++i) EXPECT_FLOAT_EQ(v.value[static_cast<size_t>(i)], 1.0f) << i;
    arcs.setDistanceLeftM(-1.0);
    arcs.vote(steep, 0.0, v);
    EXPECT_FLOAT_EQ(v.value[10], unlimited);
}

}  // namespace
}  // namespace snomote::control
