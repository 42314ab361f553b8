// snomote-sim serve: the simulated world in real time as its own process, behind the OS
// interfaces the rover's drivers use, for hardware-in-the-loop runs of the real snomoted:
//
//   DIR/gps-tty -> /dev/pts/N   a pseudo-terminal speaking the world's NMEA (drivers/gps)
//   DIR/sys/class/pwm/pwmchipN/{export,unexport,npwm,pwmM/{enable,period,duty_cycle,polarity}}
//                               read every tick: the motor duty and the servo pulse drive the
//                               simulated rover (drivers/pwm's SysfsPwm writes them)
//   DIR/sys/bus/iio/devices/iio:device0/{in_voltageN_raw,in_voltage_scale}
//                               the simulated ADC counts (drivers/adc's IioAdcChannel reads them)
//   http://127.0.0.1:PORT/mjpg/video.mjpg
//                               the rendered camera as multipart/x-mixed-replace JPEG parts, as
//                               the rover's Axis camera serves it (src/capture's MjpegHttpCamera)
//   DIR/snomoted-hil.toml       a complete snomoted config pointing at all of the above
//   DIR/truth.csv               per tick: CLOCK_MONOTONIC time (the daemon's mono_time_ns),
//                               the true pose, the commands the outputs encode, the true weather
//   DIR/camera-url              the MJPEG URL (the port is chosen by the kernel with --port 0)
//
// Not faked: the H-bridge direction GPIO (libgpiod needs the kernel's gpio-sim), so the config
// has motor.dir_line = -1 and the rover drives forward only. Nothing kernel-side reacts to
// `export`, so the channel directories are created up front.
// SIGTERM or SIGINT stops the loop and exits 0; the files stay for inspection.
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <arpa/inet.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "snomote/core/config.h"
#include "snomote/sim/world.h"
#include "snomote/weather/transfer.h"

using namespace snomote;

namespace snomote_sim {

namespace {

volatile std::sig_atomic_t g_stop = 0;
void onSignal(int) { g_stop = 1; }

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;
constexpr const char* kMjpegPath = "/mjpg/video.mjpg";
constexpr const char* kBoundary = "snomotesimframe";

int64_t monotonicNs() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

void sleepUntilNs(int64_t t) {
    timespec ts{static_cast<time_t>(t / 1'000'000'000), static_cast<long>(t % 1'000'000'000)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR && !g_stop) {
    }
}

bool makeDirs(const std::string& path) {
    for (size_t i = 1; i <= path.size(); ++i) {
        if (i != path.size() && path[i] != '/') continue;
        const std::string p = path.substr(0, i);
        if (::mkdir(p.c_str(), 0755) != 0 && errno != EEXIST) {
            std::fprintf(stderr, "snomote-sim serve: cannot create %s: %s\n", p.c_str(), std::strerror(errno));
            return false;
        }
    }
    return true;
}

bool writeText(const std::string& path, const std::string& text) {
    FILE* f = std::fopen(path.c_str(), "w");
    if (!f) {
        std::fprintf(stderr, "snomote-sim serve: cannot write %s: %s\n", path.c_str(), std::strerror(errno));
        return false;
    }
    const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
    return std::fclose(f) == 0 && ok;
}

// Written whole, then renamed over the old file, so a reader never sees half of it.
bool writeAtomically(const std::string& path, const std::string& text) {
    const std::string tmp = path + ".tmp";
    return writeText(tmp, text) && ::rename(tmp.c_str(), path.c_str()) == 0;
}

// The leading decimal number of a small attribute file written by SysfsPwm (which rewrites
// it in place: a shorter value may leave a stale tail after its newline). -1 when unreadable.
int64_t readNumber(int fd) {
    char buf[32];
    const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
    if (n <= 0) return -1;
    int64_t v = 0;
    ssize_t i = 0;
    for (; i < n && buf[i] >= '0' && buf[i] <= '9'; ++i) v = v * 10 + (buf[i] - '0');
    return i == 0 ? -1 : v;
}

// One fake PWM channel: the files SysfsPwm opens, kept open here for reading.
struct PwmFiles {
    std::string dir;
    int period_fd = -1, duty_fd = -1, enable_fd = -1;
    bool create(const std::string& chip_dir, int channel) {
        dir = chip_dir + "/pwm" + std::to_string(channel);
        if (!makeDirs(dir)) return false;
        for (const char* f : {"period", "duty_cycle", "enable"})
            if (!writeText(dir + "/" + f, "0\n")) return false;
        if (!writeText(dir + "/polarity", "normal\n")) return false;
        period_fd = ::open((dir + "/period").c_str(), O_RDONLY | O_CLOEXEC);
        duty_fd = ::open((dir + "/duty_cycle").c_str(), O_RDONLY | O_CLOEXEC);
        enable_fd = ::open((dir + "/enable").c_str(), O_RDONLY | O_CLOEXEC);
        return period_fd >= 0 && duty_fd >= 0 && enable_fd >= 0;
    }
    // Copies the files into the world's channel (period before duty: it refuses duty > period).
    void apply(hal::PwmChannel& ch) const {
        const int64_t period = readNumber(period_fd), duty = readNumber(duty_fd), enable = readNumber(enable_fd);
        if (period >= 0 && period <= UINT32_MAX) ch.setPeriodNs(static_cast<uint32_t>(period));
        if (duty >= 0 && duty <= UINT32_MAX) ch.setDutyNs(static_cast<uint32_t>(duty));
        if (enable >= 0) ch.setEnabled(enable == 1);
    }
    ~PwmFiles() {
        for (int fd : {period_fd, duty_fd, enable_fd})
            if (fd >= 0) ::close(fd);
    }
};

bool createChip(const std::string& pwm_root, int chip, int npwm) {
    const std::string d = pwm_root + "/pwmchip" + std::to_string(chip);
    return makeDirs(d) && writeText(d + "/export", "") && writeText(d + "/unexport", "") &&
           writeText(d + "/npwm", std::to_string(npwm) + "\n");
}

// The MJPEG server: a listening socket and the clients streaming from it, all non-blocking
// and served from the loop (a frame that would block a slow client is dropped for it).
class MjpegServer {
public:
    bool listen(int port) {
        fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
        if (fd_ < 0) return false;
        const int one = 1;
        ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
        sockaddr_in a{};
        a.sin_family = AF_INET;
        a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        a.sin_port = htons(static_cast<uint16_t>(port));
        if (::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(fd_, 4) != 0) return false;
        socklen_t len = sizeof a;
        ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
        port_ = ntohs(a.sin_port);
        return true;
    }
    int port() const { return port_; }
    bool hasClients() const {
        for (const Client& c : clients_)
            if (c.streaming) return true;
        return false;
    }
    // Accepts new clients and reads their requests; answers a GET of the stream path.
    void pump() {
        for (;;) {
            const int c = ::accept4(fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
            if (c < 0) break;
            clients_.push_back({c, "", false});
        }
        for (Client& c : clients_) {
            if (c.fd < 0 || c.streaming) continue;
            char buf[1024];
            const ssize_t n = ::recv(c.fd, buf, sizeof buf, 0);
            if (n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK)) {
                closeClient(c);
                continue;
            }
            if (n > 0) c.request.append(buf, static_cast<size_t>(n));
            if (c.request.size() > 16384) {
                closeClient(c);
                continue;
            }
            if (c.request.find("\r\n\r\n") == std::string::npos) continue;
            if (c.request.compare(0, 4, "GET ") != 0 ||
                c.request.compare(4, std::strlen(kMjpegPath), kMjpegPath) != 0) {
                sendAll(c, "HTTP/1.0 404 Not Found\r\nContent-Length: 0\r\n\r\n");
                closeClient(c);
                continue;
            }
            c.streaming = sendAll(c, std::string("HTTP/1.0 200 OK\r\nCache-Control: no-cache\r\n"
                                                 "Content-Type: multipart/x-mixed-replace; boundary=") +
                                         kBoundary + "\r\n\r\n");
        }
        clients_.erase(std::remove_if(clients_.begin(), clients_.end(), [](const Client& c) { return c.fd < 0; }),
                       clients_.end());
    }
    void sendFrame(const std::vector<uint8_t>& jpeg) {
        char head[160];
        std::snprintf(head, sizeof head, "--%s\r\nContent-Type: image/jpeg\r\nContent-Length: %zu\r\n\r\n", kBoundary,
                      jpeg.size());
        std::string part = head;
        part.append(reinterpret_cast<const char*>(jpeg.data()), jpeg.size());
        part += "\r\n";
        for (Client& c : clients_)
            if (c.streaming && !sendAll(c, part)) closeClient(c);
        ++frames_;
    }
    uint64_t frames() const { return frames_; }
    ~MjpegServer() {
        for (Client& c : clients_) closeClient(c);
        if (fd_ >= 0) ::close(fd_);
    }

private:
    struct Client {
        int fd;
        std::string request;
        bool streaming;
    };
    // Non-blocking, but waits up to 200 ms for a client that is slow to drain (one part is
    // small next to the socket buffer); false when the client is gone or stuck.
    static bool sendAll(Client& c, const std::string& s) {
        size_t off = 0;
        while (off < s.size()) {
            const ssize_t n = ::send(c.fd, s.data() + off, s.size() - off, MSG_NOSIGNAL);
            if (n > 0) {
                off += static_cast<size_t>(n);
                continue;
            }
            if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
                pollfd p{c.fd, POLLOUT, 0};
                if (::poll(&p, 1, 200) > 0) continue;
            }
            return false;
        }
        return true;
    }
    static void closeClient(Client& c) {
        if (c.fd >= 0) ::close(c.fd);
        c.fd = -1;
        c.streaming = false;
    }
    int fd_ = -1;
    int port_ = 0;
    std::vector<Client> clients_;
    uint64_t frames_ = 0;
};

int usage() {
    std::fprintf(stderr,
                 "usage: snomote-sim serve --config FILE --root DIR [--port N]\n"
                 "  runs the world of FILE (a scenario or config/sim.toml) in real time behind a\n"
                 "  GPS pty, a fake PWM/IIO sysfs tree and an MJPEG camera on 127.0.0.1:N (0 or\n"
                 "  absent: any free port) under DIR; writes DIR/snomoted-hil.toml for snomoted.\n");
    return 2;
}

}  // namespace

int serve(const std::vector<std::string>& args) {
    std::string config_path, root;
    int port = 0;
    for (size_t i = 0; i < args.size(); ++i) {
        const bool has_value = i + 1 < args.size();
        if (args[i] == "--config" && has_value) config_path = args[++i];
        else if (args[i] == "--root" && has_value) root = args[++i];
        else if (args[i] == "--port" && has_value) port = std::atoi(args[++i].c_str());
        else return usage();
    }
    if (config_path.empty() || root.empty() || port < 0 || port > 65535) return usage();
    while (root.size() > 1 && root.back() == '/') root.pop_back();
    if (root[0] != '/') {
        char cwd[4096];
        if (::getcwd(cwd, sizeof cwd)) root = std::string(cwd) + "/" + root;
    }

    core::Config cfg;
    core::ConfigError cerr;
    if (!core::loadConfig(config_path, cfg, cerr)) {
        std::fprintf(stderr, "snomote-sim serve: %s\n", cerr.message.c_str());
        return 2;
    }
    std::string err;
    std::unique_ptr<sim::World> world = sim::World::create(cfg, err);
    if (!world) {
        std::fprintf(stderr, "snomote-sim serve: %s\n", err.c_str());
        return 2;
    }

    // The GPS: a pty whose slave the daemon opens through DIR/gps-tty. The slave is held open
    // here too (raw, no echo), so the daemon may come and go without hanging the line up.
    const int master = ::posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (master < 0 || ::grantpt(master) != 0 || ::unlockpt(master) != 0) {
        std::fprintf(stderr, "snomote-sim serve: no pseudo-terminal: %s\n", std::strerror(errno));
        return 1;
    }
    const std::string slave_path = ::ptsname(master);
    const int slave = ::open(slave_path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    termios tio{};
    if (slave < 0 || ::tcgetattr(slave, &tio) != 0) {
        std::fprintf(stderr, "snomote-sim serve: %s: %s\n", slave_path.c_str(), std::strerror(errno));
        return 1;
    }
    ::cfmakeraw(&tio);
    ::tcsetattr(slave, TCSANOW, &tio);
    if (!makeDirs(root)) return 1;
    const std::string tty_link = root + "/gps-tty";
    ::unlink(tty_link.c_str());
    if (::symlink(slave_path.c_str(), tty_link.c_str()) != 0) {
        std::fprintf(stderr, "snomote-sim serve: cannot link %s: %s\n", tty_link.c_str(), std::strerror(errno));
        return 1;
    }

    // PWM: the chips and channels of [pwm], created up front (nothing reacts to export here).
    const std::string pwm_root = root + "/sys/class/pwm";
    const int motor_chip = static_cast<int>(cfg.pwm.motor_chip), servo_chip = static_cast<int>(cfg.pwm.servo_chip);
    const int npwm = static_cast<int>(std::max(cfg.pwm.motor_channel, cfg.pwm.servo_channel)) + 1;
    PwmFiles motor_files, servo_files;
    if (!createChip(pwm_root, motor_chip, npwm) || !createChip(pwm_root, servo_chip, npwm) ||
        !motor_files.create(pwm_root + "/pwmchip" + std::to_string(motor_chip), static_cast<int>(cfg.pwm.motor_channel)) ||
        !servo_files.create(pwm_root + "/pwmchip" + std::to_string(servo_chip), static_cast<int>(cfg.pwm.servo_channel)))
        return 1;

    // ADC: one raw file per wired channel of [adc], and the converter's scale (mV per count).
    const std::string iio_dir = root + "/sys/bus/iio/devices/iio:device0";
    if (!makeDirs(iio_dir)) return 1;
    const double scale_mv = sim::adc_model::kRefV * 1000.0 / (1 << sim::adc_model::kBits);
    char text[64];
    std::snprintf(text, sizeof text, "%.9g\n", scale_mv);
    if (!writeText(iio_dir + "/in_voltage_scale", text) || !writeText(iio_dir + "/name", "snomote-sim\n")) return 1;
    const int64_t channel_of[sim::kAdcSignals] = {cfg.adc.temperature_channel, cfg.adc.humidity_channel,
                                                  cfg.adc.pressure_channel,    cfg.adc.accel_x_channel,
                                                  cfg.adc.accel_y_channel,     cfg.adc.accel_z_channel,
                                                  cfg.adc.battery_channel};
    std::string raw_path[sim::kAdcSignals];
    for (int s = 0; s < sim::kAdcSignals; ++s) {
        if (channel_of[s] < 0) continue;
        raw_path[s] = iio_dir + "/in_voltage" + std::to_string(channel_of[s]) + "_raw";
        if (!writeText(raw_path[s], "0\n")) return 1;
    }

    MjpegServer mjpeg;
    if (!mjpeg.listen(port)) {
        std::fprintf(stderr, "snomote-sim serve: cannot listen on 127.0.0.1:%d: %s\n", port, std::strerror(errno));
        return 1;
    }
    const std::string url = "http://127.0.0.1:" + std::to_string(mjpeg.port()) + kMjpegPath;

    // The daemon's config: the scenario with the simulator off and every device pointing here.
    core::Config hil = cfg;
    hil.sim.enabled = false;
    hil.loop.clock = "monotonic";
    hil.gps.enabled = true;
    hil.gps.device = tty_link;
    hil.actuators.backend = "sysfs";
    hil.pwm.sysfs_dir = pwm_root;
    hil.motor.dir_line = -1;  // no fake GPIO: forward only
    hil.motor.enable_line = -1;
    hil.adc.enable = true;
    hil.adc.iio_dir = iio_dir;
    hil.adc.bits = sim::adc_model::kBits;
    hil.gpio.estop_line = -1;
    hil.gpio.led_line = -1;
    hil.can.enable = false;
    hil.record.dir = root + "/record";
    // The scenario's base camp, goal and start heading, as the daemon adopts them in lockstep.
    hil.mission.base_lat_deg = cfg.sim.base_lat_deg;
    hil.mission.base_lon_deg = cfg.sim.base_lon_deg;
    hil.mission.base_alt_m = cfg.sim.base_alt_m;
    world->enu().toGeodetic(Eigen::Vector3d(cfg.sim.goal_east_m, cfg.sim.goal_north_m, 0.0), hil.mission.goal_lat_deg,
                            hil.mission.goal_lon_deg, hil.mission.goal_alt_m);
    hil.mission.goal_alt_m = cfg.sim.base_alt_m;
    hil.mission.start_heading_deg = cfg.sim.start_heading_deg;
    // The camera: the MJPEG stream, as the rover reads its Axis camera.
    hil.camera.source = "mjpeg";
    hil.camera.url = url;
    if (!writeAtomically(root + "/snomoted-hil.toml",
                         "# Written by snomote-sim serve for a hardware-in-the-loop run of " + config_path +
                             "\n" + core::formatConfig(hil, core::Secrets::Include)) ||
        !writeAtomically(root + "/camera-url", url + "\n"))
        return 1;

    FILE* truth = std::fopen((root + "/truth.csv").c_str(), "w");
    if (!truth) {
        std::fprintf(stderr, "snomote-sim serve: cannot write %s/truth.csv\n", root.c_str());
        return 1;
    }
    std::fprintf(truth, "mono_time_ns,sim_time_ns,east_m,north_m,up_m,roll_deg,pitch_deg,yaw_deg,heading_deg,"
                        "speed_mps,motor_duty,steering_deg,temperature_c,pressure_kpa,humidity_pct\n");

    struct sigaction sa{};
    sa.sa_handler = onSignal;
    sigemptyset(&sa.sa_mask);
    ::sigaction(SIGTERM, &sa, nullptr);
    ::sigaction(SIGINT, &sa, nullptr);
    ::signal(SIGPIPE, SIG_IGN);

    std::fprintf(stderr, "snomote-sim serve: gps %s -> %s, pwm %s, iio %s, camera %s\n", tty_link.c_str(),
                 slave_path.c_str(), pwm_root.c_str(), iio_dir.c_str(), url.c_str());
    std::fprintf(stderr, "snomote-sim serve: ready: snomoted --config %s/snomoted-hil.toml\n", root.c_str());

    const int64_t period_ns = static_cast<int64_t>(std::llround(1e9 / cfg.loop.rate_hz));
    const int64_t frame_period_ns = static_cast<int64_t>(std::llround(1e9 / cfg.sim.camera_rate_hz));
    world->motorForward().set(true);
    cv::Mat gray(world->intrinsics().height, world->intrinsics().width, CV_8U);
    std::vector<uint8_t> jpeg;
    const std::vector<int> jpeg_params = {cv::IMWRITE_JPEG_QUALITY, 85};
    uint64_t nmea_dropped = 0, late_ticks = 0;
    int64_t next_frame_ns = 0;
    const int64_t t0 = monotonicNs();
    int64_t deadline = t0;
    char discard[256];
    while (!g_stop) {
        // Real time: step as many periods as have passed (a slow tick is caught up, not lost).
        sleepUntilNs(deadline);
        if (g_stop) break;
        motor_files.apply(world->motorPwm());
        servo_files.apply(world->servoPwm());
        world->step(period_ns);
        deadline += period_ns;
        const int64_t now = monotonicNs();
        if (now - deadline > 5 * period_ns) {
            ++late_ticks;
            deadline = now;  // far behind (the machine stalled): resynchronise
        }

        size_t n = 0;
        const char* bytes = world->lastGpsBytes(n);
        if (world->gpsEmitted() && n > 0) {
            const ssize_t w = ::write(master, bytes, n);
            if (w != static_cast<ssize_t>(n)) ++nmea_dropped;  // nobody reading: the pty is full
        }
        while (::read(master, discard, sizeof discard) > 0) {
        }
        // Nobody has read for seconds (no daemon yet): drop the backlog, so a daemon starting
        // later gets current sentences rather than a burst of stale ones.
        int pending = 0;
        if (::ioctl(slave, FIONREAD, &pending) == 0 && pending > 2048) ::tcflush(slave, TCIFLUSH);

        for (int s = 0; s < sim::kAdcSignals; ++s) {
            if (raw_path[s].empty()) continue;
            double v = 0.0;
            world->adc(static_cast<sim::AdcSignal>(s)).readVolts(v);
            const int64_t raw = weather::voltsToRaw(v, scale_mv, 0.0, sim::adc_model::kBits);
            // In place, fixed width, one pwrite: IioAdcChannel keeps the raw file open and preads
            // it (as sysfs re-reads the converter), so a renamed new file would never be seen.
            char line[16];
            const int len = std::snprintf(line, sizeof line, "%04lld\n", static_cast<long long>(raw));
            const int fd = ::open(raw_path[s].c_str(), O_WRONLY | O_CLOEXEC);
            if (fd >= 0) {
                if (::pwrite(fd, line, static_cast<size_t>(len), 0) != len) {
                }
                ::close(fd);
            }
        }

        const sim::Pose& p = world->pose();
        const sim::ActuatorState cmd = world->actuatorState();
        const sim::WeatherTruth w = world->weather().at(static_cast<double>(world->timeNs()) * 1e-9, p.position_enu);
        std::fprintf(truth, "%lld,%lld,%.4f,%.4f,%.4f,%.3f,%.3f,%.3f,%.3f,%.4f,%.4f,%.3f,%.3f,%.4f,%.2f\n",
                     static_cast<long long>(now), static_cast<long long>(world->timeNs()), p.position_enu.x(),
                     p.position_enu.y(), p.position_enu.z(), p.roll_rad * kRadToDeg, p.pitch_rad * kRadToDeg,
                     p.yaw_rad * kRadToDeg, p.headingDeg(), world->rover().speedMps(), cmd.motor_duty,
                     cmd.steering_deg, w.temperature_c, w.pressure_kpa, w.humidity_pct);
        std::fflush(truth);

        mjpeg.pump();
        if (mjpeg.hasClients() && world->timeNs() >= next_frame_ns) {
            next_frame_ns = world->timeNs() + frame_period_ns;
            world->renderDueFrame(gray, nullptr);
            if (cv::imencode(".jpg", gray, jpeg, jpeg_params)) mjpeg.sendFrame(jpeg);
        }
    }
    std::fclose(truth);
    ::close(slave);
    ::close(master);
    std::fprintf(stderr,
                 "snomote-sim serve: stopped at t = %.1f s: %.1f m driven, %llu NMEA bursts dropped, %llu stalls, "
                 "%llu frames streamed\n",
                 static_cast<double>(world->timeNs()) * 1e-9, world->rover().distanceM(),
                 static_cast<unsigned long long>(nmea_dropped), static_cast<unsigned long long>(late_ticks),
                 static_cast<unsigned long long>(mjpeg.frames()));
    return 0;
}

}  // namespace snomote_sim
