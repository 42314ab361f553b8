#include "status_json.h"

#include <cmath>
#include <ctime>

#include <nlohmann/json.hpp>

namespace snomote::web {
namespace {

using nlohmann::json;

// Rounds to `decimals` so the documents stay short and stable to read (the GPS is good to
// metres, the stage timings to microseconds). Non-finite values become null.
json num(double v, int decimals) {
    if (!std::isfinite(v)) return nullptr;
    const double scale = std::pow(10.0, decimals);
    return std::round(v * scale) / scale;
}

}  // namespace

std::string isoUtc(int64_t wall_ns) {
    const time_t secs = static_cast<time_t>(wall_ns / 1'000'000'000);
    const int ms = static_cast<int>((wall_ns / 1'000'000) % 1000);
    tm t{};
    gmtime_r(&secs, &t);
    char buf[64];
    std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", t.tm_year + 1900,
                  t.tm_mon + 1, t.tm_mday, t.tm_hour, t.tm_min, t.tm_sec, ms);
    return buf;
}

std::string statusJson(const Snapshot& s, const StatusInfo& info, const RequestCounters& c) {
    json j;
    j["version"] = info.version;
    j["seq"] = s.seq;
    j["published"] = info.have_snapshot;
    j["time"] = {{"loop_s", num(static_cast<double>(s.mono_ns - s.start_ns) * 1e-9, 3)},
                 {"utc", s.wall_ns > 0 ? json(isoUtc(s.wall_ns)) : json(nullptr)}};
    j["loop"] = {
        {"ticks", s.ticks}, {"ticks_skipped", s.ticks_skipped}, {"load_pct", num(s.load_pct, 2)}};
    j["mission"] = {
        {"state", s.state},
        {"in_state_s", num(static_cast<double>(s.mono_ns - s.state_since_ns) * 1e-9, 1)},
        {"target_index", s.target_index},
        {"route_size", s.route_size},
        {"distance_to_target_m", num(s.distance_to_target_m, 2)},
        {"goal", {{"lat_deg", num(s.goal_lat_deg, 7)}, {"lon_deg", num(s.goal_lon_deg, 7)}}}};
    j["pose"] = {
        {"valid", s.pose_valid},
        {"enu_m",
         {{"east", num(s.east_m, 2)}, {"north", num(s.north_m, 2)}, {"up", num(s.up_m, 2)}}},
        {"sigma_m",
         {{"east", num(s.sigma_east_m, 2)},
          {"north", num(s.sigma_north_m, 2)},
          {"up", num(s.sigma_up_m, 2)}}},
        {"yaw_deg", num(s.yaw_deg, 1)},
        {"sigma_yaw_deg", num(s.sigma_yaw_deg, 1)},
        {"lat_deg", num(s.lat_deg, 7)},
        {"lon_deg", num(s.lon_deg, 7)},
        {"alt_m", num(s.alt_m, 1)},
        {"base", {{"lat_deg", num(s.base_lat_deg, 7)}, {"lon_deg", num(s.base_lon_deg, 7)}}}};
    j["gps"] = {{"present", s.gps_present},
                {"has_fix", s.gps_has_fix},
                {"lost", s.gps_lost},
                {"mode", s.gps_mode},
                {"satellites", s.gps_satellites},
                {"hdop", num(s.gps_hdop, 2)},
                {"age_s", s.gps_has_fix ? num(s.gps_age_s, 2) : json(nullptr)},
                {"lat_deg", num(s.gps_lat_deg, 7)},
                {"lon_deg", num(s.gps_lon_deg, 7)},
                {"fixes", s.gps_fixes}};
    j["weather"] = {{"valid", s.weather_valid},
                    {"age_s", s.weather_valid ? num(s.weather_age_s, 2) : json(nullptr)},
                    {"temperature_c", num(s.temperature_c, 2)},
                    {"humidity_pct", num(s.humidity_pct, 1)},
                    {"pressure_kpa", num(s.pressure_kpa, 3)},
                    {"battery_v", num(s.battery_v, 2)},
                    {"accel_g", {num(s.accel_g[0], 3), num(s.accel_g[1], 3), num(s.accel_g[2], 3)}},
                    {"out_of_range_flags", s.weather_flags}};
    json causes = json::array();
    for (size_t i = 0; i < s.failsafe_active_count && i < s.failsafe_active.size(); ++i)
        causes.push_back(s.failsafe_active[i]);
    j["failsafe"] = {{"active", causes},
                     {"reaction", s.failsafe_reaction},
                     {"estop_pressed", s.estop_pressed},
                     {"watchdog_trips", s.watchdog_trips}};
    j["drive"] = {{"speed_mps", num(s.speed_mps, 3)},
                  {"yaw_rate_rps", num(s.yaw_rate_rps, 4)},
                  {"motor_duty", num(s.motor_duty, 3)},
                  {"steering_deg", num(s.steering_deg, 2)}};
    json stages = json::array();
    for (size_t i = 0; i < s.stage_count && i < s.stages.size(); ++i) {
        const StageTiming& t = s.stages[i];
        stages.push_back({{"name", t.name.data()},
                          {"rate_divisor", t.rate_divisor},
                          {"budget_us", t.budget_us},
                          {"runs", t.runs},
                          {"overruns", t.overruns},
                          {"skips", t.skips},
                          {"mean_us", num(t.mean_us, 1)},
                          {"p99_us", num(t.p99_us, 1)},
                          {"max_us", num(t.max_us, 1)},
                          {"lifetime_max_us", num(t.lifetime_max_us, 1)}});
    }
    j["stages"] = stages;
    const VisionSnapshot& v = s.vision;
    j["camera"] = {{"present", !v.gray.empty()},
                   {"frame_index", v.frame_index},
                   {"width", v.gray.cols},
                   {"height", v.gray.rows},
                   {"horizon", !v.horizon_row.empty()},
                   {"slope_map", !v.slope_deg.empty()},
                   {"candidates", v.votes.size()},
                   {"chosen_yaw_rps", v.has_choice ? num(v.chosen_yaw_rps, 4) : json(nullptr)}};
    j["last_command"] = {{"id", s.last_command.id},
                         {"kind", s.last_command.kind},
                         {"accepted", s.last_command.accepted},
                         {"reason", s.last_command.reason}};
    j["config"] = {
        {"path", info.config_path},
        {"loaded_utc",
         info.config_load_time_ns > 0 ? json(isoUtc(info.config_load_time_ns)) : json(nullptr)}};
    j["web"] = {{"commands_enabled", info.commands_enabled},
                {"requests", c.requests},
                {"ok", c.ok},
                {"not_found", c.not_found},
                {"auth_refused", c.auth_refused},
                {"host_refused", c.host_refused},
                {"too_large", c.too_large},
                {"rate_limited", c.rate_limited},
                {"bad_request", c.bad_request},
                {"unavailable", c.unavailable},
                {"commands_queued", c.commands_queued},
                {"streams_opened", c.streams_opened},
                {"streams_active", c.streams_active},
                {"frames_encoded", c.frames_encoded},
                {"publishes", c.publishes},
                {"publishes_skipped", c.publishes_skipped}};
    return j.dump();
}

std::string trackJson(const Snapshot& s) {
    json track = json::array();
    for (const TrackPoint& p : s.track) track.push_back({num(p.east_m, 2), num(p.north_m, 2)});
    json route = json::array();
    for (const TrackPoint& p : s.route_enu) route.push_back({num(p.east_m, 2), num(p.north_m, 2)});
    json j;
    j["seq"] = s.seq;
    j["frame"] = "ENU metres from the base camp";
    j["base"] = {{"lat_deg", num(s.base_lat_deg, 7)}, {"lon_deg", num(s.base_lon_deg, 7)}};
    j["route"] = route;
    j["target_index"] = s.target_index;
    j["track"] = track;
    j["pose"] = s.pose_valid
                    ? json{{"east", num(s.east_m, 2)},
                           {"north", num(s.north_m, 2)},
                           {"yaw_deg", num(s.yaw_deg, 1)},
                           {"sigma_m", num(std::hypot(s.sigma_east_m, s.sigma_north_m), 2)}}
                    : json(nullptr);
    return j.dump();
}

}  // namespace snomote::web
