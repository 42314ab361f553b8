#include "snomote/vision/terrain_horizon.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>
#include <string_view>
#include <utility>

#include "snomote/core/config.h"

namespace snomote::vision {

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Whitespace-separated tokens of a text, one at a time.
class Tokens {
  public:
    explicit Tokens(std::string_view text) : text_(text) {}
    bool next(std::string_view& tok) {
        while (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_])) != 0) {
            if (text_[pos_] == '\n') ++line_;
            ++pos_;
        }
        if (pos_ >= text_.size()) return false;
        const size_t b = pos_;
        while (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_])) == 0)
            ++pos_;
        tok = text_.substr(b, pos_ - b);
        return true;
    }
    // Peeks whether the next token starts with a letter (a header key).
    bool nextIsKey() {
        size_t p = pos_;
        while (p < text_.size() && std::isspace(static_cast<unsigned char>(text_[p])) != 0) ++p;
        return p < text_.size() && std::isalpha(static_cast<unsigned char>(text_[p])) != 0 &&
               !(text_.substr(p, 3) == "nan" || text_.substr(p, 3) == "NaN");
    }
    int line() const { return line_; }

  private:
    std::string_view text_;
    size_t pos_ = 0;
    int line_ = 1;
};

bool parseNumber(std::string_view tok, double& out) {
    const char* b = tok.data();
    const char* e = b + tok.size();
    if (b != e && *b == '+') ++b;
    const auto r = std::from_chars(b, e, out);
    return r.ec == std::errc() && r.ptr == e && std::isfinite(out);
}

std::string lower(std::string_view s) {
    std::string out(s);
    for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return out;
}

}  // namespace

ElevationGrid::ElevationGrid(cv::Mat heights, double east0_m, double north0_m, double spacing_m)
    : h_(std::move(heights)),
      east0_(east0_m),
      north0_(north0_m),
      spacing_(spacing_m),
      inv_spacing_(1.0 / spacing_m) {}

bool ElevationGrid::loadAsciiGrid(const std::string& path, double origin_height_m,
                                  ElevationGrid& out, std::string& error) {
    std::ifstream in(path, std::ios::binary);
    if (!in) {
        error = "elevation grid " + path + ": cannot open the file";
        return false;
    }
    std::ostringstream ss;
    ss << in.rdbuf();
    const std::string text = ss.str();
    auto fail = [&](const std::string& what) {
        error = "elevation grid " + path + ": " + what;
        return false;
    };
    Tokens toks(text);
    double ncols = -1, nrows = -1, xll = 0, yll = 0, cell = -1, dx = -1, dy = -1;
    double nodata = std::numeric_limits<double>::quiet_NaN();
    bool has_x = false, has_y = false, x_centre = false, y_centre = false;
    std::string_view tok;
    while (toks.nextIsKey()) {
        toks.next(tok);
        const std::string key = lower(tok);
        std::string_view val;
        double v = 0;
        if (!toks.next(val)) return fail("header key '" + key + "' without a value (truncated)");
        if (!parseNumber(val, v))
            return fail("header key '" + key + "': '" + std::string(val) + "' is not a number");
        if (key == "ncols") ncols = v;
        else if (key == "nrows") nrows = v;
        else if (key == "xllcorner" || key == "xllcenter") {
            xll = v;
            has_x = true;
            x_centre = key == "xllcenter";
        } else if (key == "yllcorner" || key == "yllcenter") {
            yll = v;
            has_y = true;
            y_centre = key == "yllcenter";
        } else if (key == "cellsize") cell = v;
        else if (key == "dx") dx = v;
        else if (key == "dy") dy = v;
        else if (key == "nodata_value") nodata = v;
        else return fail("unknown header key '" + key + "' (not an ESRI ASCII grid?)");
    }
    if (cell < 0 && dx > 0 && dy > 0) {
        if (std::abs(dx - dy) > 1e-9 * dx)
            return fail("dx and dy differ: resample to square cells (gdalwarp -tr S S)");
        cell = dx;
    }
    if (ncols < 0 || nrows < 0 || !has_x || !has_y || cell < 0)
        return fail("header needs ncols, nrows, xllcorner|xllcenter, yllcorner|yllcenter and "
                    "cellsize");
    if (ncols != std::floor(ncols) || nrows != std::floor(nrows) || ncols < 2 || nrows < 2 ||
        ncols * nrows > 2.0e8)
        return fail("ncols and nrows must be whole numbers >= 2 (and at most 2e8 posts)");
    if (!(cell > 0.0)) return fail("cellsize must be positive");
    const int nc = static_cast<int>(ncols), nr = static_cast<int>(nrows);
    cv::Mat h(nr, nc, CV_32FC1);
    int valid = 0;
    for (int r = 0; r < nr; ++r) {
        float* row = h.ptr<float>(nr - 1 - r);  // the file runs north to south
        for (int c = 0; c < nc; ++c) {
            if (!toks.next(tok)) {
                char buf[160];
                std::snprintf(buf, sizeof buf,
                              "truncated: %d of %d x %d heights (the file ends in row %d)",
                              r * nc + c, nr, nc, r + 1);
                return fail(buf);
            }
            double v = 0;
            if (!parseNumber(tok, v)) {
                char buf[200];
                std::snprintf(buf, sizeof buf, "line %d (row %d, column %d): '%.40s' is not a number",
                              toks.line(), r + 1, c + 1, std::string(tok).c_str());
                return fail(buf);
            }
            if (v == nodata) {
                row[c] = kNaN;
            } else {
                row[c] = static_cast<float>(v - origin_height_m);
                ++valid;
            }
        }
    }
    if (toks.next(tok)) return fail("more values than ncols x nrows (garbled header?)");
    if (valid == 0) return fail("every post is NODATA");
    const double e0 = x_centre ? xll : xll + 0.5 * cell;
    const double n0 = y_centre ? yll : yll + 0.5 * cell;
    out = ElevationGrid(h, e0, n0, cell);
    return true;
}

bool ElevationGrid::saveAsciiGrid(const std::string& path) const {
    std::FILE* f = std::fopen(path.c_str(), "w");
    if (f == nullptr) return false;
    std::fprintf(f, "ncols %d\nnrows %d\nxllcenter %.6f\nyllcenter %.6f\ncellsize %.6f\n"
                    "NODATA_value -9999\n",
                 h_.cols, h_.rows, east0_, north0_, spacing_);
    for (int r = h_.rows - 1; r >= 0; --r) {
        const float* row = h_.ptr<float>(r);
        for (int c = 0; c < h_.cols; ++c)
            std::fprintf(f, c + 1 < h_.cols ? "%.2f " : "%.2f\n",
                         std::isnan(row[c]) ? -9999.0 : static_cast<double>(row[c]));
    }
    return std::fclose(f) == 0;
}

float ElevationGrid::heightAt(double e, double n) const {
    const double x = (e - east0_) * inv_spacing_;
    const double y = (n - north0_) * inv_spacing_;
    if (!(x >= 0.0 && y >= 0.0 && x <= h_.cols - 1 && y <= h_.rows - 1)) return kNaN;
    const int i = std::min(static_cast<int>(x), h_.cols - 2);
    const int j = std::min(static_cast<int>(y), h_.rows - 2);
    const auto fx = static_cast<float>(x - i);
    const auto fy = static_cast<float>(y - j);
    const float* r0 = h_.ptr<float>(j) + i;
    const float* r1 = h_.ptr<float>(j + 1) + i;
    return (1.0F - fy) * ((1.0F - fx) * r0[0] + fx * r0[1]) + fy * ((1.0F - fx) * r1[0] + fx * r1[1]);
}

TerrainHorizonParams terrainHorizonParamsFromConfig(const core::Config& cfg) {
    TerrainHorizonParams p;
    p.column_step_px = static_cast<int>(cfg.horizon.dem_column_step_px);
    p.max_range_m = cfg.horizon.dem_max_range_m;
    return p;
}

TerrainHorizonPredictor::TerrainHorizonPredictor(const ElevationGrid& grid,
                                                 const TerrainHorizonParams& params,
                                                 cv::Size frame_size)
    : grid_(grid), params_(params), size_(frame_size) {
    params_.column_step_px = std::max(1, params_.column_step_px);
    samples_.reserve(static_cast<size_t>(frame_size.width / params_.column_step_px + 4));
}

double TerrainHorizonPredictor::maxTanElevation(const cv::Vec3d& c, double hx, double hy) const {
    // Range where the horizontal ray (hx, hy) leaves the grid's box.
    double t_exit = params_.max_range_m;
    auto clip = [&](double o, double d, double lo, double hi) {
        if (d > 1e-12) t_exit = std::min(t_exit, (hi - o) / d);
        else if (d < -1e-12) t_exit = std::min(t_exit, (lo - o) / d);
        else if (o < lo || o > hi) t_exit = -1.0;
    };
    clip(c[0], hx, grid_.east0(), grid_.east1());
    clip(c[1], hy, grid_.north0(), grid_.north1());
    const double curv = params_.earth_radius_m > 0.0
                            ? (1.0 - params_.refraction_k) / (2.0 * params_.earth_radius_m)
                            : 0.0;
    const double fine = 0.5 * grid_.spacing();
    double best = -std::numeric_limits<double>::infinity();
    // Starts outside the box are not followed in (a camera off the grid sees it from afar
    // only in the rare case that matters little; the flat horizon stands in).
    for (double r = params_.min_range_m; r <= t_exit; r += std::max(fine, params_.step_frac * r)) {
        const float z = grid_.heightAt(c[0] + r * hx, c[1] + r * hy);
        if (std::isnan(z)) continue;
        const double t = (static_cast<double>(z) - c[2] - curv * r * r) / r;
        best = std::max(best, t);
    }
    // And where the ray leaves the grid (its last post in this azimuth).
    const double r_end = t_exit * (1.0 - 1e-9);
    if (r_end > params_.min_range_m) {
        const float z = grid_.heightAt(c[0] + r_end * hx, c[1] + r_end * hy);
        if (!std::isnan(z)) best = std::max(best, (static_cast<double>(z) - c[2] - curv * r_end * r_end) / r_end);
    }
    return std::isfinite(best) ? best : 0.0;
}

bool TerrainHorizonPredictor::predict(const cv::Matx33d& r_world_cam, const cv::Vec3d& center_enu,
                                      double fx_px, double fy_px, double cx_px, double cy_px,
                                      std::vector<float>& rows) {
    samples_.clear();
    if (static_cast<int>(rows.size()) < size_.width) return false;
    // "Up" in camera coordinates: the flat-ground horizon is where a pixel's ray is level.
    const cv::Vec3d up(r_world_cam(2, 0), r_world_cam(2, 1), r_world_cam(2, 2));
    if (std::abs(up[1]) < 0.05) return false;
    const int step = params_.column_step_px;
    const int n = (size_.width - 1 + 2 * step) / step + 1;
    for (int i = 0; i < n; ++i) {
        const double u = -step + i * step;
        const double xn = (u - cx_px) / fx_px;
        // Row of the level ray in this column: up . (xn, yn, 1) = 0.
        const double yn = -(up[0] * xn + up[2]) / up[1];
        const cv::Vec3d d = r_world_cam * cv::Vec3d(xn, yn, 1.0);
        const double hn = std::hypot(d[0], d[1]);
        if (hn < 1e-9) continue;
        const double hx = d[0] / hn, hy = d[1] / hn;
        const double t = maxTanElevation(center_enu, hx, hy);
        // The terrain's top in this azimuth, back into the camera.
        const cv::Vec3d w(hx, hy, t);
        const cv::Vec3d cam = r_world_cam.t() * w;
        if (cam[2] < 1e-6) continue;
        samples_.emplace_back(static_cast<float>(cx_px + fx_px * cam[0] / cam[2]),
                              static_cast<float>(cy_px + fy_px * cam[1] / cam[2]));
    }
    if (samples_.size() < 2) return false;
    // Columns between samples: linear; beyond the outermost: their rows. A roll large enough
    // to fold the samples over (non-increasing columns) is skipped sample by sample.
    size_t k = 0;
    for (int x = 0; x < size_.width; ++x) {
        const auto xf = static_cast<float>(x);
        while (k + 2 < samples_.size() && samples_[k + 1].x < xf) ++k;
        const cv::Point2f& a = samples_[k];
        const cv::Point2f& b = samples_[k + 1];
        float y = 0.0F;
        if (xf <= a.x) y = a.y;
        else if (xf >= b.x || b.x - a.x < 1e-6F) y = b.y;
        else y = a.y + (b.y - a.y) * (xf - a.x) / (b.x - a.x);
        rows[static_cast<size_t>(x)] = y;
    }
    return true;
}

}  // namespace snomote::vision
