#include "pipeline.h"

#include "replay.h"
#include "sources.h"
#include "vision_stage.h"

#include <GeographicLib/LocalCartesian.hpp>

#include <cmath>
#include <vector>

#include "snomote/control/controller.h"
#include "snomote/core/log.h"
#include "snomote/drivers/iio_adc.h"
#include "snomote/gps/gps_receiver.h"
#include "snomote/mission/mission.h"
#include "snomote/record/file_system.h"
#include "snomote/record/recorder.h"
#include "snomote/slam/fast_slam.h"
#include "snomote/weather/transfer.h"

namespace snomote::daemon {
namespace {

constexpr const char* kLog = "pipeline";
constexpr double kDegToRad = M_PI / 180.0;

double yawOf(const Eigen::Quaterniond& q) {
    return std::atan2(2.0 * (q.w() * q.z() + q.x() * q.y()),
                      1.0 - 2.0 * (q.y() * q.y() + q.z() * q.z()));
}

// The route in ENU: the waypoints, then the goal.
bool routeFromConfig(const core::Config& cfg, const GeographicLib::LocalCartesian& enu,
                     std::vector<Eigen::Vector3d>& route, std::string& error) {
    std::vector<mission::Waypoint> wps;
    if (!mission::parseWaypoints(cfg.mission.waypoints, wps, error)) {
        error = cfg.source_path + ": mission.waypoints: " + error;
        return false;
    }
    route.clear();
    for (const mission::Waypoint& w : wps) {
        Eigen::Vector3d p;
        enu.Forward(w.lat_deg, w.lon_deg, cfg.mission.base_alt_m, p.x(), p.y(), p.z());
        route.push_back(p);
    }
    Eigen::Vector3d goal;
    enu.Forward(cfg.mission.goal_lat_deg, cfg.mission.goal_lon_deg, cfg.mission.goal_alt_m,
                goal.x(), goal.y(), goal.z());
    route.push_back(goal);
    return true;
}

}  // namespace

Pipeline::Pipeline(const core::Config& cfg) : cfg_(cfg) {}
Pipeline::~Pipeline() = default;

std::unique_ptr<Pipeline> Pipeline::create(const core::Config& cfg, SensorSources& sources,
                                           int64_t period_ns, std::string& error) {
    std::unique_ptr<Pipeline> p(new Pipeline(cfg));
    p->period_ns_ = period_ns;
    p->enu_ = std::make_unique<GeographicLib::LocalCartesian>(
        cfg.mission.base_lat_deg, cfg.mission.base_lon_deg, cfg.mission.base_alt_m);

    if (cfg.record.enabled) {
        record::CameraInfo cam;
        cam.width_px = static_cast<int>(cfg.slam.camera_width_px);
        cam.height_px = static_cast<int>(cfg.slam.camera_height_px);
        cam.fx_px = cfg.slam.camera_fx_px;
        cam.fy_px = cfg.slam.camera_fy_px;
        cam.cx_px = cfg.slam.camera_cx_px;
        cam.cy_px = cfg.slam.camera_cy_px;
        cam.height_m = cfg.slam.camera_up_m;
        cam.forward_m = cfg.slam.camera_forward_m;
        cam.tilt_deg = cfg.slam.camera_pitch_down_deg;
        p->recorder_ = record::Recorder::create(record::RecorderOptions::fromConfig(cfg), cam,
                                                record::PosixFileSystem::instance(), error);
        if (!p->recorder_) return nullptr;
        // A field run recorded for --replay: the GPS bytes and ADC readings as the drivers
        // read them (the commands go in record()).
        if (cfg.record.raw_enabled) {
            tapForRecording(sources, *p->recorder_, p->now_ns_, p->adc_row_);
            p->tapped_ = true;
        }
    }
    if (sources.gps)
        p->gps_ = std::make_unique<gps::GpsReceiver>(std::move(sources.gps),
                                                     gps::GpsReceiver::optionsFromConfig(cfg));
    if (sources.weather) {
        p->weather_ = std::make_unique<drivers::WeatherSensors>(
            weather::transferParamsFromConfig(cfg), cfg.adc.rate_hz);
        for (int c = 0; c < weather::kChannelCount; ++c)
            if (sources.adc[c])
                p->weather_->attach(static_cast<weather::Channel>(c), std::move(sources.adc[c]));
    }
    p->camera_ = std::move(sources.camera);
    p->replay_motion_ = std::move(sources.motion);

    // Localizer, anchored at the base camp like the mission.
    slam::FastSlamParams sp = slam::FastSlamParams::fromConfig(cfg);
    sp.origin_from_first_fix = false;
    sp.origin_lat_deg = cfg.mission.base_lat_deg;
    sp.origin_lon_deg = cfg.mission.base_lon_deg;
    sp.origin_alt_m = cfg.mission.base_alt_m;
    p->slam_ = std::make_unique<slam::FastSlam>(sp);

    std::vector<Eigen::Vector3d> route;
    if (!routeFromConfig(cfg, *p->enu_, route, error)) return nullptr;
    p->mission_ = std::make_unique<mission::Mission>(std::move(route), cfg.mission.arrival_radius_m);
    if (cfg.mission.auto_arm) p->mission_->arm("mission.auto_arm");

    // The vision stages on the camera of the sources: the slope grid for slope avoidance.
    p->vision_ = VisionStage::create(cfg, p->camera_.get(), error);
    if (!p->vision_) return nullptr;

    p->controller_ = std::make_unique<control::Controller>();
    if (!p->controller_->init(control::cameraGeometryFromConfig(cfg), control::controllerParamsFromConfig(cfg))) {
        error = cfg.source_path + ": [control] and [slam] camera keys give no usable controller";
        return nullptr;
    }

    return p;
}

void Pipeline::sense(int64_t now_ns) {
    now_ns_ = now_ns;
    fix_new_ = false;
    attitude_new_ = false;
    if (gps_) {
        gps_->poll(now_ns);
        const uint64_t fixes = gps_->parserCounters().fixes;
        if (fixes != gps_fixes_seen_) {
            gps_fixes_seen_ = fixes;
            fix_new_ = true;
        }
    }
    sample_new_ = weather_ && weather_->poll(now_ns, sample_);
    if (sample_new_) {
        // The attitude keeps its last plausible value while the rover is shaken.
        double roll = 0.0, pitch = 0.0;
        attitude_new_ = attitudeFromAccel(sample_.accel_g, roll, pitch);
        if (attitude_new_) {
            roll_rad_ = roll;
            pitch_rad_ = pitch;
        }
    }
    if (sample_new_ && tapped_) recorder_->recordAdc(adc_row_, now_ns);
}

void Pipeline::capture(int64_t now_ns) { vision_->capture(now_ns, roll_rad_, pitch_rad_); }
void Pipeline::enhance() { vision_->enhance(); }
void Pipeline::horizon() {
    // Eq. 16 over the terrain map, where one is loaded, from the localizer's last pose.
    if (vision_->hasTerrainMap() && slam_->initialised()) {
        const slam::Estimate e = slam_->estimate();
        vision_->horizon(&e.mean);
        return;
    }
    vision_->horizon();
}
void Pipeline::slope() { vision_->slope(); }
void Pipeline::features() { vision_->features(); }

void Pipeline::localize(int64_t now_ns) {
    const double dt_s = static_cast<double>(period_ns_) * 1e-9;
    if (!slam_->initialised()) {
        if (!fix_new_ || gps_->latestFix().mode < 2) return;
        // First fix: particles around it, heading from the operator's compass (or unknown).
        const msg::GpsFix& fix = gps_->latestFix();
        slam::Pose pose;
        Eigen::Vector3d sigma_enu;
        if (!slam_->fixToEnu(fix, pose.position_m, sigma_enu)) return;
        const double yaw = (90.0 - cfg_.mission.start_heading_deg) * kDegToRad;
        pose.orientation = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ());
        Eigen::Matrix<double, 6, 1> sigma;
        sigma << sigma_enu.x(), sigma_enu.y(), sigma_enu.z(), 2.0 * kDegToRad, 2.0 * kDegToRad,
            cfg_.mission.start_heading_sigma_deg * kDegToRad;
        slam_->reset(pose, sigma);
        SNOMOTE_INFO(kLog, "localizer initialised at the first fix (%.1f, %.1f) m ENU",
                     pose.position_m.x(), pose.position_m.y());
        return;
    }
    slam::Control u;
    msg::DriveCommand recorded;
    const msg::DriveCommand& moved =
        replay_motion_ ? (replay_motion_->commandAt(now_ns, recorded) ? recorded : msg::DriveCommand{})
                       : last_cmd_;
    u.speed_mps = moved.speed_mps;
    u.yaw_rate_rps = moved.yaw_rate_rps;
    slam_->predict(u, dt_s);
    // The frame was taken at the start of this tick, where predict has just moved the particles.
    const std::span<const slam::Observation> corners = vision_->newObservations();
    if (!corners.empty()) slam_->observe(corners);
    if (fix_new_) slam_->observeGps(gps_->latestFix());
    // The accelerometer's roll and pitch hold the particles' attitude where the corners do not
    // (slam.accel_attitude_sigma_deg, 0 = off).
    const double attitude_sigma_rad = slam_->params().attitude_sigma_rad;
    if (attitude_new_ && attitude_sigma_rad > 0.0)
        slam_->observeAttitude(roll_rad_, pitch_rad_, attitude_sigma_rad);
}

void Pipeline::updateMission(int64_t now_ns) {
    mission::MissionInput in;
    in.now_ns = now_ns;
    in.position_valid = slam_->initialised();
    double sigma_h = 0.0;
    if (in.position_valid) {
        const slam::Estimate est = slam_->estimate();
        in.position_enu_m = est.mean.position_m;
        sigma_h = std::sqrt(est.covariance(0, 0) + est.covariance(1, 1));
    }
    in.failsafe_hold = false;  // the actuate stage applies failsafe reactions itself
    mission_->update(in);

    failsafe_.now_ns = now_ns;
    failsafe_.gps_lost = gps_ ? gps_->lost(now_ns) : false;
    failsafe_.position_valid = in.position_valid;
    failsafe_.position_sigma_m = sigma_h;
    failsafe_.distance_from_base_m = in.position_enu_m.head<2>().norm();
    failsafe_.commanded_duty = last_cmd_.motor_duty;
    failsafe_.speed_valid = gps_ && gps_->hasFix() && gps_->latestFix().has_velocity &&
                            gps_->fixAgeS(now_ns) < 2.0;
    failsafe_.speed_mps = failsafe_.speed_valid ? gps_->latestFix().speed_mps : 0.0;
    failsafe_.battery_valid =
        weather_ && weather_->samples() > 0 && !(sample_.out_of_range_flags & msg::kFlagBattery);
    failsafe_.battery_v = sample_.battery_v;
}

void Pipeline::control(msg::DriveCommand& out) {
    out = msg::DriveCommand{};
    if (mission_->motionAllowed()) {
        const slam::Estimate est = slam_->estimate();
        control::Pose2D pose;
        pose.east_m = est.mean.position_m.x();
        pose.north_m = est.mean.position_m.y();
        pose.yaw_rad = yawOf(est.mean.orientation);
        const Eigen::Vector3d& target = mission_->target();
        // control.slope_weight = 0 keeps slope avoidance (votes and vetoes) out of the
        // decision (the shipped configs use 3, src/control/README.md).
        const slope::SlopeGrid* grid =
            cfg_.control.slope_weight > 0.0 ? vision_->freshSlopes(now_ns_) : nullptr;
        // A map kept from an earlier frame (slope.rate_hz) carries that frame's time.
        controller_->setSlopeAgeS(grid ? static_cast<double>(now_ns_ - grid->frame_ns) * 1e-9 : -1.0);
        // The plane slope model takes the slope along the heading from the inclinometer.
        controller_->setChassisPitch(pitch_rad_ * 180.0 / 3.14159265358979323846, weather_ != nullptr);
        controller_->step(pose, target.x(), target.y(), grid, vision_->slopeOffsetDeg(), out);
    } else {
        controller_->setSlopeAgeS(-1.0);
        out.brake = mission_->state() == mission::State::Arrived;
    }
    last_cmd_ = out;
}

void Pipeline::record(int64_t now_ns, const msg::DriveCommand& cmd) {
    if (!recorder_) return;
    if (fix_new_) recorder_->onGpsFix(gps_->latestFix());
    record::GeoPosition pos;
    if (slam_->initialised()) {
        const slam::Estimate est = slam_->estimate();
        const Eigen::Vector3d& p = est.mean.position_m;
        pos.valid = true;
        enu_->Reverse(p.x(), p.y(), p.z(), pos.lat_deg, pos.lon_deg, pos.alt_m);
        pos.lat_sigma_m = std::sqrt(est.covariance(1, 1));
        pos.lon_sigma_m = std::sqrt(est.covariance(0, 0));
        pos.alt_sigma_m = std::sqrt(est.covariance(2, 2));
    }
    // Half a loop period of slack: on the real clock a tick starts a little late or early, and
    // a sample due 500 ms after the last one must not wait a whole sample period for being
    // 20 us early (seen in the HIL run). On the simulated clock the ticks are exact.
    const int64_t slack_ns = period_ns_ / 2;
    if (sample_new_ && now_ns + slack_ns >= next_sample_ns_) {
        recorder_->appendSample(sample_, pos);
        const auto every_ns = static_cast<int64_t>(1e9 / cfg_.record.rate_hz);
        // Keep the phase (a late tick does not delay the rest), unless a period was missed.
        next_sample_ns_ = now_ns - next_sample_ns_ < every_ns ? next_sample_ns_ + every_ns : now_ns + every_ns;
    }
    if (pos.valid && now_ns + slack_ns >= next_track_ns_) {
        recorder_->addTrackPoint(pos, now_ns);
        const auto every_ns = static_cast<int64_t>(1e9 / cfg_.record.track_rate_hz);
        next_track_ns_ = now_ns - next_track_ns_ < every_ns ? next_track_ns_ + every_ns : now_ns + every_ns;
    }
    // The raw dataset's frames (record.raw_frame_rate_hz; the recorder thins and encodes them
    // on its own thread), stamped on the loop's clock like the NMEA bytes.
    if (vision_->newFrame()) recorder_->recordFrame(vision_->frame(), vision_->frameProcessedNs());
    recorder_->recordCommand(cmd, now_ns);
    recorder_->sync(now_ns);
}

bool Pipeline::missionComplete(int64_t now_ns) const {
    return cfg_.mission.exit_after_arrival_s > 0.0 &&
           mission_->state() == mission::State::Arrived &&
           static_cast<double>(now_ns - mission_->stateSinceNs()) * 1e-9 >=
               cfg_.mission.exit_after_arrival_s;
}

void Pipeline::applyReload(const core::Config& cfg) {
    if (gps_) gps_->applyReload(cfg);
    controller_->setTuning(control::controllerParamsFromConfig(cfg));
    vision_->applyReload(cfg);
    mission_->setArrivalRadius(cfg.mission.arrival_radius_m);
}

void Pipeline::close(int64_t now_ns) {
    if (recorder_) recorder_->close(now_ns);
}

bool Pipeline::positionEnu(Eigen::Vector3d& out) const {
    if (!slam_->initialised()) return false;
    out = slam_->estimate().mean.position_m;
    return true;
}

uint64_t Pipeline::weatherSamples() const { return weather_ ? weather_->samples() : 0; }
bool Pipeline::estimate(slam::Estimate& out) const {
    if (!slam_->initialised()) return false;
    out = slam_->estimate();
    return true;
}

void Pipeline::localizerHealth(slam::Health& out) const { out = slam_->health(); }

const char* Pipeline::stateName() const { return mission::stateName(mission_->state()); }

}  // namespace snomote::daemon
