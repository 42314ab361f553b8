// The control stage end to end on constructed slope maps, and its allocation budget.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <numbers>

#include <opencv2/core.hpp>

#include "snomote/control/controller.h"
#include "snomote/core/config.h"
#include "snomote/slope/slope_map.h"

// Counts heap allocations in this test binary (the "zero allocations per tick" rule).
namespace {
std::atomic<long> g_allocations{0};
}
void* operator new(std::size_t n) {
    g_allocations.fetch_add(1, std::memory_order_relaxed);
    if (void* p = std::malloc(n ? n : 1)) return p;
    throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace snomote::control {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

slope::SlopeGrid uniformGrid(double slope_deg) {
    slope::SlopeGrid g;
    g.allocate(640, 480, 8);
    g.valid.setTo(1);
    g.confidence.setTo(1.0);
    g.slope_deg.setTo(slope_deg);
    return g;
}

ControllerParams defaults() { return controllerParamsFromConfig(core::Config{}); }

TEST(Controller, DirectDrivesTowardTheGoal) {
    Controller c;
    ASSERT_TRUE(c.init(CameraGeometry{}, defaults()));
    msg::DriveCommand cmd;
    // Goal 30 degrees to the left, no slope information.
    ASSERT_TRUE(c.step({0.0, 0.0, 0.0}, 100.0 * std::cos(30 * kDeg), 100.0 * std::sin(30 * kDeg),
                       nullptr, 0.0, cmd));
    EXPECT_GT(cmd.yaw_rate_rps, 0.0);
    EXPECT_GT(cmd.steering_deg, 0.0);
    EXPECT_NEAR(cmd.speed_mps, 1.0, 1e-9);
    EXPECT_GT(cmd.motor_duty, 0.0);
    EXPECT_FALSE(cmd.brake);
    // Goal straight ahead: straight.
    ASSERT_TRUE(c.step({0.0, 0.0, 0.0}, 100.0, 0.0, nullptr, 0.0, cmd));
    EXPECT_NEAR(cmd.yaw_rate_rps, 0.0, 1e-6);
}

TEST(Controller, SlopeTurnsOffACrossSlopeCourse) {
    ControllerParams p = defaults();
    p.slope.roll_free_deg = 0.0;
    Controller c;
    ASSERT_TRUE(c.init(CameraGeometry{}, p));
    msg::DriveCommand cmd;
    // Steep (12 degrees) on the right of the image and ahead, flat on the left.
    slope::SlopeGrid g = uniformGrid(12.0);
    g.slope_deg.colRange(0, 280 / 8).setTo(0.0);
    ASSERT_TRUE(c.step({0.0, 0.0, 0.0}, 100.0, 0.0, &g, 0.0, cmd));
    EXPECT_GT(c.decision().yaw_rate_rps, 2.0 * kDeg);
    EXPECT_NEAR(cmd.speed_mps, p.cruise_speed_mps, 1e-9);  // the flat side: full speed
    // High predicted roll everywhere slows the rover down.
    const slope::SlopeGrid steep = uniformGrid(16.0);
    ASSERT_TRUE(c.step({0.0, 0.0, 0.0}, 100.0, 0.0, &steep, 0.0, cmd));
    EXPECT_GT(c.predictedRollDeg(), p.slow_roll_deg);
    EXPECT_LT(cmd.speed_mps, p.cruise_speed_mps);
    EXPECT_GE(cmd.speed_mps, p.min_speed_mps);
    // Without the slope behaviour (weight 0) it goes straight again.
    ControllerParams off = p;
    off.slope_weight = 0.0;
    c.setTuning(off);
    ASSERT_TRUE(c.step({0.0, 0.0, 0.0}, 100.0, 0.0, &g, 0.0, cmd));
    EXPECT_NEAR(c.decision().yaw_rate_rps, 0.0, 1e-6);
}

TEST(Controller, StopsAtTheGoalAndWhenEverythingIsVetoed) {
    Controller c;
    ASSERT_TRUE(c.init(CameraGeometry{}, defaults()));
    msg::DriveCommand cmd;
    EXPECT_FALSE(c.step({10.0, 10.0, 0.0}, 11.0, 11.0, nullptr, 0.0, cmd));
    EXPECT_TRUE(c.reached());
    EXPECT_TRUE(cmd.brake);
    EXPECT_EQ(cmd.motor_duty, 0.0);
    const slope::SlopeGrid cliff = uniformGrid(40.0);
    EXPECT_TRUE(c.step({0.0, 0.0, 0.0}, 100.0, 0.0, &cliff, 0.0, cmd));
    EXPECT_TRUE(c.decision().all_vetoed);
    EXPECT_FALSE(cmd.brake);
    EXPECT_NEAR(cmd.speed_mps, c.params().min_speed_mps, 1e-12);  // creeps
    ControllerParams stop = c.params();
    stop.min_speed_mps = 0.0;
    c.setTuning(stop);
    EXPECT_FALSE(c.step({0.0, 0.0, 0.0}, 100.0, 0.0, &cliff, 0.0, cmd));
    EXPECT_EQ(cmd.motor_duty, 0.0);
}

TEST(Controller, GoalPatienceLetsGoalPursuitWinOverASlope) {
    // Goal straight ahead across a steep slope on the right and ahead, flat on the left:
    // slope avoidance turns left, away from the course.
    ControllerParams p = defaults();
    p.slope.roll_free_deg = 0.0;
    p.slope_weight = 3.0;
    p.goal_patience_m = 10.0;
    Controller c;
    ASSERT_TRUE(c.init(CameraGeometry{}, p));
    slope::SlopeGrid g = uniformGrid(12.0);
    g.slope_deg.colRange(0, 280 / 8).setTo(0.0);
    msg::DriveCommand cmd;
    ASSERT_TRUE(c.step({0.0, 0.0, 0.0}, 100.0, 0.0, &g, 0.0, cmd));
    const double fresh = c.decision().yaw_rate_rps;
    EXPECT_GT(fresh, 2.0 * kDeg);
    EXPECT_NEAR(c.excessPathM(), 0.0, 1e-12);
    // 40 m driven sideways, away from the goal (y from 0 to 40 at x = 0): the excess is the
    // 40 m plus the 7.7 m the goal receded, and the goal weighs 1 + 47.7 / 10 times as much.
    for (int i = 1; i <= 40; ++i) ASSERT_TRUE(c.step({0.0, 1.0 * i, 0.0}, 100.0, 0.0, &g, 0.0, cmd));
    EXPECT_NEAR(c.excessPathM(), 40.0 + std::hypot(100.0, 40.0) - 100.0, 1e-9);
    const double later = c.decision().yaw_rate_rps;
    // From (0, 40) the goal at (100, 0) lies 21.8 degrees to the right; a fresh controller
    // there turns left off the slope, the impatient one markedly less.
    Controller freshCtl;
    ASSERT_TRUE(freshCtl.init(CameraGeometry{}, p));
    ASSERT_TRUE(freshCtl.step({0.0, 40.0, 0.0}, 100.0, 0.0, &g, 0.0, cmd));
    EXPECT_GT(freshCtl.decision().yaw_rate_rps, later + 1.0 * kDeg);
    // Off (0): the weight stays fixed whatever the excess.
    p.goal_patience_m = 0.0;
    c.setTuning(p);
    ASSERT_TRUE(c.step({0.0, 41.0, 0.0}, 100.0, 0.0, &g, 0.0, cmd));
    EXPECT_NEAR(c.decision().yaw_rate_rps, freshCtl.decision().yaw_rate_rps, 2.0 * kDeg);
    // A new goal restarts the track.
    ASSERT_TRUE(c.step({0.0, 42.0, 0.0}, 100.0, 5.0, &g, 0.0, cmd));
    EXPECT_NEAR(c.excessPathM(), 0.0, 1e-12);
}

TEST(Controller, GoalPatienceStartsBeyondTheDetourBudget) {
    // The slope of GoalPatienceLetsGoalPursuitWinOverASlope, a budget of half the 100 m to the
    // goal (goal_patience_free_frac 0.5): within it the goal's weight stays fixed, beyond it
    // it grows by 1 per goal_patience_m of the excess over the budget.
    core::Config cfg;
    cfg.control.goal_patience_m = 10.0;
    cfg.control.goal_patience_free_frac = 0.5;
    ControllerParams p = controllerParamsFromConfig(cfg);
    EXPECT_DOUBLE_EQ(p.goal_patience_free_frac, 0.5);
    p.slope.roll_free_deg = 0.0;
    p.slope_weight = 3.0;
    Controller c;
    ASSERT_TRUE(c.init(CameraGeometry{}, p));
    slope::SlopeGrid g = uniformGrid(12.0);
    g.slope_deg.colRange(0, 280 / 8).setTo(0.0);
    msg::DriveCommand cmd;
    // A controller with a fixed goal weight, placed where `c` has driven to.
    ControllerParams fixed = p;
    fixed.goal_patience_m = 0.0;
    auto freshYawAt = [&](double north) {
        Controller f;
        EXPECT_TRUE(f.init(CameraGeometry{}, fixed));
        msg::DriveCommand fc;
        EXPECT_TRUE(f.step({0.0, north, 0.0}, 100.0, 0.0, &g, 0.0, fc));
        return f.decision().yaw_rate_rps;
    };
    ASSERT_TRUE(c.step({0.0, 0.0, 0.0}, 100.0, 0.0, &g, 0.0, cmd));
    // 40 m sideways: excess 47.7 m, inside the 50 m budget: the same decision as fixed weights.
    for (int i = 1; i <= 40; ++i) ASSERT_TRUE(c.step({0.0, 1.0 * i, 0.0}, 100.0, 0.0, &g, 0.0, cmd));
    EXPECT_LT(c.excessPathM(), 50.0);
    EXPECT_NEAR(c.decision().yaw_rate_rps, freshYawAt(40.0), 1e-6);
    // 60 m sideways: excess 60 + 16.6 m, 26.6 m over the budget: the goal weighs 3.7 times as
    // much and the rover turns markedly less far left than with fixed weights.
    for (int i = 41; i <= 60; ++i) ASSERT_TRUE(c.step({0.0, 1.0 * i, 0.0}, 100.0, 0.0, &g, 0.0, cmd));
    EXPECT_NEAR(c.excessPathM(), 60.0 + std::hypot(100.0, 60.0) - 100.0, 1e-9);
    EXPECT_LT(c.decision().yaw_rate_rps, freshYawAt(60.0) - 1.0 * kDeg);
}

TEST(Controller, SlowsNearTheGoalSoItCannotOrbitIt) {
    Controller c;
    ASSERT_TRUE(c.init(CameraGeometry{}, defaults()));
    msg::DriveCommand cmd;
    // 5 m from the goal, 90 degrees off: the turning circle at full yaw rate must be at most
    // half the distance, radius v / w_max <= 2.5 m.
    ASSERT_TRUE(c.step({0.0, 0.0, 0.0}, 0.0, 5.0, nullptr, 0.0, cmd));
    EXPECT_LE(cmd.speed_mps / c.params().max_yaw_rate_rps, 2.5 + 1e-9);
    EXPECT_GE(cmd.speed_mps, c.params().min_speed_mps);
    // Far away: cruise speed.
    ASSERT_TRUE(c.step({0.0, 0.0, 0.0}, 100.0, 0.0, nullptr, 0.0, cmd));
    EXPECT_NEAR(cmd.speed_mps, c.params().cruise_speed_mps, 1e-9);
}

// The cross-ray slope a plane z = gx x + gy y (rover frame) shows at every pixel of `cam`.
slope::SlopeGrid planeGrid(const CameraGeometry& cam, double gx, double gy) {
    slope::SlopeGrid g;
    g.allocate(cam.width, cam.height, 8);
    g.valid.setTo(1);
    g.confidence.setTo(1.0);
    for (int r = 0; r < g.rows; ++r) {
        for (int c = 0; c < g.cols; ++c) {
            const Eigen::Vector3d d = cam.ray(g.centerX(c) + 0.5, g.centerY(r) + 0.5);
            const double h = std::hypot(d.x(), d.y());
            g.slope_deg.at<float>(r, c) = static_cast<float>(std::atan(-gx * d.y() / h + gy * d.x() / h) / kDeg);
        }
    }
    return g;
}

TEST(Controller, PredictsRollOnlyUpToTheGoalSoItTurnsIn) {
    // Driving up the fall line of a 12 deg slope, the goal 4 m to the left: turning in puts
    // the rover across the slope, which the full horizon (6 s, 6 m at 1 m/s) predicts as up to
    // 12 deg of roll, so slope avoidance keeps it going (nearly) straight past the goal. The
    // goal is only 1 m beyond its radius, and what lies beyond it is never driven.
    ControllerParams p = defaults();
    p.slope.model = SlopeModel::Plane;
    p.slope.plane_range_m = 12.0;
    p.slope.heading_horizon_s = 6.0;
    p.slope.roll_free_deg = 0.0;
    const CameraGeometry cam;
    const slope::SlopeGrid g = planeGrid(cam, std::tan(12.0 * kDeg), 0.0);
    msg::DriveCommand cmd;
    p.horizon_to_goal = false;
    Controller full;
    ASSERT_TRUE(full.init(cam, p));
    ASSERT_TRUE(full.step({0.0, 0.0, 0.0}, 0.0, 4.0, &g, 0.0, cmd));
    const double past = full.decision().yaw_rate_rps;
    p.horizon_to_goal = true;
    Controller toGoal;
    ASSERT_TRUE(toGoal.init(cam, p));
    ASSERT_TRUE(toGoal.step({0.0, 0.0, 0.0}, 0.0, 4.0, &g, 0.0, cmd));
    const double in = toGoal.decision().yaw_rate_rps;
    EXPECT_LT(past, 0.5 * p.max_yaw_rate_rps);
    EXPECT_GT(in, 0.8 * p.max_yaw_rate_rps);
    // Far from the goal both predict the full horizon: the same decision.
    ASSERT_TRUE(full.step({0.0, 0.0, 0.0}, 0.0, 100.0, &g, 0.0, cmd));
    ASSERT_TRUE(toGoal.step({0.0, 0.0, 0.0}, 0.0, 100.0, &g, 0.0, cmd));
    EXPECT_NEAR(toGoal.decision().yaw_rate_rps, full.decision().yaw_rate_rps, 1e-9);
}

TEST(Controller, NoHeapAllocationPerTick) {
    Controller c;
    ASSERT_TRUE(c.init(CameraGeometry{}, defaults()));
    const slope::SlopeGrid g = uniformGrid(5.0);
    msg::DriveCommand cmd;
    c.step({0.0, 0.0, 0.0}, 100.0, 20.0, &g, 0.0, cmd);  // warm-up
    const long before = g_allocations.load();
    for (int i = 0; i < 50; ++i) {
        c.step({0.1 * i, 0.0, 0.01 * i}, 100.0, 20.0, &g, 0.5, cmd);
        c.step({0.1 * i, 0.0, 0.01 * i}, 100.0, 20.0, nullptr, 0.0, cmd);
    }
    EXPECT_EQ(g_allocations.load() - before, 0);
}

TEST(Controller, NoHeapAllocationPerTickPlaneModel) {
    Controller c;
    ControllerParams p = defaults();
    p.slope.model = SlopeModel::Plane;
    ASSERT_TRUE(c.init(CameraGeometry{}, p));
    const slope::SlopeGrid g = uniformGrid(5.0);
    msg::DriveCommand cmd;
    c.step({0.0, 0.0, 0.0}, 100.0, 20.0, &g, 0.0, cmd);  // warm-up: sizes the cell cache
    EXPECT_GT(c.slopeAvoidance().planeCells(), 0);
    const long before = g_allocations.load();
    for (int i = 0; i < 50; ++i) {
        c.step({0.1 * i, 0.0, 0.01 * i}, 100.0, 20.0, &g, 0.5, cmd);
        c.step({0.1 * i, 0.0, 0.01 * i}, 100.0, 20.0, nullptr, 0.0, cmd);
    }
    EXPECT_EQ(g_allocations.load() - before, 0);
}

TEST(DenseSlope, NoHeapAllocationPerFrame) {
    slope::DenseSlopeEstimator est;
    ASSERT_TRUE(est.init(640, 480, slope::DenseParams{}));
    cv::Mat img(480, 640, CV_8U);
    cv::randu(img, 0, 256);
    cv::Mat mask(480, 640, CV_8U, cv::Scalar(0));
    mask.rowRange(200, 480).setTo(255);
    slope::SlopeGrid grid;
    ASSERT_TRUE(est.estimate(img, mask, grid));  // warm-up sizes the grid
    const long before = g_allocations.load();
    for (int i = 0; i < 3; ++i) ASSERT_TRUE(est.estimate(img, mask, grid));
    EXPECT_EQ(g_allocations.load() - before, 0);
}

}  // namespace
}  // namespace snomote::control
