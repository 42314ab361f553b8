// Goal pursuit behaviour (thesis 3.3.1, equation 26).
#include <algorithm>
#include <cmath>
#include <numbers>

#include "snomote/control/behaviours.h"

namespace snomote::control {

void GoalPursuit::vote(const Pose2D& pose, double goal_east_m, double goal_north_m,
                       const Arbiter& arbiter, Votes& out) {
    const double bearing = std::atan2(goal_north_m - pose.north_m, goal_east_m - pose.east_m);
    error_rad_ = std::remainder(bearing - pose.yaw_rad, 2.0 * std::numbers::pi);
    desired_rps_ = std::clamp(params_.gain_per_s * error_rad_, -arbiter.maxYawRate(),
                              arbiter.maxYawRate());
    const double sigma_rps = std::sqrt(params_.vote_variance) * arbiter.maxYawRate();
    const double inv2s2 = 1.0 / (2.0 * sigma_rps * sigma_rps);
    for (int i = 0; i < arbiter.candidates(); ++i) {
        const double d = arbiter.yawRate(i) - desired_rps_;
        out.value[static_cast<size_t>(i)] = static_cast<float>(std::exp(-d * d * inv2s2));
        out.veto[static_cast<size_t>(i)] = 0;
    }
}

}  // namespace snomote::control
