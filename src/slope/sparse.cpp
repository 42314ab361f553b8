// Sparse slope estimates: the dominant Hough line of each image block (thesis 3.2.2).
#include <algorithm>
#include <cmath>
#include <numbers>

#include <opencv2/imgproc.hpp>

#include "snomote/core/config.h"
#include "snomote/slope/slope_map.h"

namespace snomote::slope {

SparseParams sparseParamsFromConfig(const core::Config& cfg) {
    SparseParams p;
    p.block_px = static_cast<int>(cfg.slope.sparse_block_px);
    p.canny_low = cfg.slope.sparse_canny_low;
    p.canny_high = cfg.slope.sparse_canny_high;
    p.min_votes = static_cast<int>(cfg.slope.sparse_min_votes);
    p.min_ground_fraction = cfg.slope.min_ground_fraction;
    p.calibration.gain = cfg.slope.calib_gain;
    p.calibration.offset_deg = cfg.slope.calib_offset_deg;
    const DenseParams d = denseParamsFromConfig(cfg);
    p.camera = d.camera;
    return p;
}

bool SparseSlopeEstimator::init(int width, int height, const SparseParams& params) {
    width_ = height_ = 0;
    if (width < params.block_px || height < params.block_px || params.block_px < 8) return false;
    params_ = params;
    width_ = width;
    height_ = height;
    edges_.create(height, width, CV_8U);
    block_.create(params.block_px, params.block_px, CV_8U);
    return true;
}

bool SparseSlopeEstimator::estimate(const cv::Mat& gray, const cv::Mat& ground,
                                    std::vector<SparseEstimate>& out) {
    out.clear();
    if (width_ == 0 || gray.type() != CV_8UC1 || gray.cols != width_ || gray.rows != height_)
        return false;
    const bool useMask = !ground.empty();
    if (useMask && (ground.type() != CV_8UC1 || ground.cols != width_ || ground.rows != height_))
        return false;
    cv::Canny(gray, edges_, params_.canny_low, params_.canny_high);
    if (useMask) {
        // The horizon itself is the strongest edge of the frame: keep only edges a few pixels
        // inside the ground.
        cv::Mat inner;
        cv::erode(ground, inner, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(7, 7)));
        edges_.setTo(0, inner == 0);
    }
    const int b = params_.block_px;
    std::vector<cv::Vec3f> lines;
    for (int by = 0; by + b <= height_; by += b) {
        for (int bx = 0; bx + b <= width_; bx += b) {
            const cv::Rect roi(bx, by, b, b);
            if (useMask) {
                const double frac = static_cast<double>(cv::countNonZero(ground(roi))) / (b * b);
                if (frac < params_.min_ground_fraction) continue;
            }
            edges_(roi).copyTo(block_);
            lines.clear();
            cv::HoughLines(block_, lines, 1.0, std::numbers::pi / 180.0, params_.min_votes);
            if (lines.empty()) continue;
            // Lines come sorted by votes, strongest first. theta is the angle of the line's
            // normal in image axes (y down); the line runs 90 degrees from it.
            const double thetaDeg = static_cast<double>(lines[0][1]) * 180.0 / std::numbers::pi;
            double lineDeg = thetaDeg + 90.0;
            while (lineDeg > 90.0) lineDeg -= 180.0;
            while (lineDeg <= -90.0) lineDeg += 180.0;
            SparseEstimate e;
            e.center_x = bx + b / 2;
            e.center_y = by + b / 2;
            e.orientation_deg = lineDeg;
            double alphaDeg = lineDeg;
            const SlopeCamera& cam = params_.camera;
            if (cam.fx > 0.0 && cam.fy > 0.0 && cam.width > 0) {
                const double k = static_cast<double>(width_) / cam.width;
                const double fx = cam.fx * k, fy = cam.fy * k;
                const double cx = (cam.cx + 0.5) * k - 0.5, cy = (cam.cy + 0.5) * k - 0.5;
                alphaDeg =
                    slopeFromOrientationDeg(lineDeg, (e.center_x - cx) / fx, (e.center_y - cy) / fy,
                                            fx, fy, cam.tilt_deg * std::numbers::pi / 180.0);
            }
            e.slope_deg = params_.calibration.apply(alphaDeg);
            e.votes = static_cast<int>(lines[0][2]);
            out.push_back(e);
        }
    }
    return true;
}

}  // namespace snomote::slope
