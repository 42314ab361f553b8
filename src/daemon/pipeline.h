#pragma once
// The rover's sensing, estimation, mission, control and recording stages, as the daemon
// runs them between the simulator (or nothing, on the rover) and the actuate stage:
//
//   sense     GPS bytes -> fix (drivers/gps), ADC -> weather sample (drivers/adc)
//   capture, enhance, horizon, slope, features   camera frame -> slope grid and ground
//             corners (vision_stage.h)
//   localize  FastSLAM: motion model from the last command, then the frame's corners
//             (features.enabled), each new GPS fix and the accelerometer's roll and pitch
//   mission   base camp -> waypoints -> goal state machine (src/mission)
//   control   DAMN goal pursuit toward the mission's target and slope avoidance on the
//             camera's slope grid -> DriveCommand (src/control)
//   record    science log, GPX/GeoJSON track (src/record)
//
// Without a camera (camera.source = none) or a fresh slope grid, control runs the thesis'
// goal-pursuit-only ("direct") mode; without corners the localizer fuses GPS with the motion
// model alone (src/slam/README.md).
//
// Everything is built at start-up; the stage functions are the hot path and allocate nothing.

#include <cstdint>
#include <memory>
#include <string>

#include <Eigen/Core>

#include "snomote/core/config.h"
#include "snomote/drivers/failsafe.h"
#include "snomote/msg/command.h"
#include "snomote/msg/weather.h"
#include "snomote/record/raw_recorder.h"

namespace GeographicLib {
class LocalCartesian;
}
namespace snomote::hal {
class Camera;
}
namespace snomote::gps {
class GpsReceiver;
}
namespace snomote::drivers {
class WeatherSensors;
}
namespace snomote::slam {
class FastSlam;
struct Estimate;
struct Health;
}
namespace snomote::mission {
class Mission;
}
namespace snomote::control {
class Controller;
}
namespace snomote::record {
class Recorder;
}

namespace snomote::daemon {

class VisionStage;
struct SensorSources;
namespace replay {
class ReplayMotion;
}

class Pipeline {
public:
    // Takes the sensors of `sources` (sources.h: rover, simulator or replay; the GPS port, the
    // ADC channels, the camera and the replay's motion input are moved out). Returns nullptr
    // with a message when a configured file cannot be opened or a key is inconsistent.
    static std::unique_ptr<Pipeline> create(const core::Config& cfg, SensorSources& sources,
                                            int64_t period_ns, std::string& error);
    ~Pipeline();

    void sense(int64_t now_ns);
    // The camera stages; see VisionStage.
    void capture(int64_t now_ns);
    void enhance();
    void horizon();
    void slope();
    void features();
    void localize(int64_t now_ns);
    void updateMission(int64_t now_ns);
    // Writes the command the actuate stage applies (neutral unless the mission is driving).
    void control(msg::DriveCommand& out);
    void record(int64_t now_ns, const msg::DriveCommand& cmd);
    // Inputs of the failsafe evaluator for this tick.
    const drivers::FailsafeInputs& failsafeInputs() const { return failsafe_; }
    // True once the mission has arrived and mission.exit_after_arrival_s has passed.
    bool missionComplete(int64_t now_ns) const;
    void applyReload(const core::Config& cfg);
    void close(int64_t now_ns);
    const char* stateName() const;
    // The localizer's mean position in the local ENU frame; false before its first fix.
    bool positionEnu(Eigen::Vector3d& out) const;
    const VisionStage& vision() const { return *vision_; }
    // Counts for the end-of-run summary.
    uint64_t gpsFixes() const { return gps_fixes_seen_; }
    uint64_t weatherSamples() const;

    // Read-only views for the operator's view (web_link.cpp), valid after create(). gps() and
    // weather() are null when there is no such sensor.
    bool estimate(slam::Estimate& out) const;  // false before the localizer's first fix
    // Effective sample size, landmarks, associations of the last frame, counters.
    void localizerHealth(slam::Health& out) const;
    const gps::GpsReceiver* gps() const { return gps_.get(); }
    const drivers::WeatherSensors* weather() const { return weather_.get(); }
    const msg::WeatherSample& latestSample() const { return sample_; }
    const mission::Mission& mission() const { return *mission_; }
    const control::Controller& controller() const { return *controller_; }
    const GeographicLib::LocalCartesian& enu() const { return *enu_; }
    const msg::DriveCommand& lastCommand() const { return last_cmd_; }
    // The mission, for operator commands between ticks (never from a stage).
    mission::Mission& missionForCommands() { return *mission_; }

private:
    explicit Pipeline(const core::Config& cfg);

    const core::Config& cfg_;
    int64_t period_ns_ = 0;
    std::unique_ptr<GeographicLib::LocalCartesian> enu_;
    std::unique_ptr<gps::GpsReceiver> gps_;
    std::unique_ptr<drivers::WeatherSensors> weather_;
    std::unique_ptr<hal::Camera> camera_;  // for the vision stages; null = no camera
    std::unique_ptr<replay::ReplayMotion> replay_motion_;  // replay: the recorded commands
    std::unique_ptr<VisionStage> vision_;   // the camera stages, on camera_
    std::unique_ptr<slam::FastSlam> slam_;
    std::unique_ptr<mission::Mission> mission_;
    std::unique_ptr<control::Controller> controller_;
    std::unique_ptr<record::Recorder> recorder_;
    int64_t now_ns_ = 0;        // start of the current tick (raw recording taps, slope age)
    record::AdcVolts adc_row_;  // the raw ADC row the taps fill (record.raw_enabled)
    bool tapped_ = false;
    msg::WeatherSample sample_;
    double roll_rad_ = 0.0, pitch_rad_ = 0.0;  // chassis attitude from the accelerometer
    bool attitude_new_ = false;                 // roll_rad_/pitch_rad_ measured on this tick
    bool sample_new_ = false;
    size_t gps_fixes_seen_ = 0;
    bool fix_new_ = false;
    msg::DriveCommand last_cmd_;
    drivers::FailsafeInputs failsafe_;
    int64_t next_track_ns_ = 0;
    int64_t next_sample_ns_ = 0;
};

}  // namespace snomote::daemon
