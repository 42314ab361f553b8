#include "snomote/sim/camera_model.h"

#include <cmath>

#include "snomote/core/config.h"

namespace snomote::sim {

namespace {
constexpr double kDegToRad = 3.14159265358979323846 / 180.0;
}

CameraIntrinsics CameraIntrinsics::fromConfig(const core::Config& cfg) {
    CameraIntrinsics k;
    k.width = static_cast<int>(cfg.sim.camera_width_px);
    k.height = static_cast<int>(cfg.sim.camera_height_px);
    k.fx = cfg.sim.camera_fx_px;
    k.fy = cfg.sim.camera_fy_px;
    k.cx = cfg.sim.camera_cx_px >= 0.0 ? cfg.sim.camera_cx_px : 0.5 * (k.width - 1);
    k.cy = cfg.sim.camera_cy_px >= 0.0 ? cfg.sim.camera_cy_px : 0.5 * (k.height - 1);
    return k;
}

CameraMount CameraMount::fromConfig(const core::Config& cfg) {
    CameraMount m;
    m.height_m = cfg.sim.camera_height_m;
    m.forward_m = cfg.sim.camera_forward_m;
    m.tilt_deg = cfg.sim.camera_tilt_deg;
    return m;
}

double Pose::headingDeg() const {
    double h = 90.0 - yaw_rad / kDegToRad;
    h = std::fmod(h, 360.0);
    if (h < 0.0) h += 360.0;
    return h;
}

Pose makePose(int64_t time_ns, const Eigen::Vector3d& position_enu, double roll_rad,
              double pitch_rad, double yaw_rad) {
    Pose p;
    p.time_ns = time_ns;
    p.position_enu = position_enu;
    p.roll_rad = roll_rad;
    p.pitch_rad = pitch_rad;
    p.yaw_rad = yaw_rad;
    // Positive pitch (nose down) is a positive rotation about body y (left); positive roll
    // (right side down) a positive rotation about body x (forward).
    p.orientation = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()) *
                    Eigen::AngleAxisd(pitch_rad, Eigen::Vector3d::UnitY()) *
                    Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitX());
    return p;
}

CameraPose cameraPose(const Pose& body, const CameraMount& mount) {
    const double t = mount.tilt_deg * kDegToRad;
    Eigen::Matrix3d r_body_cam;
    // Columns: camera x (right), y (down), z (optical axis) in body coordinates.
    const Eigen::Vector3d z(std::cos(t), 0.0, -std::sin(t));
    const Eigen::Vector3d x(0.0, -1.0, 0.0);
    const Eigen::Vector3d y = z.cross(x);
    r_body_cam.col(0) = x;
    r_body_cam.col(1) = y;
    r_body_cam.col(2) = z;
    const Eigen::Matrix3d r_world_body = body.orientation.toRotationMatrix();
    CameraPose c;
    c.r_world_cam = r_world_body * r_body_cam;
    c.center_enu = body.position_enu +
                   r_world_body * Eigen::Vector3d(mount.forward_m, 0.0, mount.height_m);
    return c;
}

bool project(const CameraIntrinsics& k, const CameraPose& cam, const Eigen::Vector3d& p_enu,
             Eigen::Vector2d& pixel) {
    const Eigen::Vector3d pc = cam.r_world_cam.transpose() * (p_enu - cam.center_enu);
    if (pc.z() <= 1e-9) return false;
    pixel = {k.fx * pc.x() / pc.z() + k.cx, k.fy * pc.y() / pc.z() + k.cy};
    return true;
}

Eigen::Vector3d pixelRay(const CameraIntrinsics& k, const CameraPose& cam, double u, double v) {
    return (cam.r_world_cam * Eigen::Vector3d((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0))
        .normalized();
}

}  // namespace snomote::sim
