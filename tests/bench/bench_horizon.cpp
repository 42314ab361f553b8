// snomote-bench horizon: ground segmentation accuracy and time per frame of the horizon line
// (HL, thesis 3.1.4) and the baselines AHT, AHT-S and RG (3.1.1-3.1.2) against labelled masks.
//
// A dataset is either a folder with images/NAME.{jpg,png} and masks/land/NAME.png (white =
// ground), or a simulator scenario (config/scenarios/NAME.toml) rendered at seeded poses along
// and around its traverse, with the renderer's true land mask (--sim-truth terrain: its terrain
// mask, distant mountains = not ground, the thesis' convention). Default: every scenario and
// every folder under the shipped real-set root (../shared/data/horizon/); --scenarios A,B picks
// scenarios (none: --scenarios none), --data-root DIR replaces the folder root, --images/--masks
// name one folder. Both kinds go through the same evaluation loop. The algorithms see only the
// gray image and the flat-ground horizon predicted from the camera pose (the simulator's pose
// with accelerometer-like noise; a level camera for the real sets, which carry no pose), with
// the parameters of the built-in config defaults: nothing is derived from the labels or tuned
// per dataset.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "bench.h"
#include "json.h"
#include "snomote/core/config.h"
#include "snomote/sim/camera_model.h"
#include "snomote/sim/renderer.h"
#include "snomote/sim/rover.h"
#include "snomote/sim/terrain.h"
#include "snomote/sim/world.h"
#include "snomote/vision/baselines.h"
#include "snomote/vision/horizon.h"
#include "snomote/vision/terrain_horizon.h"

namespace snomote::bench {
namespace {

namespace fs = std::filesystem;

struct Dataset {
    std::string name;
    fs::path images;
    fs::path masks;
};

struct Frame {
    fs::path image;
    fs::path mask;
};

// PRED: the predicted horizon alone (over the --dem-* terrain map where given, else the
// flat-ground line) as the ground mask: what eq. 16's prediction is worth without the image.
const char* const kMethods[] = {"HL", "AHT", "AHT-S", "RG", "PRED"};

bool isDataset(const fs::path& dir) {
    std::error_code ec;
    return fs::is_directory(dir / "images", ec) && fs::is_directory(dir / "masks" / "land", ec);
}

// Every dataset folder directly under `root` (or `root` itself).
void scanRoot(const fs::path& root, std::vector<Dataset>& out) {
    std::error_code ec;
    if (isDataset(root)) {
        out.push_back({root.filename().string(), root / "images", root / "masks" / "land"});
        return;
    }
    std::vector<fs::path> dirs;
    for (const auto& e : fs::directory_iterator(root, ec))
        if (e.is_directory(ec) && isDataset(e.path())) dirs.push_back(e.path());
    std::sort(dirs.begin(), dirs.end());
    for (const auto& d : dirs) out.push_back({d.filename().string(), d / "images", d / "masks" / "land"});
}

// Images with a mask of the same stem, sorted by name.
std::vector<Frame> listFrames(const Dataset& ds, int& missing) {
    std::vector<Frame> frames;
    std::error_code ec;
    missing = 0;
    for (const auto& e : fs::directory_iterator(ds.images, ec)) {
        const std::string ext = e.path().extension().string();
        if (ext != ".jpg" && ext != ".jpeg" && ext != ".png" && ext != ".JPG" && ext != ".PNG")
            continue;
        const fs::path mask = ds.masks / (e.path().stem().string() + ".png");
        if (!fs::exists(mask, ec)) {
            ++missing;
            continue;
        }
        frames.push_back({e.path(), mask});
    }
    std::sort(frames.begin(), frames.end(),
              [](const Frame& a, const Frame& b) { return a.image < b.image; });
    return frames;
}

double errorPct(const cv::Mat& pred, const cv::Mat& truth) {
    cv::Mat diff;
    cv::compare(pred, truth, diff, cv::CMP_NE);
    return 100.0 * cv::countNonZero(diff) / static_cast<double>(truth.total());
}

struct MethodStats {
    std::vector<double> errors;
    double seconds = 0.0;
    int fallbacks = 0;
};

// The segmenters for one frame size, rebuilt when the size changes.
struct Segmenters {
    cv::Size size;
    std::unique_ptr<vision::HorizonDetector> hl;
    std::unique_ptr<vision::GroundBaselines> base;
    cv::Mat pred_mask;  // PRED
};


bool parseMethods(const std::string& list, std::vector<std::string>& out) {
    std::stringstream ss(list);
    std::string m;
    while (std::getline(ss, m, ',')) {
        if (std::find_if(std::begin(kMethods), std::end(kMethods),
                         [&](const char* k) { return m == k; }) == std::end(kMethods)) {
            std::fprintf(stderr, "horizon: unknown method '%s' (HL, AHT, AHT-S, RG, PRED)\n", m.c_str());
            return false;
        }
        out.push_back(m);
    }
    return !out.empty();
}

void writeOverlay(const fs::path& dir, const std::string& name, const cv::Mat& gray,
                  const cv::Mat& pred, const cv::Mat& truth) {
    std::error_code ec;
    fs::create_directories(dir, ec);
    // Gray image; red tint = predicted ground but sky, blue tint = missed ground.
    cv::Mat bgr;
    cv::cvtColor(gray, bgr, cv::COLOR_GRAY2BGR);
    for (int y = 0; y < gray.rows; ++y) {
        for (int x = 0; x < gray.cols; ++x) {
            const bool p = pred.at<uint8_t>(y, x) != 0;
            const bool t = truth.at<uint8_t>(y, x) != 0;
            if (p == t) continue;
            cv::Vec3b& c = bgr.at<cv::Vec3b>(y, x);
            c = p ? cv::Vec3b(c[0] / 2, c[1] / 2, 255) : cv::Vec3b(255, c[1] / 2, c[2] / 2);
        }
    }
    cv::imwrite((dir / (fs::path(name).stem().string() + ".png")).string(), bgr);
}

// The gray image with the true sky/land boundary (green), HL's horizon (red) and HL's
// candidate segments (yellow, brighter = heavier), to see which edge HL followed and why.
// `terrain_rows`: the terrain-predicted horizon (--dem-*), drawn in blue, or null.
void writeLines(const fs::path& dir, const std::string& name, const cv::Mat& gray,
                const cv::Mat& truth, const vision::HorizonDetector& hl,
                const std::vector<float>* terrain_rows) {
    cv::Mat bgr;
    cv::cvtColor(gray, bgr, cv::COLOR_GRAY2BGR);
    const std::vector<vision::Segment>& cands = hl.candidates();
    float w_max = 1e-12F;
    for (const vision::Segment& c : cands) w_max = std::max(w_max, c.weight);
    const double inv_s = 1.0 / hl.workScale();
    for (const vision::Segment& c : cands) {
        const double k = 0.25 + 0.75 * static_cast<double>(c.weight / w_max);
        auto full = [&](float v) { return cvRound((static_cast<double>(v) + 0.5) * inv_s - 0.5); };
        const cv::Point a(full(c.a.x), full(c.a.y));
        const cv::Point b(full(c.b.x), full(c.b.y));
        cv::line(bgr, a, b, cv::Scalar(0, 255 * k, 255 * k), 1);
    }
    for (int x = 0; x < gray.cols; ++x) {
        for (int y = 1; y < gray.rows; ++y)
            if (truth.at<uint8_t>(y, x) != truth.at<uint8_t>(y - 1, x))
                bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(0, 200, 0);
        if (terrain_rows != nullptr) {
            const int t = cvRound((*terrain_rows)[static_cast<size_t>(x)]);
            if (t >= 0 && t < gray.rows) bgr.at<cv::Vec3b>(t, x) = cv::Vec3b(255, 80, 0);
        }
        const int r = cvRound(hl.result().rows[static_cast<size_t>(x)]);
        if (r >= 0 && r < gray.rows) bgr.at<cv::Vec3b>(r, x) = cv::Vec3b(0, 0, 255);
    }
    cv::imwrite((dir / (fs::path(name).stem().string() + "_lines.png")).string(), bgr);
    // The frame and its truth as the algorithms saw them, to rerun or inspect one frame.
    cv::imwrite((dir / (fs::path(name).stem().string() + "_gray.png")).string(), gray);
    cv::imwrite((dir / (fs::path(name).stem().string() + "_truth.png")).string(), truth);
}

// One labelled frame of a dataset: the gray image the algorithms see, the ground mask they are
// scored against (255 = ground) and the horizon predicted from the camera pose.
struct Labelled {
    cv::Mat gray;
    cv::Mat truth;
    vision::HorizonLine predicted;
    std::string name;
    // Sequences (--sequence): false on a frame that continues the previous one, whose HL
    // then keeps its temporal prior; the scene's shift to the right since that frame (the
    // heading change as the rover would measure it, frame pixels). Independent frames: true.
    bool sequence_start = true;
    double prior_shift_x_px = 0.0;
    // --dem-spacing: the horizon predicted from a degraded elevation model of the scene and
    // the measured pose (DemOptions), one row per column; HL then scores eq. 16 over it.
    bool has_terrain = false;
    std::vector<float> terrain_rows;
    // The simulator's terrain mask (distant mountains = not ground) beside `truth`, for
    // --decompose's share of the error on the ring; empty for the real frames.
    cv::Mat terrain_truth;
};

// --dem-*: what HL gets as the "current terrain map" of eq. 16 on the simulator, made as a
// real DEM would be and never the simulator's terrain itself: posts every `spacing_m` (each the
// mean of the true height over its cell, 3 x 3 samples), N(0, noise_m) added to every post,
// the plain beyond the simulated grid at its border's height and the distant mountain ring as
// a ridge at its distance around the base camp (its top at the renderer's elevation angle seen
// from there). The pose HL is given: the camera position off by N(0, pos_err_m) east and north,
// its height the DEM's ground at that position plus the camera's height above the ground (the
// rover stands on it), the heading off by +-yaw_err_deg (random sign), roll and pitch off as
// for the flat-ground prediction. Saved as an ESRI ASCII grid and loaded through
// vision::ElevationGrid::loadAsciiGrid, as the daemon would load the field engineer's file.
struct DemOptions {
    double spacing_m = 0.0;  // 0 = off (the flat-ground prediction only)
    double noise_m = 2.0;
    double yaw_err_deg = 0.0;
    double pos_err_m = 2.0;
    double min_range_m = 2.0;  // the predictor's march starts here (TerrainHorizonParams)
};


// A dataset's frames, one at a time: fills `out` for frame i in [0, count()); false when the
// frame cannot be read (counted, skipped).
class FrameSource {
  public:
    virtual ~FrameSource() = default;
    virtual int count() const = 0;
    virtual bool get(int i, Labelled& out) = 0;
};

// The flat-ground horizon of a level camera with f = width, through the image centre: what the
// real sets, which carry no pose, get as the prediction.
vision::HorizonLine levelPrediction(cv::Size size) {
    const double f_px = size.width;
    return vision::predictHorizonFlatGround(0.0, 0.0, f_px, f_px, 0.5 * (size.width - 1),
                                            0.5 * (size.height - 1));
}

// A labelled folder (images/, masks/land/), optionally resized.
class FolderSource : public FrameSource {
  public:
    FolderSource(std::vector<Frame> frames, cv::Size force) : frames_(std::move(frames)), force_(force) {}
    int count() const override { return static_cast<int>(frames_.size()); }
    bool get(int i, Labelled& out) override {
        const Frame& f = frames_[static_cast<size_t>(i)];
        color_ = cv::imread(f.image.string(), cv::IMREAD_COLOR);
        truth_raw_ = cv::imread(f.mask.string(), cv::IMREAD_GRAYSCALE);
        if (color_.empty() || truth_raw_.empty()) return false;
        cv::cvtColor(color_, out.gray, cv::COLOR_BGR2GRAY);
        if (force_.area() > 0 && out.gray.size() != force_)
            cv::resize(out.gray, out.gray, force_, 0, 0, cv::INTER_AREA);
        if (truth_raw_.size() != out.gray.size())
            cv::resize(truth_raw_, truth_raw_, out.gray.size(), 0, 0, cv::INTER_NEAREST);
        cv::threshold(truth_raw_, out.truth, 127, 255, cv::THRESH_BINARY);
        out.predicted = levelPrediction(out.gray.size());
        out.name = f.image.filename().string();
        return true;
    }

  private:
    std::vector<Frame> frames_;
    cv::Size force_;
    cv::Mat color_, truth_raw_;
};

// A scenario's world: config/sim.toml with the scenario's [sim] section (into `cfg`).
std::unique_ptr<sim::World> loadScenario(const std::string& scenario, core::Config& cfg,
                                         std::string& err) {
    const std::string src = SNOMOTE_SOURCE_DIR;
    core::Config scen;
    core::ConfigError cerr;
    if (!core::loadConfig(src + "/config/sim.toml", cfg, cerr) ||
        !core::loadConfig(src + "/config/scenarios/" + scenario + ".toml", scen, cerr)) {
        err = cerr.message;
        return nullptr;
    }
    cfg.sim = scen.sim;
    return sim::World::create(cfg, err);
}

// Frame `index` at the chassis pose (settled on the terrain) with its true mask and the
// flat-ground horizon of the camera pose tilted by the attitude error (as an accelerometer
// would measure it).
void renderPose(sim::World& world, double east_m, double north_m, double yaw_rad,
                double roll_err_rad, double pitch_err_rad, int index, bool terrain_truth,
                sim::GroundTruth& truth, Labelled& out) {
    const sim::Pose pose = world.rover().settle(0, east_m, north_m, yaw_rad);
    const sim::CameraPose cam = sim::cameraPose(pose, world.mount());
    world.renderer().render(cam, static_cast<uint64_t>(index) + 1, out.gray, &truth);
    (terrain_truth ? truth.terrain_mask : truth.land_mask).copyTo(out.truth);
    truth.terrain_mask.copyTo(out.terrain_truth);
    const Eigen::Matrix3d err = (Eigen::AngleAxisd(roll_err_rad, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(pitch_err_rad, Eigen::Vector3d::UnitX()))
                                    .toRotationMatrix();
    const Eigen::Vector3d up = err * (cam.r_world_cam.transpose() * Eigen::Vector3d::UnitZ());
    const sim::CameraIntrinsics& k = world.intrinsics();
    out.predicted =
        vision::predictHorizonFromUp(cv::Vec3d(up.x(), up.y(), up.z()), k.fx, k.fy, k.cx, k.cy);
}

// A simulator scenario: `frames` poses drawn (seeded by the scenario's seed) along and around
// the straight traverse from the base camp to the goal: a point at a uniform fraction of the
// way, up to +-25 m to either side, heading along the traverse +-40 deg, every fourth frame
// any heading. The chassis is settled on the terrain there (its roll and pitch follow the
// ground), rendered at the config's camera size with the renderer's true land mask (terrain or
// mountains = ground, as the real sets label land). The prediction is the flat-ground horizon
// of that camera pose with the roll and pitch off by N(0, 1 deg) each, as an accelerometer
// would measure them.
class SimSource : public FrameSource {
  public:
    // terrain_truth: score against the terrain mask (mountains = not ground, the thesis'
    // traversable foreground) instead of the land mask (the Horizon-UAV convention).
    static std::unique_ptr<SimSource> create(const std::string& scenario, int frames,
                                             bool terrain_truth, const DemOptions& dem,
                                             const core::Config& run_cfg, std::string& err) {
        core::Config cfg;
        auto world = loadScenario(scenario, cfg, err);
        if (!world) return nullptr;
        auto out = std::unique_ptr<SimSource>(new SimSource(std::move(world), cfg, frames));
        out->terrain_truth_ = terrain_truth;
        if (dem.spacing_m > 0.0 && !out->makeDem(scenario, dem, cfg, run_cfg, err)) return nullptr;
        return out;
    }
    int count() const override { return frames_; }
    bool get(int i, Labelled& out) override {
        const Draw& d = draws_[static_cast<size_t>(i)];
        renderPose(*world_, d.east_m, d.north_m, d.yaw_rad, d.roll_err_rad, d.pitch_err_rad, i,
                   terrain_truth_, truth_, out);
        out.has_terrain = predictor_ != nullptr;
        if (predictor_) predictTerrain(i, d, out);
        char name[32];
        std::snprintf(name, sizeof name, "%06d", i);
        out.name = name;
        return true;
    }

  private:
    struct Draw {
        double east_m, north_m, yaw_rad, roll_err_rad, pitch_err_rad;
    };
    struct PoseError {
        double east_m, north_m, yaw_rad;
    };
    // The simulated terrain inside its grid; beyond it the renderer's plain, at the height of
    // the border where a ray from the grid's centre leaves it (the renderer continues each ray
    // at the height of its own exit point; clamping to the nearest border instead would carry
    // a high border, e.g. mountain-edge's, sideways as a ridge the renderer does not draw).
    double plainHeight(double e, double n) const {
        const sim::Terrain& t = world_->terrain();
        const double ce = 0.5 * (t.minEast() + t.maxEast()), cn = 0.5 * (t.minNorth() + t.maxNorth());
        double k = 1.0;
        const double de = e - ce, dn = n - cn;
        if (e > t.maxEast()) k = std::min(k, (t.maxEast() - ce) / de);
        if (e < t.minEast()) k = std::min(k, (t.minEast() - ce) / de);
        if (n > t.maxNorth()) k = std::min(k, (t.maxNorth() - cn) / dn);
        if (n < t.minNorth()) k = std::min(k, (t.minNorth() - cn) / dn);
        return t.height(ce + k * de, cn + k * dn);
    }
    bool makeDem(const std::string& scenario, const DemOptions& dem, const core::Config& cfg,
                 const core::Config& run_cfg, std::string& err) {
        const sim::Renderer& r = world_->renderer();
        const double ring_m = sim::Renderer::mountainRingDistanceM();
        const double half = ring_m + 400.0, s = dem.spacing_m;
        const int n = static_cast<int>(std::ceil(2.0 * half / s)) + 1;
        cv::Mat h(n, n, CV_32FC1);
        std::mt19937_64 rng(static_cast<uint64_t>(cfg.sim.seed) * 0x2545F4914F6CDD1DULL + 11u);
        std::normal_distribution<double> noise(0.0, dem.noise_m);
        for (int j = 0; j < n; ++j) {
            for (int i = 0; i < n; ++i) {
                const double e = -half + i * s, no = -half + j * s;
                double z = 0.0;
                for (int a = -1; a <= 1; ++a)
                    for (int b = -1; b <= 1; ++b) z += plainHeight(e + a * s / 3.0, no + b * s / 3.0);
                z /= 9.0;
                // The ring: a ridge 600 m wide with its crest at ring_m from the base camp.
                const double rad = std::hypot(e, no);
                const double top = ring_m * std::tan(r.mountainRingDeg(std::atan2(e, no)) *
                                                     std::numbers::pi / 180.0);
                const double u = std::abs(rad - ring_m) / 300.0;
                if (u < 1.0) z = std::max(z, top * 0.5 * (1.0 + std::cos(std::numbers::pi * u)));
                h.at<float>(j, i) = static_cast<float>(z + noise(rng));
            }
        }
        const std::string path = (fs::temp_directory_path() /
                                  ("snomote-bench-dem-" + scenario + "-" + std::to_string(getpid()) + ".asc"))
                                     .string();
        if (!vision::ElevationGrid(h, -half, -half, s).saveAsciiGrid(path)) {
            err = "cannot write " + path;
            return false;
        }
        const bool ok = vision::ElevationGrid::loadAsciiGrid(path, 0.0, dem_, err);
        fs::remove(path);
        if (!ok) return false;
        vision::TerrainHorizonParams tp = vision::terrainHorizonParamsFromConfig(run_cfg);
        tp.min_range_m = dem.min_range_m;
        predictor_ = std::make_unique<vision::TerrainHorizonPredictor>(
            dem_, tp,
            cv::Size(world_->intrinsics().width, world_->intrinsics().height));
        std::mt19937_64 prng(static_cast<uint64_t>(cfg.sim.seed) * 0x9E3779B97F4A7C15ULL + 17u);
        std::normal_distribution<double> pos(0.0, dem.pos_err_m);
        std::uniform_int_distribution<int> sign(0, 1);
        for (size_t i = 0; i < draws_.size(); ++i) {
            const double ee = pos(prng), ne = pos(prng);
            const double ye = (sign(prng) != 0 ? 1.0 : -1.0) * dem.yaw_err_deg * std::numbers::pi / 180.0;
            pose_err_.push_back({ee, ne, ye});
        }
        return true;
    }
    void predictTerrain(int i, const Draw& d, Labelled& out) {
        const sim::Pose pose = world_->rover().settle(0, d.east_m, d.north_m, d.yaw_rad);
        const sim::CameraPose cam = sim::cameraPose(pose, world_->mount());
        const PoseError& pe = pose_err_[static_cast<size_t>(i)];
        const Eigen::Matrix3d err = (Eigen::AngleAxisd(d.roll_err_rad, Eigen::Vector3d::UnitZ()) *
                                     Eigen::AngleAxisd(d.pitch_err_rad, Eigen::Vector3d::UnitX()))
                                        .toRotationMatrix();
        // The flat-ground prediction's up vector is err * R^T z, i.e. R_meas = R err^T; the
        // heading error turns it about the world's up.
        const Eigen::Matrix3d rm =
            Eigen::AngleAxisd(pe.yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
            cam.r_world_cam * err.transpose();
        const Eigen::Vector3d c = cam.center_enu;
        const double above_ground = c.z() - world_->terrain().height(c.x(), c.y());
        const double em = c.x() + pe.east_m, nm = c.y() + pe.north_m;
        const float ground = dem_.heightAt(em, nm);
        const double zm = (std::isnan(ground) ? 0.0 : static_cast<double>(ground)) + above_ground;
        cv::Matx33d r;
        for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b) r(a, b) = rm(a, b);
        const sim::CameraIntrinsics& k = world_->intrinsics();
        out.terrain_rows.resize(static_cast<size_t>(k.width));
        out.has_terrain = predictor_->predict(r, cv::Vec3d(em, nm, zm), k.fx, k.fy, k.cx, k.cy,
                                              out.terrain_rows);
    }
    vision::ElevationGrid dem_;
    std::unique_ptr<vision::TerrainHorizonPredictor> predictor_;
    std::vector<PoseError> pose_err_;
    bool terrain_truth_ = false;
    SimSource(std::unique_ptr<sim::World> world, const core::Config& cfg, int frames)
        : world_(std::move(world)), frames_(frames) {
        const sim::Terrain& t = world_->terrain();
        const Eigen::Vector2d goal(cfg.sim.goal_east_m, cfg.sim.goal_north_m);
        const double len = std::max(1.0, goal.norm());
        const Eigen::Vector2d along = goal / len;
        const Eigen::Vector2d side(-along.y(), along.x());
        const double heading = std::atan2(along.y(), along.x());  // yaw, CCW from east
        std::mt19937_64 rng(static_cast<uint64_t>(cfg.sim.seed) * 0x9E3779B97F4A7C15ULL + 5u);
        std::uniform_real_distribution<double> u01(0.0, 1.0);
        std::uniform_real_distribution<double> lateral(-25.0, 25.0);
        std::uniform_real_distribution<double> turn(-40.0, 40.0);
        std::uniform_real_distribution<double> any(-180.0, 180.0);
        std::normal_distribution<double> att(0.0, 1.0);
        constexpr double kDeg = std::numbers::pi / 180.0;
        constexpr double kMarginM = 15.0;
        for (int i = 0; i < frames; ++i) {
            Eigen::Vector2d p = u01(rng) * goal + lateral(rng) * side;
            p.x() = std::clamp(p.x(), t.minEast() + kMarginM, t.maxEast() - kMarginM);
            p.y() = std::clamp(p.y(), t.minNorth() + kMarginM, t.maxNorth() - kMarginM);
            const double yaw = i % 4 == 3 ? any(rng) * kDeg : heading + turn(rng) * kDeg;
            const double roll_err = att(rng) * kDeg;
            const double pitch_err = att(rng) * kDeg;
            draws_.push_back({p.x(), p.y(), yaw, roll_err, pitch_err});
        }
    }
    std::unique_ptr<sim::World> world_;
    int frames_;
    std::vector<Draw> draws_;
    sim::GroundTruth truth_;
};

// A simulator scenario driven (--sequence): `drives` drives of `frames` consecutive frames
// each, at the camera rate the daemon's vision stage runs at (camera.rate_hz of
// config/sim.toml, 2 Hz) and the cruise speed (control.cruise_speed_mps), starting at a seeded point along
// and around the traverse (as SimSource draws them) with a heading along it +-40 deg. The yaw
// rate is a random walk (0.7 of the last frame's plus N(0, 5 deg/s), within
// control.max_yaw_rate_dps), turning back inside where the drive nears the terrain's edge. The
// chassis is settled on the terrain at every frame; the prediction gets the same
// accelerometer-like N(0, 1 deg) roll and pitch errors, independent per frame, and the heading
// change handed to HL is the true one plus N(0, 1 deg) (odometry or gyro).
class SeqSource : public FrameSource {
  public:
    static std::unique_ptr<SeqSource> create(const std::string& scenario, int drives, int frames,
                                             bool terrain_truth, std::string& err) {
        core::Config cfg;
        auto world = loadScenario(scenario, cfg, err);
        if (!world) return nullptr;
        auto out = std::unique_ptr<SeqSource>(new SeqSource(std::move(world), cfg, drives, frames));
        out->terrain_truth_ = terrain_truth;
        return out;
    }
    int count() const override { return static_cast<int>(draws_.size()); }
    bool get(int i, Labelled& out) override {
        const Draw& d = draws_[static_cast<size_t>(i)];
        renderPose(*world_, d.east_m, d.north_m, d.yaw_rad, d.roll_err_rad, d.pitch_err_rad, i,
                   terrain_truth_, truth_, out);
        out.sequence_start = d.start;
        out.prior_shift_x_px = world_->intrinsics().fx * d.yaw_step_meas_rad;
        char name[32];
        std::snprintf(name, sizeof name, "d%d_%04d", d.drive, d.step);
        out.name = name;
        return true;
    }

  private:
    struct Draw {
        double east_m, north_m, yaw_rad, roll_err_rad, pitch_err_rad, yaw_step_meas_rad;
        int drive, step;
        bool start;
    };
    SeqSource(std::unique_ptr<sim::World> world, const core::Config& cfg, int drives, int frames)
        : world_(std::move(world)) {
        const sim::Terrain& t = world_->terrain();
        const Eigen::Vector2d goal(cfg.sim.goal_east_m, cfg.sim.goal_north_m);
        const double len = std::max(1.0, goal.norm());
        const Eigen::Vector2d along = goal / len;
        const Eigen::Vector2d side(-along.y(), along.x());
        const double heading = std::atan2(along.y(), along.x());
        constexpr double kDeg = std::numbers::pi / 180.0;
        const double dt = 1.0 / std::max(0.1, cfg.camera.rate_hz);
        const double v = cfg.control.cruise_speed_mps;
        const double max_rate = cfg.control.max_yaw_rate_dps * kDeg;
        constexpr double kMarginM = 15.0;
        const Eigen::Vector2d centre(0.5 * (t.minEast() + t.maxEast()),
                                     0.5 * (t.minNorth() + t.maxNorth()));
        for (int dr = 0; dr < drives; ++dr) {
            std::mt19937_64 rng(static_cast<uint64_t>(cfg.sim.seed) * 0x9E3779B97F4A7C15ULL +
                                1000u + static_cast<uint64_t>(dr));
            std::uniform_real_distribution<double> u01(0.0, 1.0);
            std::uniform_real_distribution<double> lateral(-25.0, 25.0);
            std::uniform_real_distribution<double> turn(-40.0, 40.0);
            std::normal_distribution<double> n01(0.0, 1.0);
            Eigen::Vector2d p = u01(rng) * goal + lateral(rng) * side;
            double yaw = heading + turn(rng) * kDeg;
            double rate = 0.0;
            for (int k = 0; k < frames; ++k) {
                p.x() = std::clamp(p.x(), t.minEast() + kMarginM, t.maxEast() - kMarginM);
                p.y() = std::clamp(p.y(), t.minNorth() + kMarginM, t.maxNorth() - kMarginM);
                const double roll_err = n01(rng) * kDeg;
                const double pitch_err = n01(rng) * kDeg;
                const double prev_yaw = draws_.empty() || k == 0 ? yaw : draws_.back().yaw_rad;
                const double meas = yaw - prev_yaw + (k == 0 ? 0.0 : n01(rng) * kDeg);
                draws_.push_back({p.x(), p.y(), yaw, roll_err, pitch_err, meas, dr, k, k == 0});
                rate = std::clamp(0.7 * rate + n01(rng) * 5.0 * kDeg, -max_rate, max_rate);
                // Near the edge: turn toward the centre at the largest rate.
                const bool near_edge = p.x() < t.minEast() + 2 * kMarginM ||
                                       p.x() > t.maxEast() - 2 * kMarginM ||
                                       p.y() < t.minNorth() + 2 * kMarginM ||
                                       p.y() > t.maxNorth() - 2 * kMarginM;
                if (near_edge) {
                    const Eigen::Vector2d to_c = centre - p;
                    const double want = std::atan2(to_c.y(), to_c.x());
                    const double diff = std::remainder(want - yaw, 2.0 * std::numbers::pi);
                    rate = std::clamp(diff / dt, -max_rate, max_rate);
                }
                yaw += rate * dt;
                p += v * dt * Eigen::Vector2d(std::cos(yaw), std::sin(yaw));
            }
        }
    }
    bool terrain_truth_ = false;
    std::unique_ptr<sim::World> world_;
    std::vector<Draw> draws_;
    sim::GroundTruth truth_;
};

// --decompose FILE: one CSV row per HL frame splitting its error (% of the pixels) into the
// part on the distant ring (land but not terrain, HL says sky: the ring's top missed), the part
// in the seed's columns and the part in the extension's (the rest), with whether the seed lies
// on the true boundary (mean offset under 2 working pixels) and two oracles: the error of the
// greedy extension from the best true candidate, and the least error of the greedy extension
// from any credible candidate (what a perfect choice of the seed would reach).
double candidateDev(const vision::Segment& c, const cv::Mat& truth, double sc) {
    double dev = 0.0;
    int n = 0;
    for (int xw = static_cast<int>(std::ceil(c.a.x)); xw <= static_cast<int>(c.b.x); ++xw) {
        const int xf = std::clamp(static_cast<int>((xw + 0.5) / sc), 0, truth.cols - 1);
        int yt = 0;
        while (yt < truth.rows && truth.at<uint8_t>(yt, xf) == 0) ++yt;
        dev += std::abs(yt * sc - static_cast<double>(c.rowAt(static_cast<float>(xw))));
        ++n;
    }
    return n > 0 ? dev / n : 1e9;
}

// Error (% of the pixels) of the ground mask below `rows_work` (working rows per working
// column) against `truth`, as HorizonDetector::fillRows / fillMask would draw it.
double rowsError(const std::vector<float>& rows_work, const cv::Mat& truth, double sc) {
    const auto s = static_cast<float>(sc);
    const int wcols = static_cast<int>(rows_work.size());
    long wrong = 0;
    for (int x = 0; x < truth.cols; ++x) {
        const float xw = std::clamp((static_cast<float>(x) + 0.5F) * s - 0.5F, 0.0F,
                                    static_cast<float>(wcols - 1));
        const int i = std::min(static_cast<int>(xw), wcols - 1);
        const int j = std::min(i + 1, wcols - 1);
        const float t = xw - static_cast<float>(i);
        const float yw = rows_work[static_cast<size_t>(i)] * (1.0F - t) + rows_work[static_cast<size_t>(j)] * t;
        const float r = (yw + 0.5F) / s - 0.5F;
        const int g = static_cast<int>(std::floor(std::clamp(r, -1.0F, static_cast<float>(truth.rows)))) + 1;
        for (int y = 0; y < truth.rows; ++y)
            wrong += (y >= g) != (truth.at<uint8_t>(y, x) != 0) ? 1 : 0;
    }
    return 100.0 * static_cast<double>(wrong) / static_cast<double>(truth.total());
}

void writeDecomposition(std::FILE* out, const std::string& dataset, const std::string& name,
                        const cv::Mat& pred, const Labelled& f, const vision::HorizonDetector& hl) {
    const double sc = hl.workScale();
    const std::vector<vision::Segment>& cands = hl.candidates();
    int seed = -1, best_true = -1, n_true = 0;
    for (size_t i = 0; i < cands.size(); ++i) {
        const auto ii = static_cast<int>(i);
        if (seed < 0 || cands[i].weight > cands[static_cast<size_t>(seed)].weight) seed = ii;
        if (candidateDev(cands[i], f.truth, sc) < 2.0) {
            ++n_true;
            if (best_true < 0 || cands[i].weight > cands[static_cast<size_t>(best_true)].weight)
                best_true = ii;
        }
    }
    const bool fallback = hl.result().fallback;
    const bool seed_true = seed >= 0 && candidateDev(cands[static_cast<size_t>(seed)], f.truth, sc) < 2.0;
    // The seed's frame columns.
    int sx0 = 0, sx1 = -1;
    if (seed >= 0 && !fallback) {
        sx0 = std::max(0, static_cast<int>(std::floor((static_cast<double>(cands[static_cast<size_t>(seed)].a.x) + 0.5) / sc)));
        sx1 = std::min(f.truth.cols - 1, static_cast<int>(std::ceil((static_cast<double>(cands[static_cast<size_t>(seed)].b.x) + 0.5) / sc)));
    }
    long ring = 0, e_ring = 0, e_seed = 0, e_ext = 0, e_high = 0;
    const bool has_ring = !f.terrain_truth.empty();
    for (int y = 0; y < f.truth.rows; ++y)
        for (int x = 0; x < f.truth.cols; ++x) {
            const bool t = f.truth.at<uint8_t>(y, x) != 0;
            const bool p = pred.at<uint8_t>(y, x) != 0;
            const bool on_ring = has_ring && t && f.terrain_truth.at<uint8_t>(y, x) == 0;
            ring += on_ring ? 1 : 0;
            if (t == p) continue;
            if (p) ++e_high;
            if (on_ring) ++e_ring;
            else if (x >= sx0 && x <= sx1) ++e_seed;
            else ++e_ext;
        }
    // The oracles (the greedy extension without the optional path, climb or re-ranking).
    const vision::HorizonParams& hp = hl.params();
    std::vector<cv::Point2f> path;
    std::vector<uint8_t> used;
    std::vector<float> rows(static_cast<size_t>(hl.workImage().cols));
    auto extendError = [&](int i) {
        vision::extendHorizon(cands, i, static_cast<int>(rows.size()), hp.extend, path, used);
        vision::pathRows(path, rows);
        return rowsError(rows, f.truth, sc);
    };
    const double e_true = best_true >= 0 ? extendError(best_true) : -1.0;
    double e_any = -1.0;
    int best_any = -1;
    for (size_t i = 0; i < cands.size(); ++i) {
        if (static_cast<double>(cands[i].weight) < hp.min_confidence) continue;
        const double e = extendError(static_cast<int>(i));
        if (e_any < 0.0 || e < e_any) {
            e_any = e;
            best_any = static_cast<int>(i);
        }
    }
    const double n = static_cast<double>(f.truth.total()) / 100.0;
    std::fprintf(out, "%s,%s,%.4f,%d,%d,%d,%d,%d,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.6f,%.6f,%.6f\n",
                 dataset.c_str(), name.c_str(),
                 static_cast<double>(e_ring + e_seed + e_ext) / n, fallback ? 1 : 0, seed_true ? 1 : 0,
                 n_true, sx0, sx1, static_cast<double>(ring) / n, static_cast<double>(e_ring) / n,
                 static_cast<double>(e_seed) / n, static_cast<double>(e_ext) / n,
                 static_cast<double>(e_high) / n, e_true, e_any,
                 best_any >= 0 ? static_cast<double>(cands[static_cast<size_t>(best_any)].weight) : 0.0,
                 seed >= 0 ? static_cast<double>(cands[static_cast<size_t>(seed)].weight) : 0.0,
                 best_true >= 0 ? static_cast<double>(cands[static_cast<size_t>(best_true)].weight) : 0.0,
                 hp.min_confidence);
}

// --climb FILE (branch climb14): where the mountain climb goes wrong. One CSV row per run of
// consecutive working columns the climb moved ("run") and one per frame ("frame"). Working
// rows throughout: r0 the line before the climb (terrain_rows), r1 after it, tl the true land
// boundary. A run's `want` counts its columns whose truth lies at least 2 rows above r0 (a
// climb was due), `gain` sums |r0 - tl| - |r1 - tl| over its columns (> 0: the climb helped);
// its features: the mean climb, the band's signed step from the sky (band - sky, > 0 brighter),
// `lower` / `upper` the step of the band's lowest / highest band_px rows over the step of the
// whole band (near 1 where the band sits on the line, near 0 for a patch over sky), the top's
// roughness (mean |top(x+1) - top(x)|), terrain - band, `ring` the columns where the
// simulator's terrain mask lies >= 2 rows below the land's (the distant ring is in view), `off`
// the mean r0 - tl and `pred_off` the mean r0 - the predicted horizon (< 0: the line above it).
// A frame row: its error with and without the climb (% of the pixels), the columns whose truth
// lies >= 3 rows above r0 and that did not climb (`miss`, their rows summed in `miss_rows`) and
// those columns' mean step at the true top (band - sky, terrain - band; over the columns where
// all three bands lie in the image and are not empty).
double workTruthRow(const cv::Mat& truth, int xw, double sc) {
    const int xf = std::clamp(static_cast<int>((xw + 0.5) / sc), 0, truth.cols - 1);
    int yt = 0;
    while (yt < truth.rows && truth.at<uint8_t>(yt, xf) == 0) ++yt;
    return yt * sc;
}

double workRow(const std::vector<float>& frame_rows, int xw, double sc) {
    const int xf = std::clamp(static_cast<int>((xw + 0.5) / sc), 0, static_cast<int>(frame_rows.size()) - 1);
    return (static_cast<double>(frame_rows[static_cast<size_t>(xf)]) + 0.5) * sc - 0.5;
}

void writeClimbRuns(std::FILE* out, const std::string& dataset, const std::string& name,
                    const Labelled& f, const vision::HorizonDetector& hl) {
    const vision::HorizonResult& res = hl.result();
    const double sc = hl.workScale();
    const cv::Mat& g = hl.workImage();
    const int w = g.cols, h = g.rows;
    const int gap = hl.params().climb.gap_px, band = hl.params().climb.band_px;
    auto mean = [&](int y0, int y1, int x) {
        y0 = std::clamp(y0, 0, h);
        y1 = std::clamp(y1, 0, h);
        double s = 0.0;
        for (int y = y0; y < y1; ++y) s += g.at<uint8_t>(y, x);
        return y1 > y0 ? s / (y1 - y0) : -1.0;
    };
    std::vector<double> r0(static_cast<size_t>(w)), r1(r0), tl(r0);
    for (int x = 0; x < w; ++x) {
        r0[static_cast<size_t>(x)] = workRow(res.terrain_rows, x, sc);
        r1[static_cast<size_t>(x)] = workRow(res.rows, x, sc);
        tl[static_cast<size_t>(x)] = workTruthRow(f.truth, x, sc);
    }
    const double e_post = errorPct(res.ground_mask, f.truth);
    const double e_pre = errorPct(res.terrain_mask, f.truth);
    int miss = 0, miss_feat = 0;
    double miss_rows = 0.0, miss_step = 0.0, miss_terr = 0.0;
    for (int x = 0; x < w;) {
        const auto ux = static_cast<size_t>(x);
        if (r0[ux] - r1[ux] <= 0.5) {
            if (!res.fallback && r0[ux] - tl[ux] >= 3.0) {
                ++miss;
                miss_rows += r0[ux] - tl[ux];
                const int y = static_cast<int>(tl[ux]), r = static_cast<int>(r0[ux]);
                const double bm = mean(y + gap, r - gap + 1, x);
                const double sky = mean(y - gap - band, y - gap, x);
                const double terrain = mean(r + gap + 1, r + gap + 1 + band, x);
                if (bm >= 0.0 && sky >= 0.0 && terrain >= 0.0) {  // every band in the image
                    ++miss_feat;
                    miss_step += bm - sky;
                    miss_terr += terrain - bm;
                }
            }
            ++x;
            continue;
        }
        int x1 = x;
        while (x1 + 1 < w && r0[static_cast<size_t>(x1 + 1)] - r1[static_cast<size_t>(x1 + 1)] > 0.5) ++x1;
        int want = 0;
        double gain = 0.0, climb = 0.0, step = 0.0, lower = 0.0, upper = 0.0, rough = 0.0, terr = 0.0, ring = 0.0,
               off = 0.0, pred_off = 0.0;
        for (int c = x; c <= x1; ++c) {
            const auto uc = static_cast<size_t>(c);
            want += r0[uc] - tl[uc] >= 2.0 ? 1 : 0;
            gain += std::abs(r0[uc] - tl[uc]) - std::abs(r1[uc] - tl[uc]);
            climb += r0[uc] - r1[uc];
            off += r0[uc] - tl[uc];
            pred_off += r0[uc] - (f.predicted.row0_px * sc + f.predicted.slope * c);
            const int y = static_cast<int>(std::lround(r1[uc])), r = static_cast<int>(r0[uc]);
            const double sky = mean(y - gap - band, y - gap, c);
            const double bm = mean(y + gap, r - gap + 1, c);
            const double low = mean(std::max(y + gap, r - gap + 1 - band), r - gap + 1, c);
            step += bm - sky;
            const double up = mean(y + gap, std::min(r - gap + 1, y + gap + band), c);
            lower += std::abs(bm - sky) > 1e-6 ? (low - sky) / (bm - sky) : 0.0;
            upper += std::abs(bm - sky) > 1e-6 ? (up - sky) / (bm - sky) : 0.0;
            terr += mean(r + gap + 1, r + gap + 1 + band, c) - bm;
            if (c > x) rough += std::abs(r1[uc] - r1[uc - 1]);
            if (!f.terrain_truth.empty()) ring += workTruthRow(f.terrain_truth, c, sc) - tl[uc] >= 2.0 ? 1 : 0;
        }
        const double n = x1 - x + 1;
        std::fprintf(out, "%s,%s,run,%d,%d,%.0f,%d,%.2f,%.2f,%.2f,%.3f,%.3f,%.3f,%.2f,%.0f,%.2f,%.2f,,,,,,\n",
                     dataset.c_str(), name.c_str(), x, x1, n, want, gain, climb / n, step / n,
                     lower / n, upper / n, n > 1 ? rough / (n - 1) : 0.0, terr / n, ring,
                     off / n, pred_off / n);
        x = x1 + 1;
    }
    std::fprintf(out, "%s,%s,frame,,,,,,,,,,,,,,,%.4f,%.4f,%d,%.1f,%.2f,%.2f\n", dataset.c_str(), name.c_str(),
                 e_pre, e_post, miss, miss_rows, miss_feat > 0 ? miss_step / miss_feat : 0.0,
                 miss_feat > 0 ? miss_terr / miss_feat : 0.0);
}

// --lines FILE: for each of the `lines_top` heaviest credible candidates of a frame, the greedy
// extension from it as seed and features of that whole line, one CSV row each, to measure a
// line-level choice of the seed offline (the oracle of --decompose: the least error over them).
// --lines-top N (default 20): how many of a frame's heaviest credible candidates --lines
// extends (branch line14: a large N gives every credible candidate's line, the oracle's set).
int g_lines_top = 20;

void writeLineFeatures(std::FILE* out, const std::string& dataset, const std::string& name,
                const Labelled& f, const vision::HorizonDetector& hl, int lines_top) {
    if (hl.result().fallback) return;
    const double sc = hl.workScale();
    const std::vector<vision::Segment>& cands = hl.candidates();
    const vision::HorizonParams& hp = hl.params();
    const cv::Mat& w = hl.workImage();
    const cv::Mat& raw = sc < 1.0 ? hl.reducedImage() : w;
    // The edge map of the working image (Canny at HL's thresholds, OpenCV's; HL's own map is
    // cleared by the tracing) and its column prefix sums, as SegmentScorer::edgePrefix.
    cv::Mat edges;
    cv::Canny(w, edges, hp.canny_low, hp.canny_high);
    cv::Mat e(w.rows + 1, w.cols, CV_32S, cv::Scalar(0));
    for (int y = 0; y < w.rows; ++y)
        for (int x = 0; x < w.cols; ++x)
            e.at<int32_t>(y + 1, x) = e.at<int32_t>(y, x) + (edges.at<uint8_t>(y, x) ? 1 : 0);
    std::vector<int> order;
    for (size_t i = 0; i < cands.size(); ++i)
        if (static_cast<double>(cands[i].weight) >= hp.min_confidence) order.push_back(static_cast<int>(i));
    std::sort(order.begin(), order.end(), [&](int a, int b) {
        return cands[static_cast<size_t>(a)].weight > cands[static_cast<size_t>(b)].weight;
    });
    if (static_cast<int>(order.size()) > lines_top) order.resize(static_cast<size_t>(lines_top));
    std::vector<cv::Point2f> path;
    std::vector<uint8_t> used;
    std::vector<float> rows(static_cast<size_t>(w.cols));
    const int h = w.rows;
    auto colMean = [&](int x, int y0, int y1) {
        y0 = std::clamp(y0, 0, h);
        y1 = std::clamp(y1, 0, h);
        if (y1 <= y0) return -1.0;
        double s = 0.0;
        for (int y = y0; y < y1; ++y) s += w.at<uint8_t>(y, x);
        return s / (y1 - y0);
    };
    auto edgeCount = [&](int x, int y0, int y1) {
        y0 = std::clamp(y0, 0, h);
        y1 = std::clamp(y1, 0, h);
        if (y1 <= y0) return 0.0;
        return static_cast<double>(e.at<int32_t>(y1, x) - e.at<int32_t>(y0, x));
    };
    for (size_t k = 0; k < order.size(); ++k) {
        const int i = order[k];
        vision::extendHorizon(cands, i, w.cols, hp.extend, path, used);
        vision::pathRows(path, rows);
        const double err = rowsError(rows, f.truth, sc);
        const double tex = vision::pathTextureContrast(rows, e, hp.cues.band_gap_px,
                                                       hp.cues.texture_band_px, hp.cues.texture_eps, 16);
        double step = 0.0, astep = 0.0, cover = 0.0, above = 0.0, below = 0.0, rise = 0.0,
               rho_a = 0.0, rho_b = 0.0, mean_row = 0.0;
        // Branch line14: the step sharpness over the line (the largest one-row step within 2
        // rows of it on the unblurred reduced image, and the far step |rows 4..8 below - rows
        // 4..8 above|) and the fog cue (band 2..7 above minus band 8..19 above; negative where
        // the line lies under a darker band with brighter above it, a crest or a cloud base).
        double sh_n1 = 0.0, sh_far = 0.0, fog = 0.0, fog_pen = 0.0;
        int n_sh = 0;
        int n = 0, n_rise = 0;
        for (int x = 0; x < w.cols; ++x) {
            const int y = static_cast<int>(std::lround(rows[static_cast<size_t>(x)]));
            mean_row += static_cast<double>(rows[static_cast<size_t>(x)]);
            if (y - 8 < 0 || y + 8 >= h) continue;
            const double a = colMean(x, y - 7, y - 1), b = colMean(x, y + 2, y + 8);
            step += b - a;
            astep += std::abs(b - a);
            above += a;
            below += b;
            cover += edgeCount(x, y - 1, y + 2) > 0 ? 1.0 : 0.0;
            rho_a += edgeCount(x, y - 14, y - 2) / 12.0;
            rho_b += edgeCount(x, y + 2, y + 14) / 12.0;
            ++n;
            const double col = colMean(x, 0, y - 1);
            if (col >= 0.0) {
                rise += col - a;
                ++n_rise;
            }
            if (y - 19 < 0) continue;
            int m1 = 0;
            for (int yy = y - 2; yy <= y + 2; ++yy)
                m1 = std::max(m1, std::abs(int(raw.at<uint8_t>(yy + 1, x)) - int(raw.at<uint8_t>(yy, x))));
            double fb = 0.0, fa = 0.0;
            for (int d = 4; d <= 8; ++d) {
                fb += raw.at<uint8_t>(y + d, x);
                fa += raw.at<uint8_t>(y - d, x);
            }
            sh_n1 += m1;
            sh_far += std::abs(fb - fa) / 5.0;
            const double f_x = a - colMean(x, y - 19, y - 7);
            fog += f_x;
            fog_pen += std::max(0.0, -f_x);
            ++n_sh;
        }
        const double dsh = std::max(1, n_sh);
        double joined_w = 0.0;
        int joined = 0;
        for (size_t j = 0; j < cands.size() && j < used.size(); ++j)
            if (used[j]) {
                joined_w += static_cast<double>(cands[j].weight) * static_cast<double>(cands[j].b.x - cands[j].a.x);
                ++joined;
            }
        const double dn = std::max(1, n);
        std::fprintf(out, "%s,%s,%zu,%.6f,%.4f,%.4f,%.3f,%.3f,%.4f,%.2f,%.2f,%.3f,%.4f,%.4f,%.2f,%d,%.4f,%d,%.1f,"
                     "%.3f,%.3f,%.3f,%.3f,%d\n",
                     dataset.c_str(), name.c_str(), k, static_cast<double>(cands[static_cast<size_t>(i)].weight),
                     err, tex, step / dn, astep / dn, cover / dn, above / dn, below / dn,
                     n_rise ? rise / n_rise : 0.0, rho_a / dn, rho_b / dn, mean_row / w.cols, joined,
                     joined_w / w.cols, n, static_cast<double>(cands[static_cast<size_t>(i)].b.x - cands[static_cast<size_t>(i)].a.x),
                     sh_n1 / dsh, sh_far / dsh, fog / dsh, fog_pen / dsh, n_sh);
    }
}

// --candidates FILE: every HL candidate of every frame with its weights and raw intensity
// features of the working image around it, one CSV row each, to measure a new cue's
// separation offline before it becomes a weight.
void writeCandidates(std::FILE* out, const std::string& dataset, const std::string& name,
                     double err_pct, const cv::Mat& truth, const vision::HorizonDetector& hl) {
    const cv::Mat& w = hl.workImage();
    const double sc = hl.workScale();
    std::vector<int> top(static_cast<size_t>(w.cols), 0);
    for (int xw = 0; xw < w.cols; ++xw) {
        const int xf = std::clamp(static_cast<int>((xw + 0.5) / sc), 0, truth.cols - 1);
        int yt = 0;
        while (yt < truth.rows && truth.at<uint8_t>(yt, xf) == 0) ++yt;
        top[static_cast<size_t>(xw)] = yt;
    }
    // Mean gray of rows [yc + d0, yc + d1) over the segment's columns (d < 0: above).
    auto band = [&](const vision::Segment& c, int d0, int d1) {
        double sum = 0.0;
        int n = 0;
        for (int x = std::max(0, static_cast<int>(std::ceil(c.a.x)));
             x <= std::min(w.cols - 1, static_cast<int>(c.b.x)); ++x) {
            const int yc = static_cast<int>(std::lround(c.rowAt(static_cast<float>(x))));
            for (int y = std::max(0, yc + d0); y < std::min(w.rows, yc + d1); ++y) {
                sum += w.at<uint8_t>(y, x);
                ++n;
            }
        }
        return n > 0 ? sum / n : -1.0;
    };
    // Mean absolute row-to-row difference in the column from the image top down to the
    // segment (minus 2 rows), and the share of those columns' rows.
    auto colAbove = [&](const vision::Segment& c, double& vdiff, double& mean_above) {
        double sd = 0.0, sm = 0.0;
        int nd = 0, nm = 0;
        for (int x = std::max(0, static_cast<int>(std::ceil(c.a.x)));
             x <= std::min(w.cols - 1, static_cast<int>(c.b.x)); ++x) {
            const int yc = static_cast<int>(std::lround(c.rowAt(static_cast<float>(x))));
            for (int y = 0; y < std::min(w.rows, yc - 2); ++y) {
                sm += w.at<uint8_t>(y, x);
                ++nm;
                if (y > 0) {
                    sd += std::abs(int(w.at<uint8_t>(y, x)) - int(w.at<uint8_t>(y - 1, x)));
                    ++nd;
                }
            }
        }
        vdiff = nd > 0 ? sd / nd : -1.0;
        mean_above = nm > 0 ? sm / nm : -1.0;
    };
    // The signed step across the candidate's line, d(x) = g(y + 2) - g(y - 2) (below minus
    // above), on the segment's own columns and on its straight extension by `ext` columns to
    // either side (clipped to the image): the share of the extension's columns whose step has
    // the segment's sign and at least half its mean size, and the extension's signed mean step
    // over the segment's mean |step|, to see whether the line goes on beyond the segment.
    auto lineSupport = [&](const vision::Segment& c, int ext, double& share, double& ratio) {
        auto step = [&](int x, float y) {
            const int yc = static_cast<int>(std::lround(y));
            if (yc - 2 < 0 || yc + 2 >= w.rows) return 0.0;
            return double(w.at<uint8_t>(yc + 2, x)) - double(w.at<uint8_t>(yc - 2, x));
        };
        const int x0 = std::max(0, static_cast<int>(std::ceil(c.a.x)));
        const int x1 = std::min(w.cols - 1, static_cast<int>(c.b.x));
        double sum = 0.0, sum_abs = 0.0;
        int n = 0;
        for (int x = x0; x <= x1; ++x) {
            const double d = step(x, c.rowAt(static_cast<float>(x)));
            sum += d;
            sum_abs += std::abs(d);
            ++n;
        }
        share = 0.0;
        ratio = 0.0;
        if (n == 0) return;
        const double sgn = sum >= 0.0 ? 1.0 : -1.0;
        const double mean_abs = sum_abs / n;
        int ne = 0, ok = 0;
        double se = 0.0;
        for (int x = std::max(0, x0 - ext); x <= std::min(w.cols - 1, x1 + ext); ++x) {
            if (x >= x0 && x <= x1) continue;
            const double d = sgn * step(x, c.rowAt(static_cast<float>(x)));
            se += d;
            ok += d >= 0.5 * mean_abs ? 1 : 0;
            ++ne;
        }
        if (ne > 0) {
            share = static_cast<double>(ok) / ne;
            ratio = se / ne / (mean_abs + 1.0);
        }
    };
    // Step sharpness across the candidate (branch line14), on image `img`: per column the
    // largest one-row step |g(y+1) - g(y)| and two-row step |g(y+1) - g(y-1)| within 2 rows of
    // the candidate's row, and the far step, the mean of rows 4..8 below minus rows 4..8 above
    // (signed, summed over the columns, so its mean is the line's step); a sharp land/sky step
    // has its whole far step within 1-2 rows, a diffuse cloud base spreads it over 6-8.
    const cv::Mat& raw = sc < 1.0 ? hl.reducedImage() : w;
    auto sharpness = [&](const cv::Mat& img, const vision::Segment& c, double& n1, double& n2,
                         double& far) {
        n1 = n2 = far = 0.0;
        int n = 0;
        for (int x = std::max(0, static_cast<int>(std::ceil(c.a.x)));
             x <= std::min(img.cols - 1, static_cast<int>(c.b.x)); ++x) {
            const int yc = static_cast<int>(std::lround(c.rowAt(static_cast<float>(x))));
            if (yc - 8 < 0 || yc + 8 >= img.rows) continue;
            int m1 = 0, m2 = 0;
            for (int y = yc - 2; y <= yc + 2; ++y) {
                m1 = std::max(m1, std::abs(int(img.at<uint8_t>(y + 1, x)) - int(img.at<uint8_t>(y, x))));
                m2 = std::max(m2, std::abs(int(img.at<uint8_t>(y + 1, x)) - int(img.at<uint8_t>(y - 1, x))));
            }
            double fb = 0.0, fa = 0.0;
            for (int d = 4; d <= 8; ++d) {
                fb += img.at<uint8_t>(yc + d, x);
                fa += img.at<uint8_t>(yc - d, x);
            }
            n1 += m1;
            n2 += m2;
            far += (fb - fa) / 5.0;
            ++n;
        }
        if (n > 0) {
            n1 /= n;
            n2 /= n;
            far /= n;
        }
    };
    const auto& cands = hl.candidates();
    for (size_t i = 0; i < cands.size(); ++i) {
        const vision::Segment& c = cands[i];
        double s_n1 = 0.0, s_n2 = 0.0, s_far = 0.0, r_n1 = 0.0, r_n2 = 0.0, r_far = 0.0;
        sharpness(w, c, s_n1, s_n2, s_far);
        sharpness(raw, c, r_n1, r_n2, r_far);
        double dev = 0.0, dev_signed = 0.0;
        int n = 0;
        for (int xw = static_cast<int>(std::ceil(c.a.x)); xw <= static_cast<int>(c.b.x); ++xw) {
            const int xc = std::clamp(xw, 0, w.cols - 1);
            const double dy = static_cast<double>(c.rowAt(static_cast<float>(xw))) - top[static_cast<size_t>(xc)] * sc;
            dev += std::abs(dy);
            dev_signed += dy;
            ++n;
        }
        const bool is_true = n > 0 && dev / n < 2.0;
        double share16 = 0.0, ratio16 = 0.0, share48 = 0.0, ratio48 = 0.0;
        lineSupport(c, 16, share16, ratio16);
        lineSupport(c, 48, share48, ratio48);
        double vdiff = 0.0, mabove = 0.0;
        colAbove(c, vdiff, mabove);
        std::fprintf(out,
                     "%s,%s,%.3f,%zu,%d,%.1f,%.1f,%.1f,%.1f,%.6g,%.4g,%.4g,%.4g,%.4g,%.4g,%.4g,%.4g,%.4g,"
                     "%.2f,%.2f,%.2f,%.2f,%.2f,%.2f,%.2f,%.2f,%.3f,%.2f,%.4g,%.4g,%.2f,%.3f,%.3f,%.3f,%.3f,"
                     "%.2f,%.2f,%.2f,%.2f,%.2f,%.2f\n",
                     dataset.c_str(), name.c_str(), err_pct, i, is_true ? 1 : 0, double(c.a.x),
                     double(c.a.y), double(c.b.x), double(c.b.y), double(c.weight), double(c.w_len),
                     double(c.w_below), double(c.w_above), double(c.w_column), double(c.w_dist),
                     double(c.w_texture), double(c.rho_above), double(c.rho_below),
                     band(c, -7, -1), band(c, -19, -7), band(c, -40, -19), band(c, 2, 8),
                     band(c, -2, -1), band(c, 2, 3), band(c, -4, -3), band(c, 4, 5), vdiff, mabove,
                     double(c.w_rise), double(c.rise), n > 0 ? dev_signed / n : 0.0, share16,
                     ratio16, share48, ratio48, s_n1, s_n2, s_far, r_n1, r_n2, r_far);
    }
}

// PRED's mask: ground = pixel centre below the predicted row (HorizonDetector's convention).
void predictionMask(const Labelled& f, cv::Mat& mask) {
    mask.create(f.gray.size(), CV_8UC1);
    for (int x = 0; x < mask.cols; ++x) {
        const double r = f.has_terrain ? static_cast<double>(f.terrain_rows[static_cast<size_t>(x)])
                                       : f.predicted.rowAt(x);
        for (int y = 0; y < mask.rows; ++y) mask.at<uint8_t>(y, x) = y > r ? 255 : 0;
    }
}

// A CSV output option (--candidates, --decompose, --lines): opens the named file and writes
// the header; 0 (and `out` null without the option), 2 on a bad option, 1 if unwritable.
int openCsv(const std::vector<std::string>& args, const char* option, const char* header,
            std::FILE*& out) {
    std::string path;
    if (!optionString(args, option, "", path)) return 2;
    out = nullptr;
    if (path.empty()) return 0;
    out = std::fopen(path.c_str(), "w");
    if (!out) {
        std::fprintf(stderr, "horizon: cannot write %s\n", path.c_str());
        return 1;
    }
    std::fputs(header, out);
    return 0;
}

int runDataset(const std::string& dataset, FrameSource& source,
               const std::vector<std::string>& methods, const std::string& dump_dir,
               const core::Config& cfg, bool per_frame, std::FILE* cand_out, bool heading_known,
               std::FILE* decomp_out, std::FILE* lines_out, std::FILE* climb_out) {
    std::fprintf(stderr, "horizon: %s: %d frames\n", dataset.c_str(), source.count());
    const vision::HorizonParams hp = vision::horizonParamsFromConfig(cfg);
    const vision::BaselineParams bp = vision::baselineParamsFromConfig(cfg);
    std::map<std::string, MethodStats> stats;
    Segmenters seg;
    int unreadable = 0;
    double hl_conf_sum = 0.0;
    Labelled f;
    for (int i = 0; i < source.count(); ++i) {
        if (!source.get(i, f)) {
            ++unreadable;
            continue;
        }
        if (seg.size != f.gray.size()) {
            seg.size = f.gray.size();
            seg.hl = std::make_unique<vision::HorizonDetector>(hp, seg.size);
            seg.base = std::make_unique<vision::GroundBaselines>(bp, seg.size);
        }
        for (const std::string& m : methods) {
            const auto t0 = std::chrono::steady_clock::now();
            const cv::Mat* pred = nullptr;
            if (m == "HL") {
                if (f.sequence_start) seg.hl->resetPrior();
                if (f.has_terrain)
                    seg.hl->detectOverTerrain(f.gray, f.predicted, f.terrain_rows,
                                              heading_known ? f.prior_shift_x_px : 0.0);
                else
                    seg.hl->detect(f.gray, f.predicted, heading_known ? f.prior_shift_x_px : 0.0);
                pred = &seg.hl->result().ground_mask;
            } else if (m == "PRED") {
                predictionMask(f, seg.pred_mask);
                pred = &seg.pred_mask;
            } else if (m == "AHT") {
                seg.base->aht(f.gray);
                pred = &seg.base->mask();
            } else if (m == "AHT-S") {
                seg.base->ahtSeed(f.gray);
                pred = &seg.base->mask();
            } else {
                seg.base->regionGrow(f.gray);
                pred = &seg.base->mask();
            }
            const auto t1 = std::chrono::steady_clock::now();
            MethodStats& s = stats[m];
            s.seconds += std::chrono::duration<double>(t1 - t0).count();
            s.errors.push_back(errorPct(*pred, f.truth));
            if (m == "HL") {
                if (seg.hl->result().fallback) ++s.fallbacks;
                hl_conf_sum += seg.hl->result().confidence;
            }
            if (per_frame) {
                // The error split: ground predicted on the true sky (the line too high) and
                // sky predicted on the true ground (too low).
                cv::Mat high;
                cv::compare(*pred, f.truth, high, cv::CMP_GT);
                const double high_pct = 100.0 * cv::countNonZero(high) / static_cast<double>(f.truth.total());
                std::fprintf(stderr, "frame %s %s %s %.2f (high %.2f low %.2f)%s\n", dataset.c_str(),
                             f.name.c_str(), m.c_str(), s.errors.back(), high_pct,
                             s.errors.back() - high_pct,
                             m == "HL" && seg.hl->result().fallback ? " fallback" : "");
            }
            if (per_frame && m == "HL") {
                // Candidates on the true boundary (within 2 working pixels over their length).
                const double sc = seg.hl->workScale();
                int n_true = 0;
                float w_true = 0.0F, w_all = 0.0F;
                vision::Segment best_true;
                for (const vision::Segment& c : seg.hl->candidates()) {
                    w_all = std::max(w_all, c.weight);
                    double dev = 0.0;
                    int n = 0;
                    for (int xw = static_cast<int>(std::ceil(c.a.x)); xw <= static_cast<int>(c.b.x); ++xw) {
                        const int xf = std::clamp(static_cast<int>((xw + 0.5) / sc), 0, f.truth.cols - 1);
                        int yt = 0;
                        while (yt < f.truth.rows && f.truth.at<uint8_t>(yt, xf) == 0) ++yt;
                        dev += std::abs(yt * sc - static_cast<double>(c.rowAt(static_cast<float>(xw))));
                        ++n;
                    }
                    if (n > 0 && dev / n < 2.0) {
                        ++n_true;
                        if (c.weight > w_true) best_true = c;
                        w_true = std::max(w_true, c.weight);
                    }
                }
                if (n_true > 0)
                    std::fprintf(stderr,
                                 "  true (%.0f,%.0f)-(%.0f,%.0f) w %.4f len %.2f below %.2f "
                                 "above %.2f column %.2f dist %.2f region %.2f texture %.2f "
                                 "(rho above %.3f below %.3f)\n",
                                 double(best_true.a.x), double(best_true.a.y), double(best_true.b.x),
                                 double(best_true.b.y), double(best_true.weight), double(best_true.w_len),
                                 double(best_true.w_below), double(best_true.w_above),
                                 double(best_true.w_column), double(best_true.w_dist),
                                 double(best_true.w_region), double(best_true.w_texture),
                                 double(best_true.rho_above), double(best_true.rho_below));
                std::fprintf(stderr, "  true candidates %d, best true w %.4f, best w %.4f\n", n_true,
                             double(w_true), double(w_all));
                // The three best candidates with their weights (working pixels), to see why.
                std::vector<vision::Segment> c = seg.hl->candidates();
                std::sort(c.begin(), c.end(), [](const vision::Segment& a, const vision::Segment& b) {
                    return a.weight > b.weight;
                });
                for (size_t k = 0; k < std::min<size_t>(3, c.size()); ++k)
                    std::fprintf(stderr,
                                 "  cand (%.0f,%.0f)-(%.0f,%.0f) w %.4f len %.2f below %.2f "
                                 "above %.2f column %.2f dist %.2f region %.2f texture %.2f "
                                 "(rho above %.3f below %.3f)\n",
                                 double(c[k].a.x), double(c[k].a.y), double(c[k].b.x),
                                 double(c[k].b.y), double(c[k].weight), double(c[k].w_len),
                                 double(c[k].w_below), double(c[k].w_above),
                                 double(c[k].w_column), double(c[k].w_dist),
                                 double(c[k].w_region), double(c[k].w_texture),
                                 double(c[k].rho_above), double(c[k].rho_below));
            }
            if (cand_out && m == "HL")
                writeCandidates(cand_out, dataset, f.name, s.errors.back(), f.truth, *seg.hl);
            if (decomp_out && m == "HL") writeDecomposition(decomp_out, dataset, f.name, *pred, f, *seg.hl);
            if (climb_out && m == "HL") writeClimbRuns(climb_out, dataset, f.name, f, *seg.hl);
            if (lines_out && m == "HL") writeLineFeatures(lines_out, dataset, f.name, f, *seg.hl, g_lines_top);
            if (!dump_dir.empty() && m == "HL") {
                writeOverlay(fs::path(dump_dir) / dataset, f.name, f.gray, *pred, f.truth);
                writeLines(fs::path(dump_dir) / dataset, f.name, f.gray, f.truth, *seg.hl,
                           f.has_terrain ? &f.terrain_rows : nullptr);
            }
        }
    }
    for (const std::string& m : methods) {
        const MethodStats& s = stats[m];
        const auto n = static_cast<int64_t>(s.errors.size());
        JsonLine line("horizon");
        line.add("dataset", dataset)
            .add("method", m)
            .add("frames", n)
            .add("median_error_pct", median(s.errors))
            .add("q1_error_pct", percentile(s.errors, 25))
            .add("q3_error_pct", percentile(s.errors, 75))
            .add("max_error_pct", percentile(s.errors, 100))
            .add("ms_per_frame", n ? 1e3 * s.seconds / static_cast<double>(n) : 0.0)
            .add("width", seg.size.width)
            .add("height", seg.size.height)
            .add("unreadable", unreadable);
        if (m == "HL")
            line.add("fallbacks", s.fallbacks)
                .add("mean_confidence", n ? hl_conf_sum / static_cast<double>(n) : 0.0);
        line.print();
    }
    return 0;
}

const char* const kScenarios[] = {"rolling-hills", "flat-whiteout", "crevasse-field",
                                  "mountain-edge"};

}  // namespace

int benchHorizon(const Args& args) {
    std::string images, masks, method_list, dump_dir;
    double limit = 0.0, width = 0.0, height = 0.0, threads = -1.0;
    if (!optionString(args, "--images", "", images) || !optionString(args, "--masks", "", masks) ||
        !optionString(args, "--methods", "HL,AHT,AHT-S,RG", method_list) ||
        !optionString(args, "--dump", "", dump_dir) ||
        !optionDouble(args, "--limit", 0.0, limit) || !optionDouble(args, "--width", 0.0, width) ||
        !optionDouble(args, "--height", 0.0, height) || !optionDouble(args, "--threads", -1.0, threads))
        return 2;
    // OpenCV's worker threads run outside detect()'s call stack, so callgrind's
    // --toggle-collect misses their instructions: count with --threads 1.
    if (threads >= 0.0) cv::setNumThreads(static_cast<int>(threads));
    std::vector<std::string> methods;
    if (!parseMethods(method_list, methods)) return 2;
    if ((width > 0.0) != (height > 0.0) || width < 0.0 || height < 0.0) {
        std::fprintf(stderr, "horizon: give both --width and --height\n");
        return 2;
    }
    std::vector<Dataset> datasets;
    std::vector<std::string> scenarios;
    std::string scenario_list;
    double sim_frames = 0.0;
    if (!optionString(args, "--scenarios", "", scenario_list) ||
        !optionDouble(args, "--sim-frames", 100.0, sim_frames))
        return 2;
    double lines_top = 20.0;
    if (!optionDouble(args, "--lines-top", 20.0, lines_top) || lines_top < 1.0) return 2;
    g_lines_top = static_cast<int>(lines_top);
    if (sim_frames < 1.0) {
        std::fprintf(stderr, "horizon: --sim-frames must be >= 1\n");
        return 2;
    }
    bool explicit_sets = false;
    if (!images.empty() || !masks.empty()) {
        if (images.empty() || masks.empty()) {
            std::fprintf(stderr, "horizon: --images and --masks go together\n");
            return 2;
        }
        fs::path dir(images);
        std::string name = dir.parent_path().filename().string();
        if (name.empty()) name = dir.filename().string();
        datasets.push_back({name, images, masks});
        explicit_sets = true;
    } else {
        std::vector<std::string> roots;
        for (size_t i = 0; i + 1 < args.size(); ++i)
            if (args[i] == "--data-root") roots.push_back(args[i + 1]);
        const bool no_folders = roots.size() == 1 && roots[0] == "none";
        explicit_sets = !roots.empty() && !no_folders;
        if (roots.empty()) roots.push_back(std::string(SNOMOTE_SHARED_DATA_DIR) + "/horizon");
        if (!no_folders)
            for (const std::string& r : roots) scanRoot(r, datasets);
    }
    // Simulator scenarios: all of them by default, none when a folder was named, or the list.
    if (scenario_list.empty()) {
        if (!explicit_sets) scenarios.assign(std::begin(kScenarios), std::end(kScenarios));
    } else if (scenario_list != "none") {
        std::stringstream ss(scenario_list);
        std::string sc;
        while (std::getline(ss, sc, ','))
            if (!sc.empty()) scenarios.push_back(sc);
    }
    if (datasets.empty() && scenarios.empty()) {
        std::fprintf(stderr, "horizon: no dataset found (need images/ and masks/land/)\n");
        return 1;
    }
    if (!dump_dir.empty()) fs::create_directories(dump_dir);
    const cv::Size force(static_cast<int>(width), static_cast<int>(height));
    // --set section.key=value overrides a config default, for exploring parameters; the
    // figures of record use the defaults.
    core::Config cfg;
    if (!applySetOptions(args, "horizon", cfg)) return 2;
    const bool per_frame = hasFlag(args, "--per-frame");
    std::FILE* cand_out = nullptr;
    std::FILE* decomp_out = nullptr;
    std::FILE* lines_out = nullptr;
    std::FILE* climb_out = nullptr;
    int rc_csv = openCsv(args, "--candidates",
                         "dataset,frame,err,idx,true,ax,ay,bx,by,weight,len,below,above,column,dist,"
                         "texture,rho_a,rho_b,mA,mA2,mA3,mB,g_m1,g_p1,g_m3,g_p3,vdiff_above,mean_above,"
                         "rise_w,rise,dev,ext16_share,ext16_ratio,ext48_share,ext48_ratio,"
                         "b_n1,b_n2,b_far,r_n1,r_n2,r_far\n",
                         cand_out);
    if (rc_csv == 0)
        rc_csv = openCsv(args, "--decompose",
                         "dataset,frame,err,fallback,seed_true,n_true,seed_x0,seed_x1,ring,"
                         "err_ring,err_seed,err_ext,err_high,err_true_seed,err_best_seed,"
                         "w_best_seed,w_seed,w_true,min_conf\n",
                         decomp_out);
    if (rc_csv == 0)
        rc_csv = openCsv(args, "--lines",
                         "dataset,frame,rank,weight,err,tex,step,astep,cover,above,below,rise,"
                         "rho_a,rho_b,mean_row,joined,joined_w,n,seed_len,sh_n1,sh_far,fog,fog_pen,n_sh\n",
                         lines_out);
    if (rc_csv == 0)
        rc_csv = openCsv(args, "--climb",
                         "dataset,frame,kind,x0,x1,n,want,gain,climb,step,lower,upper,rough,terr,ring,off,pred_off,"
                         "err_pre,err_post,miss,miss_rows,miss_step,miss_terr\n",
                         climb_out);
    if (rc_csv != 0) return rc_csv;
    std::string sim_truth;
    if (!optionString(args, "--sim-truth", "land", sim_truth) ||
        (sim_truth != "land" && sim_truth != "terrain")) {
        std::fprintf(stderr, "horizon: --sim-truth must be land or terrain\n");
        return 2;
    }
    // --sequence: each scenario as `--drives` (3) drives of --sim-frames consecutive frames
    // (SeqSource), HL keeping its temporal prior within a drive; the folders stay independent.
    const bool sequence = hasFlag(args, "--sequence");
    // --no-heading: HL is not told the heading change (the prior moves with roll and pitch only).
    const bool heading_known = !hasFlag(args, "--no-heading");
    double drives = 3.0;
    if (!optionDouble(args, "--drives", 3.0, drives)) return 2;
    DemOptions dem;
    if (!optionDouble(args, "--dem-spacing", 0.0, dem.spacing_m) ||
        !optionDouble(args, "--dem-noise", 2.0, dem.noise_m) ||
        !optionDouble(args, "--dem-yaw-err", 0.0, dem.yaw_err_deg) ||
        !optionDouble(args, "--dem-pos-err", 2.0, dem.pos_err_m) ||
        !optionDouble(args, "--dem-min-range", 2.0, dem.min_range_m))
        return 2;
    if (dem.spacing_m < 0.0 || (dem.spacing_m > 0.0 && dem.spacing_m < 1.0) || dem.noise_m < 0.0 ||
        dem.pos_err_m < 0.0 || dem.min_range_m <= 0.0 || (dem.spacing_m > 0.0 && sequence)) {
        std::fprintf(stderr, "horizon: --dem-spacing is 0 (off) or >= 1 m, not with --sequence; "
                             "--dem-noise and --dem-pos-err >= 0\n");
        return 2;
    }
    if (drives < 1.0) {
        std::fprintf(stderr, "horizon: --drives must be >= 1\n");
        return 2;
    }
    int rc = 0;
    for (const std::string& sc : scenarios) {
        std::string err;
        const int n = limit > 0.0 ? std::min(static_cast<int>(limit), static_cast<int>(sim_frames))
                                  : static_cast<int>(sim_frames);
        if (sequence) {
            std::unique_ptr<SeqSource> seq =
                SeqSource::create(sc, static_cast<int>(drives), n, sim_truth == "terrain", err);
            if (!seq) {
                std::fprintf(stderr, "horizon: scenario %s: %s\n", sc.c_str(), err.c_str());
                rc = 1;
                continue;
            }
            rc |= runDataset("sim-" + sc + "-seq", *seq, methods, dump_dir, cfg, per_frame, cand_out, heading_known, decomp_out, lines_out, climb_out);
            continue;
        }
        std::unique_ptr<SimSource> src =
            SimSource::create(sc, n, sim_truth == "terrain", dem, cfg, err);
        if (!src) {
            std::fprintf(stderr, "horizon: scenario %s: %s\n", sc.c_str(), err.c_str());
            rc = 1;
            continue;
        }
        rc |= runDataset("sim-" + sc, *src, methods, dump_dir, cfg, per_frame, cand_out, heading_known, decomp_out, lines_out, climb_out);
    }
    for (const Dataset& ds : datasets) {
        int missing = 0;
        std::vector<Frame> frames = listFrames(ds, missing);
        if (frames.empty()) {
            std::fprintf(stderr, "horizon: %s: no image with a mask in %s\n", ds.name.c_str(),
                         ds.images.string().c_str());
            rc = 1;
            continue;
        }
        if (missing)
            std::fprintf(stderr, "horizon: %s: %d images without a mask skipped\n",
                         ds.name.c_str(), missing);
        if (limit > 0 && static_cast<double>(frames.size()) > limit)
            frames.resize(static_cast<size_t>(limit));
        FolderSource src(std::move(frames), force);
        rc |= runDataset(ds.name, src, methods, dump_dir, cfg, per_frame, cand_out, heading_known, decomp_out, lines_out, climb_out);
    }
    if (cand_out) std::fclose(cand_out);
    if (decomp_out) std::fclose(decomp_out);
    if (lines_out) std::fclose(lines_out);
    if (climb_out) std::fclose(climb_out);
    return rc;
}

}  // namespace snomote::bench
