#pragma once
// The simulated consumer GPS (thesis table 1: Globalsat, 10 m rated) at 1 Hz, emitting real
// NMEA 0183 (GGA, GSA, RMC, GST with checksums) through a hal::SerialPort, with two error
// models (config sim.gps_model):
//   thesis:    truth + zero-mean Gaussian noise (thesis 4.4), sigma = sim.gps_sigma_m per
//              horizontal axis, 1.5 sigma vertical, HDOP fixed at 1.0.
//   realistic: a slowly wandering bias (first-order Gauss-Markov, sim.gps_bias_sd_m,
//              sim.gps_bias_tau_s) plus white noise of HDOP (VDOP) times sim.gps_uere_m, the
//              DOPs and satellite count varying slowly, and occasional dropouts (no fix).

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "snomote/hal/serial.h"

namespace snomote::core {
struct Config;
}

namespace snomote::sim {

// WGS84 <-> local ENU anchored at the base camp (GeographicLib::LocalCartesian).
class EnuFrame {
public:
    EnuFrame(double lat0_deg, double lon0_deg, double h0_m);
    ~EnuFrame();
    EnuFrame(const EnuFrame&) = delete;
    EnuFrame& operator=(const EnuFrame&) = delete;
    void toGeodetic(const Eigen::Vector3d& enu, double& lat_deg, double& lon_deg,
                    double& h_m) const;
    Eigen::Vector3d toEnu(double lat_deg, double lon_deg, double h_m) const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

struct GpsParams {
    uint64_t seed = 1;
    bool realistic = false;
    double rate_hz = 1.0;
    double sigma_m = 4.1;
    double bias_sd_m = 3.0;
    double bias_tau_s = 300.0;
    double uere_m = 2.0;
    double dropouts_per_hour = 4.0;
    double dropout_mean_s = 8.0;
    int64_t utc_start_s = 1242820800;  // UTC of simulated time 0
    static GpsParams fromConfig(const core::Config& cfg);
};

// Geoid separation written in GGA (fixed: the simulator has no geoid model); the altitude
// field is ellipsoidal height minus this.
constexpr double kSimGeoidSeparationM = 8.0;

// One emitted fix and its truth, for ground truth files and tests.
struct GpsRecord {
    int64_t time_ns = 0;        // simulated monotonic time of emission
    double utc_s = 0.0;         // UTC seconds since 1970 written in the sentences
    bool valid = false;         // false during a dropout (no position written)
    Eigen::Vector3d true_enu = Eigen::Vector3d::Zero();
    Eigen::Vector3d error_enu = Eigen::Vector3d::Zero();  // reported minus true
    double lat_deg = 0.0, lon_deg = 0.0, h_ellipsoid_m = 0.0;  // reported (true + error)
    double hdop = 1.0, vdop = 1.5, pdop = 1.8;
    int satellites = 0;
    double sigma_east_m = 0.0, sigma_north_m = 0.0, sigma_up_m = 0.0;  // as written in GST
};

class GpsModel {
public:
    GpsModel(const GpsParams& params, const EnuFrame& frame);
    // Called every simulation step with the true antenna position and ground velocity.
    // When a fix is due (every 1 / rate_hz), writes its sentences into `out` (at most
    // kMaxBurst bytes), fills `record`, and returns the byte count; else returns 0.
    static constexpr size_t kMaxBurst = 512;
    size_t update(int64_t time_ns, const Eigen::Vector3d& true_enu, double speed_mps,
                  double course_deg, char* out, GpsRecord& record);
    const GpsParams& params() const { return p_; }

private:
    GpsParams p_;
    const EnuFrame& frame_;
    uint64_t rng_state_;
    int64_t next_fix_ns_ = 0;
    Eigen::Vector3d bias_ = Eigen::Vector3d::Zero();
    double dop_state_ = 0.0;
    double dropout_left_s_ = 0.0;
    int64_t fixes_ = 0;
};

// A hal::SerialPort carrying the GPS bytes: a bounded FIFO (64 KiB, oldest bytes dropped
// and counted when the daemon does not read).
class SimSerialPort final : public hal::SerialPort {
public:
    SimSerialPort();
    long read(uint8_t* buf, size_t size) override;
    bool isOpen() const override { return open_; }
    // Queues bytes as if they arrived on the link now.
    void push(const char* data, size_t n);
    // Tests: a link that is down returns -1 from read().
    void setOpen(bool open) { open_ = open; }
    uint64_t bytesDropped() const { return dropped_; }

private:
    std::vector<uint8_t> ring_;
    size_t head_ = 0, size_ = 0;
    bool open_ = true;
    uint64_t dropped_ = 0;
};

// NMEA helpers (also used by tests): XOR of the bytes between '$' and '*'.
uint8_t nmeaChecksum(const char* body, size_t n);

}  // namespace snomote::sim
