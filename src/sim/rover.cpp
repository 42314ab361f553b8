#include "snomote/sim/rover.h"

#include <algorithm>
#include <cmath>

#include "rng.h"
#include "snomote/core/config.h"
#include "snomote/sim/terrain.h"

namespace snomote::sim {

namespace {
constexpr double kDeg = 3.14159265358979323846 / 180.0;
constexpr double kSlipTauS = 5.0;  // correlation time of the random slip
}

RoverParams RoverParams::fromConfig(const core::Config& cfg) {
    RoverParams p;
    p.seed = static_cast<uint64_t>(cfg.sim.seed);
    p.wheelbase_m = cfg.sim.wheelbase_m;
    p.footprint_length_m = cfg.sim.footprint_length_m;
    p.footprint_width_m = cfg.sim.footprint_width_m;
    p.max_speed_mps = cfg.sim.max_speed_mps;
    p.max_steering_deg = cfg.sim.max_steering_deg;
    p.speed_time_constant_s = cfg.sim.speed_time_constant_s;
    p.track_slip = cfg.sim.track_slip;
    p.track_slip_sd = cfg.sim.track_slip_sd;
    return p;
}

Rover::Rover(const Terrain& terrain, const RoverParams& params, double east_m, double north_m,
             double heading_deg)
    : terrain_(terrain), p_(params), rng_state_(subSeed(params.seed, 3)) {
    pose_ = settle(0, east_m, north_m, (90.0 - heading_deg) * kDeg);
    slip_now_ = p_.track_slip;
}

void Rover::setCommand(double motor_duty, double steering_deg) {
    duty_ = std::clamp(motor_duty, -1.0, 1.0);
    steering_deg_ = std::clamp(steering_deg, -p_.max_steering_deg, p_.max_steering_deg);
}

Pose Rover::settle(int64_t time_ns, double e, double n, double yaw_rad) const {
    const double c = std::cos(yaw_rad), s = std::sin(yaw_rad);
    // 3 x 3 samples over the footprint, in heading-aligned coordinates (x ahead, y left).
    Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
    Eigen::Vector3d atb = Eigen::Vector3d::Zero();
    for (int i = -1; i <= 1; ++i)
        for (int j = -1; j <= 1; ++j) {
            const double x = 0.5 * p_.footprint_length_m * i, y = 0.5 * p_.footprint_width_m * j;
            const double z = terrain_.height(e + c * x - s * y, n + s * x + c * y);
            const Eigen::Vector3d a(1.0, x, y);
            ata += a * a.transpose();
            atb += a * z;
        }
    const Eigen::Vector3d abc = ata.ldlt().solve(atb);
    const double b = abc.y(), cl = abc.z();
    const double pitch = -std::atan(b);
    const double roll = std::atan(cl / std::sqrt(1.0 + b * b));
    return makePose(time_ns, Eigen::Vector3d(e, n, abc.x()), roll, pitch, yaw_rad);
}

void Rover::step(double dt_s) {
    if (dt_s <= 0.0) return;
    const int n = std::max(1, static_cast<int>(std::ceil(dt_s / 0.01)));
    for (int i = 0; i < n; ++i) substep(dt_s / n);
}

void Rover::substep(double dt) {
    Rng rng(rng_state_);
    rng_state_ = rng.next();
    // Slowly varying random slip (first-order Gauss-Markov).
    const double phi = std::exp(-dt / kSlipTauS);
    slip_state_ = phi * slip_state_ + std::sqrt(1.0 - phi * phi) * rng.normal();
    slip_now_ = std::clamp(p_.track_slip + p_.track_slip_sd * slip_state_, 0.0, 0.95);

    const double target = duty_ * p_.max_speed_mps * (1.0 - slip_now_);
    const double old_speed = speed_mps_;
    if (p_.speed_time_constant_s > 0.0)
        speed_mps_ += (target - speed_mps_) * (1.0 - std::exp(-dt / p_.speed_time_constant_s));
    else
        speed_mps_ = target;
    // Bicycle model: yaw rate v tan(delta) / L, travel along the surface (horizontal part
    // shortened by the pitch).
    yaw_rate_rps_ = speed_mps_ * std::tan(steering_deg_ * kDeg) / p_.wheelbase_m;
    const double yaw = pose_.yaw_rad + 0.5 * yaw_rate_rps_ * dt;
    const double ds = speed_mps_ * dt;
    const double dh = ds * std::cos(pose_.pitch_rad);
    const double e = pose_.position_enu.x() + dh * std::cos(yaw);
    const double nn = pose_.position_enu.y() + dh * std::sin(yaw);
    double new_yaw = pose_.yaw_rad + yaw_rate_rps_ * dt;
    new_yaw = std::remainder(new_yaw, 2.0 * 3.14159265358979323846);
    time_s_ += dt;
    pose_ = settle(static_cast<int64_t>(std::llround(time_s_ * 1e9)), e, nn, new_yaw);
    distance_m_ += std::abs(ds);
    // Specific force: gravity reaction plus the chassis' own acceleration, in body axes.
    const Eigen::Vector3d a_body((speed_mps_ - old_speed) / dt, speed_mps_ * yaw_rate_rps_, 0.0);
    const Eigen::Vector3d g_body =
        pose_.orientation.toRotationMatrix().transpose() * Eigen::Vector3d(0.0, 0.0, 1.0);
    accel_g_ = g_body + a_body / 9.80665;
}

}  // namespace snomote::sim
