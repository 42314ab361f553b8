#pragma once
// snomoted --replay DIR: a dataset (src/sim/README.md, include/snomote/record/raw_recorder.h;
// written by `snomote-sim render` and by the rover's raw recorder) played through the loop on
// the simulated clock, behind the same hal interfaces the drivers implement:
//
//   ReplaySerialPort  the GPS bytes by receive time (nmea_chunks.csv + nmea.log byte-exact,
//                     else nmea.csv one sentence + CR LF per row)
//   ReplayAdcChannel  one column of adc.csv: the newest row at or before now
//   ReplayCamera      frames.csv: the newest frame at or before now, read from its file
//   ReplayMotion      the recorded drive commands (commands.csv) or, without them, the PWM
//                     outputs of actuators.csv decoded through the config's servo and motor
//                     calibration: the motion model's input in place of the controller's output
//
// Dataset::open reads the CSV files once at start-up (frames stay on disk). A missing optional
// file leaves that source out; a torn or unparseable row, a chunk beyond the end of nmea.log
// or an unreadable frame is skipped and counted, never fatal. The sources read the time from
// the injected clock, so they deliver what the rover had received by the tick's start.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "snomote/hal/adc.h"
#include "snomote/hal/camera.h"
#include "snomote/hal/serial.h"
#include "snomote/msg/command.h"

namespace snomote::core {
class Clock;
struct Config;
}  // namespace snomote::core

namespace snomote::daemon::replay {

// adc.csv column order (the same as weather::Channel and record::AdcSignal).
constexpr int kAdcColumns = 7;

struct FileStats {
    bool present = false;
    uint64_t rows = 0;     // rows loaded
    uint64_t skipped = 0;  // torn, unparseable or out-of-order rows (and bad chunks)
};

struct DatasetStats {
    FileStats nmea, adc, frames, actuators, commands;
    uint64_t nmea_bytes = 0;
    uint64_t skipped() const {
        return nmea.skipped + adc.skipped + frames.skipped + actuators.skipped + commands.skipped;
    }
};

class Dataset {
public:
    struct NmeaChunk {
        int64_t time_ns;
        uint64_t offset, length;  // into nmea_bytes
    };
    struct AdcRow {
        int64_t time_ns;
        double volts[kAdcColumns];  // NaN: the reading failed (empty field)
    };
    struct FrameRow {
        int64_t time_ns;
        std::string path;  // absolute (DIR + file)
    };
    struct ActuatorRow {
        int64_t time_ns;
        uint32_t motor_period_ns, motor_duty_ns;
        bool motor_enabled, motor_forward;
        uint32_t servo_period_ns, servo_duty_ns;
        bool servo_enabled;
    };
    struct CommandRow {
        int64_t time_ns;
        double speed_mps, yaw_rate_rps, steering_deg, motor_duty;
        bool brake;
    };

    // Reads DIR. nullptr with a message when DIR or dataset.yaml is missing, the format is not
    // snomote-dataset-1, or no file holds a single usable timestamped row.
    static std::shared_ptr<const Dataset> open(const std::string& dir, std::string& error);

    const std::string& dir() const { return dir_; }
    int64_t firstTimeNs() const { return first_ns_; }
    int64_t lastTimeNs() const { return last_ns_; }
    const DatasetStats& stats() const { return stats_; }
    // One line for the log: rows per file and what was skipped.
    std::string summary() const;

    // dataset.yaml of a simulated run: its base camp (the ENU origin of truth/) and goal.
    bool has_base = false;
    double base_lat_deg = 0, base_lon_deg = 0, base_alt_m = 0;
    bool has_goal = false;
    double goal_east_m = 0, goal_north_m = 0;
    // camera.yaml (0 when absent).
    int camera_width = 0, camera_height = 0;

    std::string nmea_bytes;
    std::vector<NmeaChunk> nmea;
    std::vector<AdcRow> adc;
    std::vector<FrameRow> frames;
    std::vector<ActuatorRow> actuators;
    std::vector<CommandRow> commands;

private:
    std::string dir_;
    int64_t first_ns_ = 0, last_ns_ = 0;
    DatasetStats stats_;
};

using DatasetPtr = std::shared_ptr<const Dataset>;

class ReplaySerialPort final : public hal::SerialPort {
public:
    ReplaySerialPort(DatasetPtr data, core::Clock& clock) : data_(std::move(data)), clock_(clock) {}
    // The bytes received up to now (at most `size`); 0 when none are due or the log has ended.
    long read(uint8_t* buf, size_t size) override;
    bool isOpen() const override { return true; }
    uint64_t bytesDelivered() const { return delivered_; }
    bool finished() const { return next_ >= data_->nmea.size(); }

private:
    DatasetPtr data_;
    core::Clock& clock_;
    size_t next_ = 0;        // next chunk
    uint64_t in_chunk_ = 0;  // bytes of it already delivered
    uint64_t delivered_ = 0;
};

class ReplayAdcChannel final : public hal::AdcChannel {
public:
    ReplayAdcChannel(DatasetPtr data, int column, core::Clock& clock)
        : data_(std::move(data)), column_(column), clock_(clock) {}
    // The newest row at or before now; false before the first row and for a failed reading.
    bool readVolts(double& volts) override;

private:
    DatasetPtr data_;
    int column_;
    core::Clock& clock_;
    size_t next_ = 0;  // rows [0, next_) are at or before the last read
};

class ReplayCamera final : public hal::Camera {
public:
    ReplayCamera(DatasetPtr data, core::Clock& clock) : data_(std::move(data)), clock_(clock) {}
    // The newest frame due since the last call (older ones count as dropped), converted to
    // `gray`'s size when it differs. An unreadable or missing file counts as dropped and corrupt.
    // Decoding allocates (cv::imread); replay is not the rover's hot path.
    bool grab(cv::Mat& gray, int64_t& capture_time_ns) override;
    uint64_t framesDropped() const override { return dropped_; }
    uint64_t framesDelivered() const { return delivered_; }
    uint64_t framesCorrupt() const { return corrupt_; }

private:
    DatasetPtr data_;
    core::Clock& clock_;
    size_t next_ = 0;
    uint64_t delivered_ = 0, dropped_ = 0, corrupt_ = 0;
    cv::Mat decoded_;
};

// The recorded drive commands as the localizer's motion input.
class ReplayMotion {
public:
    ReplayMotion(DatasetPtr data, const core::Config& cfg);
    // The command in force at `now_ns`: the newest commands.csv row before it (the previous
    // tick's, as the live loop uses), else the newest actuators.csv row at or before it (the
    // outputs the rover moves under from then on); false before the first.
    bool commandAt(int64_t now_ns, msg::DriveCommand& out);
    bool fromCommands() const { return !data_->commands.empty(); }

private:
    DatasetPtr data_;
    size_t next_ = 0;
    // Calibration of the outputs (actuators.csv): servo pulse -> ski angle, duty -> speed.
    double servo_mid_us_, servo_half_us_, max_angle_deg_;
    double wheelbase_m_, speed_at_full_duty_mps_, duty_deadband_;
};

}  // namespace snomote::daemon::replay
