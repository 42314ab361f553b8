#include "snomote/sim/terrain.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <vector>

#include <opencv2/core.hpp>

#include "rng.h"
#include "snomote/core/config.h"

namespace snomote::sim {

TerrainParams TerrainParams::fromConfig(const core::Config& cfg) {
    TerrainParams p;
    p.seed = static_cast<uint64_t>(cfg.sim.seed);
    p.size_m = cfg.sim.terrain_size_m;
    p.resolution_m = cfg.sim.terrain_resolution_m;
    p.origin_east_m = cfg.sim.terrain_origin_east_m;
    p.origin_north_m = cfg.sim.terrain_origin_north_m;
    p.hills = static_cast<int>(cfg.sim.hills);
    p.hill_height_m = cfg.sim.hill_height_m;
    p.hill_radius_m = cfg.sim.hill_radius_m;
    p.undulation_m = cfg.sim.undulation_m;
    p.crevasses = static_cast<int>(cfg.sim.crevasses);
    p.crevasse_depth_m = cfg.sim.crevasse_depth_m;
    p.crevasse_width_m = cfg.sim.crevasse_width_m;
    p.mountain_edge_m = cfg.sim.mountain_edge_m;
    return p;
}

namespace {
constexpr double kPi = 3.14159265358979323846;

double smoothstep(double x) {
    x = std::clamp(x, 0.0, 1.0);
    return x * x * (3.0 - 2.0 * x);
}
}  // namespace

Terrain Terrain::procedural(const TerrainParams& p) {
    Terrain t;
    t.origin_e_ = p.origin_east_m;
    t.origin_n_ = p.origin_north_m;
    t.res_ = p.resolution_m;
    const int n = static_cast<int>(std::lround(p.size_m / p.resolution_m)) + 1;
    t.h_.create(n, n, CV_32F);
    Rng rng(subSeed(p.seed, 1));

    struct Hill { double e, n, a, sx, sy, c, s; };
    std::vector<Hill> hills;
    for (int i = 0; i < p.hills; ++i) {
        Hill h;
        h.e = p.origin_east_m + rng.uniform(-0.1, 1.1) * p.size_m;
        h.n = p.origin_north_m + rng.uniform(-0.1, 1.1) * p.size_m;
        // Alternate hills and basins so the site undulates around its mean like figure 57.
        h.a = (i % 2 == 0 ? 1.0 : -1.0) * p.hill_height_m * rng.uniform(0.5, 1.5);
        const double r = p.hill_radius_m * rng.uniform(0.6, 1.5);
        h.sx = r * rng.uniform(0.8, 1.6);  // elongated along a random axis
        h.sy = r * rng.uniform(0.6, 1.0);
        const double ang = rng.uniform(0.0, kPi);
        h.c = std::cos(ang);
        h.s = std::sin(ang);
        hills.push_back(h);
    }
    struct Wave { double ke, kn, a, ph; };
    std::vector<Wave> waves;
    const int kWaves = 12;
    for (int i = 0; i < kWaves; ++i) {
        const double lambda = rng.uniform(20.0, 60.0);
        const double dir = rng.uniform(0.0, kPi);
        const double k = 2.0 * kPi / lambda;
        waves.push_back({k * std::cos(dir), k * std::sin(dir),
                         p.undulation_m * rng.uniform(0.5, 1.5) / std::sqrt(2.0 * kWaves),
                         rng.uniform(0.0, 2.0 * kPi)});
    }
    struct Crevasse { double e, n, c, s, half_len, w, d; };
    std::vector<Crevasse> crevasses;
    // A crevasse field: roughly parallel troughs (transverse to the flow), like real ones.
    const double field_dir = rng.uniform(0.0, kPi);
    for (int i = 0; i < p.crevasses; ++i) {
        Crevasse c;
        c.e = p.origin_east_m + rng.uniform(0.1, 0.9) * p.size_m;
        c.n = p.origin_north_m + rng.uniform(0.1, 0.9) * p.size_m;
        const double ang = field_dir + rng.normal(0.0, 0.15);
        c.c = std::cos(ang);
        c.s = std::sin(ang);
        c.half_len = rng.uniform(10.0, 40.0);
        c.w = p.crevasse_width_m * rng.uniform(0.6, 1.4);
        c.d = p.crevasse_depth_m * rng.uniform(0.6, 1.4);
        crevasses.push_back(c);
    }
    const double edge_phase = rng.uniform(0.0, 2.0 * kPi);

    for (int j = 0; j < n; ++j) {
        float* row = t.h_.ptr<float>(j);
        const double yn = p.origin_north_m + j * p.resolution_m;
        for (int i = 0; i < n; ++i) {
            const double xe = p.origin_east_m + i * p.resolution_m;
            double z = 0.0;
            for (const Hill& h : hills) {
                const double de = xe - h.e, dn = yn - h.n;
                const double u = (h.c * de + h.s * dn) / h.sx;
                const double v = (-h.s * de + h.c * dn) / h.sy;
                z += h.a * std::exp(-0.5 * (u * u + v * v));
            }
            for (const Wave& w : waves) z += w.a * std::sin(w.ke * xe + w.kn * yn + w.ph);
            for (const Crevasse& c : crevasses) {
                const double de = xe - c.e, dn = yn - c.n;
                const double along = c.c * de + c.s * dn;
                const double across = -c.s * de + c.c * dn;
                const double half_w = 0.5 * c.w;
                if (std::abs(across) >= half_w || std::abs(along) >= c.half_len) continue;
                // Steep-walled trough, tapering towards its ends.
                const double taper = 1.0 - std::pow(std::abs(along) / c.half_len, 4.0);
                const double q = across / half_w;
                z -= c.d * taper * (1.0 - q * q * q * q);
            }
            if (p.mountain_edge_m > 0.0) {
                // A steep wall along the north side, its foot wandering by +-25 m.
                const double foot = p.origin_north_m + 0.72 * p.size_m +
                                    25.0 * std::sin(xe / 60.0 + edge_phase);
                const double rise = (yn - foot) / (0.12 * p.size_m);
                z += p.mountain_edge_m * smoothstep(rise);
            }
            row[i] = static_cast<float>(z);
        }
    }
    t.finish();
    if (t.contains(0.0, 0.0)) {
        t.h_ -= cv::Scalar(t.height(0.0, 0.0));
        t.finish();
    }
    return t;
}

Terrain Terrain::plane(double origin_east_m, double origin_north_m, double size_m,
                       double resolution_m, double z0_m, double slope_east, double slope_north) {
    Terrain t;
    t.origin_e_ = origin_east_m;
    t.origin_n_ = origin_north_m;
    t.res_ = resolution_m;
    const int n = static_cast<int>(std::lround(size_m / resolution_m)) + 1;
    t.h_.create(n, n, CV_32F);
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i)
            t.h_.at<float>(j, i) = static_cast<float>(
                z0_m + slope_east * (origin_east_m + i * resolution_m) +
                slope_north * (origin_north_m + j * resolution_m));
    t.finish();
    return t;
}

bool Terrain::loadAsc(const std::string& path, double origin_east_m, double origin_north_m,
                      Terrain& out, std::string& error) {
    std::ifstream in(path);
    if (!in) {
        error = path + ": cannot open";
        return false;
    }
    long ncols = -1, nrows = -1;
    double cellsize = -1.0, nodata = -9999.0;
    bool have_nodata = false;
    std::string key;
    // Header: six (or five) "key value" lines in any order, case-insensitive.
    for (int k = 0; k < 6; ++k) {
        const std::streampos pos = in.tellg();
        if (!(in >> key)) break;
        std::string lower = key;
        for (char& ch : lower) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
        if (!lower.empty() && (std::isdigit(static_cast<unsigned char>(lower[0])) ||
                               lower[0] == '-' || lower[0] == '.')) {
            in.seekg(pos);
            break;
        }
        double value = 0.0;
        if (!(in >> value)) {
            error = path + ": header key '" + key + "' has no number";
            return false;
        }
        if (lower == "ncols") ncols = static_cast<long>(value);
        else if (lower == "nrows") nrows = static_cast<long>(value);
        else if (lower == "cellsize") cellsize = value;
        else if (lower == "nodata_value") { nodata = value; have_nodata = true; }
        else if (lower != "xllcorner" && lower != "yllcorner" && lower != "xllcenter" &&
                 lower != "yllcenter") {
            error = path + ": unknown header key '" + key + "'";
            return false;
        }
    }
    if (ncols < 2 || nrows < 2 || ncols > 20000 || nrows > 20000 || !(cellsize > 0.0)) {
        error = path + ": header needs ncols, nrows >= 2 and cellsize > 0";
        return false;
    }
    Terrain t;
    t.origin_e_ = origin_east_m;
    t.origin_n_ = origin_north_m;
    t.res_ = cellsize;
    t.h_.create(static_cast<int>(nrows), static_cast<int>(ncols), CV_32F);
    double sum = 0.0;
    long valid = 0;
    std::vector<uint8_t> missing(static_cast<size_t>(ncols * nrows), 0);
    for (long r = 0; r < nrows; ++r) {
        const int j = static_cast<int>(nrows - 1 - r);  // file rows run north to south
        for (long c = 0; c < ncols; ++c) {
            double v = 0.0;
            if (!(in >> v)) {
                error = path + ": truncated: expected " + std::to_string(ncols * nrows) +
                        " values, got " + std::to_string(r * ncols + c);
                return false;
            }
            if ((have_nodata && v == nodata) || !std::isfinite(v)) {
                missing[static_cast<size_t>(j * ncols + c)] = 1;
                continue;
            }
            t.h_.at<float>(j, static_cast<int>(c)) = static_cast<float>(v);
            sum += v;
            ++valid;
        }
    }
    if (valid == 0) {
        error = path + ": no valid heights";
        return false;
    }
    const float fill = static_cast<float>(sum / static_cast<double>(valid));
    for (int j = 0; j < t.h_.rows; ++j)
        for (int i = 0; i < t.h_.cols; ++i)
            if (missing[static_cast<size_t>(j * ncols + i)]) t.h_.at<float>(j, i) = fill;
    t.finish();
    out = std::move(t);
    return true;
}

bool Terrain::saveAsc(const std::string& path) const {
    FILE* f = std::fopen(path.c_str(), "w");
    if (!f) return false;
    std::fprintf(f, "ncols %d\nnrows %d\nxllcenter %.6f\nyllcenter %.6f\ncellsize %.6f\n"
                    "NODATA_value -9999\n", h_.cols, h_.rows, origin_e_, origin_n_, res_);
    for (int j = h_.rows - 1; j >= 0; --j) {
        const float* row = h_.ptr<float>(j);
        for (int i = 0; i < h_.cols; ++i) std::fprintf(f, i ? " %.3f" : "%.3f", static_cast<double>(row[i]));
        std::fputc('\n', f);
    }
    return std::fclose(f) == 0;
}

void Terrain::finish() {
    inv_res_ = 1.0 / res_;
    max_x_ = h_.cols - 1;
    max_y_ = h_.rows - 1;
    double lo = 0.0, hi = 0.0;
    cv::minMaxLoc(h_, &lo, &hi);
    min_h_ = lo;
    max_h_ = hi;
    double border = 0.0;
    int count = 0;
    for (int i = 0; i < h_.cols; ++i) {
        border += static_cast<double>(h_.at<float>(0, i)) + static_cast<double>(h_.at<float>(h_.rows - 1, i));
        count += 2;
    }
    for (int j = 0; j < h_.rows; ++j) {
        border += static_cast<double>(h_.at<float>(j, 0)) + static_cast<double>(h_.at<float>(j, h_.cols - 1));
        count += 2;
    }
    border_h_ = border / count;

    ge_.create(h_.size(), CV_32F);
    gn_.create(h_.size(), CV_32F);
    for (int j = 0; j < h_.rows; ++j) {
        const int jm = std::max(j - 1, 0), jp = std::min(j + 1, h_.rows - 1);
        for (int i = 0; i < h_.cols; ++i) {
            const int im = std::max(i - 1, 0), ip = std::min(i + 1, h_.cols - 1);
            ge_.at<float>(j, i) = static_cast<float>(
                static_cast<double>(h_.at<float>(j, ip) - h_.at<float>(j, im)) / ((ip - im) * res_));
            gn_.at<float>(j, i) = static_cast<float>(
                static_cast<double>(h_.at<float>(jp, i) - h_.at<float>(jm, i)) / ((jp - jm) * res_));
        }
    }
    const int te = (h_.cols - 2) / kTile + 1, tn = (h_.rows - 2) / kTile + 1;
    tile_max_.create(tn, te, CV_32F);
    for (int tj = 0; tj < tn; ++tj)
        for (int ti = 0; ti < te; ++ti) {
            float m = -1e30f;
            for (int j = tj * kTile; j <= std::min((tj + 1) * kTile, h_.rows - 1); ++j)
                for (int i = ti * kTile; i <= std::min((ti + 1) * kTile, h_.cols - 1); ++i)
                    m = std::max(m, h_.at<float>(j, i));
            tile_max_.at<float>(tj, ti) = m;
        }
}

namespace {
// Bilinear lookup in a CV_32F grid at fractional sample coordinates, clamped to the border.
inline double bilinear(const cv::Mat& g, double x, double y) {
    x = std::clamp(x, 0.0, static_cast<double>(g.cols - 1));
    y = std::clamp(y, 0.0, static_cast<double>(g.rows - 1));
    const int i = std::min(static_cast<int>(x), g.cols - 2);
    const int j = std::min(static_cast<int>(y), g.rows - 2);
    const double fx = x - i, fy = y - j;
    const float* r0 = g.ptr<float>(j);
    const float* r1 = g.ptr<float>(j + 1);
    const double a = r0[i], b = r0[i + 1], c = r1[i], d = r1[i + 1];
    return (1.0 - fy) * ((1.0 - fx) * a + fx * b) + fy * ((1.0 - fx) * c + fx * d);
}
}  // namespace

Eigen::Vector2d Terrain::gradient(double e, double n) const {
    const double x = (e - origin_e_) / res_, y = (n - origin_n_) / res_;
    return {bilinear(ge_, x, y), bilinear(gn_, x, y)};
}

Eigen::Vector3d Terrain::normal(double e, double n) const {
    const Eigen::Vector2d g = gradient(e, n);
    return Eigen::Vector3d(-g.x(), -g.y(), 1.0).normalized();
}

}  // namespace snomote::sim
