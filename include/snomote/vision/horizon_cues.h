#pragma once
// Building blocks of the horizon-line extraction (thesis 3.1.4), public so that each step can
// be tested on its own: seed-region statistics, edge chains and their Ramer-Douglas-Peucker
// simplification, the five per-segment weights of equations 11-16 (and two cues of our own:
// the split cue and the texture contrast), and the greedy extension.
// HorizonDetector (snomote/vision/horizon.h) strings them together. All functions here work in
// the detector's working resolution and never allocate once their output vectors have the
// capacity they need.

#include <array>
#include <cstdint>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

namespace snomote::vision {

// y = row0_px + slope * x in pixel coordinates (x right, y down, origin at the top-left pixel
// centre). Horizon rows of the predicted and of the extracted horizon.
struct HorizonLine {
    double row0_px = 0.0;
    double slope = 0.0;
    double rowAt(double x_px) const { return row0_px + slope * x_px; }
};

using Histogram = std::array<uint32_t, 256>;

// Quartile boundary intensities Q = (Q(1), Q(2), Q(3)) of a pixel set: 25%, 50% (median) and
// 75%. The "center 50% range" of eq. 14 is (q1, q3).
struct Quartiles {
    float q1 = 0.0F;
    float q2 = 0.0F;
    float q3 = 0.0F;
};

// Quartiles from a 256-bin histogram (nearest rank). Returns false for an empty histogram.
bool quartilesFromHistogram(const Histogram& hist, Quartiles& out);

// Euclidean distance ||Q_a - Q_b|| between two quartile vectors, in gray levels.
float quartileDistance(const Quartiles& a, const Quartiles& b);

// The trapezoidal seed region S directly in front of the rover: rows [top_row, bottom_row]
// (inclusive), spanning [centre - half width, centre + half width] with the half width
// interpolated linearly from the top edge to the bottom edge.
struct Trapezoid {
    int top_row = 0;
    int bottom_row = 0;
    double centre_x = 0.0;
    double top_half_width = 0.0;
    double bottom_half_width = 0.0;
    // Column span [x0, x1] of row y, clipped to [0, width - 1]; false when empty.
    bool rowSpan(int y, int width, int& x0, int& x1) const;
};

// Intensity histogram of `gray` (CV_8UC1) inside the trapezoid.
void trapezoidHistogram(const cv::Mat& gray, const Trapezoid& s, Histogram& hist);

// A candidate horizon segment with end points a (left, a.x <= b.x) and b, and its weights.
struct Segment {
    cv::Point2f a;
    cv::Point2f b;
    float w_len = 0.0F;     // eq. 11
    float w_below = 0.0F;   // eq. 12
    float w_above = 0.0F;   // eq. 13
    float w_column = 0.0F;  // eq. 14-15
    float w_dist = 0.0F;    // eq. 16
    float w_region = 1.0F;  // sky-like above and ground-like below (two-model split)
    float w_texture = 1.0F;  // texture contrast across the segment (edge densities rho_A, rho_B)
    float rho_above = 0.0F;  // edge pixels per pixel in the band above (rho_A)
    float rho_below = 0.0F;  // the same below (rho_B)
    float w_rise = 1.0F;     // no brighter sky above a darker band (W_rise)
    float rise = 0.0F;       // mean gray of the column above minus that of band A
    float weight = 0.0F;     // their product
    float length() const;
    float slope() const;            // dy/dx
    float rowAt(float x_px) const;  // y on the segment's line at column x
};

// Walks the 8-connected pixels of a binary edge map (non-zero = edge, e.g. cv::Canny's output)
// into chains, each an ordered list of pixels. `edges` is consumed (set to zero). `points`
// receives every chain's pixels back to back and `chain_end[i]` the end index (exclusive) of
// chain i in `points`. Chains shorter than `min_points` are dropped. Branches end a chain.
// Returns false if `points` or `chain_end` would have to grow beyond their capacity (the rest
// of the map is then skipped).
bool traceEdgeChains(cv::Mat& edges, int min_points, std::vector<cv::Point>& points,
                     std::vector<int>& chain_end);

// Ramer-Douglas-Peucker simplification of the polyline pts[0..n): sets `keep` to the indices
// of the kept vertices, in order (the first and last always), so that every dropped point lies
// within `epsilon_px` of the simplified polyline. `stack` is scratch space. Both vectors need
// capacity n to avoid allocation.
void simplifyRdp(const cv::Point* pts, int n, double epsilon_px, std::vector<int>& keep,
                 std::vector<std::pair<int, int>>& stack);

struct CueParams {
    int band_gap_px = 2;           // rows skipped next to the segment (edge blur)
    int band_height_px = 6;        // height of the areas B (below) and A (above)
    double alpha_below = 0.00625;  // normalisation of eq. 12, per gray level
    double alpha_above = 0.0033;   // normalisation of eq. 13, per gray level
    double column_margin = 2.0;    // widening of (Q_S(1), Q_S(3)) in eq. 14, gray levels
    double weight_floor = 0.02;    // lower bound of every weight, so no single cue vetoes
    double sigma_px = 80.0;        // sigma of the Gaussian kernel of eq. 16
    // Sigma of eq. 16 for segments below the predicted horizon; <= 0: sigma_px on both sides.
    double sigma_below_px = 0.0;
    // Eq. 16 over the terrain map (SegmentScorer::setPredictedRows): sigma above and below the
    // per-column prediction (<= 0 below: the same), and the terrain kernel's share of W_dist.
    double terrain_sigma_px = 12.0;
    double terrain_sigma_below_px = 0.0;
    double terrain_weight = 1.0;
    // Split cue: rows [0, sky_band_rows) give the sky model (the seed gives the ground model);
    // W_region = (sky-like share above * ground-like share below)^region_exponent; 0 = off.
    int sky_band_rows = 24;
    double region_exponent = 0.0;
    // Texture cue: Canny edge densities rho_A, rho_B (edge pixels per pixel) in bands of
    // texture_band_px rows above and below the segment (band_gap_px off it);
    // W_texture = ((|rho_A - rho_B| + eps) / (rho_A + rho_B + 2 eps))^texture_exponent,
    // eps = texture_eps; texture_exponent 0 = off (W_texture = 1).
    int texture_band_px = 12;
    double texture_eps = 0.01;
    double texture_exponent = 0.5;
    // Rise cue: with m_col the mean gray of the segment's columns from the image top down to
    // band A (eq. 13's band) and m_A that of band A, W_rise = exp(-max(0, m_col - m_A) /
    // rise_levels): above a crest lies darker terrain under the brighter sky, above the
    // horizon the sky itself. rise_levels <= 0 = off (W_rise = 1).
    double rise_levels = 0.0;
    // Also keep the column sums of gray (the rise cue's table) without the rise cue, for
    // climbToBandTop.
    bool gray_prefix = false;
};

// Per-frame state of the weights: the seed statistics, the image the colour cues read and
// the per-column counts of seed-coloured pixels that make eq. 15 a sum over columns.
class SegmentScorer {
  public:
    // Allocates for frames of `size`.
    explicit SegmentScorer(cv::Size size);

    // Hot path. Prepares a frame: `gray` (CV_8UC1, the constructor's size) and the seed
    // statistics Q_S. Returns false on a wrong frame.
    bool setFrame(const cv::Mat& gray, const Quartiles& seed, const CueParams& params);
    // Hot path, after setFrame: the split cue's two models, the ground from the seed's
    // histogram and the sky from the top band of the frame. Without it W_region is 1.
    void setRegionModels(const Histogram& seed_hist);
    // Hot path, after setFrame and before the edges are traced (which clears them): the
    // per-column counts of edge pixels (non-zero in `edges`, the frame's size) that make the
    // texture cue's band densities one lookup per column.
    void setEdges(const cv::Mat& edges);
    // Hot path, after setFrame: eq. 16 over the terrain map. `rows` (one per column, working
    // pixels, alive until the frame is scored) is the horizon predicted from an elevation
    // model; weightDistance then mixes its kernel (CueParams::terrain_*) into the flat one.
    // nullptr (as after setFrame) = the flat-ground prediction only.
    void setPredictedRows(const float* rows) { terrain_rows_ = rows; }
    // Whether gray level g is classed sky-like (false: ground-like) by the last models.
    bool skyLike(int g) const { return sky_lut_[static_cast<size_t>(g & 255)] != 0; }
    // Whether setEdges ran for this frame, and its prefix sum: CV_32S (rows+1) x cols, entry
    // (y, x) = edge pixels of column x in rows 0..y-1 (the texture cue's table, reused by
    // HorizonPath).
    bool hasEdges() const { return edges_; }
    const cv::Mat& edgePrefix() const { return edge_above_; }
    // Whether setFrame kept the column sums of gray (rise cue or CueParams::gray_prefix), and
    // the table: CV_32S (rows+1) x cols, entry (y, x) = sum of gray of column x in rows 0..y-1.
    bool hasGrayPrefix() const { return gray_prefix_; }
    const cv::Mat& grayPrefix() const { return gray_above_; }
    const CueParams& params() const { return params_; }

    // Fills the weights of `s` (eq. 11-16, the split and the texture cue) and their product. `predicted` is the horizon predicted
    // from the camera pose. Hot path.
    void score(Segment& s, const HorizonLine& predicted) const;

    // Individual cues (eq. 11-16), exposed for tests.
    float weightLength(const Segment& s) const;                                  // eq. 11
    float weightBelow(const Segment& s) const;                                   // eq. 12
    float weightAbove(const Segment& s) const;                                   // eq. 13
    float weightColumn(const Segment& s) const;                                  // eq. 14-15
    float weightDistance(const Segment& s, const HorizonLine& predicted) const;  // eq. 16
    float weightRegion(const Segment& s) const;  // split cue, not in the thesis
    // Texture cue, not in the thesis; also stores rho_A and rho_B in `s`.
    float weightTexture(Segment& s) const;
    // Rise cue, not in the thesis; also stores m_col - m_A in `s.rise`.
    float weightRise(Segment& s) const;
    // Quartiles of the band below (below = true) or above the segment; false when the band
    // lies outside the image.
    bool bandQuartiles(const Segment& s, bool below, Quartiles& out) const;

  private:
    cv::Size size_;
    cv::Mat gray_;       // header onto the caller's frame
    cv::Mat col_count_;  // CV_32S (rows+1) x cols: seed-coloured pixels from row y down
    cv::Mat sky_above_;     // CV_32S (rows+1) x cols: sky-like pixels in rows 0..y-1
    cv::Mat ground_below_;  // CV_32S (rows+1) x cols: ground-like pixels in rows y..rows-1
    cv::Mat edge_above_;    // CV_32S (rows+1) x cols: edge pixels in rows 0..y-1
    cv::Mat gray_above_;    // CV_32S (rows+1) x cols: sum of gray in rows 0..y-1
    const float* terrain_rows_ = nullptr;  // eq. 16 over the terrain map, or none
    bool gray_prefix_ = false;  // gray_above_ is built (the rise cue or the mountain climb)
    bool edges_ = false;
    std::array<uint8_t, 256> sky_lut_{};
    bool regions_ = false;
    Quartiles seed_;
    CueParams params_;
};

struct ExtendParams {
    double jump_penalty = 2.0;  // cost per pixel of vertical deviation from the trajectory
    double support_gain = 1.0;  // how much a candidate's (relative) weight lowers its cost
    double max_slope = 1.6;     // |dy/dx| allowed for an inferred extension
    // Over the terrain map (not in the thesis): the predicted horizon's rows, one per column
    // (working pixels), or null. Where set, the trajectory the search compares against and
    // extends along is the prediction's course shifted to the current end point, instead of
    // the straight continuation of the last segment; the path then needs capacity for
    // width / 4 more points per side.
    const float* guide_rows = nullptr;
    // Not in the thesis (branch line14): when no candidate beats extension, the trajectory to
    // the image edge takes the slope of the chord from the line's other end (as found so far:
    // the seed's far end on the first, left, walk; the line's left end on the right walk) to
    // the current end point, instead of the last segment's slope, which a short segment gets
    // wrong by much. Without guide_rows only.
    bool chord_slope = false;
};

// The greedy search of 3.1.4: starting from the end points of candidates[seed], repeatedly
// compares, for every candidate ahead, the cost of connecting to it minus its weight against
// the cost of extending the current trajectory to the candidate's far end point, and takes
// the cheapest connection that beats extension; when none does, extends the trajectory to
// the image edge. `path` receives the horizon polyline from x = 0 to x = width - 1 with
// non-decreasing x. `used` is scratch (capacity candidates.size()). Returns the number of
// candidates joined besides the seed.
int extendHorizon(const std::vector<Segment>& candidates, int seed, int width,
                  const ExtendParams& params, std::vector<cv::Point2f>& path,
                  std::vector<uint8_t>& used);

// The rows of the polyline `path` (non-decreasing x, e.g. extendHorizon's output) at the
// integer columns 0..rows.size()-1, interpolated linearly and held constant beyond its ends.
void pathRows(const std::vector<cv::Point2f>& path, std::vector<float>& rows);

// Texture contrast of a whole horizon: W_texture's ratio (|rho_A - rho_B| + eps) /
// (rho_A + rho_B + 2 eps) for the bands of band_px rows above and below rows[x] (gap_px off it)
// over consecutive windows of window_px columns, averaged over the windows: 1 where the line
// separates a bare side from a textured one over its whole width, 0.5 between smooth sides,
// near 0 inside texture. `edge_prefix`: SegmentScorer::edgePrefix() (CV_32S (height+1) x
// width, entry (y, x) = edge pixels of column x in rows 0..y-1); bands are clipped to the
// image (a row outside it has empty bands, ratio 0.5). 0 when rows or the table is empty.
float pathTextureContrast(const std::vector<float>& rows, const cv::Mat& edge_prefix, int gap_px,
                          int band_px, double eps, int window_px);

struct ClimbParams {
    // Rows above the horizon the climb may search, working pixels; 0 = off.
    int max_px = 0;
    // Least gray step from the band of band_px rows above a row (the sky) down to the band
    // between that row and the horizon (the mountain), and from the band below the horizon
    // (the terrain) up to the same band, gray levels.
    double step_levels = 6.0;
    // Largest edge density (edge pixels per pixel) of the band between, so the climb does not
    // cross the textured clouds; needs the edge table (texture cue), else not checked.
    double max_edge_density = 0.05;
    // Also a band brighter than the sky above it by step_levels (a snow-covered peak, about as
    // white as the snow in front, so without the terrain test).
    bool brighter = false;
    // The least step of such a brighter band, gray levels; 0 = step_levels (lit cloud is
    // brighter than the sky too, by less than a snow-covered peak; branch horizon13).
    double brighter_step_levels = 0.0;
    // Half width of the median filter over the columns' climbs, working pixels.
    int median_halfwidth_px = 8;
    // The band must stand on the horizon (branch climb14): the mean of its lowest band_px rows
    // must differ from the sky in the band's direction by at least sit_frac x the band's step
    // (a lit cloud or a sky gradient over a right line fails); 0 = off.
    double sit_frac = 0.0;
    // Least width of a run of climbed columns after the median, working pixels (a ring spans
    // many columns, a cloud's blob few); 0 = off.
    int min_run_px = 0;
    // A distant ring stands on the far horizon, near the horizon predicted from the camera
    // pose: a column whose line lies more than this many working pixels above the predicted
    // row (a nearer hill or a cloud edge hides the ring there) does not climb; 0 = off. Needs
    // the predicted line (climbToBandTop's `predicted`).
    double max_above_predicted_px = 0.0;
    // The far climb (branch climb15): rows above max_px, up to far_px above the horizon, are
    // tried too, but a top there needs a step of far_step_levels (dark or brighter band): a
    // distant peak rises up to ~60 working rows above the line with a step of 10-70 levels,
    // while a long search at the near steps climbs the faint sky gradients (whiteout) of a few
    // levels. far_px <= max_px = off.
    int far_px = 0;
    double far_step_levels = 0.0;
    // A far top must be a top: the band's highest band_px rows must differ from the sky by at
    // least far_top_frac x the band's step (a peak's band is uniform up to its top, a sky
    // gradient's upper rows are sky-coloured: the real frames' far losses); 0 = off.
    double far_top_frac = 0.0;
    int gap_px = 2;   // rows skipped next to a boundary (band_gap_px)
    int band_px = 6;  // height of the sky and terrain bands (band_height_px)
};

// Distant mountains as land (the labels' convention: Horizon-UAV's land masks and the
// simulator's land_mask count them as ground, while the thesis' cues, eq. 13-15, put HL at
// their foot): moves the horizon row of each column up, by at most max_px, to the top of a
// smooth band that is darker than both the sky above it and the terrain below the horizon
// (with `brighter`, also one brighter than the sky), i.e. to row y in [rows[x] - max_px,
// rows[x] - 2 gap_px - 1] maximising the step |sky(y) - band(y)| among the rows where it and
// terrain - band(y) reach step_levels (a brighter band: the step alone) and the band's edge
// density stays under max_edge_density (the middle of the rows that tie); the climbs (rows[x] - y, 0 where none qualifies) are
// then median filtered over 2 median_halfwidth_px + 1 columns. `scorer` must hold the gray
// column sums (hasGrayPrefix); else rows stay unchanged. `scratch` needs capacity 2 x
// rows.size() + 2 median_halfwidth_px + 1. `predicted`: the horizon predicted from the camera
// pose over flat ground (working pixels; HL passes its eq. 16 line, also over a terrain map) for
// the gate max_above_predicted_px; null = no gate. Returns the number of columns moved. Hot
// path, no allocation.
int climbToBandTop(std::vector<float>& rows, const SegmentScorer& scorer, const ClimbParams& p,
                   std::vector<float>& scratch, const HorizonLine* predicted = nullptr);

struct PathParams {
    // Cost per row of vertical step between neighbouring columns (total variation of y(x)),
    // except along one candidate (its slope is measured, not inferred).
    double step_cost = 0.5;
    // Cost per column of max(0, 1 - 2 r) with r the texture contrast ratio at the pixel,
    // (|rho_A - rho_B| + eps) / (rho_A + rho_B + 2 eps) over bands of texture_band_px rows
    // above and below, 2 texture_halfwidth_px + 1 columns wide (W_texture's bands, without
    // its exponent): 1 on a texture boundary, 0.5 between smooth bands, near 0 inside texture.
    double texture_cost = 1.0;
    int texture_halfwidth_px = 4;
    // Reward per column on a candidate, times its weight relative to the seed's (at most 1).
    double support_gain = 1.0;
    // Largest step in rows between neighbouring columns (ceil of the largest slope).
    int max_step_px = 2;
    // With a prior path (the greedy search's), rows farther than this from it are excluded
    // (a refinement around it); 0 = the whole column.
    int corridor_px = 10;
};

// The extension as a shortest path (a column-wise Viterbi over the rows of the working image),
// one global decision instead of the greedy search's local ones, within corridor_px rows of
// the greedy path when one is given. The path is a row y(x) per column, |y(x) - y(x-1)| <=
// max_step_px, held on the seed segment over the seed's columns; its cost is the sum over
// columns of texture_cost * max(0, 1 - 2 r(x, y)) - support_gain * rel(x, y) (rel = the
// relative weight of the heaviest candidate through that pixel, 0 off candidates) plus step_cost * |y(x) - y(x-1)| (0 along one candidate). Unlike the greedy search, a weak
// candidate collinear with the trajectory cannot steer the path, and an unsupported stretch
// costs where it runs through texture (a crest, the clouds), not along a texture boundary or
// a smooth stretch. Owns its buffers; no allocation after the constructor.
class HorizonPath {
  public:
    explicit HorizonPath(cv::Size size);

    // Hot path. `scorer` supplies the texture table (setEdges; without it the texture term is
    // constant) and its band parameters. rows[x] receives the path's row at every column x
    // (the candidate's sub-pixel row where the path runs on one, else the pixel row); `used`
    // (scratch, capacity candidates.size()) marks the candidates the path runs on. Returns the
    // number of candidates used besides the seed; -1 (rows untouched) on bad input.
    // `prior` (optional, a row per column, e.g. the greedy path): the corridor's centre.
    int solve(const std::vector<Segment>& candidates, int seed, const SegmentScorer& scorer,
              const PathParams& params, std::vector<float>& rows, std::vector<uint8_t>& used,
              const std::vector<float>* prior = nullptr);

    // The texture contrast ratio r(x, y) from the table of the last solve() (the same
    // `scorer` and `params`).
    float ratioAt(const SegmentScorer& scorer, const PathParams& params, int x, int y) const;

  private:
    void computeTexture(const SegmentScorer& scorer, const PathParams& params);

    cv::Size size_;
    cv::Mat box_;      // CV_32S (rows+1) x cols: edgePrefix summed over the column window
    cv::Mat support_;  // CV_32F cols x rows (a Mat row per image column): relative weight of
                       // the heaviest candidate
    cv::Mat owner_;    // CV_32S cols x rows: that candidate's index, -1 = none
    cv::Mat back_;     // CV_8S cols x rows: the step taken into (x, y)
    std::vector<float> cost_prev_;
    std::vector<float> cost_cur_;
};

}  // namespace snomote::vision
