#pragma once
// The mission state machine (issue: mission, science log and operator's view).
//
//   idle --arm--> armed --(position known)--> driving --(goal reached)--> arrived
//                   ^                           |  ^
//                   |                 hold/failsafe  resume/cleared
//                   |                           v  |
//                   +--------- disarm ------- holding
//   any state --fault--> fault (only disarm leaves it, back to idle)
//
// A pure class: the daemon feeds it the position estimate, failsafe verdicts and operator
// commands each tick, and it says which waypoint to steer for and whether motion is allowed.
// Every state change is logged with its cause.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace snomote::core {
struct Config;
}

namespace snomote::mission {

enum class State { Idle, Armed, Driving, Holding, Arrived, Fault };
const char* stateName(State s);

struct Waypoint {
    double lat_deg = 0.0;
    double lon_deg = 0.0;
    double alt_m = 0.0;
};

// Parses mission.waypoints ("lat,lon; lat,lon"); false with a message on a bad entry.
bool parseWaypoints(const std::string& text, std::vector<Waypoint>& out, std::string& error);

// Inputs of one tick.
struct MissionInput {
    int64_t now_ns = 0;
    bool position_valid = false;
    Eigen::Vector3d position_enu_m = Eigen::Vector3d::Zero();
    bool failsafe_hold = false;   // a failsafe wants the rover stopped for now
    bool failsafe_fault = false;  // a failsafe wants the mission aborted (e.g. e-stop)
    const char* failsafe_cause = "";
};

class Mission {
public:
    // `route_enu_m`: the waypoints then the goal, in the local ENU frame.
    Mission(std::vector<Eigen::Vector3d> route_enu_m, double arrival_radius_m);

    // Operator commands; each returns false (and changes nothing) when not allowed now.
    bool arm(const char* cause);
    bool disarm(const char* cause);
    bool hold(const char* cause);
    bool resume(const char* cause);
    // Replaces the remaining route with a single goal (operator "set goal").
    void setGoal(const Eigen::Vector3d& goal_enu_m, const char* cause);

    // Hot path: advances the state machine. Never allocates.
    void update(const MissionInput& in);

    State state() const { return state_; }
    int64_t stateSinceNs() const { return state_since_ns_; }
    // True only while driving: the controller may command motion.
    bool motionAllowed() const { return state_ == State::Driving; }
    size_t targetIndex() const { return target_; }
    size_t routeSize() const { return route_.size(); }
    const Eigen::Vector3d& target() const { return route_[target_]; }
    const Eigen::Vector3d& goal() const { return route_.back(); }
    // The waypoints then the goal (ENU, m).
    const std::vector<Eigen::Vector3d>& route() const { return route_; }
    double distanceToTargetM() const { return distance_m_; }
    void setArrivalRadius(double r_m) { arrival_radius_m_ = r_m; }
    uint64_t transitions() const { return transitions_; }

private:
    void enter(State s, const char* cause);

    std::vector<Eigen::Vector3d> route_;
    double arrival_radius_m_;
    State state_ = State::Idle;
    int64_t now_ns_ = 0;
    int64_t state_since_ns_ = 0;
    size_t target_ = 0;
    double distance_m_ = 0.0;
    bool operator_hold_ = false;
    uint64_t transitions_ = 0;
};

}  // namespace snomote::mission
