#pragma once
// Pinhole camera (thesis eq. 39) mounted on the rover body.

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace snomote::slam {

struct CameraModel {
    double fx_px = 500.0, fy_px = 500.0;  // f/m_x, f/m_y
    double cx_px = 320.0, cy_px = 240.0;  // principal point (u_0, v_0)
    int width_px = 640, height_px = 480;
    Eigen::Vector3d t_body_m = Eigen::Vector3d(0.0, 0.0, 0.5);  // camera origin in the body
    Eigen::Matrix3d r_body_cam = Eigen::Matrix3d::Identity();   // camera axes in body axes

    // A camera at (forward_m, 0, up_m) in the body, looking forward, tilted down by pitch.
    static CameraModel mounted(double fx_px, double fy_px, double cx_px, double cy_px,
                               int width_px, int height_px, double forward_m, double up_m,
                               double pitch_down_rad);

    // Pixel of a point given in camera coordinates (eq. 39). Returns false (uv untouched) when
    // the point is not in front of the camera. `jacobian`, when given, receives d(uv)/d(p_cam).
    bool project(const Eigen::Vector3d& p_cam, Eigen::Vector2d& uv,
                 Eigen::Matrix<double, 2, 3>* jacobian = nullptr) const;
    // Direction of the ray through a pixel, in camera coordinates, with z = 1.
    Eigen::Vector3d ray(const Eigen::Vector2d& uv) const;
    bool inImage(const Eigen::Vector2d& uv, double margin_px = 0.0) const;
};

}  // namespace snomote::slam
