#pragma once
// The horizon predicted from an elevation model (thesis 3.1.4, eq. 16: "the horizon predicted
// from the camera pose over flat ground or the current terrain map"): per image column, the
// highest elevation angle of the terrain along the column's azimuth, projected back into the
// image with the camera pose and intrinsics. The elevation model is an input beyond the image
// and the pose: a grid in the mission's local ENU metres, made from a public DEM with GDAL
// (src/vision/README.md, "Branch horizon11").

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/matx.hpp>
#include <opencv2/core/types.hpp>

namespace snomote::core {
struct Config;
}

namespace snomote::vision {

// A regular grid of heights in the local ENU frame of the mission (metres east, north, up of
// the base camp). Post (i, j) lies at (east0 + i * spacing, north0 + j * spacing); row j = 0 is
// the southernmost. Missing posts (NODATA) are NaN.
class ElevationGrid {
  public:
    ElevationGrid() = default;
    // `heights`: CV_32FC1, row 0 = south.
    ElevationGrid(cv::Mat heights, double east0_m, double north0_m, double spacing_m);

    // Loads an ESRI ASCII grid (`gdal_translate -of AAIGrid`): a header of ncols, nrows,
    // xllcorner|xllcenter, yllcorner|yllcenter, cellsize (or equal dx and dy) and an optional
    // NODATA_value, then nrows lines of ncols heights, north to south. x/y are ENU east/north
    // in metres; the heights minus `origin_height_m` (the DEM's height of the ENU origin) are
    // ENU up. Returns false with `error` set (naming the file and what is wrong) on a missing,
    // truncated or garbled file.
    static bool loadAsciiGrid(const std::string& path, double origin_height_m, ElevationGrid& out,
                              std::string& error);
    // Writes the grid as ESRI ASCII (xllcenter/yllcenter, NaN as NODATA_value -9999).
    bool saveAsciiGrid(const std::string& path) const;

    bool empty() const { return h_.empty(); }
    int cols() const { return h_.cols; }
    int rows() const { return h_.rows; }
    double spacing() const { return spacing_; }
    double east0() const { return east0_; }
    double north0() const { return north0_; }
    double east1() const { return east0_ + (h_.cols - 1) * spacing_; }
    double north1() const { return north0_ + (h_.rows - 1) * spacing_; }
    const cv::Mat& heights() const { return h_; }
    // Bilinear height at (e, n); NaN outside the grid or next to a missing post.
    float heightAt(double e, double n) const;

  private:
    cv::Mat h_;
    double east0_ = 0.0;
    double north0_ = 0.0;
    double spacing_ = 1.0;
    double inv_spacing_ = 1.0;
};

struct TerrainHorizonParams {
    int column_step_px = 8;       // an azimuth every this many frame columns, rows interpolated
    double min_range_m = 2.0;     // the march starts here
    double max_range_m = 10000.0;  // and ends here (or where it leaves the grid)
    double step_frac = 0.005;     // march step: max(spacing / 2, step_frac x range)
    // Earth curvature and refraction: a post at range r sinks by r^2 (1 - k) / (2 R).
    double earth_radius_m = 6371000.0;  // <= 0: flat earth
    double refraction_k = 0.13;
};

// The [horizon] dem_* keys.
TerrainHorizonParams terrainHorizonParamsFromConfig(const core::Config& cfg);

// Owns its buffers (no allocation in predict()); one instance per camera. Not thread-safe.
class TerrainHorizonPredictor {
  public:
    // `grid` must outlive the predictor. `frame_size`: the frames' size.
    TerrainHorizonPredictor(const ElevationGrid& grid, const TerrainHorizonParams& params,
                            cv::Size frame_size);

    // Fills `rows` (frame_size.width entries, sized by the caller) with the predicted horizon
    // row of every column for the camera at `center_enu` with orientation `r_world_cam`
    // (camera to ENU; camera x right, y down, z forward) and the intrinsics in pixels. Along an
    // azimuth without any terrain post the elevation is 0 (the flat-ground horizon). Returns
    // false (rows untouched) when the camera looks nearly straight up or down or the horizon
    // leaves the image sideways, so that no column could be predicted.
    bool predict(const cv::Matx33d& r_world_cam, const cv::Vec3d& center_enu, double fx_px,
                 double fy_px, double cx_px, double cy_px, std::vector<float>& rows);

    // The last predict()'s azimuth samples: their image column and row (for tests).
    const std::vector<cv::Point2f>& samples() const { return samples_; }

  private:
    double maxTanElevation(const cv::Vec3d& c, double hx, double hy) const;

    const ElevationGrid& grid_;
    TerrainHorizonParams params_;
    cv::Size size_;
    std::vector<cv::Point2f> samples_;
};

}  // namespace snomote::vision
