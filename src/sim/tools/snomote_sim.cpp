// snomote-sim: tools around the simulated world.
//   snomote-sim render --scenario NAME --out DIR [--seconds S] [--frame-rate-hz R]
//                      [--world-points] [--sift-frames N]
//   snomote-sim serve --config FILE --root DIR [--port N]      (serve.cpp: hardware in the loop)
// drives the rover from the base camp towards the scenario's goal (a plain pursuit driver
// writing the motor and servo through the same hal fakes the daemon uses) and writes a dataset
// in the format of src/sim/README.md.
#include <sys/stat.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "snomote/core/config.h"
#include "snomote/sim/features.h"
#include "snomote/sim/world.h"

using namespace snomote;

namespace snomote_sim {
int serve(const std::vector<std::string>& args);  // serve.cpp
}

namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

int usage() {
    std::fprintf(stderr,
                 "usage: snomote-sim render --scenario NAME|FILE.toml --out DIR [--seconds S]\n"
                 "                          [--frame-rate-hz R] [--world-points] [--sift-frames N]\n"
                 "  NAME is a file config/scenarios/NAME.toml (rolling-hills, flat-whiteout,\n"
                 "  crevasse-field, mountain-edge). Dataset format: src/sim/README.md.\n"
                 "       snomote-sim serve --config FILE --root DIR [--port N]\n"
                 "  hardware-in-the-loop: the world in real time behind a GPS pty, a PWM/IIO\n"
                 "  sysfs tree and an MJPEG camera under DIR (src/sim/README.md).\n");
    return 2;
}

bool makeDir(const std::string& path) {
    if (::mkdir(path.c_str(), 0755) == 0 || errno == EEXIST) return true;
    std::fprintf(stderr, "snomote-sim: cannot create %s: %s\n", path.c_str(), std::strerror(errno));
    return false;
}

bool fileExists(const std::string& p) {
    struct stat st{};
    return ::stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

std::string scenarioPath(const std::string& name) {
    if (name.find('/') != std::string::npos || (name.size() > 5 && name.substr(name.size() - 5) == ".toml"))
        return name;
    const std::string rel = "config/scenarios/" + name + ".toml";
    if (fileExists(rel)) return rel;
    return std::string(SNOMOTE_SOURCE_DIR) + "/" + rel;
}

// PFM (Portable Float Map): "Pf" gray or "PF" RGB, little-endian (scale -1), rows bottom-up.
bool writePfm(const std::string& path, const cv::Mat& m) {
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return false;
    const int ch = m.channels();
    std::fprintf(f, "%s\n%d %d\n-1\n", ch == 3 ? "PF" : "Pf", m.cols, m.rows);
    for (int r = m.rows - 1; r >= 0; --r)
        std::fwrite(m.ptr<float>(r), sizeof(float), static_cast<size_t>(m.cols * ch), f);
    return std::fclose(f) == 0;
}

struct Files {
    FILE* frames = nullptr;
    FILE* nmea_raw = nullptr;
    FILE* nmea_csv = nullptr;
    FILE* actuators = nullptr;
    FILE* adc = nullptr;
    FILE* poses = nullptr;
    FILE* frame_truth = nullptr;
    FILE* horizon = nullptr;
    FILE* gps_truth = nullptr;
    FILE* weather = nullptr;
    bool open(const std::string& dir) {
        frames = std::fopen((dir + "/frames.csv").c_str(), "w");
        nmea_raw = std::fopen((dir + "/nmea.log").c_str(), "wb");
        nmea_csv = std::fopen((dir + "/nmea.csv").c_str(), "w");
        actuators = std::fopen((dir + "/actuators.csv").c_str(), "w");
        adc = std::fopen((dir + "/adc.csv").c_str(), "w");
        poses = std::fopen((dir + "/truth/poses.csv").c_str(), "w");
        frame_truth = std::fopen((dir + "/truth/frames.csv").c_str(), "w");
        horizon = std::fopen((dir + "/truth/horizon.csv").c_str(), "w");
        gps_truth = std::fopen((dir + "/truth/gps.csv").c_str(), "w");
        weather = std::fopen((dir + "/truth/weather.csv").c_str(), "w");
        return frames && nmea_raw && nmea_csv && actuators && adc && poses && frame_truth &&
               horizon && gps_truth && weather;
    }
    bool close() {
        bool ok = true;
        for (FILE* f : {frames, nmea_raw, nmea_csv, actuators, adc, poses, frame_truth, horizon, gps_truth, weather})
            if (f && std::fclose(f) != 0) ok = false;
        return ok;
    }
};

int render(const std::vector<std::string>& args) {
    std::string scenario, out;
    double seconds = 60.0, frame_rate_hz = 2.0;
    int sift_frames = 5;
    bool world_points = false;
    for (size_t i = 0; i < args.size(); ++i) {
        const std::string& a = args[i];
        const bool has_value = i + 1 < args.size();
        if (a == "--scenario" && has_value) scenario = args[++i];
        else if (a == "--out" && has_value) out = args[++i];
        else if (a == "--seconds" && has_value) seconds = std::atof(args[++i].c_str());
        else if (a == "--frame-rate-hz" && has_value) frame_rate_hz = std::atof(args[++i].c_str());
        else if (a == "--sift-frames" && has_value) sift_frames = std::atoi(args[++i].c_str());
        else if (a == "--world-points") world_points = true;
        else return usage();
    }
    if (scenario.empty() || out.empty() || !(seconds > 0) || !(frame_rate_hz > 0)) return usage();
    const std::string path = scenarioPath(scenario);
    core::Config cfg;
    core::ConfigError cerr;
    if (!core::loadConfig(path, cfg, cerr)) {
        std::fprintf(stderr, "snomote-sim: %s\n", cerr.message.c_str());
        return 2;
    }
    std::string err;
    std::unique_ptr<sim::World> world = sim::World::create(cfg, err);
    if (!world) {
        std::fprintf(stderr, "snomote-sim: %s\n", err.c_str());
        return 2;
    }
    for (const char* d : {"", "/frames", "/truth", "/truth/land", "/truth/terrain", "/truth/slope", "/truth/world"})
        if (!makeDir(out + d)) return 1;
    Files f;
    if (!f.open(out)) {
        std::fprintf(stderr, "snomote-sim: cannot write into %s\n", out.c_str());
        return 1;
    }
    if (!world->terrain().saveAsc(out + "/truth/dem.asc")) {
        std::fprintf(stderr, "snomote-sim: cannot write %s/truth/dem.asc\n", out.c_str());
        return 1;
    }
    const sim::CameraIntrinsics& k = world->intrinsics();
    const sim::CameraMount& m = world->mount();
    {
        cv::FileStorage fs(out + "/dataset.yaml", cv::FileStorage::WRITE);
        fs << "format" << "snomote-dataset-1";
        fs << "source" << "simulator";
        fs << "scenario" << path;
        fs << "seed" << static_cast<int>(cfg.sim.seed);
        fs << "loop_rate_hz" << cfg.loop.rate_hz;
        fs << "base_lat_deg" << cfg.sim.base_lat_deg << "base_lon_deg" << cfg.sim.base_lon_deg
           << "base_alt_m" << cfg.sim.base_alt_m;
        fs << "goal_east_m" << cfg.sim.goal_east_m << "goal_north_m" << cfg.sim.goal_north_m;
        fs << "utc_start_s" << static_cast<double>(cfg.sim.utc_start_s);
        fs << "gps_model" << cfg.sim.gps_model;
    }
    {
        cv::FileStorage fs(out + "/camera.yaml", cv::FileStorage::WRITE);
        fs << "width" << k.width << "height" << k.height << "fx" << k.fx << "fy" << k.fy << "cx" << k.cx
           << "cy" << k.cy;
        const cv::Matx33d K(k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
        fs << "camera_matrix" << cv::Mat(K) << "distortion" << cv::Mat::zeros(1, 5, CV_64F);
        fs << "mount_height_m" << m.height_m << "mount_forward_m" << m.forward_m << "tilt_deg" << m.tilt_deg;
    }
    std::fprintf(f.frames, "index,capture_time_ns,file\n");
    std::fprintf(f.nmea_csv, "receive_time_ns,sentence\n");
    std::fprintf(f.actuators, "time_ns,motor_period_ns,motor_duty_ns,motor_enabled,motor_forward,"
                              "servo_period_ns,servo_duty_ns,servo_enabled\n");
    std::fprintf(f.adc, "time_ns,temperature_v,humidity_v,pressure_v,accel_x_v,accel_y_v,accel_z_v,battery_v\n");
    std::fprintf(f.poses, "time_ns,east_m,north_m,up_m,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg,heading_deg,"
                          "speed_mps,steering_deg,slip\n");
    std::fprintf(f.frame_truth, "index,time_ns,cam_east_m,cam_north_m,cam_up_m,r00,r01,r02,r10,r11,r12,r20,r21,r22\n");
    std::fprintf(f.gps_truth, "time_ns,valid,true_east_m,true_north_m,true_up_m,err_east_m,err_north_m,err_up_m,"
                              "hdop,satellites,lat_deg,lon_deg,h_ellipsoid_m\n");
    std::fprintf(f.weather, "time_ns,temperature_c,pressure_kpa,humidity_pct\n");

    sim::SimPwmChannel& motor = world->motorPwm();
    sim::SimPwmChannel& servo = world->servoPwm();
    motor.setPeriodNs(50000);
    motor.setEnabled(true);
    servo.setPeriodNs(20000000);
    servo.setEnabled(true);
    const int64_t period_ns = static_cast<int64_t>(std::llround(1e9 / cfg.loop.rate_hz));
    const int64_t frame_period_ns = static_cast<int64_t>(std::llround(1e9 / frame_rate_hz));
    const int64_t end_ns = static_cast<int64_t>(std::llround(seconds * 1e9));
    int64_t next_frame_ns = 0;
    int index = 0;
    cv::Mat gray(k.height, k.width, CV_8U);
    sim::GroundTruth gt;
    double sift_raw = 0, sift_clahe = 0;
    int sift_n = 0;
    bool reached = false;
    std::string line;
    char name[64];
    while (world->timeNs() < end_ns) {
        // Pursuit driver: steer towards the goal, slow down near it.
        const sim::Pose& p = world->pose();
        const Eigen::Vector2d to_goal = world->goalEnu() - p.position_enu.head<2>();
        const double dist = to_goal.norm();
        if (dist < 3.0) reached = true;
        double err_rad = std::remainder(std::atan2(to_goal.y(), to_goal.x()) - p.yaw_rad, 2.0 * 3.14159265358979323846);
        const double steer = std::clamp(err_rad * kRadToDeg * 1.5, -cfg.sim.max_steering_deg, cfg.sim.max_steering_deg);
        const double duty = reached ? 0.0 : std::min(0.8, 0.2 + 0.05 * dist);
        motor.setDutyNs(static_cast<uint32_t>(std::lround(duty * 50000)));
        world->motorForward().set(true);
        const double pulse_us = 0.5 * (cfg.sim.servo_min_us + cfg.sim.servo_max_us) +
                                0.5 * (cfg.sim.servo_max_us - cfg.sim.servo_min_us) * steer / cfg.sim.max_steering_deg;
        servo.setDutyNs(static_cast<uint32_t>(std::lround(pulse_us * 1000.0)));
        std::fprintf(f.actuators, "%lld,%u,%u,%d,%d,%u,%u,%d\n", static_cast<long long>(world->timeNs()),
                     motor.periodNs(), motor.dutyNs(), motor.enabled(), world->motorForward().level(),
                     servo.periodNs(), servo.dutyNs(), servo.enabled());

        world->step(period_ns);
        const int64_t t = world->timeNs();
        const sim::Pose& q = world->pose();
        std::fprintf(f.poses, "%lld,%.4f,%.4f,%.4f,%.8f,%.8f,%.8f,%.8f,%.4f,%.4f,%.4f,%.4f,%.4f,%.3f,%.4f\n",
                     static_cast<long long>(t), q.position_enu.x(), q.position_enu.y(), q.position_enu.z(),
                     q.orientation.w(), q.orientation.x(), q.orientation.y(), q.orientation.z(),
                     q.roll_rad * kRadToDeg, q.pitch_rad * kRadToDeg, q.yaw_rad * kRadToDeg, q.headingDeg(),
                     world->rover().speedMps(), world->rover().steeringDeg(), world->rover().slip());
        // Raw bytes as the serial port delivers them, and one CSV row per sentence.
        uint8_t buf[512];
        long n;
        while ((n = world->gpsSerial().read(buf, sizeof buf)) > 0) {
            std::fwrite(buf, 1, static_cast<size_t>(n), f.nmea_raw);
            for (long i = 0; i < n; ++i) {
                const char c = static_cast<char>(buf[i]);
                if (c == '\n') {
                    std::fprintf(f.nmea_csv, "%lld,%s\n", static_cast<long long>(t), line.c_str());
                    line.clear();
                } else if (c != '\r') {
                    line.push_back(c);
                }
            }
        }
        if (world->gpsEmitted()) {
            const sim::GpsRecord& g = world->lastGps();
            std::fprintf(f.gps_truth, "%lld,%d,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.2f,%d,%.9f,%.9f,%.4f\n",
                         static_cast<long long>(g.time_ns), g.valid, g.true_enu.x(), g.true_enu.y(), g.true_enu.z(),
                         g.error_enu.x(), g.error_enu.y(), g.error_enu.z(), g.hdop, g.satellites, g.lat_deg,
                         g.lon_deg, g.h_ellipsoid_m);
            const sim::WeatherTruth w = world->weather().at(static_cast<double>(t) * 1e-9, q.position_enu);
            std::fprintf(f.weather, "%lld,%.3f,%.4f,%.2f\n", static_cast<long long>(t), w.temperature_c,
                         w.pressure_kpa, w.humidity_pct);
        }
        double v[sim::kAdcSignals];
        for (int i = 0; i < sim::kAdcSignals; ++i) world->adc(static_cast<sim::AdcSignal>(i)).readVolts(v[i]);
        std::fprintf(f.adc, "%lld,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f\n", static_cast<long long>(t), v[0], v[1],
                     v[2], v[3], v[4], v[5], v[6]);

        if (t >= next_frame_ns) {
            next_frame_ns += frame_period_ns;
            world->renderDueFrame(gray, &gt);
            std::snprintf(name, sizeof name, "%06d", index);
            const std::string id = name;
            if (!cv::imwrite(out + "/frames/" + id + ".png", gray) ||
                !cv::imwrite(out + "/truth/land/" + id + ".png", gt.land_mask) ||
                !cv::imwrite(out + "/truth/terrain/" + id + ".png", gt.terrain_mask) ||
                !writePfm(out + "/truth/slope/" + id + ".pfm", gt.slope_deg) ||
                (world_points && !writePfm(out + "/truth/world/" + id + ".pfm", gt.world_enu))) {
                std::fprintf(stderr, "snomote-sim: cannot write frame %s\n", id.c_str());
                return 1;
            }
            std::fprintf(f.frames, "%d,%lld,frames/%s.png\n", index, static_cast<long long>(world->frameTimeNs()),
                         id.c_str());
            const Eigen::Matrix3d& R = gt.camera.r_world_cam;
            std::fprintf(f.frame_truth, "%d,%lld,%.4f,%.4f,%.4f", index, static_cast<long long>(world->frameTimeNs()),
                         gt.camera.center_enu.x(), gt.camera.center_enu.y(), gt.camera.center_enu.z());
            for (int r = 0; r < 3; ++r)
                for (int c = 0; c < 3; ++c) std::fprintf(f.frame_truth, ",%.8f", R(r, c));
            std::fprintf(f.frame_truth, "\n");
            std::fprintf(f.horizon, "%d", index);
            for (float h : gt.horizon_row) std::fprintf(f.horizon, ",%.3f", static_cast<double>(h));
            std::fprintf(f.horizon, "\n");
            if (sift_n < sift_frames) {
                const sim::FeatureCounts c = sim::countSiftFeatures(gray, gt.terrain_mask);
                sift_raw += c.raw;
                sift_clahe += c.clahe;
                ++sift_n;
            }
            ++index;
            std::fprintf(stderr, "\rsnomote-sim: t = %.1f s, %d frames, %.0f m to the goal", static_cast<double>(t) * 1e-9,
                         index, dist);
        }
    }
    std::fprintf(stderr, "\n");
    if (!f.close()) {
        std::fprintf(stderr, "snomote-sim: write error in %s\n", out.c_str());
        return 1;
    }
    std::printf("{\"scenario\": \"%s\", \"frames\": %d, \"seconds\": %.1f, \"distance_m\": %.1f, \"reached\": %s, "
                "\"sift_frames\": %d, \"sift_raw_mean\": %.1f, \"sift_clahe_mean\": %.1f}\n",
                scenario.c_str(), index, seconds, world->rover().distanceM(), reached ? "true" : "false", sift_n,
                sift_n ? sift_raw / sift_n : 0.0, sift_n ? sift_clahe / sift_n : 0.0);
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2) return usage();
    const std::vector<std::string> args(argv + 2, argv + argc);
    if (std::strcmp(argv[1], "render") == 0) return render(args);
    if (std::strcmp(argv[1], "serve") == 0) return snomote_sim::serve(args);
    return usage();
}
