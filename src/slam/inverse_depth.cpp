#include "snomote/slam/inverse_depth.h"

#include <cmath>

namespace snomote::slam {

namespace {

Eigen::Vector3d dDirectionDElevation(double th, double ph) {
    return Eigen::Vector3d(-std::sin(th) * std::cos(ph), -std::sin(th) * std::sin(ph),
                           std::cos(th));
}
Eigen::Vector3d dDirectionDAzimuth(double th, double ph) {
    return Eigen::Vector3d(-std::cos(th) * std::sin(ph), std::cos(th) * std::cos(ph), 0.0);
}

}  // namespace

Eigen::Vector3d rayDirection(double th, double ph) {
    return Eigen::Vector3d(std::cos(th) * std::cos(ph), std::cos(th) * std::sin(ph),
                           std::sin(th));
}

Eigen::Matrix3d rayBasis(double th, double ph) {
    const double st = std::sin(th), ct = std::cos(th), sp = std::sin(ph), cp = std::cos(ph);
    Eigen::Matrix3d b;
    b << -st * cp, -ct * sp, ct * cp,  //
        -st * sp, ct * cp, ct * sp,    //
        ct, 0.0, st;
    return b;
}

Eigen::Vector2d rayAngles(const Eigen::Vector3d& d) {
    return Eigen::Vector2d(std::atan2(d.z(), std::hypot(d.x(), d.y())), std::atan2(d.y(), d.x()));
}

Eigen::Vector3d inverseDepthToPoint(const Eigen::Vector3d& anchor, const Eigen::Vector3d& y) {
    return anchor + rayDirection(y[0], y[1]) / y[2];
}

Eigen::Matrix3d inverseDepthPointJacobian(const Eigen::Vector3d& y) {
    Eigen::Matrix3d j;
    j.col(0) = dDirectionDElevation(y[0], y[1]) / y[2];
    j.col(1) = dDirectionDAzimuth(y[0], y[1]) / y[2];
    j.col(2) = -rayDirection(y[0], y[1]) / (y[2] * y[2]);
    return j;
}

namespace {

// Eq. 40-41 projected, for m = rayDirection(y): the pixel uv, jp = d(uv)/d(h_c),
// jr = jp * R_cw and h = d(uv)/dy.
bool projectInverseDepth(const CameraModel& camera, const Eigen::Matrix3d& r_cw,
                         const Eigen::Vector3d& x_c, const Eigen::Vector3d& anchor,
                         const Eigen::Vector3d& y, const Eigen::Vector3d& m, Eigen::Vector2d& uv,
                         Eigen::Matrix<double, 2, 3>& jp, Eigen::Matrix<double, 2, 3>& jr,
                         Eigen::Matrix<double, 2, 3>& h) {
    const Eigen::Vector3d baseline = anchor - x_c;
    const Eigen::Vector3d hc = r_cw * (y[2] * baseline + m);
    if (!camera.project(hc, uv, &jp)) return false;
    Eigen::Matrix3d dhc;
    dhc.col(0) = dDirectionDElevation(y[0], y[1]);
    dhc.col(1) = dDirectionDAzimuth(y[0], y[1]);
    dhc.col(2) = baseline;
    jr = jp * r_cw;
    h = jr * dhc;
    return true;
}

}  // namespace

bool predictInverseDepth(const CameraModel& camera, const Eigen::Matrix3d& r_cw,
                         const Eigen::Vector3d& x_c, const Eigen::Vector3d& anchor,
                         const Eigen::Vector3d& y, Eigen::Vector2d& uv,
                         Eigen::Matrix<double, 2, 3>& h) {
    Eigen::Matrix<double, 2, 3> jp, jr;
    return projectInverseDepth(camera, r_cw, x_c, anchor, y, rayDirection(y[0], y[1]), uv, jp, jr, h);
}

bool predictInverseDepthFromPose(const CameraModel& camera, const Eigen::Matrix3d& r_wb,
                                 const Eigen::Vector3d& position, const Eigen::Vector3d& anchor,
                                 const Eigen::Vector3d& y, Eigen::Vector2d& uv,
                                 Eigen::Matrix<double, 2, 3>& h,
                                 Eigen::Matrix<double, 2, 6>& h_pose) {
    const Eigen::Matrix3d r_cw = (r_wb * camera.r_body_cam).transpose();
    const Eigen::Vector3d x_c = position + r_wb * camera.t_body_m;
    const Eigen::Vector3d m = rayDirection(y[0], y[1]);
    Eigen::Matrix<double, 2, 3> jp, jr;
    if (!projectInverseDepth(camera, r_cw, x_c, anchor, y, m, uv, jp, jr, h)) return false;
    // h_c = R_bc^T (R_wb^T (rho (x_a - p) + m) - rho t_b): d/d(dp) = -rho R_cw, and with
    // R_wb Exp(dtheta), R_wb^T w becomes Exp(-dtheta) b = b + [b]x dtheta for b = R_wb^T w.
    const Eigen::Vector3d b = r_wb.transpose() * (y[2] * (anchor - position) + m);
    Eigen::Matrix3d skew;
    skew << 0.0, -b.z(), b.y(), b.z(), 0.0, -b.x(), -b.y(), b.x(), 0.0;
    h_pose.leftCols<3>() = -y[2] * jr;
    h_pose.rightCols<3>() = jp * camera.r_body_cam.transpose() * skew;
    return true;
}

PoseView poseView(const CameraModel& camera, const Eigen::Matrix3d& r_wb,
                  const Eigen::Vector3d& position) {
    PoseView v;
    v.r_bw = r_wb.transpose();
    v.r_cb = camera.r_body_cam.transpose();
    v.r_cw = v.r_cb * v.r_bw;
    v.position_m = position;
    v.x_c = position + r_wb * camera.t_body_m;
    return v;
}

bool predictInverseDepthFromView(const CameraModel& camera, const PoseView& v,
                                 const Eigen::Vector3d& anchor, const Eigen::Vector3d& y,
                                 const Eigen::Matrix3d& ray, Eigen::Vector2d& uv,
                                 Eigen::Matrix<double, 2, 3>& h,
                                 Eigen::Matrix<double, 2, 6>& h_pose, bool in_image_only) {
    // As predictInverseDepthFromPose: b = R_wb^T (rho (x_a - p) + m) in body axes, the
    // camera sees h_c = R_cb (b - rho t_b).
    const Eigen::Vector3d b = v.r_bw * (y[2] * (anchor - v.position_m) + ray.col(2));
    const Eigen::Vector3d hc = v.r_cb * (b - y[2] * camera.t_body_m);
    Eigen::Matrix<double, 2, 3> jp;
    if (!camera.project(hc, uv, &jp)) return false;
    if (in_image_only && !camera.inImage(uv)) return false;
    const Eigen::Matrix<double, 2, 3> jr = jp * v.r_cw;
    h.leftCols<2>() = jr * ray.leftCols<2>();
    h.col(2) = jr * (anchor - v.x_c);
    Eigen::Matrix3d skew;
    skew << 0.0, -b.z(), b.y(), b.z(), 0.0, -b.x(), -b.y(), b.x(), 0.0;
    h_pose.leftCols<3>() = -y[2] * jr;
    h_pose.rightCols<3>() = (jp * v.r_cb) * skew;
    return true;
}

LandmarkInit initialiseInverseDepth(const CameraModel& camera, const Eigen::Matrix3d& r_wc,
                                    const Eigen::Vector3d& x_c, const Eigen::Vector2d& uv,
                                    const Eigen::Vector3d& ground_point,
                                    const Eigen::Vector3d& ground_normal,
                                    const LandmarkInitParams& params) {
    LandmarkInit out;
    const Eigen::Vector3d d = r_wc * camera.ray(uv);  // eq. 45
    const Eigen::Vector2d angles = rayAngles(d);      // eq. 43
    out.y.head<2>() = angles;

    // Angles' covariance from the pixel noise: J = d(angles)/d(d_w) * R_wc * d(ray)/d(uv).
    const double r2 = d.x() * d.x() + d.y() * d.y();
    const double r = std::sqrt(r2);
    const double n2 = d.squaredNorm();
    // The ray basis from the direction: cos theta = r / |d|, sin theta = d_z / |d|,
    // (cos phi, sin phi) = (d_x, d_y) / r; the sin/cos of the angles only where r vanishes.
    if (r > 1e-12 * std::sqrt(n2)) {
        const double in = 1.0 / std::sqrt(n2), ir = 1.0 / r;
        const double ct = r * in, st = d.z() * in, cp = d.x() * ir, sp = d.y() * ir;
        out.ray << -st * cp, -ct * sp, ct * cp,  //
            -st * sp, ct * cp, ct * sp,          //
            ct, 0.0, st;
    } else {
        out.ray = rayBasis(angles[0], angles[1]);
    }
    Eigen::Matrix<double, 2, 3> da;
    da << -d.z() * d.x() / (r * n2), -d.z() * d.y() / (r * n2), r / n2,  //
        -d.y() / r2, d.x() / r2, 0.0;
    Eigen::Matrix<double, 3, 2> dray = Eigen::Matrix<double, 3, 2>::Zero();
    dray(0, 0) = 1.0 / camera.fx_px;
    dray(1, 1) = 1.0 / camera.fy_px;
    const Eigen::Matrix2d j = da * r_wc * dray;
    out.covariance.setZero();
    out.covariance.topLeftCorner<2, 2>() =
        params.pixel_sigma_px * params.pixel_sigma_px * j * j.transpose();

    // Depth from the ground plane under the rover (eq. 44, 46).
    const double denom = ground_normal.dot(d);
    double depth = -1.0;
    if (denom < 0.0) depth = ground_normal.dot(ground_point - x_c) / denom * std::sqrt(n2);
    if (depth > 0.0 && depth <= params.max_depth_m) {
        out.y[2] = 1.0 / depth;
        const double s = params.inverse_depth_sigma_frac * out.y[2];
        out.covariance(2, 2) = s * s;
        if (params.ground_tilt_sigma_rad > 0.0) {
            // rho = -(n . u) / (n . c), u the unit ray, c = x_c - ground point; the normal
            // tilted by e (a unit vector in the plane) times delta changes rho by
            // delta (-(e . u) / (n . c) + (n . u)(e . c) / (n . c)^2).
            const Eigen::Vector3d u = d / std::sqrt(n2);
            const Eigen::Vector3d c = x_c - ground_point;
            const double nu = ground_normal.dot(u), nc = ground_normal.dot(c);
            const Eigen::Vector3d any = std::abs(ground_normal.x()) < 0.9 ? Eigen::Vector3d::UnitX()
                                                                          : Eigen::Vector3d::UnitY();
            const Eigen::Vector3d e1 = ground_normal.cross(any).normalized();
            const Eigen::Vector3d e2 = ground_normal.cross(e1);
            const double g1 = -e1.dot(u) / nc + nu * e1.dot(c) / (nc * nc);
            const double g2 = -e2.dot(u) / nc + nu * e2.dot(c) / (nc * nc);
            out.covariance(2, 2) += (g1 * g1 + g2 * g2) * params.ground_tilt_sigma_rad * params.ground_tilt_sigma_rad;
        }
    } else {
        out.y[2] = 0.0;
        out.at_infinity = true;
        const double s = params.infinity_inverse_depth_sigma_per_m;
        out.covariance(2, 2) = s * s;
    }
    return out;
}

}  // namespace snomote::slam
