// snomote-bench mission [--config FILE] [--scenario NAME] [--max-s S] [--features config|on|off]
// [--set section.key=value]: the whole
// daemon on a simulator scenario, base camp to goal, as the README's main job runs it (issue:
// mission and science log).
//
// Loads config/sim.toml (or --config FILE) with the world of config/scenarios/NAME.toml over
// it, as `snomoted --config config/sim.toml --scenario NAME` does (sim::loadScenario: the
// scenario's [sim] keys but the config's camera, sim.camera_*, its 5 Hz included; --set
// sim.camera_rate_hz=10 gives the rate before branch slam11), writes the science log to a
// temporary directory, and runs the daemon's loop tick by tick until the mission completes or
// --max-s simulated seconds pass.
// Reports whether the goal was reached (mission state "arrived"), the time, the true path
// length and the average |roll| from the simulator's ground truth, and the science log's
// sample count and largest gap between samples, and the localizer's horizontal position error
// against the truth (RMSE over the run), which is the error of the science log's positions,
// and of its attitude (roll, pitch, yaw RMS, as the slam bench's keys), the fraction of ticks
// with the true position in the estimate's 95 % ellipsoid, and the mean effective sample size
// after a camera frame; the slope maps made (slope.rate_hz) and the mean age of the map the
// control stage steered by (over its driving ticks with a fresh map). Where the yaw error lies:
// its mean (a bias), its RMS on the ticks the true rover turns faster than 2 deg/s and on the
// others, and per quarter of --max-s. --diag FILE: that time series as CSV, once a simulated
// second (position error, yaw error, the true yaw rate, the localizer's associations, and the
// horizontal error along / across the true heading with the estimate's sigmas in those
// directions and in yaw). in95_along_frac / in95_cross_frac / in95_yaw_frac: the ticks whose
// error in that direction (or yaw) lies inside the estimate's 1-D 95 % interval (1.96 sigma),
// which says which part of the ellipse is overconfident (branch vofuse15). The filter's draws: --set slam.seed=N (the slam bench's --seed; the
// terrain and GPS errors stay the scenario's sim.seed), printed as "seed".
#include <dirent.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "bench.h"
#include "daemon.h"
#include "json.h"
#include "pipeline.h"
#include "snomote/control/controller.h"
#include "snomote/core/config.h"
#include "snomote/core/log.h"
#include "snomote/sim/scenario.h"
#include "snomote/sim/world.h"
#include "snomote/slam/types.h"
#include "vision_stage.h"

namespace snomote::bench {
namespace {

// Rows and the largest gap (s, from the mono_time_ns column) of every science CSV in `dir`.
void scienceStats(const std::string& dir, uint64_t& rows, double& max_gap_s) {
    rows = 0;
    max_gap_s = 0.0;
    std::vector<std::string> files;
    if (DIR* d = opendir(dir.c_str())) {
        while (dirent* e = readdir(d))
            if (std::strncmp(e->d_name, "science-", 8) == 0 && std::strstr(e->d_name, ".csv"))
                files.push_back(dir + "/" + e->d_name);
        closedir(d);
    }
    std::vector<double> times;
    for (const std::string& f : files) {
        std::ifstream in(f);
        std::string line;
        std::getline(in, line);  // header
        while (std::getline(in, line)) {
            const size_t c1 = line.find(',');
            if (c1 == std::string::npos) continue;
            times.push_back(std::strtod(line.c_str() + c1 + 1, nullptr) * 1e-9);
            ++rows;
        }
    }
    std::sort(times.begin(), times.end());
    for (size_t i = 1; i < times.size(); ++i) max_gap_s = std::max(max_gap_s, times[i] - times[i - 1]);
}

// An angle difference in degrees, wrapped to (-180, 180].
double wrapDeg(double rad) { return std::remainder(rad, 2 * M_PI) * 180.0 / M_PI; }

}  // namespace

int benchMission(const Args& args) {
    const std::string src = SNOMOTE_SOURCE_DIR;
    std::string scenario, features, config_path, diag_path;
    double max_s = 0.0;
    if (!optionString(args, "--config", src + "/config/sim.toml", config_path) ||
        !optionString(args, "--scenario", "rolling-hills", scenario) ||
        !optionString(args, "--diag", "", diag_path) ||
        !optionDouble(args, "--max-s", 1800.0, max_s) ||
        !optionString(args, "--features", "config", features))
        return 2;
    if (features != "config" && features != "on" && features != "off") {
        std::fprintf(stderr, "mission: --features takes config, on or off, not '%s'\n", features.c_str());
        return 2;
    }
    core::Config cfg;
    core::ConfigError err;
    // The scenario gives the world (terrain, appearance, base camp, goal, GPS); the camera
    // stays the config's, the daemon's, as `snomoted --scenario` runs it
    // (sim::adoptScenarioWorld). Before branch slam11 every mission ran the localizer on the
    // schema's 10 Hz simulated camera, 5 times the daemon's then (src/slam/README.md).
    if (!core::loadConfig(config_path, cfg, err) ||
        !sim::loadScenario(src + "/config/scenarios/" + scenario + ".toml", cfg, err)) {
        std::fprintf(stderr, "mission: %s\n", err.message.c_str());
        return 2;
    }
    // The localizer with or without the camera path, for the same run.
    if (features != "config") cfg.features.enabled = features == "on";
    // --set last: over config/sim.toml, the scenario's [sim] and --features.
    if (!applySetOptions(args, "mission", cfg)) return 2;
    char tmpl[] = "/tmp/snomote-mission-XXXXXX";
    const char* dir = mkdtemp(tmpl);
    if (!dir) {
        std::perror("mission: mkdtemp");
        return 2;
    }
    cfg.record.enabled = true;
    cfg.record.dir = dir;
    cfg.mission.exit_after_arrival_s = 10.0;
    core::setLogLevel(core::Severity::Warning);

    daemon::SignalFlags flags;
    daemon::Options opt;
    daemon::Daemon d(cfg, opt, flags);
    if (d.start() != daemon::kExitOk) return 2;
    sim::World& world = *d.simWorld();
    const auto max_ticks = static_cast<uint64_t>(max_s * cfg.loop.rate_hz);
    double distance_m = 0.0, roll_sum = 0.0, roll_max = 0.0;
    uint64_t ticks = 0, err_n = 0, inside95 = 0;
    // The horizontal error split along / across the true heading against the estimate's own
    // sigma in that direction (|e| < 1.96 sigma: inside its 1-D 95 % interval), and the yaw.
    uint64_t inside95_along = 0, inside95_cross = 0, inside95_yaw = 0;
    double err2_sum = 0.0, roll2_sum = 0.0, pitch2_sum = 0.0, yaw2_sum = 0.0, frame_ess_sum = 0.0;
    uint64_t frames_seen = 0, assoc_sum = 0;  // the localizer's camera frames and associations
    double slope_age_sum = 0.0;
    double yaw_sum = 0.0, yaw2_turn = 0.0, yaw2_quarter[4] = {0.0, 0.0, 0.0, 0.0};
    uint64_t turn_n = 0, quarter_n[4] = {0, 0, 0, 0};
    double last_yaw = world.pose().yaw_rad;
    std::FILE* diag = diag_path.empty() ? nullptr : std::fopen(diag_path.c_str(), "w");
    if (diag) std::fprintf(diag, "t_s,err_m,yaw_err_deg,true_yaw_rate_dps,associations,slope_age_s,"
                                 "along_m,cross_m,sigma_along_m,sigma_cross_m,sigma_yaw_deg\n");
    const auto every_tick = static_cast<uint64_t>(std::max(1.0, cfg.loop.rate_hz));
    uint64_t slope_age_n = 0;  // control ticks that steered by a slope map
    Eigen::Vector3d last = world.pose().position_enu;
    bool reached = false;
    double arrival_s = 0.0;
    std::fprintf(stderr, "mission: %s, up to %.0f simulated s...\n", scenario.c_str(), max_s);
    while (ticks < max_ticks && d.runTicks(1)) {
        ++ticks;
        const sim::Pose& p = world.pose();
        distance_m += (p.position_enu - last).head<2>().norm();
        last = p.position_enu;
        slam::Estimate est;
        if (d.estimate(est)) {
            const Eigen::Vector3d pe = est.mean.position_m - p.position_enu;
            err2_sum += pe.head<2>().squaredNorm();
            const Eigen::Vector3d rpy = slam::rollPitchYaw(est.mean.orientation);
            roll2_sum += std::pow(wrapDeg(rpy[0] - p.roll_rad), 2);
            pitch2_sum += std::pow(wrapDeg(rpy[1] - p.pitch_rad), 2);
            const double yaw_err = wrapDeg(rpy[2] - p.yaw_rad);
            const Eigen::Vector2d t_dir(std::cos(p.yaw_rad), std::sin(p.yaw_rad)), c_dir(-t_dir.y(), t_dir.x());
            const Eigen::Matrix2d ch = est.covariance.topLeftCorner<2, 2>();
            const double along = pe.head<2>().dot(t_dir), cross = pe.head<2>().dot(c_dir);
            const double s_along = std::sqrt(std::max(0.0, t_dir.dot(ch * t_dir)));
            const double s_cross = std::sqrt(std::max(0.0, c_dir.dot(ch * c_dir)));
            const double s_yaw_deg = std::sqrt(std::max(0.0, est.covariance(5, 5))) * 180.0 / M_PI;
            if (std::abs(along) < 1.96 * s_along) ++inside95_along;
            if (std::abs(cross) < 1.96 * s_cross) ++inside95_cross;
            if (std::abs(yaw_err) < 1.96 * s_yaw_deg) ++inside95_yaw;
            if (diag && ticks % every_tick == 0) {
                slam::Health dh;
                d.localizerHealth(dh);
                std::fprintf(diag, "%.1f,%.3f,%.3f,%.3f,%d,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f\n",
                             static_cast<double>(ticks) / cfg.loop.rate_hz, pe.head<2>().norm(), yaw_err,
                             wrapDeg(p.yaw_rad - last_yaw) * cfg.loop.rate_hz, dh.associations,
                             d.pipeline().controller().slopeAgeS(), along, cross, s_along, s_cross, s_yaw_deg);
            }
            yaw2_sum += yaw_err * yaw_err;
            yaw_sum += yaw_err;
            if (std::abs(wrapDeg(p.yaw_rad - last_yaw)) * cfg.loop.rate_hz > 2.0) {
                yaw2_turn += yaw_err * yaw_err;
                ++turn_n;
            }
            const size_t q = std::min<size_t>(3, static_cast<size_t>(4 * ticks / std::max<uint64_t>(1, max_ticks)));
            yaw2_quarter[q] += yaw_err * yaw_err;
            ++quarter_n[q];
            const Eigen::Matrix3d c = est.covariance.topLeftCorner<3, 3>() + 1e-9 * Eigen::Matrix3d::Identity();
            if (pe.dot(c.ldlt().solve(pe)) < 7.815) ++inside95;  // chi-square 3 dof, 95 %
            ++err_n;
        }
        const double slope_age_s = d.pipeline().controller().slopeAgeS();
        if (slope_age_s >= 0.0) {
            slope_age_sum += slope_age_s;
            ++slope_age_n;
        }
        slam::Health h;
        d.localizerHealth(h);
        if (h.frames != frames_seen) {
            frames_seen = h.frames;
            assoc_sum += static_cast<uint64_t>(h.associations);
            frame_ess_sum += h.ess;
        }
        last_yaw = p.yaw_rad;
        const double roll = std::abs(p.roll_rad) * 180.0 / M_PI;
        roll_sum += roll;
        roll_max = std::max(roll_max, roll);
        if (!reached && std::strcmp(d.stateName(), "arrived") == 0) {
            reached = true;
            arrival_s = static_cast<double>(ticks) / cfg.loop.rate_hz;
        }
    }
    const Eigen::Vector2d goal = world.goalEnu();
    const double miss_m = (world.pose().position_enu.head<2>() - goal).norm();
    slam::Health h;
    d.localizerHealth(h);
    const uint64_t slope_maps = d.pipeline().vision().slopeMaps();
    if (diag) std::fclose(diag);
    d.finish();
    uint64_t rows = 0;
    double max_gap_s = 0.0;
    scienceStats(dir, rows, max_gap_s);
    // Over the ticks with an estimate (after the first fix).
    const auto rmsOver = [](double sum2, uint64_t n) { return n ? std::sqrt(sum2 / static_cast<double>(n)) : 0.0; };
    const auto rms = [&](double sum2) { return rmsOver(sum2, err_n); };
    // Wall time of the camera stages per simulated second (this machine, noisy: callgrind for
    // instruction counts, tests/bench/README.md).
    const double sim_s = static_cast<double>(ticks) / cfg.loop.rate_hz;
    std::vector<std::pair<std::string, double>> stage_ms;
    const core::Scheduler& sched = d.scheduler();
    for (size_t i = 0; i < sched.stageCount(); ++i) {
        const std::string& name = sched.stage(i).name;
        if (name == "enhance" || name == "horizon" || name == "slope" || name == "features" || name == "localize")
            stage_ms.emplace_back(name + "_ms_per_s",
                                  sim_s > 0 ? 1e-6 * static_cast<double>(sched.counters(i).exec.totalNs()) / sim_s : 0.0);
    }
    JsonLine line("mission");
    line
        .add("scenario", scenario)
        .add("seed", static_cast<double>(cfg.slam.seed))
        .add("sim_seed", static_cast<double>(cfg.sim.seed))
        .add("reached", reached)
        .add("time_s", reached ? arrival_s : static_cast<double>(ticks) / cfg.loop.rate_hz)
        .add("distance_m", distance_m)
        .add("straight_m", goal.norm())
        .add("final_miss_m", miss_m)
        .add("position_rmse_m", rms(err2_sum))
        .add("roll_rms_deg", rms(roll2_sum))
        .add("pitch_rms_deg", rms(pitch2_sum))
        .add("yaw_rms_deg", rms(yaw2_sum))
        .add("in95_frac", err_n ? static_cast<double>(inside95) / static_cast<double>(err_n) : 0.0)
        .add("in95_along_frac", err_n ? static_cast<double>(inside95_along) / static_cast<double>(err_n) : 0.0)
        .add("in95_cross_frac", err_n ? static_cast<double>(inside95_cross) / static_cast<double>(err_n) : 0.0)
        .add("in95_yaw_frac", err_n ? static_cast<double>(inside95_yaw) / static_cast<double>(err_n) : 0.0)
        .add("yaw_mean_deg", err_n ? yaw_sum / static_cast<double>(err_n) : 0.0)
        .add("yaw_turning_rms_deg", rmsOver(yaw2_turn, turn_n))
        .add("yaw_straight_rms_deg", rmsOver(yaw2_sum - yaw2_turn, err_n - turn_n))
        .add("turning_frac", err_n ? static_cast<double>(turn_n) / static_cast<double>(err_n) : 0.0)
        .add("yaw_rms_q1_deg", rmsOver(yaw2_quarter[0], quarter_n[0]))
        .add("yaw_rms_q2_deg", rmsOver(yaw2_quarter[1], quarter_n[1]))
        .add("yaw_rms_q3_deg", rmsOver(yaw2_quarter[2], quarter_n[2]))
        .add("yaw_rms_q4_deg", rmsOver(yaw2_quarter[3], quarter_n[3]))
        .add("avg_roll_deg", ticks ? roll_sum / static_cast<double>(ticks) : 0.0)
        .add("max_roll_deg", roll_max)
        .add("samples", rows)
        .add("max_gap_s", max_gap_s)
        .add("log_dir", dir)
        .add("slam_frames", frames_seen)
        .add("associations_per_frame",
             frames_seen ? static_cast<double>(assoc_sum) / static_cast<double>(frames_seen) : 0.0)
        .add("mean_frame_ess", frames_seen ? frame_ess_sum / static_cast<double>(frames_seen) : 0.0)
        .add("frame_resamples", h.frame_resamples)
        .add("particles", h.particles)
        .add("frame_log_likelihood_divisor", cfg.slam.frame_log_likelihood_divisor)
        .add("sim_camera_rate_hz", cfg.sim.camera_rate_hz)
        .add("camera_rate_hz", cfg.camera.rate_hz)
        .add("pyramid_level", cfg.features.pyramid_level)
        .add("max_descriptor_distance", cfg.slam.max_descriptor_distance)
        .add("frame_weight_reference_hz", cfg.slam.frame_weight_reference_hz)
        .add("slope_rate_hz", cfg.slope.rate_hz)
        .add("slope_maps", slope_maps)
        .add("slope_control_ticks", slope_age_n)
        .add("mean_slope_age_s", slope_age_n ? slope_age_sum / static_cast<double>(slope_age_n) : 0.0);
    for (const auto& [key, ms] : stage_ms) line.add(key, ms);
    line.print();
    return 0;
}

}  // namespace snomote::bench
