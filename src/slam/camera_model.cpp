#include "snomote/slam/camera_model.h"

#include <cmath>

namespace snomote::slam {

CameraModel CameraModel::mounted(double fx_px, double fy_px, double cx_px, double cy_px,
                                 int width_px, int height_px, double forward_m, double up_m,
                                 double pitch_down_rad) {
    CameraModel c;
    c.fx_px = fx_px;
    c.fy_px = fy_px;
    c.cx_px = cx_px;
    c.cy_px = cy_px;
    c.width_px = width_px;
    c.height_px = height_px;
    c.t_body_m = Eigen::Vector3d(forward_m, 0.0, up_m);
    const double cp = std::cos(pitch_down_rad), sp = std::sin(pitch_down_rad);
    const Eigen::Vector3d z(cp, 0.0, -sp);  // optical axis
    const Eigen::Vector3d x(0.0, -1.0, 0.0);  // image right = body right
    c.r_body_cam.col(0) = x;
    c.r_body_cam.col(1) = z.cross(x);  // image down
    c.r_body_cam.col(2) = z;
    return c;
}

bool CameraModel::project(const Eigen::Vector3d& p, Eigen::Vector2d& uv,
                          Eigen::Matrix<double, 2, 3>* jacobian) const {
    if (!(p.z() > 1e-9 * p.norm()) || !(p.z() > 0.0)) return false;
    const double iz = 1.0 / p.z();
    uv = Eigen::Vector2d(fx_px * p.x() * iz + cx_px, fy_px * p.y() * iz + cy_px);
    if (jacobian) {
        *jacobian << fx_px * iz, 0.0, -fx_px * p.x() * iz * iz,  //
            0.0, fy_px * iz, -fy_px * p.y() * iz * iz;
    }
    return true;
}

Eigen::Vector3d CameraModel::ray(const Eigen::Vector2d& uv) const {
    return Eigen::Vector3d((uv.x() - cx_px) / fx_px, (uv.y() - cy_px) / fy_px, 1.0);
}

bool CameraModel::inImage(const Eigen::Vector2d& uv, double margin_px) const {
    return uv.x() >= -margin_px && uv.y() >= -margin_px && uv.x() < width_px + margin_px &&
           uv.y() < height_px + margin_px;
}

}  // namespace snomote::slam
