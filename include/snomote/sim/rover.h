#pragma once
// The simulated SnoMote Mk2 (thesis 2.1.2): two rear drive tracks and front steering skis,
// moving as a bicycle model over the terrain, its chassis resting on the snow under its
// footprint (so roll and pitch come from the terrain), with configurable track slip.

#include <cstdint>

#include <Eigen/Core>

#include "snomote/sim/camera_model.h"

namespace snomote::core {
struct Config;
}

namespace snomote::sim {

class Terrain;

struct RoverParams {
    uint64_t seed = 1;
    double wheelbase_m = 0.55;
    double footprint_length_m = 0.7;
    double footprint_width_m = 0.5;
    double max_speed_mps = 1.0;
    double max_steering_deg = 30.0;
    double speed_time_constant_s = 0.4;
    double track_slip = 0.05;
    double track_slip_sd = 0.02;
    static RoverParams fromConfig(const core::Config& cfg);
};

class Rover {
public:
    // Places the rover at ENU (east, north) with a heading clockwise from north, at rest.
    Rover(const Terrain& terrain, const RoverParams& params, double east_m, double north_m,
          double heading_deg);

    // Direct command interface (benchmarks, and what the actuator decoder calls): motor duty
    // -1..1 (negative = reverse) and front ski angle in degrees, left positive; both clamped.
    void setCommand(double motor_duty, double steering_deg);
    // Advances by dt_s (internally in steps of at most 10 ms). Deterministic.
    void step(double dt_s);

    const Pose& pose() const { return pose_; }
    double motorDuty() const { return duty_; }
    double steeringDeg() const { return steering_deg_; }
    double speedMps() const { return speed_mps_; }   // along the track, signed
    double yawRateRps() const { return yaw_rate_rps_; }
    double slip() const { return slip_now_; }
    double distanceM() const { return distance_m_; }  // travelled over ground
    // Specific force in the body frame (x forward, y left, z up) in units of g: what a chassis
    // mounted accelerometer reads (+1 g on z at rest on the flat).
    Eigen::Vector3d specificForceG() const { return accel_g_; }
    const RoverParams& params() const { return p_; }

    // Orientation of a chassis resting on the terrain at (e, n) with yaw `yaw_rad`: least
    // squares plane through heights sampled over the footprint; roll = atan(c / sqrt(1 + b^2)),
    // pitch = -atan(b) for the plane's rise b ahead and c to the left. Sets position and angles.
    Pose settle(int64_t time_ns, double e, double n, double yaw_rad) const;

private:
    void substep(double dt_s);

    const Terrain& terrain_;
    RoverParams p_;
    Pose pose_;
    double duty_ = 0.0, steering_deg_ = 0.0;
    double speed_mps_ = 0.0, yaw_rate_rps_ = 0.0, distance_m_ = 0.0;
    double slip_state_ = 0.0, slip_now_ = 0.0;
    Eigen::Vector3d accel_g_{0.0, 0.0, 1.0};
    uint64_t rng_state_ = 0;
    double time_s_ = 0.0;
};

}  // namespace snomote::sim
