// The loop's camera stages (src/daemon/vision_stage.*) on scripted frames: a bright overcast
// sky over snow whose ripples run at a known angle in the image.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <string>
#include <set>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "snomote/core/config.h"
#include "snomote/hal/camera.h"
#include "vision_stage.h"

using namespace snomote;

namespace {

constexpr double kPi = 3.14159265358979323846;

// Delivers the queued frames, one per grab().
class ScriptedCamera final : public hal::Camera {
public:
    bool grab(cv::Mat& gray, int64_t& capture_time_ns) override {
        if (frames_.empty()) return false;
        frames_.front().copyTo(gray);
        frames_.pop_front();
        capture_time_ns = 0;
        return true;
    }
    uint64_t framesDropped() const override { return 0; }
    std::deque<cv::Mat> frames_;
};

// Sky (210) above row `horizon_row`, below it ripples whose crests fall to the right at
// `ripple_deg` in image axes, 12 px apart, plus noise.
cv::Mat rippleScene(cv::Size size, int horizon_row, double ripple_deg) {
    cv::Mat img(size, CV_8UC1);
    cv::RNG rng(7);
    const double t = std::tan(ripple_deg * kPi / 180.0);
    for (int y = 0; y < size.height; ++y)
        for (int x = 0; x < size.width; ++x) {
            const double v = y <= horizon_row
                                 ? 210.0 + rng.gaussian(1.5)
                                 : 120.0 + 40.0 * std::sin(2.0 * kPi * (y - t * x) / 12.0) +
                                       rng.gaussian(4.0);
            img.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(v);
        }
    return img;
}

core::Config smallCameraConfig() {
    core::Config cfg;
    cfg.slam.camera_width_px = 320;
    cfg.slam.camera_height_px = 240;
    cfg.slam.camera_fx_px = cfg.slam.camera_fy_px = 280.0;
    cfg.slam.camera_cx_px = 159.5;
    cfg.slam.camera_cy_px = 119.5;
    cfg.slam.camera_pitch_down_deg = 8.0;
    cfg.camera.max_age_s = 2.0;
    return cfg;
}

TEST(AttitudeFromAccel, GivesRollAndPitchOfTheGravityVector) {
    double roll = 1.0, pitch = 1.0;
    const double level[3] = {0.0, 0.0, 1.0};
    ASSERT_TRUE(daemon::attitudeFromAccel(level, roll, pitch));
    EXPECT_NEAR(roll, 0.0, 1e-12);
    EXPECT_NEAR(pitch, 0.0, 1e-12);
    const double r = 10.0 * kPi / 180.0, p = 5.0 * kPi / 180.0;
    // Right side down: the left (y) axis tilts up. Nose down: the forward (x) axis tilts down.
    const double rolled[3] = {0.0, std::sin(r), std::cos(r)};
    ASSERT_TRUE(daemon::attitudeFromAccel(rolled, roll, pitch));
    EXPECT_NEAR(roll, r, 1e-9);
    EXPECT_NEAR(pitch, 0.0, 1e-9);
    const double pitched[3] = {-std::sin(p), 0.0, std::cos(p)};
    ASSERT_TRUE(daemon::attitudeFromAccel(pitched, roll, pitch));
    EXPECT_NEAR(pitch, p, 1e-9);
    const double shaken[3] = {0.0, 0.0, 2.0};
    EXPECT_FALSE(daemon::attitudeFromAccel(shaken, roll, pitch));
    const double broken[3] = {NAN, 0.0, 1.0};
    EXPECT_FALSE(daemon::attitudeFromAccel(broken, roll, pitch));
}

TEST(VisionStage, WithoutACameraDoesNothing) {
    std::string error;
    auto v = daemon::VisionStage::create(smallCameraConfig(), nullptr, error);
    ASSERT_TRUE(v) << error;
    EXPECT_FALSE(v->hasCamera());
    EXPECT_FALSE(v->capture(0, 0.0, 0.0));
    v->enhance();
    v->horizon();
    v->slope();
    EXPECT_EQ(v->freshSlopes(0), nullptr);
    EXPECT_EQ(v->frames(), 0u);
}

TEST(VisionStage, FindsTheHorizonAndTheRippleOrientationAndAgesTheSlopeMap) {
    const core::Config cfg = smallCameraConfig();
    ScriptedCamera cam;
    std::string error;
    auto v = daemon::VisionStage::create(cfg, &cam, error);
    ASSERT_TRUE(v) << error;

    EXPECT_FALSE(v->capture(0, 0.0, 0.0));  // nothing queued yet
    EXPECT_EQ(v->freshSlopes(0), nullptr);

    const int horizon_row = 90;
    cam.frames_.push_back(rippleScene(cv::Size(320, 240), horizon_row, 10.0));
    const int64_t t0 = 5'000'000'000;
    ASSERT_TRUE(v->capture(t0, 0.0, 0.0));
    v->enhance();
    v->horizon();
    v->slope();
    EXPECT_EQ(v->frames(), 1u);

    const vision::HorizonResult& h = v->horizonResult();
    EXPECT_FALSE(h.fallback);
    std::vector<float> rows = h.rows;
    std::nth_element(rows.begin(), rows.begin() + rows.size() / 2, rows.end());
    EXPECT_NEAR(rows[rows.size() / 2], horizon_row, 3.0);

    const slope::SlopeGrid* grid = v->freshSlopes(t0 + 1'000'000'000);
    ASSERT_NE(grid, nullptr);
    std::vector<float> slopes;
    for (int r = 0; r < grid->rows; ++r)
        for (int c = 0; c < grid->cols; ++c) {
            if (!grid->valid.at<uint8_t>(r, c)) continue;
            EXPECT_GT(grid->centerY(r), horizon_row);  // estimates only on the ground
            slopes.push_back(grid->slope_deg.at<float>(r, c));
        }
    ASSERT_GT(slopes.size(), 50u);
    std::nth_element(slopes.begin(), slopes.begin() + slopes.size() / 2, slopes.end());
    EXPECT_NEAR(slopes[slopes.size() / 2], 10.0, 1.5);  // calibration (1, 0): slope = orientation

    // Older than camera.max_age_s: control must not steer by it.
    EXPECT_EQ(v->freshSlopes(t0 + 2'500'000'000), nullptr);

    // A frame of the wrong size is skipped, not processed.
    cam.frames_.push_back(cv::Mat(100, 100, CV_8UC1, cv::Scalar(128)));
    EXPECT_FALSE(v->capture(t0 + 3'000'000'000, 0.0, 0.0));
    EXPECT_EQ(v->frames(), 1u);
}

// Sky (210) above row `horizon_row`, below it random blobs with corners (sastrugi after CLAHE).
cv::Mat blobScene(cv::Size size, int horizon_row) {
    cv::Mat noise(size.height / 8, size.width / 8, CV_8U);
    cv::RNG rng(5);
    rng.fill(noise, cv::RNG::UNIFORM, 60, 200);
    cv::Mat img;
    cv::resize(noise, img, size, 0, 0, cv::INTER_LINEAR);
    img.rowRange(0, horizon_row + 1).setTo(210);
    return img;
}

// One tick of the camera stages on the queued frame; false when there was none.
bool processFrame(daemon::VisionStage& v) {
    if (!v.capture(0, 0.0, 0.0)) return false;
    v.enhance();
    v.horizon();
    v.slope();
    v.features();
    return true;
}

TEST(VisionStage, GivesTheLocalizerCornersOnTheGroundOfEachNewFrameOnly) {
    core::Config cfg = smallCameraConfig();
    cfg.features.enabled = true;
    cfg.features.capacity = 150;
    ScriptedCamera cam;
    std::string error;
    auto v = daemon::VisionStage::create(cfg, &cam, error);
    ASSERT_TRUE(v) << error;
    const int horizon_row = 80;
    cam.frames_.push_back(blobScene(cv::Size(320, 240), horizon_row));
    ASSERT_TRUE(processFrame(*v));
    const std::span<const slam::Observation> corners = v->newObservations();
    EXPECT_GT(corners.size(), 60u);
    EXPECT_LE(corners.size(), 150u);
    EXPECT_EQ(v->lastCorners(), corners.size());
    const cv::Mat& ground = v->horizonResult().ground_mask;
    for (const slam::Observation& o : corners) {
        EXPECT_GT(o.v_px, horizon_row);
        EXPECT_EQ(ground.at<uint8_t>(static_cast<int>(o.v_px), static_cast<int>(o.u_px)), 255);
    }
    // The next tick has no new frame: nothing for the localizer to observe twice.
    EXPECT_FALSE(v->capture(100'000'000, 0.0, 0.0));
    v->features();
    EXPECT_TRUE(v->newObservations().empty());

    // features.enabled = false: the stage runs, the localizer gets nothing.
    cfg.features.enabled = false;
    auto off = daemon::VisionStage::create(cfg, &cam, error);
    ASSERT_TRUE(off) << error;
    cam.frames_.push_back(blobScene(cv::Size(320, 240), horizon_row));
    ASSERT_TRUE(off->capture(0, 0.0, 0.0));
    off->enhance();
    off->horizon();
    off->features();
    EXPECT_TRUE(off->newObservations().empty());
}

// features.tracker = "klt": the daemon's corners carry track ids that persist into the next
// frame of the same scene; an unknown tracker name is refused at start-up.
TEST(VisionStage, TracksTheLocalizersCornersWithKlt) {
    core::Config cfg = smallCameraConfig();
    cfg.features.enabled = true;
    cfg.features.capacity = 150;
    cfg.features.tracker = "klt";
    ScriptedCamera cam;
    std::string error;
    auto v = daemon::VisionStage::create(cfg, &cam, error);
    ASSERT_TRUE(v) << error;
    const cv::Mat frame = blobScene(cv::Size(320, 240), 80);
    cam.frames_.push_back(frame.clone());
    ASSERT_TRUE(processFrame(*v));
    std::set<uint32_t> first;
    for (const slam::Observation& o : v->newObservations()) {
        EXPECT_NE(o.track_id, 0u);
        first.insert(o.track_id);
    }
    ASSERT_GT(first.size(), 40u);
    cam.frames_.push_back(frame.clone());
    ASSERT_TRUE(v->capture(500'000'000, 0.0, 0.0));
    v->enhance();
    v->horizon();
    v->features();
    size_t kept = 0;
    for (const slam::Observation& o : v->newObservations()) kept += first.count(o.track_id);
    EXPECT_GT(kept, first.size() * 9 / 10);
    cfg.features.tracker = "optical";
    EXPECT_FALSE(daemon::VisionStage::create(cfg, &cam, error));
    EXPECT_NE(error.find("features.tracker"), std::string::npos);
}

// features.pyramid_level = 1 (the shipped configs'): the daemon's 640x480 frame gives corners
// found on its half-resolution level, in the frame's own pixels (where the level-0 corners of
// the same frame are), on the ground.
TEST(VisionStage, FindsTheLocalizersCornersOnThePyramidLevelInFramePixels) {
    core::Config cfg = smallCameraConfig();
    cfg.slam.camera_width_px = 640;
    cfg.slam.camera_height_px = 480;
    cfg.slam.camera_fx_px = cfg.slam.camera_fy_px = 560.0;
    cfg.slam.camera_cx_px = 319.5;
    cfg.slam.camera_cy_px = 239.5;
    cfg.features.enabled = true;
    const int horizon_row = 160;
    const cv::Mat frame = blobScene(cv::Size(640, 480), horizon_row);
    std::vector<slam::Observation> level0;
    for (int level : {0, 1}) {
        cfg.features.pyramid_level = level;
        ScriptedCamera cam;
        std::string error;
        auto v = daemon::VisionStage::create(cfg, &cam, error);
        ASSERT_TRUE(v) << error;
        EXPECT_EQ(v->cornerLevel(), level);
        cam.frames_.push_back(frame.clone());
        ASSERT_TRUE(processFrame(*v));
        const std::span<const slam::Observation> corners = v->newObservations();
        ASSERT_GT(corners.size(), 100u) << "level " << level;
        const cv::Mat& ground = v->horizonResult().ground_mask;
        float max_u = 0.0f, max_v = 0.0f;
        for (const slam::Observation& o : corners) {
            EXPECT_GT(o.v_px, horizon_row);
            EXPECT_EQ(ground.at<uint8_t>(static_cast<int>(o.v_px), static_cast<int>(o.u_px)), 255);
            max_u = std::max(max_u, o.u_px);
            max_v = std::max(max_v, o.v_px);
        }
        EXPECT_GT(max_u, 480.0f);  // the whole frame, not the level's 320x240
        EXPECT_GT(max_v, 360.0f);
        if (level == 0) {
            level0.assign(corners.begin(), corners.end());
            continue;
        }
        // Most level-1 corners sit on a level-0 corner of the same blob (2 frame px).
        size_t near = 0;
        for (const slam::Observation& o : corners) {
            double best = 1e9;
            for (const slam::Observation& q : level0)
                best = std::min(best, static_cast<double>(std::hypot(o.u_px - q.u_px, o.v_px - q.v_px)));
            if (best <= 2.0) ++near;
        }
        EXPECT_GT(near, corners.size() / 2);
    }
}

// horizon.dem_path: the camera 0.5 m above a plain 10 m below it that ends 60 m ahead (a
// plateau's rim): its horizon lies 49 rows below the flat-ground prediction, and a dark cloud
// bank's edge 10 rows above it. From the localizer's pose the terrain map's prediction finds
// the rim; without a pose the flat ground's eq. 16 prefers the cloud edge.
TEST(VisionStage, WeighsTheHorizonOverTheTerrainMapFromThePose) {
    const std::filesystem::path dir =
        std::filesystem::temp_directory_path() /
        ("snomote_vision_dem_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()));
    std::filesystem::create_directories(dir);
    const std::string path = (dir / "dem.asc").string();
    {
        std::FILE* f = std::fopen(path.c_str(), "w");
        ASSERT_NE(f, nullptr);
        std::fprintf(f, "ncols 25\nnrows 25\nxllcenter -60\nyllcenter -60\ncellsize 5\n");
        for (int r = 0; r < 25; ++r)
            for (int c = 0; c < 25; ++c) std::fprintf(f, c < 24 ? "1790 " : "1790\n");
        std::fclose(f);
    }
    core::Config cfg = smallCameraConfig();
    cfg.horizon.dem_path = path;
    cfg.horizon.dem_origin_height_m = 1800.0;  // the grid's height of the base camp
    // The rim's row: the point (60, 0, -10.5) m from the camera, tilted down by 8 deg.
    const double t = 8.0 * kPi / 180.0;
    const double rim_row = 119.5 + 280.0 * (-60.0 * std::sin(t) + 10.5 * std::cos(t)) /
                                       (60.0 * std::cos(t) + 10.5 * std::sin(t));
    ASSERT_NEAR(rim_row, 128.9, 0.1);
    // Overcast sky (215) over snow (150) below the rim, a dark cloud bank (70) above row 70.
    cv::Mat scene(cv::Size(320, 240), CV_8UC1);
    cv::RNG rng(3);
    for (int y = 0; y < scene.rows; ++y)
        for (int x = 0; x < scene.cols; ++x) {
            const double v = y > rim_row ? 150.0 + rng.gaussian(8.0)
                             : y < 70    ? 70.0 + rng.gaussian(4.0)
                                         : 215.0 + rng.gaussian(2.0);
            scene.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(v);
        }
    ScriptedCamera cam;
    std::string error;
    auto v = daemon::VisionStage::create(cfg, &cam, error);
    ASSERT_TRUE(v) << error;
    EXPECT_TRUE(v->hasTerrainMap());
    auto median = [](std::vector<float> rows) {
        std::nth_element(rows.begin(), rows.begin() + rows.size() / 2, rows.end());
        return static_cast<double>(rows[rows.size() / 2]);
    };
    // No pose yet (the localizer not initialised): the flat ground alone finds the cloud edge.
    cam.frames_.push_back(scene);
    ASSERT_TRUE(v->capture(0, 0.0, 0.0));
    v->horizon();
    EXPECT_NEAR(median(v->horizonResult().rows), 70.0, 4.0);
    EXPECT_EQ(v->terrainFrames(), 0u);
    // From the pose (body at the base camp, facing east): the rim.
    cam.frames_.push_back(scene);
    ASSERT_TRUE(v->capture(1, 0.0, 0.0));
    slam::Pose pose;
    v->horizon(&pose);
    EXPECT_EQ(v->terrainFrames(), 1u);
    EXPECT_FALSE(v->horizonResult().fallback);
    EXPECT_NEAR(median(v->horizonResult().rows), rim_row, 3.0);

    // A missing or broken grid stops the start with the key and the reason.
    cfg.horizon.dem_path = (dir / "missing.asc").string();
    EXPECT_FALSE(daemon::VisionStage::create(cfg, &cam, error));
    EXPECT_NE(error.find("horizon.dem_path"), std::string::npos) << error;
    EXPECT_NE(error.find("cannot open"), std::string::npos) << error;
    std::filesystem::remove_all(dir);
}

// features.horizon_margin_px: the localizer's corners only that far under HL's horizon row;
// off (0) they reach up to the horizon.
TEST(VisionStage, KeepsTheLocalizersCornersTheMarginBelowTheHorizon) {
    core::Config cfg = smallCameraConfig();
    cfg.features.enabled = true;
    const int horizon_row = 80;
    const double margin_px = 30.0;
    float top[2] = {0.0f, 0.0f};  // highest corner (smallest row), margin off / on
    for (int on : {0, 1}) {
        cfg.features.horizon_margin_px = on ? margin_px : 0.0;
        ScriptedCamera cam;
        std::string error;
        auto v = daemon::VisionStage::create(cfg, &cam, error);
        ASSERT_TRUE(v) << error;
        cam.frames_.push_back(blobScene(cv::Size(320, 240), horizon_row));
        ASSERT_TRUE(processFrame(*v));
        const std::span<const slam::Observation> corners = v->newObservations();
        ASSERT_GT(corners.size(), 40u) << "margin " << on;
        const std::vector<float>& rows = v->horizonResult().rows;
        top[on] = 1e9f;
        for (const slam::Observation& o : corners) {
            const float r = rows[static_cast<size_t>(std::lround(o.u_px))];
            if (on) {
                EXPECT_GE(static_cast<double>(o.v_px), static_cast<double>(r) + margin_px - 1.0) << o.u_px;
            }
            top[on] = std::min(top[on], o.v_px);
        }
    }
    EXPECT_LT(top[0], horizon_row + 15.0f);  // without the margin corners near the horizon
    EXPECT_GE(static_cast<double>(top[1]), horizon_row + margin_px - 3.0);
}

// The mask itself: HL's terrain from margin_px under each column's terrain row. The horizon
// proper (rows, ground_mask) lies higher where it climbed over a distant range: not ground.
TEST(GroundBelowHorizon, CutsTheMarginUnderEachColumnsTerrainRow) {
    vision::HorizonResult r;
    r.terrain_mask = cv::Mat(10, 3, CV_8UC1, cv::Scalar(0));
    r.ground_mask = cv::Mat(10, 3, CV_8UC1, cv::Scalar(0));
    r.terrain_rows = {2.5f, -1.0f, 9.5f};
    r.rows = {0.5f, -1.0f, 4.5f};
    for (int x = 0; x < 3; ++x)
        for (int y = 0; y < 10; ++y) {
            r.terrain_mask.at<uint8_t>(y, x) = y > r.terrain_rows[static_cast<size_t>(x)] ? 255 : 0;
            r.ground_mask.at<uint8_t>(y, x) = y > r.rows[static_cast<size_t>(x)] ? 255 : 0;
        }
    cv::Mat out(10, 3, CV_8UC1, cv::Scalar(7));
    daemon::groundBelowHorizon(r, 0.0, out);
    EXPECT_EQ(cv::countNonZero(out != r.terrain_mask), 0);
    daemon::groundBelowHorizon(r, 3.0, out);
    for (int y = 0; y < 10; ++y) {
        EXPECT_EQ(out.at<uint8_t>(y, 0), y >= 6 ? 255 : 0) << y;  // 2.5 + 3 < y
        EXPECT_EQ(out.at<uint8_t>(y, 1), y >= 3 ? 255 : 0) << y;  // -1 + 3 < y
        EXPECT_EQ(out.at<uint8_t>(y, 2), 0) << y;                  // no ground
    }
}

TEST(VisionStage, RefusesASlopeGridThatDoesNotFitTheFrame) {
    core::Config cfg = smallCameraConfig();
    cfg.slam.camera_width_px = 2;  // below what the config's ranges allow: the guard itself
    cfg.slam.camera_height_px = 2;
    std::string error;
    EXPECT_FALSE(daemon::VisionStage::create(cfg, nullptr, error));
    EXPECT_NE(error.find("[slope]"), std::string::npos) << error;
}

// slope.rate_hz under a faster camera: the slope map on the newest frame once its period has
// passed, the corners' CLAHE on every frame, and a kept map marked with its own frame's time.
TEST(VisionStage, SlopeMapRunsAtItsOwnRateAndKeepsItsFrameTime) {
    core::Config cfg = smallCameraConfig();
    cfg.camera.rate_hz = 5.0;
    cfg.slope.rate_hz = 2.0;
    ScriptedCamera cam;
    std::string error;
    auto v = daemon::VisionStage::create(cfg, &cam, error);
    ASSERT_TRUE(v) << error;
    const cv::Mat scene = rippleScene(cv::Size(320, 240), 90, 10.0);
    const int64_t t0 = 5'000'000'000, frame_ns = 200'000'000;
    std::vector<int64_t> map_times;
    for (int i = 0; i < 25; ++i) {  // 5 s of a 5 Hz camera
        const int64_t now = t0 + i * frame_ns;
        cam.frames_.push_back(scene);
        ASSERT_TRUE(v->capture(now, 0.0, 0.0));
        v->enhance();
        v->horizon();
        v->slope();
        if (v->slopeDue()) map_times.push_back(now);
        // Between maps control gets the last map, with the time of the frame it came from.
        const slope::SlopeGrid* grid = v->freshSlopes(now);
        ASSERT_NE(grid, nullptr);
        EXPECT_EQ(grid->frame_ns, map_times.back());
        EXPECT_EQ(v->slopeFrameNs(), map_times.back());
        EXPECT_LT(now - grid->frame_ns, 600'000'000);
    }
    EXPECT_EQ(v->frames(), 25u);
    // 2 maps a second on average (the first frame, then every 400 or 600 ms: the newest frame
    // once 500 ms, less half a camera period of slack, have passed).
    EXPECT_EQ(v->slopeMaps(), map_times.size());
    EXPECT_EQ(map_times.size(), 10u);
    for (size_t i = 1; i < map_times.size(); ++i) {
        const int64_t gap = map_times[i] - map_times[i - 1];
        EXPECT_TRUE(gap == 400'000'000 || gap == 600'000'000) << gap;
    }
    EXPECT_EQ(map_times.back() - map_times.front(), 9 * 500'000'000LL - 100'000'000LL);

    // A kept map ages out by its own frame's time, not the newest frame's.
    cam.frames_.push_back(scene);
    const int64_t last_map = map_times.back();
    const int64_t next = t0 + 25 * frame_ns;
    ASSERT_TRUE(v->capture(next, 0.0, 0.0));
    v->enhance();
    v->horizon();
    v->slope();
    const int64_t kept = v->slopeDue() ? next : last_map;
    EXPECT_NE(v->freshSlopes(kept + 2'000'000'000), nullptr);
    EXPECT_EQ(v->freshSlopes(kept + 2'000'000'001), nullptr);

    // 0 = every frame.
    cfg.slope.rate_hz = 0.0;
    auto every = daemon::VisionStage::create(cfg, &cam, error);
    ASSERT_TRUE(every) << error;
    for (int i = 0; i < 5; ++i) {
        cam.frames_.push_back(scene);
        ASSERT_TRUE(every->capture(t0 + i * frame_ns, 0.0, 0.0));
        EXPECT_TRUE(every->slopeDue());
        every->enhance();
        every->horizon();
        every->slope();
    }
    EXPECT_EQ(every->slopeMaps(), 5u);
}

}  // namespace
