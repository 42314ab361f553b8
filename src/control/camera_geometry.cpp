// Pinhole projection between the rover frame and the image.
#include <cmath>
#include <numbers>

#include <Eigen/Geometry>

#include "snomote/control/camera_geometry.h"

namespace snomote::control {

Eigen::Vector3d CameraGeometry::axisForward() const {
    const double t = tilt_down_deg * std::numbers::pi / 180.0;
    return {std::cos(t), 0.0, -std::sin(t)};
}

Eigen::Vector3d CameraGeometry::axisDown() const {
    // forward x right, so (right, down, forward) is right-handed.
    return axisForward().cross(axisRight());
}

bool CameraGeometry::project(const Eigen::Vector3d& p_rover, double& u, double& v) const {
    const Eigen::Vector3d d = p_rover - center();
    const double z = d.dot(axisForward());
    if (z <= 1e-6) return false;
    u = cx + fx * d.dot(axisRight()) / z;
    v = cy + fy * d.dot(axisDown()) / z;
    return u >= 0.0 && v >= 0.0 && u < width && v < height;
}

Eigen::Vector3d CameraGeometry::ray(double u, double v) const {
    const Eigen::Vector3d d =
        axisForward() + ((u - cx) / fx) * axisRight() + ((v - cy) / fy) * axisDown();
    return d.normalized();
}

}  // namespace snomote::control
