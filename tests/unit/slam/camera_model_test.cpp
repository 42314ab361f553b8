#include "snomote/slam/camera_model.h"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

namespace snomote::slam {
namespace {

CameraModel level() { return CameraModel::mounted(500, 400, 320, 240, 640, 480, 0.0, 0.5, 0.0); }

TEST(CameraModel, MountedAxesLookForwardRightIsImageX) {
    const CameraModel c = level();
    // Camera z = body forward, camera x = body right (-y), camera y = body down (-z).
    EXPECT_TRUE(c.r_body_cam.col(2).isApprox(Eigen::Vector3d(1, 0, 0)));
    EXPECT_TRUE(c.r_body_cam.col(0).isApprox(Eigen::Vector3d(0, -1, 0)));
    EXPECT_TRUE(c.r_body_cam.col(1).isApprox(Eigen::Vector3d(0, 0, -1)));
    EXPECT_NEAR(c.r_body_cam.determinant(), 1.0, 1e-12);
    const CameraModel down = CameraModel::mounted(500, 500, 320, 240, 640, 480, 0, 0.5,
                                                  std::numbers::pi / 4);
    const double h = std::sqrt(0.5);
    EXPECT_TRUE(down.r_body_cam.col(2).isApprox(Eigen::Vector3d(h, 0, -h)));
}

TEST(CameraModel, ProjectsHandComputedPoints) {
    const CameraModel c = level();
    Eigen::Vector2d uv;
    ASSERT_TRUE(c.project(Eigen::Vector3d(0, 0, 10), uv));
    EXPECT_DOUBLE_EQ(uv.x(), 320);
    EXPECT_DOUBLE_EQ(uv.y(), 240);
    // 1 m right and 2 m down at 10 m: u = 320 + 500 * 0.1, v = 240 + 400 * 0.2 (eq. 39).
    ASSERT_TRUE(c.project(Eigen::Vector3d(1, 2, 10), uv));
    EXPECT_DOUBLE_EQ(uv.x(), 370);
    EXPECT_DOUBLE_EQ(uv.y(), 320);
    EXPECT_FALSE(c.project(Eigen::Vector3d(1, 2, -10), uv));
    EXPECT_FALSE(c.project(Eigen::Vector3d(1, 2, 0), uv));
}

TEST(CameraModel, RayInvertsProjection) {
    const CameraModel c = level();
    const Eigen::Vector3d r = c.ray(Eigen::Vector2d(370, 320));
    EXPECT_TRUE(r.isApprox(Eigen::Vector3d(0.1, 0.2, 1.0)));
}

TEST(CameraModel, JacobianMatchesFiniteDifferences) {
    const CameraModel c = level();
    const Eigen::Vector3d p(0.7, -0.4, 6.0);
    Eigen::Vector2d uv;
    Eigen::Matrix<double, 2, 3> j;
    ASSERT_TRUE(c.project(p, uv, &j));
    for (int k = 0; k < 3; ++k) {
        Eigen::Vector3d d = Eigen::Vector3d::Zero();
        d[k] = 1e-6;
        Eigen::Vector2d a, b;
        ASSERT_TRUE(c.project(p + d, a));
        ASSERT_TRUE(c.project(p - d, b));
        EXPECT_TRUE(((a - b) / 2e-6).isApprox(j.col(k), 1e-6)) << k;
    }
}

TEST(CameraModel, InImageHonoursBounds) {
    const CameraModel c = level();
    EXPECT_TRUE(c.inImage(Eigen::Vector2d(0, 0)));
    EXPECT_TRUE(c.inImage(Eigen::Vector2d(639.5, 479.5)));
    EXPECT_FALSE(c.inImage(Eigen::Vector2d(640, 10)));
    EXPECT_FALSE(c.inImage(Eigen::Vector2d(-1, 10)));
    EXPECT_TRUE(c.inImage(Eigen::Vector2d(-1, 10), 2.0));
}

}  // namespace
}  // namespace snomote::slam
