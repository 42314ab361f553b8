#pragma once
// From (speed, yaw rate) to the rover's actuators: the bicycle model for the front steering
// skis (thesis 2.1.2, SnoMote Mk2: rear tracks, front skis) and the motor's speed-to-duty
// calibration.

namespace snomote::control {

struct VehicleParams {
    double wheelbase_m = 0.6;           // rear-axle to ski pivot
    double max_steering_deg = 25.0;     // ski angle limit, either side
    double speed_at_full_duty_mps = 2.0;
    double duty_deadband = 0.1;         // duty the motor needs before the rover moves
    double max_duty = 1.0;
};

struct SteeringResult {
    double steering_deg = 0.0;   // left positive
    double yaw_rate_rps = 0.0;   // what the rover will actually turn at (after the limit)
    bool saturated = false;
};

// Bicycle model: yaw_rate = v tan(delta) / L, so delta = atan(yaw_rate L / v), limited to
// +-max_steering_deg. Reversing flips the sense of the steering. At |v| below 1 mm/s the skis
// are centred (no yaw is possible without speed).
SteeringResult steeringForYawRate(double speed_mps, double yaw_rate_rps, const VehicleParams& p);
// Largest yaw rate reachable at `speed_mps` (rad/s, >= 0).
double maxYawRate(double speed_mps, const VehicleParams& p);
// Motor duty in [-max_duty, max_duty]: 0 at standstill, else sign(v) (deadband + (1 -
// deadband) |v| / speed_at_full_duty), clamped.
double dutyForSpeed(double speed_mps, const VehicleParams& p);

}  // namespace snomote::control
