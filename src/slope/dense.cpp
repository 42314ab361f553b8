// Dense slope estimates from the structure tensor (thesis 3.2.3, equations 23-25).
#include <algorithm>
#include <cmath>
#include <numbers>

#include <opencv2/core.hpp>

#include "snomote/core/config.h"
#include "snomote/slope/slope_map.h"

namespace snomote::slope {
namespace {

// std::lround's rounding (half away from zero) for the window sums' fixed point, inline: the
// libm call was 30 % of a frame's instructions.
inline int64_t roundHalfAway(double v) { return static_cast<int64_t>(v >= 0.0 ? v + 0.5 : v - 0.5); }

constexpr double kRadToDeg = 180.0 / std::numbers::pi;

// Wraps an orientation (period 180 degrees) into (-90, 90].
double wrapOrientationDeg(double a) {
    while (a > 90.0) a -= 180.0;
    while (a <= -90.0) a += 180.0;
    return a;
}

struct Vec2 {
    double x, y;
};
double cross(const Vec2& a, const Vec2& b) {
    return a.x * b.y - a.y * b.x;
}

// World up in camera axes (x right, y down, z forward) for a camera tilted down by `tilt`
// on a chassis with roll `roll` (right side down positive) and pitch `pitch` (nose down
// positive), ZYX Euler angles: in the chassis frame (x forward, y left, z up) up is
// (-sin pitch, sin roll cos pitch, cos roll cos pitch); the camera's axes there are
// x = (0, -1, 0), y = (-sin tilt, 0, -cos tilt), z = (cos tilt, 0, -sin tilt).
// Level chassis: (0, -cos tilt, -sin tilt).
void upInCamera(double tilt, double roll, double pitch, double& ux, double& uy, double& uz) {
    const double bx = -std::sin(pitch), by = std::sin(roll) * std::cos(pitch),
                 bz = std::cos(roll) * std::cos(pitch);
    const double st = std::sin(tilt), ct = std::cos(tilt);
    ux = -by;
    uy = -st * bx - ct * bz;
    uz = ct * bx - st * bz;
}

// J(up x d) and J(r x d) at normalised image point (x, y) (slopeFromOrientationDeg), for
// world up (ux, uy, uz) in camera axes. J w = (fx (w_x - x w_z), fy (w_y - y w_z)), up to the
// positive factor 1/depth, which the ratio does not need.
void projectedDirections(double x, double y, double fx, double fy, double ux, double uy,
                         double uz, Vec2& a, Vec2& b) {
    const double dx = x, dy = y, dz = 1.0;
    // r = d x up, normalised (image right for the central ray).
    double rx = dy * uz - dz * uy, ry = dz * ux - dx * uz, rz = dx * uy - dy * ux;
    const double rn = std::sqrt(rx * rx + ry * ry + rz * rz);
    rx /= rn;
    ry /= rn;
    rz /= rn;
    const double ax = uy * dz - uz * dy, ay = uz * dx - ux * dz, az = ux * dy - uy * dx;  // up x d
    const double bx = ry * dz - rz * dy, by = rz * dx - rx * dz, bz = rx * dy - ry * dx;  // r x d
    a = {fx * (ax - x * az), fy * (ay - y * az)};
    b = {fx * (bx - x * bz), fy * (by - y * bz)};
}

double slopeFromDirections(double orientation_deg, const Vec2& a, const Vec2& b) {
    const double o = orientation_deg / kRadToDeg;
    const Vec2 e{std::cos(o), std::sin(o)};
    const double ca = cross(e, a), cb = cross(e, b);
    // alpha in (-90, 90]: the sign of cb only flips both terms.
    const double alpha = std::atan2(cb >= 0.0 ? -ca : ca, std::abs(cb)) * kRadToDeg;
    return wrapOrientationDeg(alpha);
}

}  // namespace

double slopeFromOrientationDeg(double orientation_deg, double x, double y, double fx, double fy,
                               double tilt_rad, double roll_rad, double pitch_rad) {
    double ux = 0.0, uy = 0.0, uz = 0.0;
    upInCamera(tilt_rad, roll_rad, pitch_rad, ux, uy, uz);
    Vec2 a{}, b{};
    projectedDirections(x, y, fx, fy, ux, uy, uz, a, b);
    return slopeFromDirections(orientation_deg, a, b);
}

void SlopeGrid::allocate(int width, int height, int spacing) {
    image_width = width;
    image_height = height;
    spacing_px = spacing;
    rows = spacing > 0 ? height / spacing : 0;
    cols = spacing > 0 ? width / spacing : 0;
    orientation_deg.create(rows, cols, CV_32F);
    slope_deg.create(rows, cols, CV_32F);
    confidence.create(rows, cols, CV_32F);
    variance_deg2.create(rows, cols, CV_32F);
    valid.create(rows, cols, CV_8U);
    orientation_deg.setTo(0);
    slope_deg.setTo(0);
    confidence.setTo(0);
    variance_deg2.setTo(0);
    valid.setTo(0);
}

bool SlopeGrid::lookup(double u, double v, float& slope, float& conf) const {
    if (spacing_px <= 0) return false;
    const int col = static_cast<int>(std::floor(u / spacing_px));
    const int row = static_cast<int>(std::floor(v / spacing_px));
    if (col < 0 || row < 0 || col >= cols || row >= rows) return false;
    if (!valid.at<uint8_t>(row, col)) return false;
    slope = slope_deg.at<float>(row, col);
    conf = confidence.at<float>(row, col);
    return true;
}

int SlopeGrid::validCount() const {
    return rows > 0 ? cv::countNonZero(valid) : 0;
}

DenseParams denseParamsFromConfig(const core::Config& cfg) {
    DenseParams p;
    p.spacing_px = static_cast<int>(cfg.slope.grid_spacing_px);
    p.neighbourhood_px = static_cast<int>(cfg.slope.neighbourhood_px);
    p.min_ground_fraction = cfg.slope.min_ground_fraction;
    p.min_gradient_energy = cfg.slope.min_gradient_energy;
    p.gradient_norm = static_cast<int>(cfg.slope.gradient_norm);
    p.min_depression_deg = cfg.slope.min_depression_deg;
    p.min_coherence = cfg.slope.min_coherence;
    p.window_ground_m = cfg.slope.window_ground_m;
    p.min_window_px = static_cast<int>(cfg.slope.min_window_px);
    p.horizon_clearance = cfg.slope.horizon_clearance;
    p.camera.height_m = cfg.slam.camera_up_m;
    p.calibration.gain = cfg.slope.calib_gain;
    p.calibration.offset_deg = cfg.slope.calib_offset_deg;
    p.camera.fx = cfg.slam.camera_fx_px;
    p.camera.fy = cfg.slam.camera_fy_px;
    p.camera.cx = cfg.slam.camera_cx_px;
    p.camera.cy = cfg.slam.camera_cy_px;
    p.camera.width = static_cast<int>(cfg.slam.camera_width_px);
    p.camera.tilt_deg = cfg.slam.camera_pitch_down_deg;
    return p;
}

bool DenseSlopeEstimator::init(int width, int height, const DenseParams& params) {
    width_ = 0;
    height_ = 0;
    if (width < 3 || height < 3 || params.spacing_px < 2 || params.neighbourhood_px < 3 ||
        params.neighbourhood_px > 321 || params.gradient_norm < 0 || params.gradient_norm > 2 ||
        params.window_ground_m < 0.0 || params.horizon_clearance < 0.0 ||
        (params.window_ground_m > 0.0 &&
         (params.min_window_px < 3 || params.min_window_px > params.neighbourhood_px)))
        return false;
    params_ = params;
    width_ = width;
    height_ = height;
    const size_t n = static_cast<size_t>(width + 1) * static_cast<size_t>(height + 1);
    satCount_.assign(n, 0);
    satEnergy_.assign(n, 0);
    satGxy_.assign(n, 0);
    satVy_.assign(n, 0);
    satWEnergy_.assign(params.gradient_norm > 0 ? n : 0, 0);
    geomA_.clear();
    geomB_.clear();
    depressionSin_.clear();
    halfW_.clear();
    halfH_.clear();
    topRow_.assign(params.horizon_clearance > 0.0 ? static_cast<size_t>(width) : 0, 0);
    topBlock_.assign(params.horizon_clearance > 0.0 ? static_cast<size_t>(width / params.spacing_px + 1) : 0, 0);
    haveCamera_ = false;
    const SlopeCamera& cam = params.camera;
    if (cam.fx > 0.0 && cam.fy > 0.0 && cam.width > 0) {
        // Intrinsics for a frame of another size scale with its width (pixel centres on
        // integer coordinates).
        const double k = static_cast<double>(width) / cam.width;
        const double fx = cam.fx * k, fy = cam.fy * k;
        const double cx = (cam.cx + 0.5) * k - 0.5, cy = (cam.cy + 0.5) * k - 0.5;
        const int rows = height / params.spacing_px, cols = width / params.spacing_px;
        geomA_.resize(2 * static_cast<size_t>(rows) * static_cast<size_t>(cols));
        geomB_.resize(geomA_.size());
        depressionSin_.resize(geomA_.size() / 2);
        if (params.window_ground_m > 0.0 && cam.height_m > 0.0) {
            halfW_.resize(depressionSin_.size());
            halfH_.resize(depressionSin_.size());
        }
        const double tilt = cam.tilt_deg / kRadToDeg;
        haveCamera_ = true;
        fx_ = fx;
        fy_ = fy;
        cx_ = cx;
        cy_ = cy;
        tilt_rad_ = tilt;
        computeGeometry(0.0, 0.0);
    }
    return true;
}

void DenseSlopeEstimator::computeGeometry(double roll_rad, double pitch_rad) {
    geom_roll_rad_ = roll_rad;
    geom_pitch_rad_ = pitch_rad;
    double ux = 0.0, uy = 0.0, uz = 0.0;
    upInCamera(tilt_rad_, roll_rad, pitch_rad, ux, uy, uz);
    const int rows = height_ / params_.spacing_px, cols = width_ / params_.spacing_px;
    for (int r = 0; r < rows; ++r)
        for (int c = 0; c < cols; ++c) {
            const int u = params_.spacing_px / 2 + c * params_.spacing_px;
            const int v = params_.spacing_px / 2 + r * params_.spacing_px;
            Vec2 a{}, b{};
            const double x = (u - cx_) / fx_, y = (v - cy_) / fy_;
            projectedDirections(x, y, fx_, fy_, ux, uy, uz, a, b);
            depressionSin_[static_cast<size_t>(r) * static_cast<size_t>(cols) +
                           static_cast<size_t>(c)] =
                static_cast<float>(-(x * ux + y * uy + uz) / std::sqrt(x * x + y * y + 1.0));
            const size_t i =
                2 * (static_cast<size_t>(r) * static_cast<size_t>(cols) + static_cast<size_t>(c));
            geomA_[i] = static_cast<float>(a.x);
            geomA_[i + 1] = static_cast<float>(a.y);
            geomB_[i] = static_cast<float>(b.x);
            geomB_[i + 1] = static_cast<float>(b.y);
            if (!halfW_.empty()) windowFor(r, c);
        }
}

void DenseSlopeEstimator::windowFor(int r, int c) {
    const size_t k = static_cast<size_t>(r) * static_cast<size_t>(width_ / params_.spacing_px) +
                     static_cast<size_t>(c);
    // A patch of window_ground_m at slant distance height / sin(depression) spans
    // fx window_ground_m sin(depression) / height pixels.
    const double dep = std::max(0.0, static_cast<double>(depressionSin_[k]));
    const double want = fx_ * params_.window_ground_m * dep / params_.camera.height_m;
    const int side = std::clamp(static_cast<int>(want), params_.min_window_px, params_.neighbourhood_px);

    // Near the top or bottom border the window is shifted inside the image, by at most
    // min_window_px / 2: its centre stays near the cell's.
    const int v = params_.spacing_px / 2 + r * params_.spacing_px;
    const int room = std::min(v, height_ - 1 - v);
    const int hh = std::max(params_.min_window_px, std::min(side, 2 * room + params_.min_window_px)) / 2;
    const int hw = hh;
    halfW_[k] = static_cast<int16_t>(hw);
    halfH_[k] = static_cast<int16_t>(hh);
}

int DenseSlopeEstimator::windowSidePx(int row, int col) const {
    const int cols = params_.spacing_px > 0 ? width_ / params_.spacing_px : 0;
    if (halfH_.empty() || row < 0 || col < 0 || col >= cols || row >= height_ / params_.spacing_px)
        return 2 * (params_.neighbourhood_px / 2) + 1;
    return 2 * halfH_[static_cast<size_t>(row) * static_cast<size_t>(cols) + static_cast<size_t>(col)] + 1;
}

void DenseSlopeEstimator::setTuning(const DenseParams& params) {
    params_.min_ground_fraction = params.min_ground_fraction;
    params_.min_gradient_energy = params.min_gradient_energy;
    params_.min_coherence = params.min_coherence;
    params_.min_depression_deg = params.min_depression_deg;
    if (!topRow_.empty()) params_.horizon_clearance = params.horizon_clearance;
    params_.calibration = params.calibration;
}

bool DenseSlopeEstimator::estimate(const cv::Mat& gray, const cv::Mat& ground, SlopeGrid& out) {
    if (haveCamera_ && (geom_roll_rad_ != 0.0 || geom_pitch_rad_ != 0.0)) computeGeometry(0.0, 0.0);
    return estimateImpl(gray, ground, out);
}

bool DenseSlopeEstimator::estimate(const cv::Mat& gray, const cv::Mat& ground, double roll_deg,
                                   double pitch_deg, SlopeGrid& out) {
    const double roll = roll_deg / kRadToDeg, pitch = pitch_deg / kRadToDeg;
    if (haveCamera_ && (roll != geom_roll_rad_ || pitch != geom_pitch_rad_))
        computeGeometry(roll, pitch);
    return estimateImpl(gray, ground, out);
}

bool DenseSlopeEstimator::estimateImpl(const cv::Mat& gray, const cv::Mat& ground, SlopeGrid& out) {
    if (width_ == 0 || gray.type() != CV_8UC1 || gray.cols != width_ || gray.rows != height_)
        return false;
    const bool useMask = !ground.empty();
    if (useMask && (ground.type() != CV_8UC1 || ground.cols != width_ || ground.rows != height_))
        return false;
    if (out.image_width != width_ || out.image_height != height_ ||
        out.spacing_px != params_.spacing_px)
        out.allocate(width_, height_, params_.spacing_px);

    // Pass 1: Scharr gradients of pixels whose whole 3x3 support is ground, accumulated
    // into summed-area tables. Gradients across the mask border (the horizon) are excluded:
    // they would dominate the texture.
    const int W = width_;
    const int H = height_;
    const int norm = params_.gradient_norm;
    const size_t stride = static_cast<size_t>(W) + 1;
    for (int y = 0; y < H; ++y) {
        uint64_t rowCount = 0;
        uint64_t rowEnergy = 0;
        uint64_t rowGxy = 0;
        uint64_t rowVy = 0;
        uint64_t rowW = 0;
        const bool inner = y >= 1 && y < H - 1;
        const uint8_t* pm = inner ? gray.ptr<uint8_t>(y - 1) : nullptr;
        const uint8_t* p0 = gray.ptr<uint8_t>(y);
        const uint8_t* pp = inner ? gray.ptr<uint8_t>(y + 1) : nullptr;
        const uint8_t* mm = (useMask && inner) ? ground.ptr<uint8_t>(y - 1) : nullptr;
        const uint8_t* m0 = useMask ? ground.ptr<uint8_t>(y) : nullptr;
        const uint8_t* mp = (useMask && inner) ? ground.ptr<uint8_t>(y + 1) : nullptr;
        const uint64_t* above = &satCount_[static_cast<size_t>(y) * stride];
        uint64_t* cur = &satCount_[static_cast<size_t>(y + 1) * stride];
        const uint64_t* aboveE = &satEnergy_[static_cast<size_t>(y) * stride];
        uint64_t* curE = &satEnergy_[static_cast<size_t>(y + 1) * stride];
        const uint64_t* aboveX = &satGxy_[static_cast<size_t>(y) * stride];
        uint64_t* curX = &satGxy_[static_cast<size_t>(y + 1) * stride];
        const uint64_t* aboveY = &satVy_[static_cast<size_t>(y) * stride];
        uint64_t* curY = &satVy_[static_cast<size_t>(y + 1) * stride];
        const uint64_t* aboveW = norm > 0 ? &satWEnergy_[static_cast<size_t>(y) * stride] : nullptr;
        uint64_t* curW = norm > 0 ? &satWEnergy_[static_cast<size_t>(y + 1) * stride] : nullptr;
        cur[0] = curE[0] = curX[0] = curY[0] = 0;
        if (curW) curW[0] = 0;
        for (int x = 0; x < W; ++x) {
            bool use = inner && x >= 1 && x < W - 1;
            if (use && useMask) {
                use = mm[x - 1] && mm[x] && mm[x + 1] && m0[x - 1] && m0[x] && m0[x + 1] &&
                      mp[x - 1] && mp[x] && mp[x + 1];
            }
            if (use) {
                // Scharr kernels (3, 10, 3): markedly less orientation bias than Sobel at the
                // short wavelengths of snow texture. Scaled by 1/8 with rounding so |g| <= 510.
                const int gxs = 3 * (pm[x + 1] - pm[x - 1]) + 10 * (p0[x + 1] - p0[x - 1]) +
                                3 * (pp[x + 1] - pp[x - 1]);
                const int gys = 3 * (pp[x - 1] - pm[x - 1]) + 10 * (pp[x] - pm[x]) +
                                3 * (pp[x + 1] - pm[x + 1]);
                const int gx = (gxs + 4) >> 3;
                const int gy = (gys + 4) >> 3;
                const int e = gx * gx + gy * gy;
                rowCount += 1u;
                rowEnergy += static_cast<uint64_t>(e);
                if (norm == 0 || e == 0) {
                    rowGxy += static_cast<uint64_t>(gx * gy);
                    rowVy += static_cast<uint64_t>(gx * gx - gy * gy);
                } else {
                    // Scaled so no pixel contributes more than an unweighted one could
                    // (|g| <= 510).
                    const double k = norm == 1 ? 510.0 / std::sqrt(static_cast<double>(e))
                                               : 260100.0 / static_cast<double>(e);
                    rowGxy += static_cast<uint64_t>(roundHalfAway(k * gx * gy));
                    rowVy += static_cast<uint64_t>(roundHalfAway(k * (gx * gx - gy * gy)));
                    rowW += static_cast<uint64_t>(roundHalfAway(k * e));
                }
            }
            if (curW) curW[x + 1] = aboveW[x + 1] + rowW;
            cur[x + 1] = above[x + 1] + rowCount;
            curE[x + 1] = aboveE[x + 1] + rowEnergy;
            curX[x + 1] = aboveX[x + 1] + rowGxy;
            curY[x + 1] = aboveY[x + 1] + rowVy;
        }
    }

    // The ground mask's top per column and its largest per block of grid columns: the
    // horizon line, a crest's when the terrain rises ahead.
    const bool clearance = !topRow_.empty() && params_.horizon_clearance > 0.0 && useMask;
    if (clearance) {
        const int sp = params_.spacing_px;
        std::fill(topBlock_.begin(), topBlock_.end(), 0);
        for (int x = 0; x < W; ++x) {
            int y = 0;
            while (y < H && !ground.ptr<uint8_t>(y)[x]) ++y;
            topRow_[static_cast<size_t>(x)] = y;
            int& b = topBlock_[static_cast<size_t>(x / sp)];
            b = std::max(b, y);
        }
    }
    const bool perCell = !halfW_.empty();

    // Pass 2: one orientation per grid point from its window sums.
    const int half = params_.neighbourhood_px / 2;
    const bool shiftBorder = params_.shift_border_windows;
    const float minDepressionSin =
        static_cast<float>(std::sin(params_.min_depression_deg / kRadToDeg));
    const double gain = params_.calibration.gain;
    const double varScale = gain * gain * kRadToDeg * kRadToDeg * 0.5;
    auto windowSum = [&](const std::vector<uint64_t>& sat, int x0, int y0, int x1, int y1) {
        const uint64_t s = sat[static_cast<size_t>(y1) * stride + static_cast<size_t>(x1)] -
                           sat[static_cast<size_t>(y0) * stride + static_cast<size_t>(x1)] -
                           sat[static_cast<size_t>(y1) * stride + static_cast<size_t>(x0)] +
                           sat[static_cast<size_t>(y0) * stride + static_cast<size_t>(x0)];
        return s;
    };
    for (int r = 0; r < out.rows; ++r) {
        const int cy = out.centerY(r);
        // Windows that would cross the image border are shifted inside it (when the image
        // is large enough) rather than clipped: a clipped window has fewer texture elements and
        // a noisier orientation, the bottom rows' estimates most.
        int ry0 = cy - half, ry1 = cy + half + 1;
        if (shiftBorder) {
            if (ry0 < 0) { ry1 = std::min(H, ry1 - ry0); ry0 = 0; }
            if (ry1 > H) { ry0 = std::max(0, ry0 - (ry1 - H)); ry1 = H; }
        }
        ry0 = std::max(0, ry0);
        ry1 = std::min(H, ry1);
        float* orient = out.orientation_deg.ptr<float>(r);
        float* slope = out.slope_deg.ptr<float>(r);
        float* conf = out.confidence.ptr<float>(r);
        float* var = out.variance_deg2.ptr<float>(r);
        uint8_t* ok = out.valid.ptr<uint8_t>(r);
        const uint8_t* mrow = useMask ? ground.ptr<uint8_t>(cy) : nullptr;
        for (int c = 0; c < out.cols; ++c) {
            const int cx = out.centerX(c);
            ok[c] = 0;
            conf[c] = 0.0f;
            if (useMask && !mrow[cx]) continue;
            if (!depressionSin_.empty() &&
                depressionSin_[static_cast<size_t>(r) * static_cast<size_t>(out.cols) +
                               static_cast<size_t>(c)] < minDepressionSin)
                continue;
            const size_t cell = static_cast<size_t>(r) * static_cast<size_t>(out.cols) + static_cast<size_t>(c);
            const int hw = perCell ? halfW_[cell] : half;
            int y0 = ry0, y1 = ry1;
            if (perCell) {
                const int hh = halfH_[cell];
                y0 = cy - hh;
                y1 = cy + hh + 1;
                if (shiftBorder) {
                    if (y0 < 0) { y1 = std::min(H, y1 - y0); y0 = 0; }
                    if (y1 > H) { y0 = std::max(0, y0 - (y1 - H)); y1 = H; }
                }
                y0 = std::max(0, y0);
                y1 = std::min(H, y1);
            }
            int x0 = cx - hw, x1 = cx + hw + 1;
            if (shiftBorder) {
                if (x0 < 0) { x1 = std::min(W, x1 - x0); x0 = 0; }
                if (x1 > W) { x0 = std::max(0, x0 - (x1 - W)); x1 = W; }
            }
            x0 = std::max(0, x0);
            x1 = std::min(W, x1);
            if (clearance) {
                // The lowest horizon point over the window's columns (blocks of spacing_px).
                const int sp = params_.spacing_px;
                int top = 0;
                for (int b = x0 / sp; b <= (x1 - 1) / sp; ++b) top = std::max(top, topBlock_[static_cast<size_t>(b)]);
                if (cy - top < params_.horizon_clearance * half) continue;
            }
            const uint64_t count = windowSum(satCount_, x0, y0, x1, y1);
            const double area = static_cast<double>((x1 - x0) * (y1 - y0));
            if (count == 0 || static_cast<double>(count) < params_.min_ground_fraction * area)
                continue;
            const double energy = static_cast<double>(windowSum(satEnergy_, x0, y0, x1, y1));
            if (energy < params_.min_gradient_energy * static_cast<double>(count)) continue;
            const double vx =
                2.0 * static_cast<double>(static_cast<int64_t>(windowSum(satGxy_, x0, y0, x1, y1)));
            const double vy =
                static_cast<double>(static_cast<int64_t>(windowSum(satVy_, x0, y0, x1, y1)));
            const double wEnergy =
                norm > 0 ? static_cast<double>(windowSum(satWEnergy_, x0, y0, x1, y1)) : energy;
            if (!(wEnergy > 0.0)) continue;
            const double coherence = std::sqrt(vx * vx + vy * vy) / wEnergy;
            if (!(coherence > params_.min_coherence) || coherence <= 0.0) continue;
            // Dominant gradient angle in image axes (x right, y down); texture lines are
            // perpendicular to it.
            const double gradientDeg = 0.5 * std::atan2(vx, vy) * kRadToDeg;
            const double lineDeg = wrapOrientationDeg(gradientDeg + 90.0);
            const double rc = std::min(coherence, 1.0);
            double alphaDeg = lineDeg, dAlpha = 1.0;
            if (!geomA_.empty()) {
                const size_t i = 2 * (static_cast<size_t>(r) * static_cast<size_t>(out.cols) +
                                      static_cast<size_t>(c));
                const Vec2 a{geomA_[i], geomA_[i + 1]}, b{geomB_[i], geomB_[i + 1]};
                alphaDeg = slopeFromDirections(lineDeg, a, b);
                dAlpha =
                    wrapOrientationDeg(slopeFromDirections(lineDeg + 0.5, a, b) - alphaDeg) / 0.5;
            }
            orient[c] = static_cast<float>(lineDeg);
            slope[c] = static_cast<float>(params_.calibration.apply(alphaDeg));
            conf[c] = static_cast<float>(rc);
            var[c] = static_cast<float>(-std::log(rc) * varScale * dAlpha * dAlpha);
            ok[c] = 1;
        }
    }
    return true;
}

}  // namespace snomote::slope
