#pragma once
// The control stage: goal pursuit and slope avoidance voting in a DAMN arbiter, the speed
// policy, and the vehicle mapping to a DriveCommand (thesis 3.3).

#include "snomote/control/arbiter.h"
#include "snomote/control/behaviours.h"
#include "snomote/control/camera_geometry.h"
#include "snomote/control/vehicle.h"
#include "snomote/msg/command.h"

namespace snomote::core {
struct Config;
}

namespace snomote::control {

struct ControllerParams {
    int candidates = 21;
    double max_yaw_rate_rps = 0.2618;  // 15 deg/s
    double cruise_speed_mps = 1.0;
    double min_speed_mps = 0.3;
    double full_speed_vote = 0.6;
    double slow_roll_deg = 10.0;
    double goal_weight = 1.0;
    double slope_weight = 1.0;
    double smoothing_sigma_candidates = 1.0;
    double goal_radius_m = 3.0;
    // The guard against circling: goal pursuit's weight is goal_weight * (1 + excess /
    // goal_patience_m), excess the distance driven beyond the progress made towards the goal
    // since it was set (0 = off, the thesis' fixed weight).
    double goal_patience_m = 0.0;
    // The excess counted by the guard starts only beyond this fraction of the distance to the
    // goal when it was set (a detour budget: 0.5 = half the straight line); 0 = from the start.
    double goal_patience_free_frac = 0.0;
    // Slope avoidance predicts roll only over the distance left to the goal's radius
    // (SlopeAvoidance::setDistanceLeftM); false = always the full horizon.
    bool horizon_to_goal = true;
    GoalPursuitParams goal;
    SlopeAvoidanceParams slope;
    VehicleParams vehicle;
};
ControllerParams controllerParamsFromConfig(const core::Config& cfg);
// The rover's camera as the controller projects arcs into it: the [slam] camera keys.
CameraGeometry cameraGeometryFromConfig(const core::Config& cfg);

class Controller {
public:
    // Builds the arbiter and precomputes the slope arcs. Allocates; start-up only.
    bool init(const CameraGeometry& camera, const ControllerParams& params);
    // Applies the reloadable keys (weights, smoothing, speeds, goal and slope tuning).
    void setTuning(const ControllerParams& params);

    // One control tick. `grid` may be null (no slope information: goal pursuit alone, the
    // thesis' "direct" runs). slope_offset_deg: see SlopeAvoidance::vote. Fills `out`; at the
    // goal (within goal_radius_m) it commands a stop with the brake on; when every candidate
    // is vetoed it creeps along the least bad one at min_speed_mps (a stop if that is 0).
    // Hot path, no allocation. Returns true while driving.
    bool step(const Pose2D& pose, double goal_east_m, double goal_north_m,
              const slope::SlopeGrid* grid, double slope_offset_deg, msg::DriveCommand& out);

    // The chassis pitch from an inclinometer (nose down positive) for the plane slope model
    // (SlopeAvoidance::setChassisPitch); without a call the model uses the slope map alone.
    void setChassisPitch(double pitch_deg, bool valid) { slope_.setChassisPitch(pitch_deg, valid); }
    // How old the slope grid of the next step() is (now minus SlopeGrid::frame_ns, s; the
    // daemon's slope map runs at slope.rate_hz, below the camera's rate), for the operator and
    // the benches; negative = no grid. step() steers by the grid as it is.
    void setSlopeAgeS(double age_s) { slope_age_s_ = age_s; }
    double slopeAgeS() const { return slope_age_s_; }
    const Decision& decision() const { return decision_; }
    bool reached() const { return reached_; }
    // Predicted maximum |roll| on the chosen candidate (0 without slope information).
    double predictedRollDeg() const { return predicted_roll_deg_; }
    // Distance driven beyond the progress made towards the current goal, metres.
    double excessPathM() const { return excess_m_; }
    Arbiter& arbiter() { return arbiter_; }
    const Arbiter& arbiter() const { return arbiter_; }
    const GoalPursuit& goal() const { return goal_; }
    const SlopeAvoidance& slopeAvoidance() const { return slope_; }
    const ControllerParams& params() const { return params_; }

private:
    ControllerParams params_;
    Arbiter arbiter_;
    GoalPursuit goal_;
    SlopeAvoidance slope_;
    int goalId_ = -1;
    int slopeId_ = -1;
    Decision decision_;
    bool reached_ = false;
    double predicted_roll_deg_ = 0.0;
    double slope_age_s_ = -1.0;
    // The circling guard's track of the current goal.
    bool tracking_ = false;
    double goalE_ = 0.0, goalN_ = 0.0, lastE_ = 0.0, lastN_ = 0.0;
    double travelled_m_ = 0.0, start_dist_m_ = 0.0, excess_m_ = 0.0;
};

}  // namespace snomote::control
