#pragma once
// What the loop shows the operator: one snapshot of the daemon's state, filled by the loop
// and read by the web server's threads (src/web/README.md).
//
// Every buffer is reserved once (reserve()) so that filling and copying a snapshot on the loop
// thread allocates nothing: vectors are assigned within their capacity, cv::Mats are copied
// into matrices of the same size and type. A Snapshot is not copyable (a cv::Mat copy would
// share pixels between threads); copyInto() makes the deep copy.

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

namespace snomote::web {

// The camera frame and what the vision and control stages made of it. Empty `gray` = no
// camera (the page says so). Every field other than gray may be empty on its own.
struct VisionSnapshot {
    cv::Mat gray;                      // CV_8U, the frame the stages saw
    int64_t frame_time_ns = 0;         // monotonic capture time
    uint64_t frame_index = 0;          // counts frames, to tell a new one from the last
    std::vector<int16_t> horizon_row;  // per image column: horizon row, -1 = none found
    // Slope map (thesis 3.2.3): slope_deg and slope_confidence are CV_32F grids of the same
    // size; cell (r, c) is centred on pixel (slope_origin_x_px + c * slope_cell_x_px,
    // slope_origin_y_px + r * slope_cell_y_px). Confidence in [0, 1].
    cv::Mat slope_deg;
    cv::Mat slope_confidence;
    float slope_origin_x_px = 0.0f, slope_origin_y_px = 0.0f;
    float slope_cell_x_px = 0.0f, slope_cell_y_px = 0.0f;
    // DAMN arbiter (thesis 3.3): the combined vote of every candidate yaw rate.
    std::vector<float> votes;              // [0, 1], one per candidate
    std::vector<float> candidate_yaw_rps;  // same length, counter-clockwise positive
    bool has_choice = false;
    float chosen_yaw_rps = 0.0f;
    std::vector<cv::Point2f> arc_px;  // the chosen arc projected into the image (u right, v down)
};

// One row of core::Scheduler's statistics.
struct StageTiming {
    std::array<char, 24> name{};  // NUL-terminated (truncated)
    uint32_t budget_us = 0;
    uint32_t rate_divisor = 1;
    uint64_t runs = 0, overruns = 0, skips = 0;
    float mean_us = 0.0f, p99_us = 0.0f, max_us = 0.0f, lifetime_max_us = 0.0f;
};

struct TrackPoint {
    float east_m = 0.0f;
    float north_m = 0.0f;
};

// The last operator command the loop handled.
struct CommandResult {
    uint64_t id = 0;        // 0 = none yet
    const char* kind = "";  // static strings: command kind, and the loop's verdict
    bool accepted = false;
    const char* reason = "";
};

struct Snapshot {
    static constexpr size_t kMaxStages = 32;
    static constexpr size_t kMaxRoute = 64;

    Snapshot() = default;
    Snapshot(const Snapshot&) = delete;
    Snapshot& operator=(const Snapshot&) = delete;

    // Reserves every buffer (start-up): track points, route, image columns, vote candidates.
    void reserve(size_t track_points, int image_width, size_t candidates, size_t arc_points);
    // Deep copy into `out`; allocates only where `out` is smaller than this (never after
    // out.reserve() with the same figures and a frame of the same size).
    void copyInto(Snapshot& out) const;

    uint64_t seq = 0;      // publish counter (set by Server::publish)
    int64_t mono_ns = 0;   // loop time of the snapshot (simulated on the sim clock)
    int64_t start_ns = 0;  // loop time of the first snapshot (the page shows time since)
    int64_t wall_ns = 0;   // CLOCK_REALTIME when published
    uint64_t ticks = 0, ticks_skipped = 0;
    float load_pct = 0.0f;

    // Mission (src/mission): state name and since when, target, route.
    const char* state = "running";  // static string
    int64_t state_since_ns = 0;
    uint32_t target_index = 0;
    uint32_t route_size = 0;  // the whole route (route_enu may hold fewer)
    float distance_to_target_m = 0.0f;
    std::vector<TrackPoint> route_enu;  // waypoints then the goal
    double goal_lat_deg = 0.0, goal_lon_deg = 0.0;

    // Localizer pose (ENU from the base camp, and WGS84) and its 1-sigma.
    bool pose_valid = false;
    double east_m = 0.0, north_m = 0.0, up_m = 0.0;
    double sigma_east_m = 0.0, sigma_north_m = 0.0, sigma_up_m = 0.0;
    double yaw_deg = 0.0, sigma_yaw_deg = 0.0;  // heading counter-clockwise from east
    double lat_deg = 0.0, lon_deg = 0.0, alt_m = 0.0;
    double base_lat_deg = 0.0, base_lon_deg = 0.0;

    // GPS.
    bool gps_present = false, gps_has_fix = false, gps_lost = false;
    int gps_mode = 0, gps_satellites = 0;
    double gps_hdop = 0.0, gps_age_s = 0.0;
    double gps_lat_deg = 0.0, gps_lon_deg = 0.0;
    uint64_t gps_fixes = 0;

    // Latest weather sample.
    bool weather_valid = false;
    double weather_age_s = 0.0;
    double temperature_c = 0.0, humidity_pct = 0.0, pressure_kpa = 0.0, battery_v = 0.0;
    double accel_g[3] = {0.0, 0.0, 0.0};
    uint32_t weather_flags = 0;

    // Failsafe (drivers/failsafe): names of the active causes (static strings), the reaction
    // in force, e-stop and watchdog.
    static constexpr size_t kMaxFailsafeCauses = 8;
    std::array<const char*, kMaxFailsafeCauses> failsafe_active{};
    size_t failsafe_active_count = 0;
    const char* failsafe_reaction = "none";
    bool estop_pressed = false;
    uint64_t watchdog_trips = 0;

    // Drive command of this tick.
    double speed_mps = 0.0, yaw_rate_rps = 0.0, motor_duty = 0.0, steering_deg = 0.0;

    std::array<StageTiming, kMaxStages> stages{};
    size_t stage_count = 0;

    std::vector<TrackPoint> track;  // localizer track so far (thinned), oldest first
    CommandResult last_command;
    VisionSnapshot vision;
};

}  // namespace snomote::web
