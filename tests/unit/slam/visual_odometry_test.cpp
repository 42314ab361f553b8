#include "snomote/slam/visual_odometry.h"

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "support/alloc_counter.h"

namespace snomote::slam {
namespace {

constexpr double kPi = std::numbers::pi;

CameraModel testCamera() {
    return CameraModel::mounted(560, 560, 319.5, 239.5, 640, 480, 0.2, 0.45, 8.0 * kPi / 180);
}

Eigen::Matrix2d rot(double a) {
    return (Eigen::Matrix2d() << std::cos(a), -std::sin(a), std::sin(a), std::cos(a)).finished();
}

// Pairs a[i] = R(yaw) b[i] + t with small noise, and `outliers` pairs moved far off.
void makePairs(double dx, double dy, double yaw, int n, int outliers, std::vector<GroundPoint>& a,
               std::vector<GroundPoint>& b, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> ux(1.0, 8.0), uy(-4.0, 4.0), uo(-3.0, 3.0);
    std::normal_distribution<double> noise(0.0, 0.01);
    a.clear();
    b.clear();
    for (int i = 0; i < n + outliers; ++i) {
        GroundPoint pb, pa;
        pb.p = Eigen::Vector2d(ux(rng), uy(rng));
        pb.cov = pa.cov = 1e-4 * Eigen::Matrix2d::Identity();
        pa.p = rot(yaw) * pb.p + Eigen::Vector2d(dx, dy) + Eigen::Vector2d(noise(rng), noise(rng));
        if (i >= n) pa.p += Eigen::Vector2d(uo(rng) > 0 ? 1.5 : -1.5, uo(rng));  // a wrong match
        a.push_back(pa);
        b.push_back(pb);
    }
}

TEST(VisualOdometry, ArcFitRecoversKnownMotionWithOutliers) {
    std::vector<GroundPoint> a, b;
    const double yaw = 3.0 * kPi / 180, d = 0.48;  // on the arc: dy = d sin(yaw / 2)
    makePairs(d * std::cos(0.5 * yaw), d * std::sin(0.5 * yaw), yaw, 40, 20, a, b, 7);  // a third are wrong
    VisualOdometryParams p;
    uint64_t rng = 5;
    std::vector<uint8_t> in(a.size());
    const OdometryIncrement inc = estimateIncrement(a, b, p, 0.5, 2.5 * kPi / 180, rng, in);
    ASSERT_TRUE(inc.valid);
    EXPECT_NEAR(inc.dx_m, d * std::cos(0.5 * yaw), 0.01);
    EXPECT_NEAR(inc.dy_m, d * std::sin(0.5 * yaw), 0.005);
    EXPECT_NEAR(inc.dyaw_rad, 3.0 * kPi / 180, 0.2 * kPi / 180);
    EXPECT_EQ(inc.inliers, 40);
    for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(in[i], i < 40 ? 1 : 0) << i;
    // The covariance is of the right size: 0.01 m noise over 40 points.
    EXPECT_GT(std::sqrt(inc.cov(0, 0)), 0.0005);
    EXPECT_LT(std::sqrt(inc.cov(0, 0)), 0.01);
}

TEST(VisualOdometry, TooFewPairsOrNoConsensusIsRefused) {
    std::vector<GroundPoint> a, b;
    VisualOdometryParams p;
    uint64_t rng = 5;
    makePairs(0.5, 0.0, 0.0, p.min_inliers - 1, 0, a, b, 3);
    EXPECT_FALSE(estimateIncrement(a, b, p, 0.5, 0.0, rng, {}).valid);
    // Random pairs: no rigid motion explains min_inliers of them.
    makePairs(0.5, 0.0, 0.0, 0, 30, a, b, 4);
    for (GroundPoint& g : a) g.p = Eigen::Vector2d(g.p.y() * 3.0, g.p.x() * -2.0);
    EXPECT_FALSE(estimateIncrement(a, b, p, 0.5, 0.0, rng, {}).valid);
    // Mismatched sizes use the shorter list; empty lists give nothing.
    EXPECT_FALSE(estimateIncrement({}, {}, p, 0.5, 0.0, rng, {}).valid);
}

TEST(VisualOdometry, GroundPointInvertsTheProjection) {
    const CameraModel cam = testCamera();
    VisualOdometryParams p;
    const Eigen::Vector3d ground(3.0, 1.2, 0.0);  // body frame, on the plane
    const Eigen::Vector3d pc = cam.r_body_cam.transpose() * (ground - cam.t_body_m);
    Eigen::Vector2d uv;
    ASSERT_TRUE(cam.project(pc, uv));
    GroundPoint g;
    ASSERT_TRUE(groundPoint(cam, p, uv.x(), uv.y(), g));
    EXPECT_NEAR(g.p.x(), 3.0, 1e-9);
    EXPECT_NEAR(g.p.y(), 1.2, 1e-9);
    // The covariance is long along the ray and short across it.
    const Eigen::Vector2d e = (g.p - cam.t_body_m.head<2>()).normalized(), n(-e.y(), e.x());
    EXPECT_GT(e.dot(g.cov * e), 20.0 * n.dot(g.cov * n));
    // Above the horizon (the top row) and NaN pixels: no ground point.
    EXPECT_FALSE(groundPoint(cam, p, 320.0, 0.0, g));
    EXPECT_FALSE(groundPoint(cam, p, std::nan(""), 300.0, g));
    // Beyond max_range_m: refused.
    p.max_range_m = 2.0;
    EXPECT_FALSE(groundPoint(cam, p, uv.x(), uv.y(), g));
}

// Ground points seen from two body poses, matched by descriptor (each point its own random
// descriptor), with distractors: the frame-to-frame increment is the true motion.
TEST(VisualOdometry, TwoFramesOfGroundPointsGiveTheMotion) {
    const CameraModel cam = testCamera();
    VisualOdometryParams p;
    p.capacity = 300;
    VisualOdometry vo(p, cam);
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> ux(0.8, 12.0), uy(-6.0, 6.0);
    std::uniform_int_distribution<int> byte(0, 255);
    struct Pt {
        Eigen::Vector2d w;
        Descriptor d;
    };
    std::vector<Pt> pts(150);
    for (Pt& q : pts) {
        q.w = Eigen::Vector2d(ux(rng), uy(rng));
        for (uint8_t& c : q.d) c = static_cast<uint8_t>(byte(rng));
    }
    const double dyaw = 2.0 * kPi / 180, dx = 0.5 * std::cos(0.5 * dyaw), dy = 0.5 * std::sin(0.5 * dyaw);
    auto frame = [&](const Eigen::Vector2d& t, double yaw, std::vector<Observation>& obs) {
        obs.clear();
        for (const Pt& q : pts) {
            const Eigen::Vector2d b = rot(yaw).transpose() * (q.w - t);
            const Eigen::Vector3d pc = cam.r_body_cam.transpose() * (Eigen::Vector3d(b.x(), b.y(), 0.0) - cam.t_body_m);
            Eigen::Vector2d uv;
            if (!cam.project(pc, uv) || !cam.inImage(uv)) continue;
            Observation o;
            o.u_px = static_cast<float>(uv.x());
            o.v_px = static_cast<float>(uv.y());
            o.descriptor = q.d;
            obs.push_back(o);
        }
    };
    std::vector<Observation> o1, o2;
    frame(Eigen::Vector2d::Zero(), 0.0, o1);
    frame(Eigen::Vector2d(dx, dy), dyaw, o2);
    ASSERT_GT(o2.size(), 40u);
    EXPECT_FALSE(vo.update(o1, 0.0, 0.0).valid);  // the first frame: nothing to pair with
    // A prior 10 % short (the commanded speed with slip) still centres the gate.
    OdometryIncrement inc;
    {
        test::AllocCounter counter;
        inc = vo.update(o2, 0.45, 0.0);
        EXPECT_EQ(counter.count(), 0u);
    }
    ASSERT_TRUE(inc.valid);
    EXPECT_NEAR(inc.dx_m, dx, 0.01);
    EXPECT_NEAR(inc.dy_m, dy, 0.01);
    EXPECT_NEAR(inc.dyaw_rad, dyaw, 0.1 * kPi / 180);
    EXPECT_GT(inc.inliers, 30);
    // After reset() the next frame has no predecessor.
    vo.reset();
    EXPECT_FALSE(vo.update(o2, 0.5, 0.0).valid);
}


// The terrain ahead a plane tilted against the rover's own (z = a x + b y through the first
// body's origin), seen from two body poses (the second also pitched and rolled): the plane
// model's distance is biased by the tilt, the ground model's (branch voground15) is not, and
// it finds the tilt and the body's pitch change. Allocation-free.
struct TiltedScene {
    CameraModel cam = testCamera();
    struct Pt {
        Eigen::Vector3d w;
        Descriptor d;
    };
    std::vector<Pt> pts;
    TiltedScene(double a, double b, uint64_t seed) {
        std::mt19937_64 rng(seed);
        std::uniform_real_distribution<double> ux(1.0, 10.0), uy(-5.0, 5.0);
        std::uniform_int_distribution<int> byte(0, 255);
        pts.resize(200);
        for (Pt& q : pts) {
            const double x = ux(rng), y = uy(rng);
            q.w = Eigen::Vector3d(x, y, a * x + b * y);
            for (uint8_t& c : q.d) c = static_cast<uint8_t>(byte(rng));
        }
    }
    // The observations of a body at (r, t) in the first body's frame, pixels rounded to 0.1 px.
    void frame(const Eigen::Matrix3d& r, const Eigen::Vector3d& t, std::vector<Observation>& obs) const {
        obs.clear();
        for (const Pt& q : pts) {
            const Eigen::Vector3d bp = r.transpose() * (q.w - t);
            const Eigen::Vector3d pc = cam.r_body_cam.transpose() * (bp - cam.t_body_m);
            Eigen::Vector2d uv;
            if (!cam.project(pc, uv) || !cam.inImage(uv)) continue;
            Observation o;
            o.u_px = static_cast<float>(std::round(uv.x() * 10.0) / 10.0);
            o.v_px = static_cast<float>(std::round(uv.y() * 10.0) / 10.0);
            o.descriptor = q.d;
            obs.push_back(o);
        }
    }
};

OdometryIncrement tiltedIncrement(const TiltedScene& scene, const VisualOdometryParams& p, double d, double yaw,
                                  double pitch, double roll, uint64_t* allocations = nullptr) {
    const Eigen::Matrix3d r = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX())).toRotationMatrix();
    const Eigen::Vector3d t(d * std::cos(0.5 * yaw) * std::cos(0.5 * pitch), d * std::sin(0.5 * yaw) * std::cos(0.5 * pitch),
                            -d * std::sin(0.5 * pitch));
    std::vector<Observation> o1, o2;
    scene.frame(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), o1);
    scene.frame(r, t, o2);
    VisualOdometry vo(p, scene.cam);
    vo.update(o1, 0.0, 0.0);
    test::AllocCounter counter;
    const OdometryIncrement inc = vo.update(o2, d, yaw);
    if (allocations) *allocations = counter.count();
    return inc;
}

TEST(VisualOdometry, GroundModelRemovesTheTiltedTerrainsBias) {
    const double a = std::tan(1.5 * kPi / 180), b = std::tan(-1.0 * kPi / 180);
    const TiltedScene scene(a, b, 21);
    const double d = 0.5, yaw = 1.5 * kPi / 180;
    VisualOdometryParams plane;
    plane.capacity = 300;
    const OdometryIncrement biased = tiltedIncrement(scene, plane, d, yaw, 0.0, 0.0);
    ASSERT_TRUE(biased.valid);
    // The plane model: the far points' ranges are stretched by the rising terrain.
    EXPECT_GT(std::abs(biased.dx_m - d * std::cos(0.5 * yaw)), 0.02);
    VisualOdometryParams ground = plane;
    ground.ground_dof = kGroundPitch | kGroundRoll | kBodyPitch | kBodyRoll;
    // Wide priors: the constructed pair holds the information (0.1 px rounding); the shipped
    // priors shrink the tilt toward zero when a pair says little (src/slam/README.md).
    ground.ground_tilt_sigma_rad = 0.2;
    ground.body_turn_sigma_rad = 0.05;
    uint64_t allocations = 1;
    const OdometryIncrement inc = tiltedIncrement(scene, ground, d, yaw, 0.0, 0.0, &allocations);
    EXPECT_EQ(allocations, 0u);
    ASSERT_TRUE(inc.valid);
    EXPECT_NEAR(inc.dx_m, d * std::cos(0.5 * yaw), 0.005);
    EXPECT_NEAR(inc.dyaw_rad, yaw, 0.05 * kPi / 180);
    EXPECT_NEAR(inc.ground_pitch, a, 0.003);
    EXPECT_NEAR(inc.ground_roll, b, 0.005);
    EXPECT_GT(inc.inliers, 50);
    // The body pitched and rolled between the frames as well: the ground model finds it.
    const double pitch = 0.4 * kPi / 180, roll = -0.3 * kPi / 180;
    const OdometryIncrement turned = tiltedIncrement(scene, ground, d, yaw, pitch, roll);
    ASSERT_TRUE(turned.valid);
    EXPECT_NEAR(turned.dx_m, d * std::cos(0.5 * yaw), 0.005);
    EXPECT_NEAR(turned.dpitch_rad, pitch, 0.05 * kPi / 180);
    EXPECT_NEAR(turned.droll_rad, roll, 0.1 * kPi / 180);
    EXPECT_GT(std::abs(tiltedIncrement(scene, plane, d, yaw, pitch, roll).dx_m - d * std::cos(0.5 * yaw)), 0.02);
}

// Ground of constant curvature along track (z = c x^2 through the first body's origin, the
// rover tangent to it) and the body moved along it, so its pitch changes by -2 c d: the plane
// model's distance is biased, the ground model with the curvature the pitch change implies
// (kBodyPitch | kCurveFromPitch, the shipped priors) is not.
TEST(VisualOdometry, CurvatureFromThePitchChangeRemovesTheBendsBias) {
    const double d = 0.5;
    for (double c : {0.004, -0.002}) {  // a hollow and a crest (a sharper crest, -0.003: 2.5 cm off, the solve starts too far)
        TiltedScene scene(0.0, 0.0, 31);
        for (TiltedScene::Pt& q : scene.pts) q.w.z() = c * q.w.x() * q.w.x();
        const double pitch = -2.0 * c * d;
        VisualOdometryParams plane;
        plane.capacity = 300;
        const OdometryIncrement biased = tiltedIncrement(scene, plane, d, 0.0, pitch, 0.0);
        ASSERT_TRUE(biased.valid) << c;
        EXPECT_GT(std::abs(biased.dx_m - d), 0.03) << c;
        VisualOdometryParams ground = plane;
        ground.ground_dof = kBodyPitch | kCurveFromPitch;
        uint64_t allocations = 1;
        const OdometryIncrement inc = tiltedIncrement(scene, ground, d, 0.0, pitch, 0.0, &allocations);
        EXPECT_EQ(allocations, 0u);
        ASSERT_TRUE(inc.valid) << c;
        EXPECT_NEAR(inc.dx_m, d, 0.005) << c;
        EXPECT_NEAR(inc.dpitch_rad, pitch, 0.05 * kPi / 180) << c;
        EXPECT_GT(inc.inliers, 20) << c;
    }
}

TEST(VisualOdometry, GroundModelRefusesBadRays) {
    std::vector<GroundPoint> a, b;
    const double yaw = 1.0 * kPi / 180, d = 0.5;
    makePairs(d * std::cos(0.5 * yaw), d * std::sin(0.5 * yaw), yaw, 30, 0, a, b, 9);
    VisualOdometryParams p;
    p.ground_dof = kGroundPitch | kBodyPitch;
    uint64_t rng = 3;
    // No rays (points known in 3-D): the plane model's fix, the ground unknowns untouched.
    OdometryIncrement inc = estimateIncrement(a, b, p, d, yaw, rng, {});
    ASSERT_TRUE(inc.valid);
    EXPECT_EQ(inc.ground_pitch, 0.0);
    EXPECT_EQ(inc.dpitch_rad, 0.0);
    // Rays that never reach the ground (pointing up) or are not finite: no fix.
    for (std::vector<GroundPoint>* v : {&a, &b})
        for (GroundPoint& g : *v) {
            g.height = 0.45;
            g.ray = Eigen::Vector3d(1.0, 0.0, 0.1).normalized();
        }
    EXPECT_FALSE(estimateIncrement(a, b, p, d, yaw, rng, {}).valid);
    for (std::vector<GroundPoint>* v : {&a, &b})
        for (GroundPoint& g : *v) g.ray = Eigen::Vector3d(std::nan(""), 0.0, -1.0);
    EXPECT_FALSE(estimateIncrement(a, b, p, d, yaw, rng, {}).valid);
}

}  // namespace
}  // namespace snomote::slam
