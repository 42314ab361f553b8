#include "snomote/vision/terrain_horizon.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "snomote/vision/horizon.h"
#include "synthetic.h"

namespace snomote::vision {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;
const cv::Size kFrame(640, 480);
constexpr double kF = 500.0, kCx = 319.5, kCy = 239.5;

// Camera to ENU for a camera turned `yaw_rad` counter-clockwise from looking north, pitched up
// by `pitch_rad` and rolled right side down by `roll_rad`. Camera x right, y down, z forward.
cv::Matx33d cameraToEnu(double yaw_rad, double pitch_rad, double roll_rad) {
    // Level camera looking north: x = east, y = down, z = north.
    const cv::Matx33d level(1, 0, 0,   //
                            0, 0, 1,   //
                            0, -1, 0);
    const double cy = std::cos(yaw_rad), sy = std::sin(yaw_rad);
    const cv::Matx33d yaw(cy, -sy, 0, sy, cy, 0, 0, 0, 1);  // about ENU up
    const double cp = std::cos(pitch_rad), sp = std::sin(pitch_rad);
    const cv::Matx33d pitch(1, 0, 0, 0, cp, -sp, 0, sp, cp);  // about camera x: z tilts up
    const double cr = std::cos(roll_rad), sr = std::sin(roll_rad);
    const cv::Matx33d roll(cr, -sr, 0, sr, cr, 0, 0, 0, 1);  // about camera z
    return yaw * level * pitch * roll;
}

// A grid of `spacing_m` posts over [-half, half]^2 with heights z(e, n).
template <class F>
ElevationGrid makeGrid(double half_m, double spacing_m, F z) {
    const int n = static_cast<int>(std::lround(2.0 * half_m / spacing_m)) + 1;
    cv::Mat h(n, n, CV_32FC1);
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i)
            h.at<float>(j, i) = static_cast<float>(z(-half_m + i * spacing_m, -half_m + j * spacing_m));
    return ElevationGrid(h, -half_m, -half_m, spacing_m);
}

// Projects ENU point p into the camera; returns (u, v).
cv::Point2d project(const cv::Matx33d& r, const cv::Vec3d& c, const cv::Vec3d& p) {
    const cv::Vec3d q = r.t() * (p - c);
    return {kCx + kF * q[0] / q[2], kCy + kF * q[1] / q[2]};
}

TEST(TerrainHorizon, FlatGroundGivesTheFlatGroundPrediction) {
    const ElevationGrid grid = makeGrid(3000.0, 30.0, [](double, double) { return 0.0; });
    TerrainHorizonParams p;
    p.earth_radius_m = 0.0;  // flat earth: the level plane's vanishing line
    TerrainHorizonPredictor pred(grid, p, kFrame);
    std::vector<float> rows(static_cast<size_t>(kFrame.width));
    const double poses[][3] = {{0.0, 0.0, 0.0}, {0.7, 4.0 * kDeg, 0.0}, {-2.0, -3.0 * kDeg, 5.0 * kDeg}};
    for (const auto& ps : poses) {
        const cv::Matx33d r = cameraToEnu(ps[0], ps[1], ps[2]);
        ASSERT_TRUE(pred.predict(r, cv::Vec3d(10.0, -20.0, 1.5), kF, kF, kCx, kCy, rows));
        const cv::Vec3d up(r(2, 0), r(2, 1), r(2, 2));
        const HorizonLine flat = predictHorizonFromUp(up, kF, kF, kCx, kCy);
        // The ground 1.5 m below the camera at up to 3 km dips by 1.5 / 3000 rad = 0.25 px.
        for (int x = 0; x < kFrame.width; x += 7)
            EXPECT_NEAR(rows[static_cast<size_t>(x)], flat.rowAt(x), 0.35) << x;
    }
}

TEST(TerrainHorizon, ARidgeAtAKnownDistanceGivesTheHandComputedRow) {
    // A plateau 20 m high from 200 m north of the camera on; the camera 2 m up looking north:
    // the plateau's edge is 18 m above the camera at a depth of 200 m, so the horizon is the
    // straight row cy - f x 18 / 200 = cy - 45.
    const ElevationGrid grid =
        makeGrid(1000.0, 5.0, [](double, double n) { return n >= 200.0 ? 20.0 : 0.0; });
    TerrainHorizonParams p;
    p.earth_radius_m = 0.0;
    p.min_range_m = 2.5;  // with the 2.5 m steps the march lands on the edge's post
    TerrainHorizonPredictor pred(grid, p, kFrame);
    std::vector<float> rows(static_cast<size_t>(kFrame.width));
    ASSERT_TRUE(pred.predict(cameraToEnu(0.0, 0.0, 0.0), cv::Vec3d(0.0, 0.0, 2.0), kF, kF, kCx, kCy,
                             rows));
    EXPECT_NEAR(rows[320], kCy - 45.0, 0.1);
    // Off the centre the march meets the edge up to one step (2.5 m) late: 18 / 202.5.
    for (int x = 0; x < kFrame.width; x += 5) EXPECT_NEAR(rows[static_cast<size_t>(x)], kCy - 45.0, 0.6) << x;
    // With the earth's curvature (k = 0.13) the edge sinks by 200^2 x 0.87 / 2R = 2.7 mm.
    TerrainHorizonParams pc = p;
    pc.earth_radius_m = 6371000.0;
    TerrainHorizonPredictor curved(grid, pc, kFrame);
    ASSERT_TRUE(curved.predict(cameraToEnu(0.0, 0.0, 0.0), cv::Vec3d(0.0, 0.0, 2.0), kF, kF, kCx, kCy,
                               rows));
    EXPECT_NEAR(rows[320], kCy - kF * (18.0 - 200.0 * 200.0 * 0.87 / (2.0 * 6371000.0)) / 200.0, 0.01);
}

TEST(TerrainHorizon, ATiltedCameraSeesTheRidgeWhereItProjects) {
    // The same plateau seen by a camera turned 20 deg, pitched up 5 deg and rolled 3 deg:
    // the edge (a straight line in the world) projects to a straight line in the image.
    const ElevationGrid grid =
        makeGrid(1000.0, 5.0, [](double, double n) { return n >= 200.0 ? 20.0 : 0.0; });
    TerrainHorizonParams p;
    p.earth_radius_m = 0.0;
    TerrainHorizonPredictor pred(grid, p, kFrame);
    std::vector<float> rows(static_cast<size_t>(kFrame.width));
    const cv::Matx33d r = cameraToEnu(20.0 * kDeg, 5.0 * kDeg, 3.0 * kDeg);
    const cv::Vec3d c(0.0, 0.0, 2.0);
    ASSERT_TRUE(pred.predict(r, c, kF, kF, kCx, kCy, rows));
    const cv::Point2d a = project(r, c, cv::Vec3d(-300.0, 200.0, 20.0));
    const cv::Point2d b = project(r, c, cv::Vec3d(100.0, 200.0, 20.0));
    ASSERT_LT(a.x, 0.0);
    ASSERT_GT(b.x, kFrame.width - 1.0);
    for (int x = 0; x < kFrame.width; x += 5) {
        const double want = a.y + (b.y - a.y) * (x - a.x) / (b.x - a.x);
        EXPECT_NEAR(rows[static_cast<size_t>(x)], want, 0.8) << x;
    }
    // The line is tilted by the roll (right side down rolls the horizon up on the right).
    EXPECT_LT(rows[600], rows[40] - 10.0F);
    // A camera looking straight down predicts nothing.
    std::vector<float> before = rows;
    EXPECT_FALSE(pred.predict(cameraToEnu(0.0, -89.0 * kDeg, 0.0), c, kF, kF, kCx, kCy, rows));
    EXPECT_EQ(rows, before);
}

TEST(TerrainHorizon, BeyondTheGridTheHorizonIsFlat) {
    // A camera whose view leaves a small grid at once sees the level horizon (elevation 0).
    const ElevationGrid grid = makeGrid(50.0, 10.0, [](double, double) { return -30.0; });
    TerrainHorizonParams p;
    p.earth_radius_m = 0.0;
    TerrainHorizonPredictor pred(grid, p, kFrame);
    std::vector<float> rows(static_cast<size_t>(kFrame.width));
    // Outside the grid altogether: no post in any azimuth.
    ASSERT_TRUE(pred.predict(cameraToEnu(0.0, 0.0, 0.0), cv::Vec3d(500.0, 500.0, 0.0), kF, kF, kCx,
                             kCy, rows));
    for (int x = 0; x < kFrame.width; x += 9) EXPECT_NEAR(rows[static_cast<size_t>(x)], kCy, 1e-3);
    // Inside, over ground 30 m below: the horizon dips to the grid's edge (-30 / 50).
    ASSERT_TRUE(pred.predict(cameraToEnu(0.0, 0.0, 0.0), cv::Vec3d(0.0, 0.0, 0.0), kF, kF, kCx, kCy,
                             rows));
    EXPECT_NEAR(rows[320], kCy + kF * 30.0 / 50.0, 0.5);
}

class ElevationGridFile : public ::testing::Test {
  protected:
    void SetUp() override {
        dir_ = std::filesystem::temp_directory_path() /
               ("snomote_dem_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
                "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
        std::filesystem::create_directories(dir_);
    }
    void TearDown() override { std::filesystem::remove_all(dir_); }
    std::string write(const std::string& name, const std::string& text) {
        const std::string path = (dir_ / name).string();
        std::ofstream(path) << text;
        return path;
    }
    std::filesystem::path dir_;
};

TEST_F(ElevationGridFile, LoadsAnAsciiGridNorthToSouth) {
    const std::string path = write("ok.asc",
                                   "ncols 3\nnrows 2\nxllcorner 100\nyllcorner -50\ncellsize 10\n"
                                   "NODATA_value -9999\n"
                                   "110 120 -9999\n"
                                   "100 101.5 102\n");
    ElevationGrid g;
    std::string err;
    ASSERT_TRUE(ElevationGrid::loadAsciiGrid(path, 100.0, g, err)) << err;
    EXPECT_EQ(g.cols(), 3);
    EXPECT_EQ(g.rows(), 2);
    EXPECT_DOUBLE_EQ(g.east0(), 105.0);   // the south-west post's centre
    EXPECT_DOUBLE_EQ(g.north0(), -45.0);
    EXPECT_DOUBLE_EQ(g.spacing(), 10.0);
    EXPECT_FLOAT_EQ(g.heightAt(105.0, -45.0), 0.0F);    // the last line is the south row
    EXPECT_FLOAT_EQ(g.heightAt(110.0, -45.0), 0.75F);
    EXPECT_FLOAT_EQ(g.heightAt(105.0, -35.0), 10.0F);
    EXPECT_FLOAT_EQ(g.heightAt(110.0, -40.0), (0.0F + 1.5F + 10.0F + 20.0F) / 4.0F);
    EXPECT_TRUE(std::isnan(g.heightAt(120.0, -40.0)));  // next to the NODATA post
    EXPECT_TRUE(std::isnan(g.heightAt(100.0, -40.0)));  // outside
    // Saved and loaded again: the same grid (xllcenter).
    const std::string again = (dir_ / "again.asc").string();
    ASSERT_TRUE(g.saveAsciiGrid(again));
    ElevationGrid h;
    ASSERT_TRUE(ElevationGrid::loadAsciiGrid(again, 0.0, h, err)) << err;
    EXPECT_DOUBLE_EQ(h.east0(), 105.0);
    EXPECT_FLOAT_EQ(h.heightAt(110.0, -45.0), 0.75F);
    EXPECT_TRUE(std::isnan(h.heightAt(125.0, -35.0)));
    // GDAL's dx / dy form with square cells.
    ASSERT_TRUE(ElevationGrid::loadAsciiGrid(
        write("dxdy.asc", "NCOLS 2\nNROWS 2\nXLLCENTER 0\nYLLCENTER 0\nDX 30\nDY 30\n1 2\n3 4\n"), 0.0,
        g, err))
        << err;
    EXPECT_FLOAT_EQ(g.heightAt(30.0, 30.0), 2.0F);
}

TEST_F(ElevationGridFile, ReportsMissingTruncatedAndGarbledFiles) {
    ElevationGrid g;
    std::string err;
    EXPECT_FALSE(ElevationGrid::loadAsciiGrid((dir_ / "nope.asc").string(), 0.0, g, err));
    EXPECT_NE(err.find("cannot open"), std::string::npos) << err;
    EXPECT_NE(err.find("nope.asc"), std::string::npos) << err;
    const std::string head = "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 10\n";
    EXPECT_FALSE(ElevationGrid::loadAsciiGrid(write("t.asc", head + "1 2 3\n4 5\n"), 0.0, g, err));
    EXPECT_NE(err.find("truncated: 5 of 2 x 3"), std::string::npos) << err;
    EXPECT_FALSE(ElevationGrid::loadAsciiGrid(write("g.asc", head + "1 2 3\n4 x5 6\n"), 0.0, g, err));
    EXPECT_NE(err.find("line 7 (row 2, column 2): 'x5' is not a number"), std::string::npos) << err;
    EXPECT_FALSE(ElevationGrid::loadAsciiGrid(write("e.asc", head + "1 2 3\n4 5 6 7\n"), 0.0, g, err));
    EXPECT_NE(err.find("more values"), std::string::npos) << err;
    EXPECT_FALSE(ElevationGrid::loadAsciiGrid(write("k.asc", "ncols 3\nnrows 2\nfoo 1\n"), 0.0, g, err));
    EXPECT_NE(err.find("unknown header key 'foo'"), std::string::npos) << err;
    EXPECT_FALSE(ElevationGrid::loadAsciiGrid(write("h.asc", "ncols 3\nnrows 2\n1 2 3\n4 5 6\n"), 0.0, g,
                                              err));
    EXPECT_NE(err.find("header needs"), std::string::npos) << err;
    EXPECT_FALSE(ElevationGrid::loadAsciiGrid(
        write("d.asc", "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ndx 30\ndy 20\n1 2\n3 4\n"), 0.0, g,
        err));
    EXPECT_NE(err.find("dx and dy differ"), std::string::npos) << err;
    EXPECT_FALSE(ElevationGrid::loadAsciiGrid(write("c.asc", "ncols 2\nnrows 2\nxllcorner 0\n"
                                                             "yllcorner 0\ncellsize 0\n1 2\n3 4\n"),
                                              0.0, g, err));
    EXPECT_NE(err.find("cellsize must be positive"), std::string::npos) << err;
    EXPECT_FALSE(ElevationGrid::loadAsciiGrid(write("v.asc", "ncols 2\nnrows\n"), 0.0, g, err));
    EXPECT_NE(err.find("header key 'nrows' without a value"), std::string::npos) << err;
    EXPECT_FALSE(ElevationGrid::loadAsciiGrid(
        write("a.asc", "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\nNODATA_value 9\n"
                       "9 9\n9 9\n"),
        0.0, g, err));
    EXPECT_NE(err.find("every post is NODATA"), std::string::npos) << err;
    EXPECT_TRUE(g.empty()) << "a failed load leaves the grid alone";
}

// The temporal prior's scenes of horizon_test: a horizon at row 130 (sky 215 over ground 150)
// under a dark cloud bank above row 70, whose lower edge is the longer edge.
cv::Mat cloudScene(uint64_t seed) {
    const cv::Size size(320, 240);
    cv::Mat img = test::scene(size, [](double) { return 130.0; }, 215, 2, 150, 8, seed);
    cv::RNG rng(seed + 100);
    for (int y = 0; y < 70; ++y)
        for (int x = 0; x < size.width; ++x)
            img.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(70 + rng.gaussian(4));
    return img;
}

TEST(HorizonOverTerrain, TheTerrainPredictionPicksTheHorizonTheFlatOneMisses) {
    // A flat-ground prediction 50 rows above the horizon (the terrain rises toward it) favours
    // the cloud edge at row 70; the terrain-predicted rows at 128 bring eq. 16 to the horizon.
    const cv::Size size(320, 240);
    const HorizonLine flat{80.0, 0.0};
    const std::vector<float> terrain(static_cast<size_t>(size.width), 128.0F);
    HorizonDetector det(HorizonParams{}, size);
    const cv::Mat img = cloudScene(5);
    ASSERT_TRUE(det.detect(img, flat));
    EXPECT_NEAR(det.result().rows[160], 70.0, 3.0);
    ASSERT_TRUE(det.detectOverTerrain(img, flat, terrain));
    EXPECT_FALSE(det.result().fallback);
    EXPECT_NEAR(det.result().rows[160], 130.0, 3.0);
    // dem_weight 0: the flat kernel alone, bit-identical to detect().
    HorizonParams p0;
    p0.dem_weight = 0.0;
    HorizonDetector zero(p0, size);
    ASSERT_TRUE(zero.detectOverTerrain(img, flat, terrain));
    ASSERT_TRUE(det.detect(img, flat));
    EXPECT_EQ(zero.result().rows, det.result().rows);
    EXPECT_EQ(zero.result().confidence, det.result().confidence);
    // A wrong-sized row vector is refused.
    EXPECT_FALSE(det.detectOverTerrain(img, flat, std::vector<float>(10, 0.0F)));
}

TEST(HorizonOverTerrain, TheBandKeepsTheFoundHorizonNearThePrediction) {
    // The horizon at row 130, the terrain prediction at 122 (sigma 0.05: still found): with
    // dem_band_frac 0.02 (4.8 rows) the rows stop at 126.8; off, they follow the edge.
    const cv::Size size(320, 240);
    const cv::Mat img = test::scene(size, [](double) { return 130.0; }, 215, 2, 150, 8, 9);
    const std::vector<float> terrain(static_cast<size_t>(size.width), 122.0F);
    HorizonParams p;
    p.dem_sigma_frac = 0.05;
    HorizonDetector off(p, size);
    ASSERT_TRUE(off.detectOverTerrain(img, HorizonLine{120.0, 0.0}, terrain));
    EXPECT_FALSE(off.result().fallback);
    EXPECT_NEAR(off.result().rows[160], 130.0, 1.5);
    p.dem_band_frac = 0.02;
    HorizonDetector on(p, size);
    ASSERT_TRUE(on.detectOverTerrain(img, HorizonLine{120.0, 0.0}, terrain));
    for (const float r : on.result().rows) EXPECT_LE(r, 122.0F + 4.8F + 1e-4F);
    EXPECT_NEAR(on.result().rows[160], 126.8, 1e-3);
}

TEST(HorizonOverTerrain, AWhiteoutFallsBackToTheTerrainPrediction) {
    const cv::Size size(320, 240);
    const cv::Mat img = test::scene(size, [](double) { return -1.0; }, 215, 2, 215, 2, 13);
    std::vector<float> terrain(static_cast<size_t>(size.width));
    for (size_t x = 0; x < terrain.size(); ++x) terrain[x] = 90.0F + 0.1F * static_cast<float>(x);
    HorizonDetector det(HorizonParams{}, size);
    ASSERT_TRUE(det.detectOverTerrain(img, HorizonLine{100.0, 0.0}, terrain));
    EXPECT_TRUE(det.result().fallback);
    EXPECT_EQ(det.result().rows, terrain);
}

}  // namespace
}  // namespace snomote::vision
