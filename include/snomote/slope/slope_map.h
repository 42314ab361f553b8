#pragma once
// Visual terrain slope from the texture of the snow in one image (thesis 3.2).
//
// Wind erosion leaves ripples and sastrugi on the snow. Seen from a rover, the ground's
// perspective stretches that texture along the image's horizontal, and a terrain that slopes
// across the line of sight rotates the stretched texture by about the slope angle. The dense
// estimator measures the dominant texture orientation on a grid (structure tensor, thesis
// equations 23-25); the sparse one takes the dominant Hough line of each image block (3.2.2).
// A geometric inversion for the camera (slopeFromOrientationDeg) and a linear calibration
// (SlopeCalibration) map orientation to slope.
//
// Conventions (shared with the simulator's ground truth and the control module):
//   - orientation_deg: angle of the texture lines in image axes (x right, y down), i.e.
//     clockwise as seen on screen, 0 = horizontal, in (-90, 90]; positive = lines falling to
//     the right.
//   - slope_deg: inclination of the terrain across the line of sight at that pixel, positive
//     when the terrain falls toward the right of the image (thesis 3.2.2, figure 29; the
//     simulator's GroundTruth::slope_deg and the sign of the roll, right side down, of a rover
//     driving along the line of sight).
//   - masks: 8-bit, one channel, nonzero = ground.

#include <cstdint>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace snomote::core {
struct Config;
}

namespace snomote::slope {

// slope_deg = gain * alpha + offset_deg, alpha the slope from the geometric inversion of the
// orientation (slopeFromOrientationDeg; the orientation itself without a camera). The shipped
// (1, 0): the inversion is the geometry, and the simulator's fit (`snomote-bench slope`,
// src/slope/README.md) leaves no gain to correct beyond the attenuation its noise causes.
struct SlopeCalibration {
    double gain = 1.0;
    double offset_deg = 0.0;
    double apply(double alpha_deg) const { return gain * alpha_deg + offset_deg; }
};

// A regular grid of slope estimates over the image. Cell (row, col) is centred on pixel
// (centerX(col), centerY(row)). All planes are rows x cols, allocated once by allocate().
struct SlopeGrid {
    int image_width = 0;
    int image_height = 0;
    int spacing_px = 0;
    int rows = 0;
    int cols = 0;
    cv::Mat orientation_deg;  // CV_32F, raw texture orientation
    cv::Mat slope_deg;        // CV_32F, calibrated slope
    cv::Mat confidence;       // CV_32F, coherence in [0, 1] (0 where invalid)
    cv::Mat variance_deg2;    // CV_32F, spread of the slope within the window, deg^2
    cv::Mat valid;            // CV_8U, 1 = estimate present
    // When the frame the estimates come from was taken (the caller's clock, ns; the daemon's
    // VisionStage sets it, 0 = unset). A map kept between slope ticks (slope.rate_hz) keeps
    // the time of its own frame, not the newest frame's.
    int64_t frame_ns = 0;

    // Sizes the planes for an image and spacing and marks every cell invalid. Allocates; call
    // at start-up (or when the image size changes).
    void allocate(int width, int height, int spacing);
    int centerX(int col) const { return spacing_px / 2 + col * spacing_px; }
    int centerY(int row) const { return spacing_px / 2 + row * spacing_px; }
    // The cell nearest pixel (u, v); false when outside the grid or invalid. Hot path.
    bool lookup(double u, double v, float& slope, float& conf) const;
    int validCount() const;
};

// The camera the estimates are made for (the rover's: config [slam] camera_*). fx <= 0 = none:
// then slope = calibration(orientation) without the geometric inversion below.
struct SlopeCamera {
    double fx = 0.0, fy = 0.0, cx = 0.0, cy = 0.0;
    int width = 0;            // image width the intrinsics are for (frames are scaled to it)
    double tilt_deg = 0.0;    // optical axis below the chassis' forward axis
    double height_m = 0.0;    // above the ground (window_ground_m); 0 = unknown
};

// The inclination alpha across the line of sight that makes isotropic ground texture appear
// at image orientation `orientation_deg` at normalised image point (x, y) = ((u-cx)/fx,
// (v-cy)/fy) of a camera tilted down by tilt_rad, chassis level. A plane's texture seen along
// ray d is least foreshortened along n x d (n the plane's normal): its image lines run along
// J (n x d), J the projection's Jacobian. With n = cos(alpha) up + sin(alpha) r (r the
// horizontal right of the ray: falling to the right is positive), J (n x d) is parallel to
// e = (cos o, sin o) when  tan(alpha) = -cross(e, J(up x d)) / cross(e, J(r x d)).
// At the image centre this is tan(alpha) = cos(tilt) tan(o); towards the image edges it
// removes the perspective tilt of horizontal texture (about 9 degrees at the bottom corners).
// With roll_rad / pitch_rad (the chassis' roll, right side down positive, and pitch, nose down
// positive) the same for a tilted chassis: the alpha is then the world inclination across the
// line of sight (up is the world's, r its horizontal), not one relative to the chassis.
double slopeFromOrientationDeg(double orientation_deg, double x, double y, double fx, double fy,
                               double tilt_rad, double roll_rad = 0.0, double pitch_rad = 0.0);

struct DenseParams {
    int spacing_px = 8;
    int neighbourhood_px = 25;
    double min_ground_fraction = 0.6;
    double min_gradient_energy = 4.0;
    double min_coherence = 0.02;
    // Per-pixel weight of the gradient's outer product: 0 = none (|g|^2, eqs. 23-24), 1 = 1/|g|
    // (weight |g|), 2 = 1/|g|^2 (every textured pixel one vote). Higher values keep a few
    // strong edges (ice borders, crevasse lips) from dominating a window.
    int gradient_norm = 0;
    // Cells whose centre ray lies less than this below the horizon (flat ground, the chassis
    // attitude when given) get no estimate: their window reaches from tens of metres to the
    // horizon and says nothing about the slope at the centre pixel. Needs a camera.
    double min_depression_deg = 2.0;
    // Windows crossing the image border are shifted inside it instead of clipped.
    bool shift_border_windows = true;
    // > 0: each window spans about this much flat ground across (side = fx window_ground_m
    // sin(depression) / camera height: the same number of texture elements at every range),
    // between min_window_px and neighbourhood_px, and no more than 2 * (rows to the nearer
    // of the top and bottom border) + min_window_px (a window shifted inside the image far
    // from its cell measures other ground). 0: every window is neighbourhood_px square.
    // Needs a camera with height_m.
    double window_ground_m = 0.0;
    int min_window_px = 31;
    // > 0: no estimate where the cell lies less than horizon_clearance * neighbourhood_px / 2
    // below the lowest top of the ground mask among the window's columns (a crest's horizon
    // line: such windows mix the crest with terrain far behind it).
    double horizon_clearance = 0.0;
    SlopeCalibration calibration;
    SlopeCamera camera;
};
DenseParams denseParamsFromConfig(const core::Config& cfg);

// Dense slope estimates (thesis 3.2.3). For every grid point whose window lies mostly on
// ground, from the Scharr gradients (gx, gy, scaled by 1/8) of ground pixels in the window:
//   Vx = sum 2 gx gy,  Vy = sum (gx^2 - gy^2)                         (eqs. 23, 24)
//   dominant gradient angle = 1/2 atan2(Vx, Vy), texture lines perpendicular  (eq. 25)
//   coherence = sqrt(Vx^2 + Vy^2) / sum (gx^2 + gy^2)
//   slope     = calibration(alpha), alpha from the orientation by slopeFromOrientationDeg
//               when the params name a camera (else alpha = orientation)
//   variance  = (gain dalpha/do)^2 * (-ln(coherence) / 2) in deg^2: the circular variance of
//               the orientations inside the window (a wrapped-normal model of the doubled
//               angles), carried through the inversion.
// Window sums come from summed-area tables kept in 64-bit unsigned wrap-around arithmetic,
// exact for any window (|g| <= 510 after the scaling).
class DenseSlopeEstimator {
public:
    // Preallocates every buffer for width x height frames. Returns false (and leaves the
    // estimator unusable) when the sizes or parameters are out of range.
    bool init(int width, int height, const DenseParams& params);
    // Reloadable thresholds and calibration (the grid geometry stays).
    void setTuning(const DenseParams& params);
    // Hot path, no allocation. `gray`: CV_8U (CLAHE-enhanced), `ground`: CV_8U mask or empty
    // (= everything ground), both width x height. Fills `out` (allocated here on first use or
    // size change). Returns false on a size or type mismatch.
    bool estimate(const cv::Mat& gray, const cv::Mat& ground, SlopeGrid& out);
    // The same for a chassis at roll_deg (right side down positive) and pitch_deg (nose down
    // positive), from the accelerometer: the geometric inversion uses the camera's actual
    // attitude, and the slopes are world inclinations across each line of sight (the roll is
    // not to be added again). Needs a camera in the params (else as the overload above). Hot
    // path, no allocation (the per-cell geometry is recomputed when the attitude changes).
    bool estimate(const cv::Mat& gray, const cv::Mat& ground, double roll_deg, double pitch_deg,
                  SlopeGrid& out);
    const DenseParams& params() const { return params_; }
    // The window side (pixels, 2 half + 1) of grid cell (row, col) under the current attitude.
    int windowSidePx(int row, int col) const;

private:
    bool estimateImpl(const cv::Mat& gray, const cv::Mat& ground, SlopeGrid& out);
    void computeGeometry(double roll_rad, double pitch_rad);
    void windowFor(int r, int c);  // halfW_, halfH_ of one cell from its depression
    bool haveCamera_ = false;
    double fx_ = 0.0, fy_ = 0.0, cx_ = 0.0, cy_ = 0.0, tilt_rad_ = 0.0;
    double geom_roll_rad_ = 0.0, geom_pitch_rad_ = 0.0;
    DenseParams params_;
    int width_ = 0;
    int height_ = 0;
    // Per grid cell (row-major, spacing_px grid): the projected directions J(up x d) and
    // J(r x d) of slopeFromOrientationDeg, empty without a camera.
    std::vector<float> geomA_, geomB_;
    // Per grid cell: sine of the centre ray's depression below the horizon.
    std::vector<float> depressionSin_;
    // Per grid cell (window_ground_m > 0): the window's half width and half height, pixels.
    std::vector<int16_t> halfW_, halfH_;
    // Per image column: first ground row of the mask (height when none); per grid column
    // block of spacing_px columns: the largest of those (horizon_clearance).
    std::vector<int> topRow_, topBlock_;
    // Summed-area tables, (height+1) x (width+1): ground count, gx^2+gy^2, gx gy, gx^2-gy^2.
    std::vector<uint64_t> satCount_;
    std::vector<uint64_t> satEnergy_;
    std::vector<uint64_t> satGxy_;
    std::vector<uint64_t> satVy_;
    std::vector<uint64_t> satWEnergy_;  // weighted energy (gradient_norm > 0), for the coherence
};

struct SparseParams {
    int block_px = 64;
    double canny_low = 40.0;
    double canny_high = 120.0;
    int min_votes = 12;
    double min_ground_fraction = 0.6;
    SlopeCalibration calibration;
    SlopeCamera camera;  // as DenseParams::camera: the geometric inversion of each block's line
};
SparseParams sparseParamsFromConfig(const core::Config& cfg);

struct SparseEstimate {
    int center_x = 0;
    int center_y = 0;
    double orientation_deg = 0.0;
    double slope_deg = 0.0;
    int votes = 0;
};

// Sparse slope estimates (thesis 3.2.2): Canny edges of the enhanced frame restricted to the
// ground, then in each block the strongest Hough line (eqs. 21-22). A comparison baseline for
// the benchmark, not a loop stage: OpenCV's Canny and Hough allocate internally.
class SparseSlopeEstimator {
public:
    bool init(int width, int height, const SparseParams& params);
    // Appends one estimate per block with enough ground and votes to `out` (cleared first).
    bool estimate(const cv::Mat& gray, const cv::Mat& ground, std::vector<SparseEstimate>& out);

private:
    SparseParams params_;
    int width_ = 0;
    int height_ = 0;
    cv::Mat edges_;
    cv::Mat block_;
};

// Least-squares line y = slope * x + intercept and Pearson's r over n pairs.
struct LinearFit {
    double slope = 0.0;
    double intercept = 0.0;
    double r = 0.0;
    int64_t n = 0;
};
LinearFit fitLine(const std::vector<double>& x, const std::vector<double>& y);

}  // namespace snomote::slope
