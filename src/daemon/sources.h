#pragma once
// Where the loop's sensors come from and whether its outputs go anywhere, chosen once at
// start-up by the daemon:
//
//   rover     the drivers the config names: [gps] termios port, [adc] IIO channels, the
//             actuate stage opens actuators.backend itself
//   simulator ([sim] enabled) the world's NMEA port, ADC channels, camera and outputs
//   replay    (--replay DIR) the dataset's NMEA bytes, ADC rows and frames on the simulated
//             clock; the recorded commands feed the motion model and nothing is driven
//
// The pipeline takes the sensors (GPS receiver, weather package, and the camera for the vision
// stages); the daemon hands `outputs` to the actuate stage.

#include <array>
#include <memory>
#include <string>

#include "actuate.h"
#include "replay.h"
#include "snomote/core/config.h"
#include "snomote/hal/adc.h"
#include "snomote/hal/camera.h"
#include "snomote/hal/serial.h"
#include "snomote/weather/transfer.h"

namespace snomote::core {
class Clock;
}
namespace snomote::record {
class Recorder;
struct AdcVolts;
}
namespace snomote::sim {
class World;
}

namespace snomote::daemon {

struct SensorSources {
    std::unique_ptr<hal::SerialPort> gps;  // NMEA byte stream; null = no GPS
    // One ADC per weather channel (weather::Channel order); null = not wired.
    std::array<std::unique_ptr<hal::AdcChannel>, weather::kChannelCount> adc;
    bool weather = false;                 // build the weather package (some channel is wired)
    std::unique_ptr<hal::Camera> camera;  // null = no camera source
    // False in replay: the commands are computed and dropped, no device is opened.
    bool drive_actuators = true;
    // Devices the actuate stage drives instead of opening actuators.backend (the world's
    // outputs; in replay an empty set). Null on the rover.
    std::unique_ptr<ActuateStage::SimIo> outputs;
    // Replay only: the dataset, and its recorded commands as the motion model's input.
    replay::DatasetPtr dataset;
    std::unique_ptr<replay::ReplayMotion> motion;
    // Replay only (borrowed from `gps` / `camera`, for the end-of-run summary).
    const replay::ReplaySerialPort* replay_gps = nullptr;
    const replay::ReplayCamera* replay_camera = nullptr;
};

// The rover: a TermiosSerialPort for cfg.gps when enabled, the IIO channels of [adc] when
// enabled, the camera of [camera] (camera_source.h; `clock` outlives it). False with a
// message naming the key or file.
bool roverSources(const core::Config& cfg, core::Clock& clock, SensorSources& out,
                  std::string& error);
// The simulated world's devices (the world outlives the sources and everything they go into);
// the camera when camera.source = "sim". False with a message on an inconsistent camera.
bool worldSources(const core::Config& cfg, sim::World& world, SensorSources& out,
                  std::string& error);
// A dataset opened by replay::Dataset::open, played on `clock` (which outlives the sources).
// The ADC channels are the [adc] keys' channels that the dataset has; the camera only when it
// has frames.
void replaySources(const core::Config& cfg, replay::DatasetPtr dataset, core::Clock& clock,
                   SensorSources& out);

// Raw recording (record.raw_enabled): wraps the GPS port and the ADC channels of `sources` so
// every byte read goes to recorder.recordNmea stamped with `*now_ns`, and every channel reading
// lands in its column of `adc_row` (NaN when it failed) for the caller to record per sample.
// `recorder`, `now_ns` and `adc_row` outlive the sources.
void tapForRecording(SensorSources& sources, record::Recorder& recorder, const int64_t& now_ns,
                     record::AdcVolts& adc_row);

}  // namespace snomote::daemon
