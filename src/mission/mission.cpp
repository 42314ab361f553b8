#include "snomote/mission/mission.h"

#include <cstdio>
#include <cstdlib>

#include "snomote/core/log.h"

namespace snomote::mission {
namespace {
constexpr const char* kLog = "mission";
}

const char* stateName(State s) {
    switch (s) {
        case State::Idle: return "idle";
        case State::Armed: return "armed";
        case State::Driving: return "driving";
        case State::Holding: return "holding";
        case State::Arrived: return "arrived";
        case State::Fault: return "fault";
    }
    return "?";
}

bool parseWaypoints(const std::string& text, std::vector<Waypoint>& out, std::string& error) {
    out.clear();
    size_t start = 0;
    int index = 0;
    while (start < text.size()) {
        size_t end = text.find(';', start);
        if (end == std::string::npos) end = text.size();
        const std::string item = text.substr(start, end - start);
        start = end + 1;
        if (item.find_first_not_of(" \t") == std::string::npos) continue;
        ++index;
        Waypoint w;
        char* p = nullptr;
        w.lat_deg = std::strtod(item.c_str(), &p);
        const bool comma = p && *p == ',';
        char* q = nullptr;
        if (comma) w.lon_deg = std::strtod(p + 1, &q);
        const bool tail_ok = q && std::string(q).find_first_not_of(" \t") == std::string::npos;
        if (!comma || !tail_ok || q == p + 1 || w.lat_deg < -90 || w.lat_deg > 90 ||
            w.lon_deg < -180 || w.lon_deg > 180) {
            error = "waypoint " + std::to_string(index) + " '" + item +
                    "' is not 'lat,lon' in degrees";
            return false;
        }
        out.push_back(w);
    }
    return true;
}

Mission::Mission(std::vector<Eigen::Vector3d> route_enu_m, double arrival_radius_m)
    : route_(std::move(route_enu_m)), arrival_radius_m_(arrival_radius_m) {
    if (route_.empty()) route_.push_back(Eigen::Vector3d::Zero());  // nowhere to go: home
}

void Mission::enter(State s, const char* cause) {
    if (s == state_) return;
    SNOMOTE_INFO(kLog, "%s -> %s: %s", stateName(state_), stateName(s), cause);
    state_ = s;
    state_since_ns_ = now_ns_;
    ++transitions_;
}

bool Mission::arm(const char* cause) {
    if (state_ != State::Idle) return false;
    enter(State::Armed, cause);
    return true;
}

bool Mission::disarm(const char* cause) {
    if (state_ == State::Idle) return false;
    operator_hold_ = false;
    enter(State::Idle, cause);
    return true;
}

bool Mission::hold(const char* cause) {
    if (state_ != State::Driving && state_ != State::Armed && state_ != State::Holding)
        return false;
    operator_hold_ = true;
    if (state_ == State::Driving) enter(State::Holding, cause);
    return true;
}

bool Mission::resume(const char* cause) {
    if (!operator_hold_) return false;
    operator_hold_ = false;
    SNOMOTE_INFO(kLog, "operator hold released: %s", cause);
    return true;
}

void Mission::setGoal(const Eigen::Vector3d& goal_enu_m, const char* cause) {
    route_.assign(1, goal_enu_m);
    target_ = 0;
    SNOMOTE_INFO(kLog, "new goal (%.1f, %.1f) m ENU: %s", goal_enu_m.x(), goal_enu_m.y(), cause);
    if (state_ == State::Arrived) enter(State::Armed, "new goal after arrival");
}

void Mission::update(const MissionInput& in) {
    now_ns_ = in.now_ns;
    if (in.position_valid)
        distance_m_ = (route_[target_] - in.position_enu_m).head<2>().norm();
    if (in.failsafe_fault && state_ != State::Idle && state_ != State::Fault) {
        enter(State::Fault, in.failsafe_cause);
        return;
    }
    switch (state_) {
        case State::Idle:
        case State::Fault:
        case State::Arrived: return;
        case State::Armed:
            if (!in.position_valid || in.failsafe_hold || operator_hold_) return;
            enter(State::Driving, "armed with a position estimate");
            break;
        case State::Driving:
            if (operator_hold_) {
                enter(State::Holding, "operator hold");
                return;
            }
            if (in.failsafe_hold || !in.position_valid) {
                enter(State::Holding, in.position_valid ? in.failsafe_cause : "position lost");
                return;
            }
            break;
        case State::Holding:
            if (!operator_hold_ && !in.failsafe_hold && in.position_valid)
                enter(State::Driving, "hold cleared");
            return;
    }
    // Driving: advance along the route.
    while (distance_m_ <= arrival_radius_m_) {
        if (target_ + 1 >= route_.size()) {
            enter(State::Arrived, "goal reached");
            return;
        }
        ++target_;
        SNOMOTE_INFO(kLog, "waypoint %zu of %zu reached", target_, route_.size() - 1);
        distance_m_ = (route_[target_] - in.position_enu_m).head<2>().norm();
    }
}

}  // namespace snomote::mission
