#pragma once
// The simulated world as the daemon and the tools use it: terrain, renderer, rover, GPS,
// weather and accelerometer, and the hal implementations the daemon wires in place of the
// rover's drivers when [sim] enabled = true.
//
// Lockstep: the daemon's 'sim' stage runs first in every tick and calls step(period_ns),
// which advances the rover under the actuator outputs the previous tick wrote, then updates
// the sensors (GPS bytes queued on the serial port, ADC volts, camera frame due). A run is a
// pure function of the config (and its seed): nothing reads the wall clock.

#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include <opencv2/core/mat.hpp>

#include "snomote/hal/camera.h"
#include "snomote/sim/actuators.h"
#include "snomote/sim/camera_model.h"
#include "snomote/sim/gps.h"
#include "snomote/sim/renderer.h"
#include "snomote/sim/rover.h"
#include "snomote/sim/sensors.h"
#include "snomote/sim/terrain.h"

namespace snomote::core {
struct Config;
}

namespace snomote::sim {

class World;

// hal::Camera delivering rendered frames: a new frame is due every 1 / sim.camera_rate_hz;
// grab() renders the newest due frame (from the pose at its due time) on demand, so a run that
// never grabs pays nothing for rendering. Frames that fell due and were superseded before a
// grab count as dropped.
class SimCamera final : public hal::Camera {
public:
    explicit SimCamera(World& world) : world_(world) {}
    bool grab(cv::Mat& gray, int64_t& capture_time_ns) override;
    uint64_t framesDropped() const override { return dropped_; }

private:
    World& world_;
    uint64_t delivered_ = 0;  // index + 1 of the last delivered frame
    uint64_t dropped_ = 0;
};

class World {
public:
    // Builds the world from the [sim] keys: loads sim.dem_path or generates the terrain from
    // the seed, precomputes the renderer, puts the rover at the base camp. Returns nullptr
    // with `error` set when the DEM cannot be loaded or the base camp is off the terrain.
    static std::unique_ptr<World> create(const core::Config& cfg, std::string& error);
    ~World();

    // Advances the world by dt_ns using the current actuator outputs (or the direct command).
    // Hot path: no allocation, no logging.
    void step(int64_t dt_ns);
    int64_t timeNs() const { return time_ns_; }

    // Direct command interface (benchmarks): when enabled, the PWM/GPIO outputs are ignored
    // and the rover follows setCommand.
    void setDirectDrive(bool on) { direct_ = on; }
    void setCommand(double motor_duty, double steering_deg) { rover_->setCommand(motor_duty, steering_deg); }

    // The hal implementations for the daemon's stages.
    SimPwmChannel& motorPwm() { return motor_pwm_; }
    SimGpioLine& motorForward() { return motor_forward_; }  // H-bridge direction, active = forward
    SimPwmChannel& servoPwm() { return servo_pwm_; }
    SimSerialPort& gpsSerial() { return serial_; }
    SimAdcChannel& adc(AdcSignal s) { return adc_[static_cast<size_t>(s)]; }
    SimCamera& camera() { return camera_; }

    // Ground truth and components.
    const Terrain& terrain() const { return terrain_; }
    Renderer& renderer() { return *renderer_; }
    Rover& rover() { return *rover_; }
    const Pose& pose() const { return rover_->pose(); }
    CameraPose cameraPoseNow() const { return cameraPose(rover_->pose(), mount_); }
    const CameraIntrinsics& intrinsics() const { return intrinsics_; }
    const CameraMount& mount() const { return mount_; }
    const EnuFrame& enu() const { return *enu_; }
    const WeatherModel& weather() const { return weather_; }
    ActuatorState actuatorState() const { return last_cmd_; }
    Eigen::Vector2d goalEnu() const { return goal_; }
    // The GPS fix emitted in the last step (emitted = false when none was due) and its bytes.
    bool gpsEmitted() const { return gps_len_ > 0; }
    const GpsRecord& lastGps() const { return gps_rec_; }
    const char* lastGpsBytes(size_t& n) const {
        n = gps_len_;
        return gps_burst_;
    }

    // Camera frames: index of the newest due frame (0 = none yet), its due time and pose.
    uint64_t framesDue() const { return frames_due_; }
    int64_t frameTimeNs() const { return frame_time_ns_; }
    const Pose& framePose() const { return frame_pose_; }
    // Renders the newest due frame (with ground truth when `truth` is non-null).
    void renderDueFrame(cv::Mat& gray, GroundTruth* truth);

private:
    World(const core::Config& cfg, Terrain terrain);

    Terrain terrain_;
    CameraIntrinsics intrinsics_;
    CameraMount mount_;
    std::unique_ptr<Renderer> renderer_;
    std::unique_ptr<Rover> rover_;
    std::unique_ptr<EnuFrame> enu_;
    std::unique_ptr<GpsModel> gps_;
    SimSerialPort serial_;
    GpsRecord gps_rec_;
    char gps_burst_[GpsModel::kMaxBurst] = {};
    size_t gps_len_ = 0;
    SimPwmChannel motor_pwm_, servo_pwm_;
    SimGpioLine motor_forward_;
    ActuatorDecoder decoder_;
    ActuatorState last_cmd_;
    bool direct_ = false;
    std::array<SimAdcChannel, kAdcSignals> adc_;
    WeatherModel weather_;
    SimCamera camera_;
    int64_t time_ns_ = 0;
    int64_t frame_period_ns_ = 0, next_frame_ns_ = 0, frame_time_ns_ = 0;
    uint64_t frames_due_ = 0;
    Pose frame_pose_;
    Eigen::Vector2d goal_;
    double antenna_height_m_ = 0.5;
};

}  // namespace snomote::sim
