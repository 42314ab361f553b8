#pragma once
// The raw recorder: writes what the sensors delivered, as one dataset directory that
// `snomoted --replay DIR` plays back through the loop. The layout is the simulator's (written by
// `snomote-sim render`, documented in src/sim/README.md), minus the ground truth:
//
//   DIR/dataset.yaml     format: snomote-dataset-1, source: recorded   (OpenCV FileStorage YAML)
//   DIR/camera.yaml      width, height, fx, fy, cx, cy, camera_matrix, distortion,
//                        mount_height_m, mount_forward_m, tilt_deg
//   DIR/frames.csv       index,capture_time_ns,file                  (file relative to DIR)
//   DIR/frames/NNNNNN.png|jpg
//   DIR/nmea.log         the GPS bytes exactly as read, concatenated
//   DIR/nmea.csv         receive_time_ns,sentence                    (one row per line received;
//                        the sentence is the rest of the row, commas included, without CR LF)
//   DIR/actuators.csv    time_ns,motor_period_ns,motor_duty_ns,motor_enabled,motor_forward,
//                        servo_period_ns,servo_duty_ns,servo_enabled (the PWM outputs)
//   DIR/adc.csv          time_ns,temperature_v,humidity_v,pressure_v,accel_x_v,accel_y_v,
//                        accel_z_v,battery_v                         (volts at the ADC pins)
// and, beyond the simulator's files:
//   DIR/nmea_chunks.csv  receive_time_ns,offset,length  (each read of nmea.log: byte-exact replay)
//   DIR/commands.csv     time_ns,speed_mps,yaw_rate_rps,steering_deg,motor_duty,brake
// Times are the loop's monotonic clock in ns (the simulated clock in lockstep runs). An ADC
// reading that failed is an empty field.
//
// The loop thread only copies: frames into one of a few preallocated slots that an encoder
// thread turns into files; rows and NMEA bytes into preallocated buffers that sync() writes.
// Nothing is allocated per call once the first frame has sized the slots.

#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "snomote/record/file_system.h"

namespace cv {
class Mat;
}

namespace snomote::msg {
struct DriveCommand;
}

namespace snomote::record {

// Camera model written to camera.toml (the same quantities as the simulator's camera keys).
struct CameraInfo {
    int width_px = 640;
    int height_px = 480;
    double fx_px = 560.0, fy_px = 560.0;
    double cx_px = 319.5, cy_px = 239.5;
    double height_m = 0.45;  // optical centre above the chassis' ground contact
    double forward_m = 0.2;  // ahead of the chassis centre
    double tilt_deg = 8.0;   // below the chassis' forward axis
};

// The PWM outputs as the actuate stage last wrote them (columns of actuators.csv).
struct ActuatorOutputs {
    uint32_t motor_period_ns = 0;
    uint32_t motor_duty_ns = 0;
    bool motor_enabled = false;
    bool motor_forward = true;
    uint32_t servo_period_ns = 0;
    uint32_t servo_duty_ns = 0;
    bool servo_enabled = false;
};

// One reading of every weather ADC channel, in volts at the pin (columns of adc.csv).
enum AdcSignal : int {
    kAdcTemperature = 0,
    kAdcHumidity,
    kAdcPressure,
    kAdcAccelX,
    kAdcAccelY,
    kAdcAccelZ,
    kAdcBattery,
    kAdcSignals
};
struct AdcVolts {
    double volts[kAdcSignals] = {NAN, NAN, NAN, NAN, NAN, NAN, NAN};  // NaN = read failed
};

struct RawRecorderOptions {
    std::string dir;             // the dataset directory (created)
    double frame_rate_hz = 2.0;  // frames kept per second at most
    bool jpeg = false;           // false = PNG
    int jpeg_quality = 90;
    int frame_queue = 8;  // slots waiting for the encoder thread
    double sync_interval_s = 2.0;
    size_t buffer_bytes = 256 * 1024;  // per CSV / NMEA buffer
};

struct RawRecorderStats {
    uint64_t frames_written = 0;
    uint64_t frames_skipped = 0;  // above frame_rate_hz
    uint64_t frames_dropped = 0;  // queue full, stopped, or a write error
    uint64_t nmea_bytes = 0;
    uint64_t nmea_sentences = 0;
    uint64_t commands = 0;
    uint64_t actuator_samples = 0;
    uint64_t adc_samples = 0;
    uint64_t records_dropped = 0;  // NMEA reads, commands, ADC rows refused (stopped, buffer full)
    uint64_t write_errors = 0;
};

class RawRecorder {
  public:
    // Creates the directory and its metadata files; starts the encoder thread. Returns nullptr
    // and fills `error` on failure.
    static std::unique_ptr<RawRecorder> open(const RawRecorderOptions& options,
                                             const CameraInfo& camera, FileSystem& fs,
                                             std::string& error);
    ~RawRecorder();
    RawRecorder(const RawRecorder&) = delete;
    RawRecorder& operator=(const RawRecorder&) = delete;

    // Hot path. Each returns false when the record was not kept (skipped by rate, dropped, or
    // stopped). `gray` is 8-bit, one or three channels.
    bool recordFrame(const cv::Mat& gray, int64_t capture_time_ns);
    bool recordNmea(const uint8_t* bytes, size_t size, int64_t receive_time_ns);
    bool recordCommand(const msg::DriveCommand& command, int64_t time_ns);
    bool recordActuators(const ActuatorOutputs& outputs, int64_t time_ns);
    bool recordAdc(const AdcVolts& adc, int64_t time_ns);

    // Per tick: writes buffered rows and bytes, fdatasyncs every sync_interval_s. Returns false
    // on a write error.
    bool sync(int64_t now_ns, bool force = false);
    // Stops recording for good (disk policy): syncs what is buffered, closes the files.
    void stop(int64_t now_ns);
    bool stopped() const { return stopped_; }
    // True once a write failed with ENOSPC or EDQUOT (the disk is full): the owner stops it.
    bool diskFull() const { return disk_full_.load(std::memory_order_relaxed); }
    void close(int64_t now_ns) { stop(now_ns); }

    RawRecorderStats stats() const;
    const std::string& dir() const { return options_.dir; }

  private:
    class Stream;
    RawRecorder(const RawRecorderOptions& options, FileSystem& fs);
    void encoderLoop();
    void noteError(int err);
    template <class Fill>
    bool appendRow(Stream& stream, uint64_t& counter, Fill&& fill);

    RawRecorderOptions options_;
    FileSystem& fs_;
    std::unique_ptr<Stream> nmea_raw_, nmea_sentences_, nmea_chunks_, commands_, actuators_, adc_;
    char nmea_line_[256] = {};  // the sentence being assembled for nmea.csv
    size_t nmea_line_len_ = 0;
    uint64_t nmea_offset_ = 0;
    int64_t frame_period_ns_;
    int64_t last_frame_ns_ = INT64_MIN;
    int64_t last_sync_ns_ = INT64_MIN;
    bool stopped_ = false;
    std::atomic<bool> disk_full_{false};
    RawRecorderStats stats_;

    // Encoder thread and its frame slots.
    struct Slot;
    std::vector<std::unique_ptr<Slot>> slots_;
    std::vector<int> free_, queued_;  // slot indices; capacity reserved at open
    mutable std::mutex mutex_;
    std::condition_variable wake_;
    bool quit_ = false;
    uint64_t next_frame_index_ = 0;
    int slot_cols_ = 0, slot_rows_ = 0, slot_type_ = -1;  // what the slots are sized for
    std::atomic<uint64_t> frames_written_{0}, frame_errors_{0};
    int frames_csv_fd_ = -1;
    std::thread encoder_;
};

}  // namespace snomote::record
