#include "snomote/web/snapshot.h"

namespace snomote::web {
namespace {

template <typename T>
void copyVector(const std::vector<T>& from, std::vector<T>& to) {
    to.assign(from.begin(), from.end());  // within capacity: no allocation
}

void copyMat(const cv::Mat& from, cv::Mat& to) {
    if (from.empty()) {
        to.release();  // "none" (rare: a camera that stops delivering)
        return;
    }
    from.copyTo(to);  // same size and type: no allocation
}

}  // namespace

void Snapshot::reserve(size_t track_points, int image_width, size_t candidates, size_t arc_points) {
    track.reserve(track_points);
    route_enu.reserve(kMaxRoute);
    vision.horizon_row.reserve(static_cast<size_t>(image_width > 0 ? image_width : 0));
    vision.votes.reserve(candidates);
    vision.candidate_yaw_rps.reserve(candidates);
    vision.arc_px.reserve(arc_points);
}

void Snapshot::copyInto(Snapshot& out) const {
    out.seq = seq;
    out.mono_ns = mono_ns;
    out.start_ns = start_ns;
    out.wall_ns = wall_ns;
    out.ticks = ticks;
    out.ticks_skipped = ticks_skipped;
    out.load_pct = load_pct;
    out.state = state;
    out.state_since_ns = state_since_ns;
    out.target_index = target_index;
    out.route_size = route_size;
    out.distance_to_target_m = distance_to_target_m;
    copyVector(route_enu, out.route_enu);
    out.goal_lat_deg = goal_lat_deg;
    out.goal_lon_deg = goal_lon_deg;
    out.pose_valid = pose_valid;
    out.east_m = east_m;
    out.north_m = north_m;
    out.up_m = up_m;
    out.sigma_east_m = sigma_east_m;
    out.sigma_north_m = sigma_north_m;
    out.sigma_up_m = sigma_up_m;
    out.yaw_deg = yaw_deg;
    out.sigma_yaw_deg = sigma_yaw_deg;
    out.lat_deg = lat_deg;
    out.lon_deg = lon_deg;
    out.alt_m = alt_m;
    out.base_lat_deg = base_lat_deg;
    out.base_lon_deg = base_lon_deg;
    out.gps_present = gps_present;
    out.gps_has_fix = gps_has_fix;
    out.gps_lost = gps_lost;
    out.gps_mode = gps_mode;
    out.gps_satellites = gps_satellites;
    out.gps_hdop = gps_hdop;
    out.gps_age_s = gps_age_s;
    out.gps_lat_deg = gps_lat_deg;
    out.gps_lon_deg = gps_lon_deg;
    out.gps_fixes = gps_fixes;
    out.weather_valid = weather_valid;
    out.weather_age_s = weather_age_s;
    out.temperature_c = temperature_c;
    out.humidity_pct = humidity_pct;
    out.pressure_kpa = pressure_kpa;
    out.battery_v = battery_v;
    for (int i = 0; i < 3; ++i) out.accel_g[i] = accel_g[i];
    out.weather_flags = weather_flags;
    out.failsafe_active = failsafe_active;
    out.failsafe_active_count = failsafe_active_count;
    out.failsafe_reaction = failsafe_reaction;
    out.estop_pressed = estop_pressed;
    out.watchdog_trips = watchdog_trips;
    out.speed_mps = speed_mps;
    out.yaw_rate_rps = yaw_rate_rps;
    out.motor_duty = motor_duty;
    out.steering_deg = steering_deg;
    out.stages = stages;
    out.stage_count = stage_count;
    copyVector(track, out.track);
    out.last_command = last_command;

    const VisionSnapshot& v = vision;
    VisionSnapshot& o = out.vision;
    copyMat(v.gray, o.gray);
    o.frame_time_ns = v.frame_time_ns;
    o.frame_index = v.frame_index;
    copyVector(v.horizon_row, o.horizon_row);
    copyMat(v.slope_deg, o.slope_deg);
    copyMat(v.slope_confidence, o.slope_confidence);
    o.slope_origin_x_px = v.slope_origin_x_px;
    o.slope_origin_y_px = v.slope_origin_y_px;
    o.slope_cell_x_px = v.slope_cell_x_px;
    o.slope_cell_y_px = v.slope_cell_y_px;
    copyVector(v.votes, o.votes);
    copyVector(v.candidate_yaw_rps, o.candidate_yaw_rps);
    o.has_choice = v.has_choice;
    o.chosen_yaw_rps = v.chosen_yaw_rps;
    copyVector(v.arc_px, o.arc_px);
}

}  // namespace snomote::web
