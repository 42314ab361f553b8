// Bicycle model and motor calibration (thesis 2.1.2).
#include <algorithm>
#include <cmath>
#include <numbers>

#include "snomote/control/vehicle.h"

namespace snomote::control {

SteeringResult steeringForYawRate(double speed_mps, double yaw_rate_rps, const VehicleParams& p) {
    SteeringResult r;
    if (std::abs(speed_mps) < 1e-3 || p.wheelbase_m <= 0.0) return r;
    const double limit = p.max_steering_deg * std::numbers::pi / 180.0;
    // yaw_rate = v tan(delta) / L
    const double delta = std::atan(yaw_rate_rps * p.wheelbase_m / speed_mps);
    const double clamped = std::clamp(delta, -limit, limit);
    r.saturated = std::abs(delta) > limit;
    r.steering_deg = clamped * 180.0 / std::numbers::pi;
    r.yaw_rate_rps = speed_mps * std::tan(clamped) / p.wheelbase_m;
    return r;
}

double maxYawRate(double speed_mps, const VehicleParams& p) {
    if (p.wheelbase_m <= 0.0) return 0.0;
    return std::abs(speed_mps) * std::tan(p.max_steering_deg * std::numbers::pi / 180.0) /
           p.wheelbase_m;
}

double dutyForSpeed(double speed_mps, const VehicleParams& p) {
    if (speed_mps == 0.0 || p.speed_at_full_duty_mps <= 0.0) return 0.0;
    const double mag = p.duty_deadband +
                       (1.0 - p.duty_deadband) * std::abs(speed_mps) / p.speed_at_full_duty_mps;
    return std::copysign(std::min(mag, p.max_duty), speed_mps);
}

}  // namespace snomote::control
