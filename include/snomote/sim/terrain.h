#pragma once
// The simulated glacier's surface: a regular height field in the local ENU frame (metres,
// origin at the base camp), bilinear between samples (thesis 2.3: the simulator renders a DEM).

#include <cstdint>
#include <string>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

namespace snomote::core {
struct Config;
}

namespace snomote::sim {

// Parameters of the procedural terrain (the [sim] config keys of the same names).
struct TerrainParams {
    uint64_t seed = 1;
    double size_m = 600.0;
    double resolution_m = 1.0;
    double origin_east_m = -300.0;  // south-west corner relative to the base camp
    double origin_north_m = -300.0;
    int hills = 14;
    double hill_height_m = 12.0;
    double hill_radius_m = 70.0;
    double undulation_m = 1.5;
    int crevasses = 0;
    double crevasse_depth_m = 3.0;
    double crevasse_width_m = 3.0;
    double mountain_edge_m = 0.0;

    static TerrainParams fromConfig(const core::Config& cfg);
};

class Terrain {
public:
    Terrain() = default;
    // Sum of Gaussian hills and basins, rolling undulations, optional crevasse troughs and a
    // steep mountain edge along the north side; shifted so the base camp (0, 0) is at height 0
    // when it lies on the terrain.
    static Terrain procedural(const TerrainParams& p);
    // A plane z = z0 + slope_east * e + slope_north * n over the square [origin, origin + size].
    static Terrain plane(double origin_east_m, double origin_north_m, double size_m,
                         double resolution_m, double z0_m, double slope_east,
                         double slope_north);
    // Loads an ESRI ASCII grid (ncols, nrows, xllcorner|xllcenter, yllcorner|yllcenter,
    // cellsize, optional NODATA_value, rows north to south). The file's own georeference is
    // ignored: the grid's south-west sample is placed at (origin_east_m, origin_north_m).
    // NODATA cells take the mean of the valid ones. Returns false with `error` set on a
    // missing, truncated or malformed file.
    static bool loadAsc(const std::string& path, double origin_east_m, double origin_north_m,
                        Terrain& out, std::string& error);
    // Writes the grid as ESRI ASCII (xllcenter/yllcenter = ENU of the south-west sample).
    bool saveAsc(const std::string& path) const;

    bool empty() const { return h_.empty(); }
    // Height (m) at ENU (e, n), bilinear; clamped to the border outside the grid. Inline: the
    // renderer's inner loop.
    double height(double e, double n) const {
        double x = (e - origin_e_) * inv_res_, y = (n - origin_n_) * inv_res_;
        x = x < 0.0 ? 0.0 : (x > max_x_ ? max_x_ : x);
        y = y < 0.0 ? 0.0 : (y > max_y_ ? max_y_ : y);
        int i = static_cast<int>(x), j = static_cast<int>(y);
        if (i > h_.cols - 2) i = h_.cols - 2;
        if (j > h_.rows - 2) j = h_.rows - 2;
        const double fx = x - i, fy = y - j;
        const float* r0 = h_.ptr<float>(j);
        const float* r1 = h_.ptr<float>(j + 1);
        const double a = r0[i], b = r0[i + 1], c = r1[i], d = r1[i + 1];
        return (1.0 - fy) * ((1.0 - fx) * a + fx * b) + fy * ((1.0 - fx) * c + fx * d);
    }
    // Smooth gradient (dz/de, dz/dn) from bilinearly interpolated central differences.
    Eigen::Vector2d gradient(double e, double n) const;
    // Upward unit normal from gradient().
    Eigen::Vector3d normal(double e, double n) const;
    bool contains(double e, double n) const {
        return e >= minEast() && e <= maxEast() && n >= minNorth() && n <= maxNorth();
    }

    double minEast() const { return origin_e_; }
    double minNorth() const { return origin_n_; }
    double maxEast() const { return origin_e_ + (h_.cols - 1) * res_; }
    double maxNorth() const { return origin_n_ + (h_.rows - 1) * res_; }
    double resolution() const { return res_; }
    int cols() const { return h_.cols; }
    int rows() const { return h_.rows; }
    double minHeight() const { return min_h_; }
    double maxHeight() const { return max_h_; }
    // Mean height along the border: the height of the plain the renderer puts beyond the grid.
    double borderHeight() const { return border_h_; }
    // Samples, CV_32F, row j = north index (row 0 is the south edge), col i = east index.
    const cv::Mat& samples() const { return h_; }

    // Ray-casting acceleration: the maximum height over a block of kTile x kTile cells
    // (including its border samples). Tile (ti, tj) covers east cells [ti*kTile, (ti+1)*kTile].
    static constexpr int kTile = 8;
    float tileMax(int ti, int tj) const { return tile_max_.at<float>(tj, ti); }
    int tilesEast() const { return tile_max_.cols; }
    int tilesNorth() const { return tile_max_.rows; }

private:
    void finish();  // bounds, gradients, tile maxima

    cv::Mat h_;         // CV_32F heights
    cv::Mat ge_, gn_;   // CV_32F central-difference gradients
    cv::Mat tile_max_;  // CV_32F
    double origin_e_ = 0.0, origin_n_ = 0.0, res_ = 1.0;
    double min_h_ = 0.0, max_h_ = 0.0, border_h_ = 0.0;
    double inv_res_ = 1.0, max_x_ = 0.0, max_y_ = 0.0;
};

}  // namespace snomote::sim
