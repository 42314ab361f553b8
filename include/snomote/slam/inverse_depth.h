#pragma once
// Inverse-depth landmarks (thesis 4.3.3-4.3.4): a landmark is the anchor x_a (camera position
// when first seen, a fixed parameter) plus the EKF state y = (elevation theta, azimuth phi,
// inverse depth rho) of the ray from the anchor, in world axes. rho = 0 is a point at infinity.

#include <Eigen/Core>
#include <Eigen/LU>

#include "snomote/slam/camera_model.h"

namespace snomote::slam {

// Unit direction m(theta, phi) = (cos theta cos phi, cos theta sin phi, sin theta) (eq. 41).
Eigen::Vector3d rayDirection(double elevation_rad, double azimuth_rad);
// Columns dm/dtheta, dm/dphi and m(theta, phi): what a projection needs of the angles.
Eigen::Matrix3d rayBasis(double elevation_rad, double azimuth_rad);
// Elevation and azimuth of a (not necessarily unit) direction (eq. 43).
Eigen::Vector2d rayAngles(const Eigen::Vector3d& direction);
// World position x_a + m / rho (eq. 41). Requires rho > 0.
Eigen::Vector3d inverseDepthToPoint(const Eigen::Vector3d& anchor_m, const Eigen::Vector3d& y);
// d(world position)/dy, for the position covariance J P J^T. Requires rho > 0.
Eigen::Matrix3d inverseDepthPointJacobian(const Eigen::Vector3d& y);

// Predicted pixel of a landmark seen from a camera at x_c with orientation r_cw (world ->
// camera), and H = d(uv)/dy (eq. 40-41, in the scaled form h_c = R_cw (rho (x_a - x_c) + m),
// valid at rho = 0). Returns false when the landmark is not in front of the camera.
bool predictInverseDepth(const CameraModel& camera, const Eigen::Matrix3d& r_cw,
                         const Eigen::Vector3d& x_c, const Eigen::Vector3d& anchor_m,
                         const Eigen::Vector3d& y, Eigen::Vector2d& uv,
                         Eigen::Matrix<double, 2, 3>& h);

// The same prediction from the rover pose (orientation r_wb body -> world, body origin at
// position_m, camera mounted as in `camera`), also giving h_pose = d(uv)/d(pose error) for the
// error (dp world, dtheta body) of the pose (position + dp, r_wb * Exp(dtheta)): the pose
// Jacobian of FastSLAM 2.0's proposal step.
bool predictInverseDepthFromPose(const CameraModel& camera, const Eigen::Matrix3d& r_wb,
                                 const Eigen::Vector3d& position_m,
                                 const Eigen::Vector3d& anchor_m, const Eigen::Vector3d& y,
                                 Eigen::Vector2d& uv, Eigen::Matrix<double, 2, 3>& h,
                                 Eigen::Matrix<double, 2, 6>& h_pose);

// A rover pose prepared once for projecting many landmarks (predictInverseDepthFromPose's
// per-pose part).
struct PoseView {
    Eigen::Matrix3d r_bw;   // world -> body
    Eigen::Matrix3d r_cw;   // world -> camera
    Eigen::Matrix3d r_cb;   // body -> camera
    Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
    Eigen::Vector3d x_c = Eigen::Vector3d::Zero();  // camera centre in the world
};
PoseView poseView(const CameraModel& camera, const Eigen::Matrix3d& r_wb,
                  const Eigen::Vector3d& position_m);
// predictInverseDepthFromPose with the pose prepared and the landmark's rayBasis given. With
// in_image_only it also returns false (Jacobians not computed) when uv falls outside the image.
bool predictInverseDepthFromView(const CameraModel& camera, const PoseView& view,
                                 const Eigen::Vector3d& anchor_m, const Eigen::Vector3d& y,
                                 const Eigen::Matrix3d& ray, Eigen::Vector2d& uv,
                                 Eigen::Matrix<double, 2, 3>& h,
                                 Eigen::Matrix<double, 2, 6>& h_pose, bool in_image_only = false);

struct LandmarkInit {
    Eigen::Vector3d y = Eigen::Vector3d::Zero();
    Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
    // rayBasis(y[0], y[1]), from the ray's direction (no sin/cos).
    Eigen::Matrix3d ray = Eigen::Matrix3d::Identity();
    bool at_infinity = false;
};

struct LandmarkInitParams {
    double pixel_sigma_px = 1.5;
    double inverse_depth_sigma_frac = 0.5;     // ground-plane landmarks
    // 1-sigma tilt of the true terrain against the ground plane (isotropic, about both axes
    // in the plane): adds (d rho / d tilt)^2 sigma^2 to the inverse-depth variance, which for a
    // ray at elevation alpha below the plane is about (cos alpha / h)^2 sigma^2 (h = camera
    // height over the plane): shallow rays, whose intersection a small tilt moves far, get an
    // inverse-depth sigma near their value instead of a fixed fraction of it.
    double ground_tilt_sigma_rad = 0.0;
    double infinity_inverse_depth_sigma_per_m = 0.02;
    double max_depth_m = 200.0;                // farther ground intersections go to infinity
};

// New landmark from pixel uv seen by a camera at x_c with orientation r_wc (camera -> world):
// angles of the ray (eq. 42-43, 45), inverse depth from the intersection with the ground plane
// through `ground_point_m` with normal `ground_normal` (eq. 44, 46), or rho = 0 when the ray
// does not meet the plane ahead (above the horizon). The covariance maps the pixel noise
// through the ray angles and sets the inverse-depth sigma from the params.
LandmarkInit initialiseInverseDepth(const CameraModel& camera, const Eigen::Matrix3d& r_wc,
                                    const Eigen::Vector3d& x_c, const Eigen::Vector2d& uv,
                                    const Eigen::Vector3d& ground_point_m,
                                    const Eigen::Vector3d& ground_normal,
                                    const LandmarkInitParams& params);

}  // namespace snomote::slam
