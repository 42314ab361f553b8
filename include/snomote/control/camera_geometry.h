#pragma once
// The pinhole camera as the controller needs it: intrinsics and the mounting on the rover.
//
// Rover frame: origin on the ground under the rear axle (the bicycle model's reference
// point), x forward, y left, z up. The camera sits camera_forward_m ahead of it at height_m,
// looking forward, pitched down by tilt_down_deg, without roll. Image axes: u right, v down.

#include <Eigen/Core>

namespace snomote::control {

struct CameraGeometry {
    int width = 640;
    int height = 480;
    double fx = 580.0;  // pixels
    double fy = 580.0;
    double cx = 319.5;
    double cy = 239.5;
    double height_m = 0.8;
    double tilt_down_deg = 15.0;
    double forward_m = 0.3;

    // Camera position in the rover frame.
    Eigen::Vector3d center() const { return {forward_m, 0.0, height_m}; }
    // Unit vectors of the camera axes (image right, image down, optical axis) in the rover frame.
    Eigen::Vector3d axisRight() const { return {0.0, -1.0, 0.0}; }
    Eigen::Vector3d axisDown() const;
    Eigen::Vector3d axisForward() const;
    // Projects a point given in the rover frame. Returns false when it is behind the camera or
    // outside the image; (u, v) are then unspecified.
    bool project(const Eigen::Vector3d& p_rover, double& u, double& v) const;
    // Unit direction, in the rover frame, of the ray through pixel (u, v).
    Eigen::Vector3d ray(double u, double v) const;
};

}  // namespace snomote::control
