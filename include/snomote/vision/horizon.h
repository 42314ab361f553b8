#pragma once
// Horizon-line extraction (thesis 3.1.4): cuts the traversable foreground from sky, clouds and
// mountains. Seed statistics from a fixed trapezoid at the bottom of the image, Canny edges,
// RDP line segments, five weights per segment (eq. 11-16), the best segment as seed and a
// greedy extension to both image edges. Output: the horizon row of every column and the
// ground mask below it.

#include <cstdint>
#include <memory>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "snomote/vision/horizon_cues.h"

namespace snomote::core {
struct Config;
}

namespace snomote::vision {

namespace detail {
class AreaReducer;
class GaussianSmoother;
class CannyDetector;
}  // namespace detail

struct HorizonParams {
    // Working resolution: frames wider than this are reduced (cv::INTER_AREA) first.
    int work_width_px = 320;
    // Seed trapezoid S, in fractions of the image size, centred horizontally.
    double seed_top_frac = 0.78;           // top edge row / height
    double seed_bottom_frac = 0.98;        // bottom edge row / height
    double seed_top_width_frac = 0.30;     // top edge width / width
    double seed_bottom_width_frac = 0.50;  // bottom edge width / width
    double blur_sigma_px = 1.2;            // Gaussian blur before Canny (working pixels)
    double canny_low = 12.0;               // Canny hysteresis thresholds (Sobel 3x3 units)
    double canny_high = 36.0;
    double rdp_epsilon_px = 1.5;     // RDP tolerance
    double min_segment_px = 10.0;    // minimum candidate length
    double max_segment_slope = 1.6;  // |dy/dx| of a candidate; the horizon is y(x)
    int max_segments = 2048;         // candidates per frame; the rest are counted
    // Sigma of the eq. 16 kernel around the predicted horizon, as a fraction of the height;
    // wide when the pose is uncertain or unknown.
    double predicted_sigma_frac = 0.35;
    // The same below the predicted horizon (0 = predicted_sigma_frac).
    double below_sigma_frac = 0.04;
    // Height of the top band that gives the split cue's sky model, fraction of the height.
    double sky_band_frac = 0.2;
    CueParams cues;  // eq. 12-16; cues.sigma_px is set from predicted_sigma_frac
    ExtendParams extend;
    // The extension from the seed: the shortest path of HorizonPath (true) or the thesis'
    // greedy search (extendHorizon). The path's max_step_px follows max_segment_slope.
    bool path_extension = false;
    PathParams path;
    // Re-ranking of the seed by its whole line: the rerank_count heaviest candidates (0 or 1 =
    // off, the thesis' choice of the heaviest) are each extended (greedy search), and the one
    // with the largest weight x C^rerank_exponent seeds the result, C = pathTextureContrast of
    // its extended horizon over windows of rerank_window_px columns (W_texture's bands). Needs
    // the texture cue's edge table (texture_exponent > 0).
    int rerank_count = 0;
    double rerank_exponent = 2.0;
    int rerank_window_px = 16;
    // Distant mountains as land: after the extension, the horizon climbs to the top of a
    // smooth dark band above it (climbToBandTop; climb.max_px 0 = off). Its gap and band
    // heights follow cues.band_gap_px and cues.band_height_px.
    ClimbParams climb;  // climb.max_above_predicted_px is set from climb_max_above_predicted_frac
    // The climb's gate on the predicted horizon, a share of the height (branch climb14); 0 = off.
    double climb_max_above_predicted_frac = 0.0;
    // Below this seed weight no segment is credible (whiteout): fall back to the prediction.
    double min_confidence = 0.0004;
    // Temporal prior (not in the thesis; eq. 16 allows "the current terrain map"): on a
    // sequence, the previous frame's accepted horizon, moved by the change of the predicted
    // horizon (the attitude) and by detect()'s horizontal shift (the heading), mixed into eq. 16:
    // W_dist' = (1 - lambda) W_dist + lambda W_prior, lambda = prior_weight x strength, W_prior
    // the mean over the segment's columns of a Gaussian (sigma prior_sigma_frac of the height)
    // of its distance to the prior. The strength is 1 after a frame whose heaviest candidate by
    // eq. 16 alone lies on the found horizon (within prior_agree_frac of the height, mean over
    // its columns) and is multiplied by prior_decay after one where the prior overruled it or
    // that falls back; the
    // prior is dropped below a strength of prior_min_strength. The prior never decides whether
    // a horizon is found (the fallback test uses eq. 16 alone) and only candidates that pass
    // min_confidence on their own may seed. prior_weight 0 = off (the thesis).
    double prior_weight = 0.0;
    double prior_sigma_frac = 0.04;
    double prior_agree_frac = 0.04;
    double prior_decay = 0.5;
    double prior_min_strength = 0.1;
    // Only a frame whose seed weight (eq. 16 alone) reaches this sets the prior; a less
    // confident one carries it on as a fallback frame does.
    double prior_min_confidence = 0.0;
    // Eq. 16 over the terrain map (detectOverTerrain, terrain_horizon.h): the Gaussian around
    // the terrain-predicted rows has sigma dem_sigma_frac of the height above them and
    // dem_sigma_below_frac (0 = the same) below; W_dist = (1 - dem_weight) x the flat-ground
    // kernel + dem_weight x the terrain kernel. Unused by detect().
    double dem_sigma_frac = 0.02;
    double dem_sigma_below_frac = 0.0;
    double dem_weight = 1.0;
    // Over the terrain map, the greedy extension follows the prediction's course
    // (ExtendParams::guide_rows; not in the thesis).
    bool dem_follow_extension = true;
    // Over the terrain map, the found rows are clamped to the terrain-predicted rows +- this
    // fraction of the height, column by column (0 = off; not in the thesis).
    double dem_band_frac = 0.0;
};

// The [horizon] section of the configuration.
HorizonParams horizonParamsFromConfig(const core::Config& cfg);

// The horizon predicted for a camera over flat ground: the image of the plane through the
// camera centre perpendicular to gravity (the vanishing line). pitch_rad > 0 = camera tilted
// up (horizon moves down), roll_rad > 0 = camera rolled right side down (horizon rises on the
// right). Intrinsics in pixels. Returns a line in the same pixel frame as fx..cy.
HorizonLine predictHorizonFlatGround(double pitch_rad, double roll_rad, double fx_px, double fy_px,
                                     double cx_px, double cy_px);

// The same from the "up" direction (against gravity) in camera coordinates (x right, y down,
// z forward), e.g. the accelerometer's specific force rotated into the camera frame or the
// pose estimate's R_cam_world * (0, 0, 1). Need not be unit length.
HorizonLine predictHorizonFromUp(const cv::Vec3d& up_cam, double fx_px, double fy_px, double cx_px,
                                 double cy_px);

struct HorizonResult {
    std::vector<float> rows;  // horizon row per image column (may lie outside [0, height))
    cv::Mat ground_mask;      // CV_8UC1, 255 = ground (pixel centre below the horizon)
    // The near terrain's edge: `rows` before the mountain climb (equal to `rows` when the
    // climb is off or did not move). The horizon counts a distant range as land, as the
    // labels do; the slope map and the corners want only the terrain under the rover's
    // ground plane, and read `terrain_mask`.
    std::vector<float> terrain_rows;
    cv::Mat terrain_mask;     // CV_8UC1, 255 = pixel centre below terrain_rows
    double confidence = 0.0;  // combined weight of the seed segment (0 = none)
    bool fallback = false;    // true: no credible segment, rows = predicted horizon
    int candidates = 0;       // segments that passed the length and slope tests
    int joined = 0;           // candidates joined to the seed
    int dropped = 0;          // segments beyond max_segments
};

// Owns every buffer of the extraction; one instance per camera. Not thread-safe.
class HorizonDetector {
  public:
    // `frame_size`: the size of the frames detect() will see.
    HorizonDetector(const HorizonParams& params, cv::Size frame_size);
    ~HorizonDetector();
    HorizonDetector(const HorizonDetector&) = delete;
    HorizonDetector& operator=(const HorizonDetector&) = delete;

    // Hot path. Extracts the horizon of `gray` (CV_8UC1, the constructor's size) into
    // result(). `predicted` is the flat-ground horizon for the current pose in frame pixels
    // (predictHorizonFlatGround / predictHorizonFromUp); when no segment is credible
    // (result().fallback, e.g. a full whiteout) result().rows is exactly this line.
    // Returns false, leaving result() unchanged, on a wrong frame. No heap allocation after
    // the constructor; about 18.5 million instructions per 640x480 frame (x86-64, GCC 12),
    // all on the calling thread (no OpenCV worker threads).
    bool detect(const cv::Mat& gray, const HorizonLine& predicted);
    // The same on a sequence: `prior_shift_x_px` (frame pixels) is how far the scene moved to
    // the right in the image since the previous detect() (the heading change: fx x the yaw to
    // the left, in radians); with prior_weight > 0 the previous frame's horizon is the temporal
    // prior (HorizonParams). Call resetPrior() where the sequence breaks.
    bool detect(const cv::Mat& gray, const HorizonLine& predicted, double prior_shift_x_px);
    // The same with eq. 16 over the terrain map: `terrain_rows` (one per frame column, frame
    // pixels; TerrainHorizonPredictor) is the horizon predicted from the elevation model,
    // `predicted` the flat-ground one. A fallback frame outputs `terrain_rows`. The temporal
    // prior still follows `predicted`'s change.
    bool detectOverTerrain(const cv::Mat& gray, const HorizonLine& predicted,
                           const std::vector<float>& terrain_rows, double prior_shift_x_px = 0.0);
    // Forgets the temporal prior (the next frame is scored as an independent one).
    void resetPrior();
    // The temporal prior's strength for the next frame (0 = no prior).
    double priorStrength() const { return prior_valid_ ? prior_strength_ : 0.0; }
    // The temporal prior's rows (working pixels) in the last frame's coordinates.
    const std::vector<float>& priorRows() const { return last_rows_; }

    const HorizonResult& result() const { return result_; }
    // The candidates of the last frame with their weights, in working-resolution pixels.
    const std::vector<Segment>& candidates() const { return segments_; }
    // The seed region, in frame pixels.
    const Trapezoid& seedRegion() const { return seed_full_; }
    double workScale() const { return scale_; }  // working pixels per frame pixel
    // The blurred working-resolution image the weights of the last frame read (CV_8UC1).
    const cv::Mat& workImage() const { return blurred_; }
    // The same before the blur: the frame's area reduction, filled only when the frame is
    // wider than the working width (workScale() < 1).
    const cv::Mat& reducedImage() const { return small_; }
    const HorizonParams& params() const { return params_; }

  private:
    bool runFrame(const cv::Mat& gray, const HorizonLine& predicted, double prior_shift_x_px,
                  const std::vector<float>* terrain_rows);
    void buildSegments();
    void fillRows(const std::vector<cv::Point2f>& path_work, std::vector<float>& out);
    bool extend(int seed);
    int rerank(int best);
    bool climb(const HorizonLine& pred_work);  // true when it moved the path
    void fillRowsFromLine(const HorizonLine& line);
    void fillFallback(const HorizonLine& line, const std::vector<float>* terrain_rows);
    void workTerrainRows(const std::vector<float>& rows);
    void fillMask();
    void fillBelow(const std::vector<float>& rows, cv::Mat& mask);
    void movePrior(const HorizonLine& pred_work, double shift_work);
    int applyPrior(int best_flat);
    void updatePrior(bool accepted, int best_flat, const HorizonLine& pred_work);
    float priorKernel(const Segment& s) const;

    HorizonParams params_;
    cv::Size size_;
    cv::Size work_size_;
    double scale_ = 1.0;
    Trapezoid seed_full_;
    Trapezoid seed_work_;
    cv::Mat small_;
    cv::Mat blurred_;
    cv::Mat edges_;
    std::unique_ptr<detail::AreaReducer> reducer_;
    std::unique_ptr<detail::GaussianSmoother> smoother_;
    std::unique_ptr<detail::CannyDetector> canny_;
    std::unique_ptr<SegmentScorer> scorer_;
    std::vector<cv::Point> chain_points_;
    std::vector<int> chain_end_;
    std::vector<int> keep_;
    std::vector<std::pair<int, int>> rdp_stack_;
    std::vector<Segment> segments_;
    std::vector<cv::Point2f> path_;
    std::vector<int> order_;
    std::vector<float> trial_rows_;
    std::vector<float> climb_scratch_;
    std::unique_ptr<HorizonPath> path_dp_;
    std::vector<float> path_rows_;
    std::vector<float> prior_rows_;
    // The temporal prior: the last accepted horizon (working rows) and the eq. 16 line of its
    // frame; `temporal_` is the prior moved into the current frame.
    std::vector<float> last_rows_;
    std::vector<float> temporal_;
    std::vector<float> terrain_work_;  // the terrain-predicted rows at working resolution
    HorizonLine last_pred_work_;
    bool prior_valid_ = false;
    double prior_strength_ = 0.0;
    double prior_lambda_ = 0.0;  // lambda of the current frame (0 = no prior used)
    std::vector<uint8_t> used_;
    std::vector<int> first_ground_;
    HorizonResult result_;
};

}  // namespace snomote::vision
