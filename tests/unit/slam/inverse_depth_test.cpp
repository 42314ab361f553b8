#include "snomote/slam/inverse_depth.h"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

namespace snomote::slam {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(InverseDepth, PointFromHandComputedStates) {
    const Eigen::Vector3d a(1, 2, 3);
    // Eq. 41: x_a + m(theta, phi) / rho.
    EXPECT_TRUE(inverseDepthToPoint(a, Eigen::Vector3d(0, 0, 0.5)).isApprox(Eigen::Vector3d(3, 2, 3)));
    EXPECT_TRUE(inverseDepthToPoint(a, Eigen::Vector3d(0, kPi / 2, 0.25))
                    .isApprox(Eigen::Vector3d(1, 6, 3)));
    EXPECT_TRUE(inverseDepthToPoint(a, Eigen::Vector3d(kPi / 2, 0, 1.0))
                    .isApprox(Eigen::Vector3d(1, 2, 4)));
    const Eigen::Vector3d p = inverseDepthToPoint(a, Eigen::Vector3d(kPi / 4, kPi / 4, 0.5));
    EXPECT_NEAR(p.x(), 2.0, 1e-12);
    EXPECT_NEAR(p.y(), 3.0, 1e-12);
    EXPECT_NEAR(p.z(), 3.0 + std::sqrt(2.0), 1e-12);
}

TEST(InverseDepth, AnglesInvertDirection) {
    const Eigen::Vector2d a = rayAngles(Eigen::Vector3d(1, 1, std::sqrt(2.0)));
    EXPECT_NEAR(a[0], kPi / 4, 1e-12);
    EXPECT_NEAR(a[1], kPi / 4, 1e-12);
    const Eigen::Vector2d b = rayAngles(Eigen::Vector3d(-3, 0, -3));
    EXPECT_NEAR(b[0], -kPi / 4, 1e-12);
    EXPECT_NEAR(std::abs(b[1]), kPi, 1e-12);
    EXPECT_TRUE(rayDirection(a[0], a[1]).isApprox(Eigen::Vector3d(1, 1, std::sqrt(2.0)).normalized()));
}

TEST(InverseDepth, PointJacobianMatchesFiniteDifferences) {
    const Eigen::Vector3d a(1, 2, 3), y(0.2, -0.7, 0.1);
    const Eigen::Matrix3d j = inverseDepthPointJacobian(y);
    for (int k = 0; k < 3; ++k) {
        Eigen::Vector3d d = Eigen::Vector3d::Zero();
        d[k] = 1e-7;
        const Eigen::Vector3d num =
            (inverseDepthToPoint(a, y + d) - inverseDepthToPoint(a, y - d)) / 2e-7;
        EXPECT_TRUE(num.isApprox(j.col(k), 1e-5)) << k;
    }
}

// A level camera 1 m up at the world origin looking east (camera z = world x).
struct Rig {
    CameraModel cam = CameraModel::mounted(500, 500, 320, 240, 640, 480, 0.0, 1.0, 0.0);
    Eigen::Matrix3d r_wc = cam.r_body_cam;  // body = world
    Eigen::Vector3d x_c = Eigen::Vector3d(0, 0, 1);
};

TEST(InverseDepth, PredictsHandComputedPixel) {
    const Rig rig;
    // Landmark anchored at the camera, 10 m east, 1 m below it (on the ground): pixel
    // (320, 240 + 500 * 1 / 10).
    const Eigen::Vector3d p(10, 0, 0);
    const Eigen::Vector3d d = p - rig.x_c;
    const Eigen::Vector2d ang = rayAngles(d);
    const Eigen::Vector3d y(ang[0], ang[1], 1.0 / d.norm());
    Eigen::Vector2d uv;
    Eigen::Matrix<double, 2, 3> h;
    ASSERT_TRUE(predictInverseDepth(rig.cam, rig.r_wc.transpose(), rig.x_c, rig.x_c, y, uv, h));
    EXPECT_NEAR(uv.x(), 320.0, 1e-9);
    EXPECT_NEAR(uv.y(), 290.0, 1e-9);
    // Seen from 5 m further east (camera moved, anchor kept): 1 m below at 5 m -> v = 340;
    // 2 m to the north is 2 m to the left -> u = 320 - 500 * 2 / 5 = 120.
    const Eigen::Vector3d p2(10, 2, 0);
    const Eigen::Vector3d d2 = p2 - rig.x_c;
    const Eigen::Vector2d ang2 = rayAngles(d2);
    const Eigen::Vector3d y2(ang2[0], ang2[1], 1.0 / d2.norm());
    ASSERT_TRUE(predictInverseDepth(rig.cam, rig.r_wc.transpose(), Eigen::Vector3d(5, 0, 1),
                                    rig.x_c, y2, uv, h));
    EXPECT_NEAR(uv.x(), 120.0, 1e-9);
    EXPECT_NEAR(uv.y(), 340.0, 1e-9);
}

TEST(InverseDepth, PointAtInfinityIgnoresTranslation) {
    const Rig rig;
    const Eigen::Vector3d y(0.05, 0.1, 0.0);
    Eigen::Vector2d a, b;
    Eigen::Matrix<double, 2, 3> h;
    ASSERT_TRUE(predictInverseDepth(rig.cam, rig.r_wc.transpose(), rig.x_c, rig.x_c, y, a, h));
    ASSERT_TRUE(predictInverseDepth(rig.cam, rig.r_wc.transpose(), Eigen::Vector3d(50, -20, 3),
                                    rig.x_c, y, b, h));
    EXPECT_NEAR((a - b).norm(), 0.0, 1e-9);
    // Above the horizon (up is image -v) and left (north is image -u).
    EXPECT_LT(a.y(), 240.0);
    EXPECT_LT(a.x(), 320.0);
}

TEST(InverseDepth, MeasurementJacobianMatchesFiniteDifferences) {
    const Rig rig;
    const Eigen::Vector3d anchor(-2, 1, 1.2), y(-0.1, 0.15, 0.08);
    const Eigen::Vector3d x_c(3, 0.5, 1.0);
    const Eigen::Matrix3d r_cw = rig.r_wc.transpose();
    Eigen::Vector2d uv;
    Eigen::Matrix<double, 2, 3> h;
    ASSERT_TRUE(predictInverseDepth(rig.cam, r_cw, x_c, anchor, y, uv, h));
    for (int k = 0; k < 3; ++k) {
        Eigen::Vector3d d = Eigen::Vector3d::Zero();
        d[k] = 1e-7;
        Eigen::Vector2d a, b;
        Eigen::Matrix<double, 2, 3> unused;
        ASSERT_TRUE(predictInverseDepth(rig.cam, r_cw, x_c, anchor, y + d, a, unused));
        ASSERT_TRUE(predictInverseDepth(rig.cam, r_cw, x_c, anchor, y - d, b, unused));
        EXPECT_TRUE(((a - b) / 2e-7).isApprox(h.col(k), 1e-5)) << k;
    }
}

TEST(InverseDepth, GroundPlaneInitialisationHandComputed) {
    // Camera 1 m up, tilted 45 degrees down: the principal ray meets the ground sqrt(2) m away
    // (eq. 44), at elevation -45 degrees, azimuth 0.
    const CameraModel cam = CameraModel::mounted(500, 500, 320, 240, 640, 480, 0, 1.0, kPi / 4);
    const Eigen::Vector3d x_c(0, 0, 1);
    LandmarkInitParams p;
    const LandmarkInit init = initialiseInverseDepth(cam, cam.r_body_cam, x_c,
                                                     Eigen::Vector2d(320, 240), Eigen::Vector3d::Zero(),
                                                     Eigen::Vector3d::UnitZ(), p);
    EXPECT_FALSE(init.at_infinity);
    EXPECT_NEAR(init.y[0], -kPi / 4, 1e-12);
    EXPECT_NEAR(init.y[1], 0.0, 1e-12);
    EXPECT_NEAR(init.y[2], 1.0 / std::sqrt(2.0), 1e-12);
    EXPECT_TRUE(inverseDepthToPoint(x_c, init.y).isApprox(Eigen::Vector3d(1, 0, 0)));
    EXPECT_NEAR(std::sqrt(init.covariance(2, 2)), p.inverse_depth_sigma_frac * init.y[2], 1e-12);
    // Pixel noise of 1.5 px at f = 500 maps to about 1.5 / 500 rad of elevation (the horizontal
    // angle shrinks by cos(elevation) in azimuth: 1.5 / 500 / cos 45).
    EXPECT_NEAR(std::sqrt(init.covariance(0, 0)), 1.5 / 500, 1e-5);
    EXPECT_NEAR(std::sqrt(init.covariance(1, 1)), 1.5 / 500 / std::cos(kPi / 4), 1e-5);
}

// The ground-tilt term (init_ground_tilt_sigma_deg): 45 degree ray from 1 m up meets the
// plane at rho = 1 / sqrt(2); a plane tilted by delta about the y axis (normal (sin d, 0, cos d))
// moves it to (1 - tan delta) / sqrt(2), so d rho / d delta = -1 / sqrt(2), and tilts about the
// ray's own vertical plane's normal (x axis) do not move it: the added variance is sigma^2 / 2.
TEST(InverseDepth, GroundTiltSigmaHandComputed) {
    const CameraModel cam = CameraModel::mounted(500, 500, 320, 240, 640, 480, 0, 1.0, kPi / 4);
    const Eigen::Vector3d x_c(0, 0, 1);
    LandmarkInitParams p;
    p.ground_tilt_sigma_rad = 0.1;
    const LandmarkInit init = initialiseInverseDepth(cam, cam.r_body_cam, x_c, Eigen::Vector2d(320, 240),
                                                     Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), p);
    const double rho = 1.0 / std::sqrt(2.0);
    EXPECT_NEAR(init.y[2], rho, 1e-12);
    EXPECT_NEAR(init.covariance(2, 2), std::pow(p.inverse_depth_sigma_frac * rho, 2) + 0.01 / 2.0, 1e-12);
}

// Against finite differences of the intersection over tilts of the plane's normal about two
// horizontal axes, for a shallow and a steep ray of a camera 0.45 m up on a rover that is
// itself pitched: the shallow ray's sigma approaches its value, the steep ray's stays small.
TEST(InverseDepth, GroundTiltSigmaMatchesFiniteDifferences) {
    const CameraModel cam = CameraModel::mounted(560, 560, 319.5, 239.5, 640, 480, 0.2, 0.45, 8.0 * kPi / 180);
    const Eigen::Matrix3d r_wb = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                                 Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()).toRotationMatrix();
    const Eigen::Vector3d ground(3, -2, 1), normal = r_wb.col(2);
    const Eigen::Vector3d x_c = ground + r_wb * cam.t_body_m;
    const Eigen::Matrix3d r_wc = r_wb * cam.r_body_cam;
    LandmarkInitParams p0, p;
    p.ground_tilt_sigma_rad = 0.05;
    for (const double v : {170.0, 300.0, 470.0}) {
        const Eigen::Vector2d uv(200, v);
        const LandmarkInit base = initialiseInverseDepth(cam, r_wc, x_c, uv, ground, normal, p0);
        const LandmarkInit tilt = initialiseInverseDepth(cam, r_wc, x_c, uv, ground, normal, p);
        ASSERT_FALSE(base.at_infinity) << v;
        double var = 0.0;
        const double eps = 1e-6;
        for (const Eigen::Vector3d& axis : {Eigen::Vector3d(r_wb.col(0)), Eigen::Vector3d(r_wb.col(1))}) {
            const Eigen::Vector3d n2 = Eigen::AngleAxisd(eps, axis) * normal;
            const LandmarkInit moved = initialiseInverseDepth(cam, r_wc, x_c, uv, ground, n2, p0);
            const double g = (moved.y[2] - base.y[2]) / eps;
            var += g * g * p.ground_tilt_sigma_rad * p.ground_tilt_sigma_rad;
        }
        EXPECT_NEAR(tilt.covariance(2, 2) - base.covariance(2, 2), var, 1e-6 * var) << v;
        EXPECT_EQ(tilt.y[2], base.y[2]);
        if (v == 170.0) {
            EXPECT_GT(std::sqrt(tilt.covariance(2, 2)), 0.8 * tilt.y[2]);
        }
        if (v == 470.0) {
            EXPECT_LT(std::sqrt(var), 0.2 * tilt.y[2]);
        }
    }
}

TEST(InverseDepth, AboveTheHorizonInitialisesAtInfinity) {
    const Rig rig;
    LandmarkInitParams p;
    const LandmarkInit up = initialiseInverseDepth(rig.cam, rig.r_wc, rig.x_c,
                                                   Eigen::Vector2d(300, 100), Eigen::Vector3d::Zero(),
                                                   Eigen::Vector3d::UnitZ(), p);
    EXPECT_TRUE(up.at_infinity);
    EXPECT_EQ(up.y[2], 0.0);
    EXPECT_GT(up.y[0], 0.0);
    // Just below the horizon, 1 m up: the ground is 500 m away, beyond max_depth_m.
    const LandmarkInit far = initialiseInverseDepth(rig.cam, rig.r_wc, rig.x_c,
                                                    Eigen::Vector2d(320, 241), Eigen::Vector3d::Zero(),
                                                    Eigen::Vector3d::UnitZ(), p);
    EXPECT_TRUE(far.at_infinity);
    const LandmarkInit near = initialiseInverseDepth(rig.cam, rig.r_wc, rig.x_c,
                                                     Eigen::Vector2d(320, 265), Eigen::Vector3d::Zero(),
                                                     Eigen::Vector3d::UnitZ(), p);
    EXPECT_FALSE(near.at_infinity);
    EXPECT_NEAR(1.0 / near.y[2], std::hypot(20.0, 1.0), 1e-9);
}

// The new landmark's ray basis comes from the ray's direction without sin/cos: it must equal
// rayBasis of the initialised angles, over the whole image and a straight-up ray.
TEST(InverseDepth, InitialisedRayBasisEqualsTheAnglesBasis) {
    const Rig rig;
    LandmarkInitParams p;
    for (double u = 0; u <= 640; u += 80) {
        for (double v = 0; v <= 480; v += 60) {
            const LandmarkInit init = initialiseInverseDepth(rig.cam, rig.r_wc, rig.x_c, Eigen::Vector2d(u, v),
                                                             Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), p);
            EXPECT_TRUE(init.ray.isApprox(rayBasis(init.y[0], init.y[1]), 1e-12)) << u << " " << v;
        }
    }
    // Looking straight up: the azimuth is arbitrary, the basis is the angles' one.
    const CameraModel up_cam = CameraModel::mounted(500, 500, 320, 240, 640, 480, 0, 1.0, -kPi / 2);
    const LandmarkInit up = initialiseInverseDepth(up_cam, up_cam.r_body_cam, Eigen::Vector3d(0, 0, 1),
                                                   Eigen::Vector2d(320, 240), Eigen::Vector3d::Zero(),
                                                   Eigen::Vector3d::UnitZ(), p);
    EXPECT_TRUE(up.ray.isApprox(rayBasis(up.y[0], up.y[1]), 1e-12));
}

// The proposal's pose Jacobian: d(uv)/d(dp world, dtheta body) against finite differences of
// the projection from the perturbed pose, for a finite and an infinite landmark.
TEST(InverseDepth, PoseJacobianMatchesFiniteDifferences) {
    const CameraModel cam = CameraModel::mounted(500, 500, 320, 240, 640, 480, 0.2, 0.5, 0.15);
    const Eigen::Matrix3d r_wb =
        (Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(-0.03, Eigen::Vector3d::UnitX()))
            .toRotationMatrix();
    const Eigen::Vector3d p(3.0, -2.0, 1.0);
    const Eigen::Vector3d anchor(2.0, -3.0, 1.6);
    for (const double rho : {0.08, 0.0}) {
        // A landmark ahead of the rover (yaw 0.7 rad), slightly below the camera.
        const Eigen::Vector3d target = p + r_wb * Eigen::Vector3d(12.0, 1.5, -0.3);
        Eigen::Vector3d y;
        y.head<2>() = rayAngles(target - anchor);
        y[2] = rho;
        Eigen::Vector2d uv0;
        Eigen::Matrix<double, 2, 3> h, h_ref;
        Eigen::Matrix<double, 2, 6> hp;
        ASSERT_TRUE(predictInverseDepthFromPose(cam, r_wb, p, anchor, y, uv0, h, hp));
        // Same pixel and landmark Jacobian as the camera-pose form.
        const Eigen::Matrix3d r_cw = (r_wb * cam.r_body_cam).transpose();
        Eigen::Vector2d uv_ref;
        ASSERT_TRUE(predictInverseDepth(cam, r_cw, p + r_wb * cam.t_body_m, anchor, y, uv_ref, h_ref));
        EXPECT_TRUE(uv0.isApprox(uv_ref, 1e-12));
        EXPECT_TRUE(h.isApprox(h_ref, 1e-12));
        // The prepared-pose form with the cached ray basis (the filter's hot path) agrees.
        {
            Eigen::Vector2d uv_v;
            Eigen::Matrix<double, 2, 3> h_v;
            Eigen::Matrix<double, 2, 6> hp_v;
            ASSERT_TRUE(predictInverseDepthFromView(cam, poseView(cam, r_wb, p), anchor, y,
                                                    rayBasis(y[0], y[1]), uv_v, h_v, hp_v));
            EXPECT_TRUE(uv_v.isApprox(uv0, 1e-12));
            EXPECT_TRUE(h_v.isApprox(h, 1e-10));
            EXPECT_TRUE(hp_v.isApprox(hp, 1e-10));
            const Eigen::Matrix3d rb = rayBasis(y[0], y[1]);
            EXPECT_TRUE(rb.col(2).isApprox(rayDirection(y[0], y[1]), 1e-15));
        }
        const double eps = 1e-6;
        for (int k = 0; k < 6; ++k) {
            Eigen::Vector3d dp = Eigen::Vector3d::Zero(), dth = Eigen::Vector3d::Zero();
            (k < 3 ? dp : dth)[k % 3] = eps;
            const Eigen::Matrix3d r_pert =
                r_wb * Eigen::AngleAxisd(dth.norm(), dth.norm() > 0 ? dth.normalized()
                                                                     : Eigen::Vector3d::UnitX())
                           .toRotationMatrix();
            Eigen::Vector2d uv1;
            Eigen::Matrix<double, 2, 3> h1;
            Eigen::Matrix<double, 2, 6> hp1;
            ASSERT_TRUE(predictInverseDepthFromPose(cam, r_pert, p + dp, anchor, y, uv1, h1, hp1));
            const Eigen::Vector2d numeric = (uv1 - uv0) / eps;
            EXPECT_NEAR(numeric.x(), hp(0, k), 1e-3 * (1.0 + std::abs(hp(0, k)))) << k << " rho " << rho;
            EXPECT_NEAR(numeric.y(), hp(1, k), 1e-3 * (1.0 + std::abs(hp(1, k)))) << k << " rho " << rho;
        }
        if (rho == 0.0) {
            EXPECT_TRUE(hp.leftCols<3>().isZero(1e-12));  // at infinity: no parallax
        }
    }
}

}  // namespace
}  // namespace snomote::slam
