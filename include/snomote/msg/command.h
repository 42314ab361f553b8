#pragma once
// The drive command the controller produces and the actuate stage writes.

namespace snomote::msg {

struct DriveCommand {
    double speed_mps = 0.0;     // signed, forward positive
    double yaw_rate_rps = 0.0;  // counter-clockwise positive
    double steering_deg = 0.0;  // front ski angle, left positive
    double motor_duty = 0.0;    // -1..1 (reverse..forward), 0 = coast
    bool brake = false;
};

}  // namespace snomote::msg
