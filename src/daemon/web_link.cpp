#include "web_link.h"

#include <GeographicLib/LocalCartesian.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <ctime>

#include "actuate.h"
#include "pipeline.h"
#include "snomote/control/controller.h"
#include "snomote/core/config.h"
#include "snomote/core/log.h"
#include "snomote/core/scheduler.h"
#include "snomote/drivers/iio_adc.h"
#include "snomote/gps/gps_receiver.h"
#include "snomote/mission/mission.h"
#include "snomote/slam/types.h"
#include "snomote/version.h"
#include "snomote/web/server.h"

namespace snomote::daemon {
namespace {

constexpr const char* kLog = "web";
constexpr double kRadToDeg = 180.0 / M_PI;
constexpr const char* kByOperator = "operator command (web)";

double yawOf(const Eigen::Quaterniond& q) {
    return std::atan2(2.0 * (q.w() * q.z() + q.x() * q.y()),
                      1.0 - 2.0 * (q.y() * q.y() + q.z() * q.z()));
}

int64_t wallNs() {
    timespec ts{};
    clock_gettime(CLOCK_REALTIME, &ts);
    return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

float us(double ns) {
    return static_cast<float>(ns * 1e-3);
}

}  // namespace

WebLink::WebLink(const core::Config& cfg) : cfg_(cfg) {}
WebLink::~WebLink() {
    stop();
}

std::unique_ptr<WebLink> WebLink::create(const core::Config& cfg, const Pipeline& pipeline,
                                         std::string& error) {
    std::unique_ptr<WebLink> w(new WebLink(cfg));
    web::ServerOptions options = web::ServerOptions::fromConfig(cfg);
    options.version = std::string(SNOMOTE_VERSION) + " (" + SNOMOTE_GIT_DESCRIBE + ")";
    web::Server::Reserve reserve;
    reserve.track_points = static_cast<size_t>(cfg.web.track_points);
    reserve.image_width = static_cast<int>(cfg.slam.camera_width_px);  // the vision stages' frames
    reserve.candidates =
        static_cast<size_t>(std::max(0, pipeline.controller().arbiter().candidates()));
    reserve.arc_points = 64;
    w->server_ = web::Server::create(options, reserve, error);
    if (!w->server_) return nullptr;
    w->divisor_ = static_cast<uint32_t>(
        std::max(1L, std::lround(cfg.loop.rate_hz / cfg.web.publish_rate_hz)));
    return w;
}

void WebLink::stop() {
    if (server_) server_->stop();
}

void WebLink::configReloaded(const core::Config& cfg) {
    server_->setConfigInfo(cfg.source_path, cfg.load_time_ns);
}

// Keeps the track within its reserved capacity: a point is added once the rover moved the
// current spacing from the last one; when full, every other point goes and the spacing
// doubles, so the whole track stays on the map at an even resolution.
void WebLink::addTrackPoint(double east_m, double north_m) {
    std::vector<web::TrackPoint>& track = server_->staging().track;
    if (!track.empty()) {
        const web::TrackPoint& last = track.back();
        if (std::hypot(east_m - static_cast<double>(last.east_m),
                       north_m - static_cast<double>(last.north_m)) < track_spacing_m_)
            return;
    }
    if (track.size() == track.capacity()) {
        size_t kept = 0;
        for (size_t i = 0; i < track.size(); i += 2) track[kept++] = track[i];
        track.resize(kept);
        track_spacing_m_ *= 2.0;
    }
    track.push_back({static_cast<float>(east_m), static_cast<float>(north_m)});
}

void WebLink::publish(int64_t now_ns, const Pipeline& pipeline, const core::Scheduler& scheduler,
                      const ActuateStage& actuate) {
    web::Snapshot& s = server_->staging();
    const GeographicLib::LocalCartesian& enu = pipeline.enu();
    s.mono_ns = now_ns;
    if (s.start_ns == 0) s.start_ns = now_ns;
    s.wall_ns = wallNs();
    const core::SchedulerCounters& totals = scheduler.totals();
    s.ticks = totals.ticks_run;
    s.ticks_skipped = totals.ticks_skipped;
    s.load_pct = static_cast<float>(scheduler.loadPercent());

    const mission::Mission& m = pipeline.mission();
    s.state = mission::stateName(m.state());
    s.state_since_ns = m.stateSinceNs();
    s.target_index = static_cast<uint32_t>(m.targetIndex());
    s.route_size = static_cast<uint32_t>(m.routeSize());
    s.distance_to_target_m = static_cast<float>(m.distanceToTargetM());
    s.route_enu.clear();
    for (const Eigen::Vector3d& p : m.route()) {
        if (s.route_enu.size() == web::Snapshot::kMaxRoute) break;
        s.route_enu.push_back({static_cast<float>(p.x()), static_cast<float>(p.y())});
    }
    double alt = 0.0;
    enu.Reverse(m.goal().x(), m.goal().y(), m.goal().z(), s.goal_lat_deg, s.goal_lon_deg, alt);
    s.base_lat_deg = cfg_.mission.base_lat_deg;
    s.base_lon_deg = cfg_.mission.base_lon_deg;

    slam::Estimate est;
    s.pose_valid = pipeline.estimate(est);
    if (s.pose_valid) {
        const Eigen::Vector3d& p = est.mean.position_m;
        s.east_m = p.x();
        s.north_m = p.y();
        s.up_m = p.z();
        s.sigma_east_m = std::sqrt(std::max(0.0, est.covariance(0, 0)));
        s.sigma_north_m = std::sqrt(std::max(0.0, est.covariance(1, 1)));
        s.sigma_up_m = std::sqrt(std::max(0.0, est.covariance(2, 2)));
        s.yaw_deg = yawOf(est.mean.orientation) * kRadToDeg;
        s.sigma_yaw_deg = std::sqrt(std::max(0.0, est.covariance(5, 5))) * kRadToDeg;
        enu.Reverse(p.x(), p.y(), p.z(), s.lat_deg, s.lon_deg, s.alt_m);
        addTrackPoint(p.x(), p.y());
    }

    const gps::GpsReceiver* gps = pipeline.gps();
    s.gps_present = gps != nullptr;
    s.gps_has_fix = gps && gps->hasFix();
    s.gps_lost = gps && gps->lost(now_ns);
    if (s.gps_has_fix) {
        const msg::GpsFix& fix = gps->latestFix();
        s.gps_mode = fix.mode;
        s.gps_satellites = fix.satellites;
        s.gps_hdop = fix.hdop;
        s.gps_age_s = gps->fixAgeS(now_ns);
        s.gps_lat_deg = fix.lat_deg;
        s.gps_lon_deg = fix.lon_deg;
    }
    s.gps_fixes = gps ? gps->parserCounters().fixes : 0;

    const drivers::WeatherSensors* weather = pipeline.weather();
    s.weather_valid = weather && weather->samples() > 0;
    if (s.weather_valid) {
        const msg::WeatherSample& w = pipeline.latestSample();
        s.weather_age_s = static_cast<double>(now_ns - w.time_ns) * 1e-9;
        s.temperature_c = w.temperature_c;
        s.humidity_pct = w.humidity_pct;
        s.pressure_kpa = w.pressure_kpa;
        s.battery_v = w.battery_v;
        for (int i = 0; i < 3; ++i) s.accel_g[i] = w.accel_g[i];
        s.weather_flags = w.out_of_range_flags;
    }

    s.failsafe_active_count = 0;
    for (int c = 0; c < static_cast<int>(drivers::FailsafeCause::kCount); ++c) {
        const auto cause = static_cast<drivers::FailsafeCause>(c);
        if (actuate.failsafe().active(cause) && s.failsafe_active_count < s.failsafe_active.size())
            s.failsafe_active[s.failsafe_active_count++] = drivers::causeName(cause);
    }
    s.failsafe_reaction = drivers::reactionName(actuate.reaction());
    s.estop_pressed = actuate.estop() && actuate.estop()->pressed();
    s.watchdog_trips = actuate.watchdog() ? actuate.watchdog()->trips() : 0;

    const msg::DriveCommand& cmd = pipeline.lastCommand();
    s.speed_mps = cmd.speed_mps;
    s.yaw_rate_rps = cmd.yaw_rate_rps;
    s.motor_duty = cmd.motor_duty;
    s.steering_deg = cmd.steering_deg;

    s.stage_count = std::min(scheduler.stageCount(), s.stages.size());
    for (size_t i = 0; i < s.stage_count; ++i) {
        const core::StageSpec& spec = scheduler.stage(i);
        const core::StageCounters& c = scheduler.counters(i);
        web::StageTiming& t = s.stages[i];
        const size_t n = std::min(spec.name.size(), t.name.size() - 1);
        std::memcpy(t.name.data(), spec.name.data(), n);
        t.name[n] = '\0';
        t.budget_us = spec.budget_us;
        t.rate_divisor = spec.rate_divisor;
        t.runs = c.runs;
        t.overruns = c.overruns;
        t.skips = c.skips;
        t.mean_us = us(c.exec.meanNs());
        t.p99_us = us(static_cast<double>(c.exec.p99Ns()));
        t.max_us = us(static_cast<double>(c.exec.maxNs()));
        t.lifetime_max_us = us(static_cast<double>(c.exec.lifetimeMaxNs()));
    }

    VisionFeed feed;
    feed.vision = &pipeline.vision();
    feed.controller = &pipeline.controller();
    feed.controlling = m.motionAllowed();
    fillVisionSnapshot(feed, vision_, s.vision);

    server_->publish();
}

void WebLink::applyCommands(Pipeline& pipeline) {
    web::Command cmd;
    while (server_->commands().tryPop(cmd)) {  // at most the queue's capacity
        mission::Mission& m = pipeline.missionForCommands();
        bool ok = false;
        const char* reason = "";
        switch (cmd.kind) {
            case web::CommandKind::Arm:
                ok = m.arm(kByOperator);
                if (!ok) reason = "only an idle mission can be armed";
                break;
            case web::CommandKind::Disarm:
                ok = m.disarm(kByOperator);
                if (!ok) reason = "already idle";
                break;
            case web::CommandKind::Hold:
                ok = m.hold(kByOperator);
                if (!ok) reason = "only an armed, driving or holding mission can hold";
                break;
            case web::CommandKind::Resume:
                ok = m.resume(kByOperator);
                if (!ok) reason = "no operator hold to release";
                break;
            case web::CommandKind::SetGoal: {
                Eigen::Vector3d goal;
                pipeline.enu().Forward(cmd.lat_deg, cmd.lon_deg, cfg_.mission.base_alt_m, goal.x(),
                                       goal.y(), goal.z());
                const double radius_m = cfg_.failsafe.mission_radius_m;
                if (radius_m > 0.0 && goal.head<2>().norm() > radius_m) {
                    reason = "outside the mission area (failsafe.mission_radius_m)";
                    break;
                }
                m.setGoal(goal, kByOperator);
                ok = true;
                break;
            }
        }
        SNOMOTE_INFO(kLog, "command #%llu %s: %s%s", static_cast<unsigned long long>(cmd.id),
                     web::commandName(cmd.kind), ok ? "done" : "refused, ", reason);
        server_->staging().last_command = {cmd.id, web::commandName(cmd.kind), ok, reason};
    }
}

}  // namespace snomote::daemon
