#include "snomote/sim/terrain.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <opencv2/core.hpp>

using namespace snomote::sim;

namespace {

std::string tempPath(const char* name) {
    return std::string(::testing::TempDir()) + "/" + name + std::to_string(::getpid());
}

TEST(TerrainTest, PlaneHeightAndGradient) {
    const Terrain t = Terrain::plane(-50.0, -50.0, 100.0, 1.0, 2.0, 0.1, -0.2);
    EXPECT_NEAR(t.height(3.3, 7.7), 2.0 + 0.33 - 1.54, 1e-5);
    const Eigen::Vector2d g = t.gradient(10.25, -3.5);
    EXPECT_NEAR(g.x(), 0.1, 1e-5);
    EXPECT_NEAR(g.y(), -0.2, 1e-5);
    EXPECT_TRUE(t.contains(50.0, -50.0));
    EXPECT_FALSE(t.contains(50.1, 0.0));
}

TEST(TerrainTest, ProceduralIsDeterministicAndAnchoredAtBaseCamp) {
    TerrainParams p;
    p.size_m = 200.0;
    p.origin_east_m = -100.0;
    p.origin_north_m = -100.0;
    p.crevasses = 5;
    p.mountain_edge_m = 30.0;
    const Terrain a = Terrain::procedural(p), b = Terrain::procedural(p);
    EXPECT_EQ(cv::norm(a.samples(), b.samples(), cv::NORM_INF), 0.0);
    EXPECT_NEAR(a.height(0.0, 0.0), 0.0, 1e-4);
    p.seed = 2;
    const Terrain c = Terrain::procedural(p);
    EXPECT_GT(cv::norm(a.samples(), c.samples(), cv::NORM_INF), 0.5);
    // The mountain edge makes the north side high.
    EXPECT_GT(a.height(0.0, 99.0) - a.height(0.0, -99.0), 10.0);
    // Tile maxima bound the surface.
    for (int tj = 0; tj < a.tilesNorth(); ++tj)
        for (int ti = 0; ti < a.tilesEast(); ++ti) {
            const double e = a.minEast() + (ti + 0.5) * Terrain::kTile * a.resolution();
            const double n = a.minNorth() + (tj + 0.5) * Terrain::kTile * a.resolution();
            if (a.contains(e, n)) {
                EXPECT_LE(a.height(e, n), static_cast<double>(a.tileMax(ti, tj)) + 1e-4);
            }
        }
}

TEST(TerrainTest, AscRoundTrip) {
    TerrainParams p;
    p.size_m = 40.0;
    p.origin_east_m = -20.0;
    p.origin_north_m = -10.0;
    const Terrain a = Terrain::procedural(p);
    const std::string path = tempPath("dem.asc");
    ASSERT_TRUE(a.saveAsc(path));
    Terrain b;
    std::string err;
    ASSERT_TRUE(Terrain::loadAsc(path, -20.0, -10.0, b, err)) << err;
    ASSERT_EQ(b.cols(), a.cols());
    ASSERT_EQ(b.rows(), a.rows());
    EXPECT_LT(cv::norm(a.samples(), b.samples(), cv::NORM_INF), 1e-3);
    EXPECT_NEAR(b.height(3.7, 12.2), a.height(3.7, 12.2), 1e-3);
    std::remove(path.c_str());
}

TEST(TerrainTest, AscErrors) {
    Terrain t;
    std::string err;
    EXPECT_FALSE(Terrain::loadAsc("/nonexistent.asc", 0, 0, t, err));
    EXPECT_NE(err.find("cannot open"), std::string::npos);
    const std::string path = tempPath("bad.asc");
    {
        std::ofstream f(path);
        f << "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n4 5\n";
    }
    EXPECT_FALSE(Terrain::loadAsc(path, 0, 0, t, err));
    EXPECT_NE(err.find("truncated"), std::string::npos) << err;
    {
        std::ofstream f(path);
        f << "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 2\nNODATA_value -9999\n"
             "1 -9999\n3 4\n";
    }
    ASSERT_TRUE(Terrain::loadAsc(path, 0, 0, t, err)) << err;
    // Rows run north to south: the first line is the north row.
    EXPECT_FLOAT_EQ(t.samples().at<float>(0, 0), 3.0f);
    EXPECT_FLOAT_EQ(t.samples().at<float>(1, 0), 1.0f);
    EXPECT_NEAR(t.samples().at<float>(1, 1), (1.0 + 3.0 + 4.0) / 3.0, 1e-5);  // NODATA filled
    std::remove(path.c_str());
}

}  // namespace
