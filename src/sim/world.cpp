#include "snomote/sim/world.h"

#include <cmath>

#include "snomote/core/config.h"

namespace snomote::sim {

bool SimCamera::grab(cv::Mat& gray, int64_t& capture_time_ns) {
    const uint64_t due = world_.framesDue();
    if (due == 0 || due <= delivered_) return false;
    dropped_ += due - delivered_ - 1;
    delivered_ = due;
    world_.renderDueFrame(gray, nullptr);
    capture_time_ns = world_.frameTimeNs();
    return true;
}

std::unique_ptr<World> World::create(const core::Config& cfg, std::string& error) {
    Terrain terrain;
    if (!cfg.sim.dem_path.empty()) {
        if (!Terrain::loadAsc(cfg.sim.dem_path, cfg.sim.terrain_origin_east_m,
                              cfg.sim.terrain_origin_north_m, terrain, error))
            return nullptr;
    } else {
        terrain = Terrain::procedural(TerrainParams::fromConfig(cfg));
    }
    if (!terrain.contains(0.0, 0.0)) {
        error = "sim: the base camp (ENU 0, 0) is off the terrain; check sim.terrain_origin_*";
        return nullptr;
    }
    return std::unique_ptr<World>(new World(cfg, std::move(terrain)));
}

World::World(const core::Config& cfg, Terrain terrain)
    : terrain_(std::move(terrain)),
      intrinsics_(CameraIntrinsics::fromConfig(cfg)),
      mount_(CameraMount::fromConfig(cfg)),
      decoder_(ActuatorParams::fromConfig(cfg)),
      weather_(WeatherParams::fromConfig(cfg)),
      camera_(*this),
      goal_(cfg.sim.goal_east_m, cfg.sim.goal_north_m) {
    renderer_ = std::make_unique<Renderer>(terrain_, intrinsics_, AppearanceParams::fromConfig(cfg),
                                           static_cast<int>(cfg.sim.render_threads));
    rover_ = std::make_unique<Rover>(terrain_, RoverParams::fromConfig(cfg), 0.0, 0.0,
                                     cfg.sim.start_heading_deg);
    enu_ = std::make_unique<EnuFrame>(cfg.sim.base_lat_deg, cfg.sim.base_lon_deg, cfg.sim.base_alt_m);
    gps_ = std::make_unique<GpsModel>(GpsParams::fromConfig(cfg), *enu_);
    frame_period_ns_ = static_cast<int64_t>(std::llround(1e9 / cfg.sim.camera_rate_hz));
    frame_pose_ = rover_->pose();
    weather_.sample(0.0, rover_->pose().position_enu, rover_->specificForceG(), 0.0, adc_);
}

World::~World() = default;

void World::step(int64_t dt_ns) {
    if (!direct_) {
        last_cmd_ = decoder_.decode(motor_pwm_, motor_forward_, servo_pwm_);
        rover_->setCommand(last_cmd_.motor_duty, last_cmd_.steering_deg);
    } else {
        last_cmd_ = {rover_->motorDuty(), rover_->steeringDeg()};
    }
    rover_->step(static_cast<double>(dt_ns) * 1e-9);
    time_ns_ += dt_ns;

    const Pose& p = rover_->pose();
    const Eigen::Vector3d antenna =
        p.position_enu + p.orientation * Eigen::Vector3d(0.0, 0.0, antenna_height_m_);
    double course = 90.0 - p.yaw_rad * 180.0 / 3.14159265358979323846;
    if (rover_->speedMps() < 0.0) course += 180.0;
    course = std::fmod(course + 720.0, 360.0);
    gps_len_ = gps_->update(time_ns_, antenna, std::abs(rover_->speedMps()), course, gps_burst_, gps_rec_);
    if (gps_len_ > 0) serial_.push(gps_burst_, gps_len_);

    weather_.sample(static_cast<double>(time_ns_) * 1e-9, p.position_enu, rover_->specificForceG(),
                    std::abs(rover_->motorDuty()), adc_);

    if (time_ns_ >= next_frame_ns_) {
        ++frames_due_;
        frame_time_ns_ = time_ns_;
        frame_pose_ = p;
        frame_pose_.time_ns = time_ns_;
        next_frame_ns_ += frame_period_ns_;
        if (next_frame_ns_ <= time_ns_) next_frame_ns_ = time_ns_ + frame_period_ns_;
    }
}

void World::renderDueFrame(cv::Mat& gray, GroundTruth* truth) {
    renderer_->render(cameraPose(frame_pose_, mount_), frames_due_, gray, truth);
}

}  // namespace snomote::sim
