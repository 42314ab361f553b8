// The control stage: DAMN arbitration, speed policy and vehicle mapping (thesis 3.3).
#include <algorithm>
#include <cmath>
#include <numbers>

#include "snomote/control/controller.h"
#include "snomote/core/config.h"

namespace snomote::control {

CameraGeometry cameraGeometryFromConfig(const core::Config& cfg) {
    CameraGeometry cam;
    cam.width = static_cast<int>(cfg.slam.camera_width_px);
    cam.height = static_cast<int>(cfg.slam.camera_height_px);
    cam.fx = cfg.slam.camera_fx_px;
    cam.fy = cfg.slam.camera_fy_px;
    cam.cx = cfg.slam.camera_cx_px;
    cam.cy = cfg.slam.camera_cy_px;
    cam.height_m = cfg.slam.camera_up_m;
    cam.forward_m = cfg.slam.camera_forward_m;
    cam.tilt_down_deg = cfg.slam.camera_pitch_down_deg;
    return cam;
}

ControllerParams controllerParamsFromConfig(const core::Config& cfg) {
    const auto& c = cfg.control;
    ControllerParams p;
    p.candidates = static_cast<int>(c.candidates);
    p.max_yaw_rate_rps = c.max_yaw_rate_dps * std::numbers::pi / 180.0;
    p.cruise_speed_mps = c.cruise_speed_mps;
    p.min_speed_mps = c.min_speed_mps;
    p.full_speed_vote = c.full_speed_vote;
    p.slow_roll_deg = c.slow_roll_deg;
    p.goal_weight = c.goal_weight;
    p.slope_weight = c.slope_weight;
    p.smoothing_sigma_candidates = c.smoothing_sigma_candidates;
    p.goal_radius_m = c.goal_radius_m;
    p.goal_patience_m = c.goal_patience_m;
    p.goal_patience_free_frac = c.goal_patience_free_frac;
    p.horizon_to_goal = c.horizon_to_goal;
    p.goal.gain_per_s = c.goal_gain_per_s;
    p.goal.vote_variance = c.goal_vote_variance;
    p.slope.model = c.slope_model == "plane" ? SlopeModel::Plane : SlopeModel::ArcPixels;
    p.slope.plane_range_m = c.plane_range_m;
    p.slope.heading_horizon_s = c.heading_horizon_s;
    p.slope.pitch_weight = c.pitch_weight;
    p.slope.speed_mps = c.cruise_speed_mps;
    p.slope.arc_time_min_s = c.arc_time_min_s;
    p.slope.arc_time_max_s = c.arc_time_max_s;
    p.slope.roll_max_deg = c.roll_max_deg;
    p.slope.roll_free_deg = c.roll_free_deg;
    p.slope.veto_roll_deg = c.veto_roll_deg;
    p.slope.veto_pitch_deg = c.veto_pitch_deg;
    p.slope.veto_length_m = c.veto_length_m;
    p.slope.min_confidence = c.min_confidence;
    p.vehicle.wheelbase_m = c.wheelbase_m;
    p.vehicle.max_steering_deg = c.max_steering_deg;
    p.vehicle.speed_at_full_duty_mps = c.speed_at_full_duty_mps;
    p.vehicle.duty_deadband = c.duty_deadband;
    p.vehicle.max_duty = c.max_duty;
    return p;
}

bool Controller::init(const CameraGeometry& camera, const ControllerParams& params) {
    params_ = params;
    if (!arbiter_.init(params.candidates, params.max_yaw_rate_rps)) return false;
    goalId_ = arbiter_.addBehaviour(params.goal_weight);
    slopeId_ = arbiter_.addBehaviour(params.slope_weight);
    arbiter_.setSmoothing(params.smoothing_sigma_candidates);
    goal_.setParams(params.goal);
    if (!slope_.init(camera, arbiter_, params.slope)) return false;
    reached_ = false;
    tracking_ = false;
    excess_m_ = 0.0;
    return true;
}

void Controller::setTuning(const ControllerParams& p) {
    params_.cruise_speed_mps = p.cruise_speed_mps;
    params_.min_speed_mps = p.min_speed_mps;
    params_.full_speed_vote = p.full_speed_vote;
    params_.slow_roll_deg = p.slow_roll_deg;
    params_.goal_weight = p.goal_weight;
    params_.slope_weight = p.slope_weight;
    params_.smoothing_sigma_candidates = p.smoothing_sigma_candidates;
    params_.goal_radius_m = p.goal_radius_m;
    params_.goal_patience_m = p.goal_patience_m;
    params_.goal_patience_free_frac = p.goal_patience_free_frac;
    params_.horizon_to_goal = p.horizon_to_goal;
    params_.goal = p.goal;
    params_.vehicle.speed_at_full_duty_mps = p.vehicle.speed_at_full_duty_mps;
    params_.vehicle.duty_deadband = p.vehicle.duty_deadband;
    params_.vehicle.max_duty = p.vehicle.max_duty;
    arbiter_.setWeight(goalId_, p.goal_weight);
    arbiter_.setWeight(slopeId_, p.slope_weight);
    arbiter_.setSmoothing(p.smoothing_sigma_candidates);
    goal_.setParams(p.goal);
    slope_.setTuning(p.slope);
}

bool Controller::step(const Pose2D& pose, double goal_east_m, double goal_north_m,
                      const slope::SlopeGrid* grid, double slope_offset_deg,
                      msg::DriveCommand& out) {
    out = msg::DriveCommand{};
    predicted_roll_deg_ = 0.0;
    const double dist = std::hypot(goal_east_m - pose.east_m, goal_north_m - pose.north_m);
    if (dist <= params_.goal_radius_m) {
        reached_ = true;
        tracking_ = false;
        excess_m_ = 0.0;
        decision_ = Decision{};
        out.brake = true;
        return false;
    }
    reached_ = false;
    // Circling guard: whatever slope avoidance prefers, every metre driven without getting
    // closer makes the goal weigh more, so goal pursuit wins eventually.
    if (!tracking_ || goal_east_m != goalE_ || goal_north_m != goalN_) {
        tracking_ = true;
        goalE_ = goal_east_m;
        goalN_ = goal_north_m;
        travelled_m_ = 0.0;
        start_dist_m_ = dist;
    } else {
        travelled_m_ += std::hypot(pose.east_m - lastE_, pose.north_m - lastN_);
    }
    lastE_ = pose.east_m;
    lastN_ = pose.north_m;
    excess_m_ = std::max(0.0, travelled_m_ - (start_dist_m_ - dist));
    // Detours within the budget are slope avoidance's to choose; beyond it, patience runs out.
    const double over = std::max(0.0, excess_m_ - params_.goal_patience_free_frac * start_dist_m_);
    const double boost = params_.goal_patience_m > 0.0 ? 1.0 + over / params_.goal_patience_m : 1.0;
    arbiter_.setWeight(goalId_, params_.goal_weight * boost);
    goal_.vote(pose, goal_east_m, goal_north_m, arbiter_, arbiter_.votes(goalId_));
    Votes& sv = arbiter_.votes(slopeId_);
    if (grid) {
        slope_.setDistanceLeftM(params_.horizon_to_goal ? std::max(0.0, dist - params_.goal_radius_m) : -1.0);
        slope_.vote(*grid, slope_offset_deg, sv);
    } else {
        sv.reset(1.0f);  // no information: every candidate equally good
    }
    decision_ = arbiter_.arbitrate();
    if (grid) predicted_roll_deg_ = std::max(0.0f, slope_.maxRollDeg(decision_.index));
    if (decision_.all_vetoed) {
        // Standing still on a slope is no safer than leaving it, and a rover that stops for
        // good never gets anywhere: creep along the least bad arc at the minimum speed.
        const double creep = params_.min_speed_mps;
        const SteeringResult st = steeringForYawRate(creep, decision_.yaw_rate_rps, params_.vehicle);
        out.speed_mps = creep;
        out.yaw_rate_rps = st.yaw_rate_rps;
        out.steering_deg = st.steering_deg;
        out.motor_duty = dutyForSpeed(creep, params_.vehicle);
        return creep > 0.0;
    }

    // Speed: full when the winner is clear and the arc is gentle, down to min_speed otherwise.
    const double fVote = std::clamp(decision_.vote / params_.full_speed_vote, 0.0, 1.0);
    const double rollSpan = std::max(1e-6, params_.slope.veto_roll_deg - params_.slow_roll_deg);
    const double fRoll =
        std::clamp(1.0 - (predicted_roll_deg_ - params_.slow_roll_deg) / rollSpan, 0.0, 1.0);
    // Near the goal the turning circle at the maximum yaw rate (radius v / w_max) must fit
    // inside the remaining distance, or a rover arriving at an angle orbits the goal for ever
    // (3.05 m at 0.8 m/s and 15 deg/s, against a 3 m goal radius): v <= w_max dist / 2.
    const double approach = params_.max_yaw_rate_rps * dist / 2.0;
    const double speed =
        std::max(params_.min_speed_mps,
                 std::min(approach, params_.cruise_speed_mps * std::min(fVote, fRoll)));
    const SteeringResult st = steeringForYawRate(speed, decision_.yaw_rate_rps, params_.vehicle);
    out.speed_mps = speed;
    out.yaw_rate_rps = st.yaw_rate_rps;
    out.steering_deg = st.steering_deg;
    out.motor_duty = dutyForSpeed(speed, params_.vehicle);
    out.brake = false;
    return true;
}

}  // namespace snomote::control
