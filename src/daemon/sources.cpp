#include "sources.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "camera_source.h"
#include "sim_hardware.h"
#include "snomote/core/log.h"
#include "snomote/drivers/iio_adc.h"
#include "snomote/gps/termios_serial_port.h"
#include "snomote/record/recorder.h"
#include "snomote/sim/world.h"

namespace snomote::daemon {
namespace {

class BorrowedSerial final : public hal::SerialPort {
public:
    explicit BorrowedSerial(hal::SerialPort& p) : p_(p) {}
    long read(uint8_t* buf, size_t size) override { return p_.read(buf, size); }
    bool isOpen() const override { return p_.isOpen(); }

private:
    hal::SerialPort& p_;
};

class BorrowedAdc final : public hal::AdcChannel {
public:
    explicit BorrowedAdc(hal::AdcChannel& a) : a_(a) {}
    bool readVolts(double& volts) override { return a_.readVolts(volts); }
    bool lastAtRail() const override { return a_.lastAtRail(); }

private:
    hal::AdcChannel& a_;
};

class BorrowedCamera final : public hal::Camera {
public:
    explicit BorrowedCamera(hal::Camera& c) : c_(c) {}
    bool grab(cv::Mat& gray, int64_t& t) override { return c_.grab(gray, t); }
    uint64_t framesDropped() const override { return c_.framesDropped(); }

private:
    hal::Camera& c_;
};

// A port whose reads are also written to the raw dataset.
class RecordingSerial final : public hal::SerialPort {
public:
    RecordingSerial(std::unique_ptr<hal::SerialPort> p, record::Recorder& rec, const int64_t& now)
        : p_(std::move(p)), rec_(rec), now_(now) {}
    long read(uint8_t* buf, size_t size) override {
        const long n = p_->read(buf, size);
        if (n > 0) rec_.recordNmea(buf, static_cast<size_t>(n), now_);
        return n;
    }
    bool isOpen() const override { return p_->isOpen(); }

private:
    std::unique_ptr<hal::SerialPort> p_;
    record::Recorder& rec_;
    const int64_t& now_;
};

// A channel whose readings are also kept in one column of the raw ADC row.
class RecordingAdc final : public hal::AdcChannel {
public:
    RecordingAdc(std::unique_ptr<hal::AdcChannel> a, double& slot) : a_(std::move(a)), slot_(slot) {}
    bool readVolts(double& volts) override {
        const bool ok = a_->readVolts(volts);
        slot_ = ok ? volts : std::numeric_limits<double>::quiet_NaN();
        return ok;
    }
    bool lastAtRail() const override { return a_->lastAtRail(); }

private:
    std::unique_ptr<hal::AdcChannel> a_;
    double& slot_;
};

// The [adc] channel numbers in weather::Channel order (-1 = not wired).
std::array<int64_t, weather::kChannelCount> adcChannels(const core::Config& cfg) {
    return {cfg.adc.temperature_channel, cfg.adc.humidity_channel, cfg.adc.pressure_channel,
            cfg.adc.accel_x_channel,     cfg.adc.accel_y_channel,  cfg.adc.accel_z_channel,
            cfg.adc.battery_channel};
}

}  // namespace

bool roverSources(const core::Config& cfg, core::Clock& clock, SensorSources& out,
                  std::string& error) {
    if (!openCamera(cfg, clock, out.camera, error)) return false;
    if (cfg.gps.enabled) {
        gps::TermiosSerialPortOptions p;
        p.device = cfg.gps.device;
        p.baud = static_cast<int>(cfg.gps.baud);
        p.reopen_initial_s = cfg.gps.reopen_initial_s;
        p.reopen_max_s = std::max(cfg.gps.reopen_max_s, cfg.gps.reopen_initial_s);
        if (gps::TermiosSerialPort::baudConstant(p.baud) == 0) {
            error = cfg.source_path + ": gps.baud: " + std::to_string(cfg.gps.baud) +
                    " is not a baud rate this system supports";
            return false;
        }
        // Not opened yet: the first poll does, and reopens with back-off (a missing device is
        // "GPS lost", not a start-up failure).
        out.gps = std::make_unique<gps::TermiosSerialPort>(p);
    }
    if (cfg.adc.enable) {
        const auto channels = adcChannels(cfg);
        for (int c = 0; c < weather::kChannelCount; ++c) {
            if (channels[c] < 0) continue;
            out.adc[c] = drivers::IioAdcChannel::open(cfg.adc.iio_dir, static_cast<int>(channels[c]),
                                                      static_cast<int>(cfg.adc.bits), error);
            if (!out.adc[c]) return false;
        }
        out.weather = true;
    }
    return true;
}

bool worldSources(const core::Config& cfg, sim::World& world, SensorSources& out,
                  std::string& error) {
    if (cfg.camera.source == "sim") {
        if (world.intrinsics().width != cfg.slam.camera_width_px ||
            world.intrinsics().height != cfg.slam.camera_height_px) {
            error = cfg.source_path +
                    ": sim.camera_width_px/height_px must equal slam.camera_width_px/height_px "
                    "(the camera the vision stages expect)";
            return false;
        }
        // The simulator renders at its own rate; the vision stages and the localizer run on
        // every frame it renders, whatever the rover's camera.rate_hz says.
        if (cfg.sim.camera_rate_hz != cfg.camera.rate_hz)
            SNOMOTE_WARN("sources", "sim.camera_rate_hz = %.3g differs from camera.rate_hz = %.3g: the vision "
                         "stages and the localizer run on the simulator's %.3g frames a second",
                         cfg.sim.camera_rate_hz, cfg.camera.rate_hz, cfg.sim.camera_rate_hz);
        out.camera = std::make_unique<BorrowedCamera>(world.camera());
    } else if (cfg.camera.source != "none") {
        error = cfg.source_path + ": camera.source = \"" + cfg.camera.source +
                "\": with [sim] enabled the camera is \"sim\" or \"none\"";
        return false;
    }
    out.gps = std::make_unique<BorrowedSerial>(world.gpsSerial());
    static const sim::AdcSignal kSignal[weather::kChannelCount] = {
        sim::AdcSignal::Temperature, sim::AdcSignal::Humidity, sim::AdcSignal::Pressure,
        sim::AdcSignal::AccelX,      sim::AdcSignal::AccelY,   sim::AdcSignal::AccelZ,
        sim::AdcSignal::Battery};
    for (int c = 0; c < weather::kChannelCount; ++c)
        out.adc[c] = std::make_unique<BorrowedAdc>(world.adc(kSignal[c]));
    out.weather = true;
    out.outputs = std::make_unique<ActuateStage::SimIo>();
    out.outputs->outputs = simActuatorHardware(world);
    return true;
}

void replaySources(const core::Config& cfg, replay::DatasetPtr dataset, core::Clock& clock,
                   SensorSources& out) {
    if (!dataset->nmea.empty()) {
        auto port = std::make_unique<replay::ReplaySerialPort>(dataset, clock);
        out.replay_gps = port.get();
        out.gps = std::move(port);
    }
    if (!dataset->adc.empty()) {
        // adc.csv has one column per sensor; the config says which sensors the rover has.
        const auto channels = adcChannels(cfg);
        for (int c = 0; c < weather::kChannelCount; ++c)
            if (channels[c] >= 0) out.adc[c] = std::make_unique<replay::ReplayAdcChannel>(dataset, c, clock);
        out.weather = true;
    }
    if (!dataset->frames.empty()) {
        auto cam = std::make_unique<replay::ReplayCamera>(dataset, clock);
        out.replay_camera = cam.get();
        out.camera = std::move(cam);
    }
    if (!dataset->commands.empty() || !dataset->actuators.empty())
        out.motion = std::make_unique<replay::ReplayMotion>(dataset, cfg);
    out.drive_actuators = false;
    out.outputs = std::make_unique<ActuateStage::SimIo>();  // no devices: nothing is driven
    out.dataset = std::move(dataset);
}

void tapForRecording(SensorSources& sources, record::Recorder& recorder, const int64_t& now_ns,
                     record::AdcVolts& adc_row) {
    static_assert(static_cast<int>(record::kAdcSignals) == weather::kChannelCount,
                  "adc.csv columns are the weather channels");
    if (sources.gps) sources.gps = std::make_unique<RecordingSerial>(std::move(sources.gps), recorder, now_ns);
    for (int c = 0; c < weather::kChannelCount; ++c)
        if (sources.adc[c]) sources.adc[c] = std::make_unique<RecordingAdc>(std::move(sources.adc[c]), adc_row.volts[c]);
}

}  // namespace snomote::daemon
