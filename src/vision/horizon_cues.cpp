#include <algorithm>
#include <cmath>

#include "snomote/vision/horizon_cues.h"

namespace snomote::vision {

bool quartilesFromHistogram(const Histogram& hist, Quartiles& out) {
    uint64_t total = 0;
    for (uint32_t c : hist) total += c;
    if (total == 0) return false;
    // Nearest rank: the smallest intensity whose cumulative count reaches p * total.
    const uint64_t r1 = std::max<uint64_t>(1, (total + 3) / 4);
    const uint64_t r2 = std::max<uint64_t>(1, (total + 1) / 2);
    const uint64_t r3 = std::max<uint64_t>(1, (3 * total + 3) / 4);
    uint64_t cum = 0;
    int i = 0;
    float* dst[3] = {&out.q1, &out.q2, &out.q3};
    const uint64_t ranks[3] = {r1, r2, r3};
    for (int k = 0; k < 3; ++k) {
        while (cum + hist[static_cast<size_t>(i)] < ranks[k]) cum += hist[static_cast<size_t>(i++)];
        *dst[k] = static_cast<float>(i);
    }
    return true;
}

float quartileDistance(const Quartiles& a, const Quartiles& b) {
    const float d1 = a.q1 - b.q1;
    const float d2 = a.q2 - b.q2;
    const float d3 = a.q3 - b.q3;
    return std::sqrt(d1 * d1 + d2 * d2 + d3 * d3);
}

bool Trapezoid::rowSpan(int y, int width, int& x0, int& x1) const {
    if (y < top_row || y > bottom_row) return false;
    const double t =
        bottom_row > top_row ? static_cast<double>(y - top_row) / (bottom_row - top_row) : 0.0;
    const double half = top_half_width + t * (bottom_half_width - top_half_width);
    x0 = std::max(0, static_cast<int>(std::lround(centre_x - half)));
    x1 = std::min(width - 1, static_cast<int>(std::lround(centre_x + half)));
    return x0 <= x1;
}

void trapezoidHistogram(const cv::Mat& gray, const Trapezoid& s, Histogram& hist) {
    hist.fill(0);
    const int y0 = std::max(0, s.top_row);
    const int y1 = std::min(gray.rows - 1, s.bottom_row);
    for (int y = y0; y <= y1; ++y) {
        int x0 = 0;
        int x1 = 0;
        if (!s.rowSpan(y, gray.cols, x0, x1)) continue;
        const uint8_t* row = gray.ptr<uint8_t>(y);
        for (int x = x0; x <= x1; ++x) ++hist[row[x]];
    }
}

float Segment::length() const {
    return std::hypot(b.x - a.x, b.y - a.y);
}

float Segment::slope() const {
    const float dx = b.x - a.x;
    return dx > 1e-6F ? (b.y - a.y) / dx : 0.0F;
}

float Segment::rowAt(float x_px) const {
    return a.y + slope() * (x_px - a.x);
}

namespace {

// 4-neighbours first, so a staircase edge is followed pixel by pixel instead of leaving its
// corner pixels behind as stray one-pixel chains.
constexpr int kDx[8] = {1, 0, -1, 0, 1, -1, -1, 1};
constexpr int kDy[8] = {0, 1, 0, -1, 1, 1, -1, -1};

// Follows unvisited edge pixels from (x, y), appending them. Returns false when out of capacity.
bool walk(cv::Mat& edges, int x, int y, std::vector<cv::Point>& points) {
    for (;;) {
        int k = 0;
        for (; k < 8; ++k) {
            uint8_t& p = edges.at<uint8_t>(y + kDy[k], x + kDx[k]);
            if (p != 0) {
                p = 0;
                break;
            }
        }
        if (k == 8) return true;
        if (points.size() == points.capacity()) return false;
        x += kDx[k];
        y += kDy[k];
        points.emplace_back(x, y);
    }
}

}  // namespace

bool traceEdgeChains(cv::Mat& edges, int min_points, std::vector<cv::Point>& points,
                     std::vector<int>& chain_end) {
    points.clear();
    chain_end.clear();
    const int w = edges.cols;
    const int h = edges.rows;
    if (w < 3 || h < 3) return true;
    // A zero border lets walk() look at all 8 neighbours without bounds checks.
    edges.row(0).setTo(0);
    edges.row(h - 1).setTo(0);
    edges.col(0).setTo(0);
    edges.col(w - 1).setTo(0);
    for (int y = 1; y < h - 1; ++y) {
        uint8_t* row = edges.ptr<uint8_t>(y);
        for (int x = 1; x < w - 1; ++x) {
            if (row[x] == 0) continue;
            if (points.size() == points.capacity()) return false;
            row[x] = 0;
            const auto start = static_cast<std::ptrdiff_t>(points.size());
            // One direction, reversed, then the other: the chain runs end to end.
            bool ok = walk(edges, x, y, points);
            std::reverse(points.begin() + start, points.end());
            if (ok && points.size() < points.capacity()) {
                points.emplace_back(x, y);
                ok = walk(edges, x, y, points);
            } else {
                ok = false;
            }
            if (!ok) return false;
            if (static_cast<int>(points.size() - static_cast<size_t>(start)) < min_points) {
                points.resize(static_cast<size_t>(start));
                continue;
            }
            if (chain_end.size() == chain_end.capacity()) return false;
            chain_end.push_back(static_cast<int>(points.size()));
        }
    }
    return true;
}

void simplifyRdp(const cv::Point* pts, int n, double epsilon_px, std::vector<int>& keep,
                 std::vector<std::pair<int, int>>& stack) {
    keep.clear();
    stack.clear();
    if (n <= 0) return;
    if (n == 1) {
        keep.push_back(0);
        return;
    }
    // Depth first, left range first, so the kept vertices come out in order.
    stack.emplace_back(0, n - 1);
    while (!stack.empty()) {
        const auto [first, last] = stack.back();
        stack.pop_back();
        const double ax = pts[first].x;
        const double ay = pts[first].y;
        const double dx = pts[last].x - ax;
        const double dy = pts[last].y - ay;
        const double len = std::hypot(dx, dy);
        double dmax = -1.0;
        int imax = -1;
        for (int i = first + 1; i < last; ++i) {
            const double px = pts[i].x - ax;
            const double py = pts[i].y - ay;
            const double d = len > 0.0 ? std::abs(dx * py - dy * px) / len : std::hypot(px, py);
            if (d > dmax) {
                dmax = d;
                imax = i;
            }
        }
        if (imax >= 0 && dmax > epsilon_px) {
            stack.emplace_back(imax, last);
            stack.emplace_back(first, imax);
        } else {
            keep.push_back(first);
        }
    }
    keep.push_back(n - 1);
}

SegmentScorer::SegmentScorer(cv::Size size)
    : size_(size),
      col_count_(size.height + 1, size.width, CV_32S, cv::Scalar(0)),
      sky_above_(size.height + 1, size.width, CV_32S, cv::Scalar(0)),
      ground_below_(size.height + 1, size.width, CV_32S, cv::Scalar(0)),
      edge_above_(size.height + 1, size.width, CV_32S, cv::Scalar(0)),
      gray_above_(size.height + 1, size.width, CV_32S, cv::Scalar(0)) {}

bool SegmentScorer::setFrame(const cv::Mat& gray, const Quartiles& seed, const CueParams& params) {
    if (gray.type() != CV_8UC1 || gray.size() != size_) return false;
    gray_ = gray;
    seed_ = seed;
    params_ = params;
    regions_ = false;
    edges_ = false;
    terrain_rows_ = nullptr;
    // Eq. 14: A(i, j) = 1 inside the centre 50% range of the seed, (Q_S(1), Q_S(3)), widened
    // by a small margin so that an 8-bit quantised, very uniform seed keeps a usable range.
    // col_count_(y, x) = sum of A over rows y..height-1 of column x, so eq. 15 costs one
    // lookup per column of the segment.
    const double lo = static_cast<double>(seed.q1) - params.column_margin;
    const double hi = static_cast<double>(seed.q3) + params.column_margin;
    const int w = size_.width;
    int32_t* below = col_count_.ptr<int32_t>(size_.height);
    std::fill(below, below + w, 0);
    for (int y = size_.height - 1; y >= 0; --y) {
        const uint8_t* g = gray.ptr<uint8_t>(y);
        int32_t* c = col_count_.ptr<int32_t>(y);
        for (int x = 0; x < w; ++x) c[x] = below[x] + static_cast<int32_t>(g[x] > lo && g[x] < hi);
        below = c;
    }
    // The rise cue's column sums of gray from the top (255 x 4096 rows fit an int32).
    gray_prefix_ = params.rise_levels > 0.0 || params.gray_prefix;
    if (gray_prefix_) {
        int32_t* above = gray_above_.ptr<int32_t>(0);
        std::fill(above, above + w, 0);
        for (int y = 0; y < size_.height; ++y) {
            const uint8_t* g = gray.ptr<uint8_t>(y);
            int32_t* c = gray_above_.ptr<int32_t>(y + 1);
            for (int x = 0; x < w; ++x) c[x] = above[x] + g[x];
            above = c;
        }
    }
    return true;
}

void SegmentScorer::setRegionModels(const Histogram& seed_hist) {
    // The sky model: the top band of the frame, which shows sky in nearly every frame as the
    // seed shows ground. Each gray level (in bins of 8, so sparse histograms still compare)
    // is sky-like where the band's share of it exceeds the seed's.
    const int band = std::clamp(params_.sky_band_rows, 0, size_.height);
    if (band == 0 || params_.region_exponent <= 0.0) return;
    constexpr int kBins = 32;
    std::array<uint32_t, kBins> top{};
    std::array<uint64_t, kBins> seed{};
    uint64_t n_seed = 0;
    for (int y = 0; y < band; ++y) {
        const uint8_t* g = gray_.ptr<uint8_t>(y);
        for (int x = 0; x < size_.width; ++x) ++top[static_cast<size_t>(g[x] >> 3)];
    }
    const uint64_t n_top = static_cast<uint64_t>(band) * static_cast<uint64_t>(size_.width);
    for (int g = 0; g < 256; ++g) {
        seed[static_cast<size_t>(g >> 3)] += seed_hist[static_cast<size_t>(g)];
        n_seed += seed_hist[static_cast<size_t>(g)];
    }
    if (n_seed == 0) return;
    // Gray levels neither model has seen go to the nearer model's median.
    uint64_t cum = 0;
    int top_median = 0;
    while (top_median < kBins - 1 && (cum += top[static_cast<size_t>(top_median)]) * 2 < n_top)
        ++top_median;
    const int top_median_level = 8 * top_median + 4;
    for (int g = 0; g < 256; ++g) {
        const auto b = static_cast<size_t>(g >> 3);
        // Compare top[b] / n_top with seed[b] / n_seed without division.
        const uint64_t t = static_cast<uint64_t>(top[b]) * n_seed;
        const uint64_t s = seed[b] * n_top;
        bool sky = t > s;
        if (t == 0 && s == 0)
            sky = static_cast<float>(std::abs(g - top_median_level)) <
                  std::abs(static_cast<float>(g) - seed_.q2);
        sky_lut_[static_cast<size_t>(g)] = sky ? 1 : 0;
    }
    const int w = size_.width;
    const int h = size_.height;
    int32_t* above = sky_above_.ptr<int32_t>(0);
    std::fill(above, above + w, 0);
    for (int y = 0; y < h; ++y) {
        const uint8_t* g = gray_.ptr<uint8_t>(y);
        int32_t* c = sky_above_.ptr<int32_t>(y + 1);
        for (int x = 0; x < w; ++x) c[x] = above[x] + sky_lut_[g[x]];
        above = c;
    }
    int32_t* below = ground_below_.ptr<int32_t>(h);
    std::fill(below, below + w, 0);
    for (int y = h - 1; y >= 0; --y) {
        const uint8_t* g = gray_.ptr<uint8_t>(y);
        int32_t* c = ground_below_.ptr<int32_t>(y);
        for (int x = 0; x < w; ++x) c[x] = below[x] + (1 - sky_lut_[g[x]]);
        below = c;
    }
    regions_ = true;
}

void SegmentScorer::setEdges(const cv::Mat& edges) {
    if (params_.texture_exponent <= 0.0 || edges.type() != CV_8UC1 || edges.size() != size_) return;
    const int w = size_.width;
    int32_t* above = edge_above_.ptr<int32_t>(0);
    std::fill(above, above + w, 0);
    for (int y = 0; y < size_.height; ++y) {
        const uint8_t* e = edges.ptr<uint8_t>(y);
        int32_t* c = edge_above_.ptr<int32_t>(y + 1);
        for (int x = 0; x < w; ++x) c[x] = above[x] + static_cast<int32_t>(e[x] != 0);
        above = c;
    }
    edges_ = true;
}

float SegmentScorer::weightLength(const Segment& s) const {
    return s.length() / static_cast<float>(size_.width);  // eq. 11
}

bool SegmentScorer::bandQuartiles(const Segment& s, bool below, Quartiles& out) const {
    Histogram hist;
    hist.fill(0);
    const int x0 = std::max(0, static_cast<int>(std::ceil(s.a.x)));
    const int x1 = std::min(size_.width - 1, static_cast<int>(std::floor(s.b.x)));
    const int sign = below ? 1 : -1;
    int count = 0;
    for (int x = x0; x <= x1; ++x) {
        const float yc = s.rowAt(static_cast<float>(x));
        for (int d = params_.band_gap_px; d < params_.band_gap_px + params_.band_height_px; ++d) {
            const int y = cvRound(yc + static_cast<float>(sign * d));
            if (y < 0 || y >= size_.height) continue;
            ++hist[gray_.ptr<uint8_t>(y)[x]];
            ++count;
        }
    }
    if (count < params_.band_height_px) return false;
    return quartilesFromHistogram(hist, out);
}

namespace {
// The bands a line through row r is judged by (eq. 13's band A above, band B below): band_px
// rows each, gap_px off the line, clipped to the image's h rows. Above: rows [a0, a1); below:
// rows [b0, b1).
struct Bands {
    int a0, a1, b0, b1;
};
Bands bandsAt(int r, int gap_px, int band_px, int h) {
    return {std::clamp(r - gap_px - band_px + 1, 0, h), std::clamp(r - gap_px + 1, 0, h),
            std::clamp(r + gap_px, 0, h), std::clamp(r + gap_px + band_px, 0, h)};
}
// W_texture's contrast of two edge densities: 1 for a bare side against a textured one, 0.5
// between two smooth sides, near 0 inside texture.
template <typename T>
T textureRatio(T rho_a, T rho_b, T eps) {
    return (std::abs(rho_a - rho_b) + eps) / (rho_a + rho_b + T(2) * eps);
}
// Sum of column x of a prefix table (entry (y, x) = sum over rows 0..y-1) over rows [y0, y1).
int32_t columnSum(const cv::Mat& prefix, int y0, int y1, int x) {
    return prefix.ptr<int32_t>(y1)[x] - prefix.ptr<int32_t>(y0)[x];
}

float clampWeight(double w, double floor) {
    return static_cast<float>(std::clamp(w, floor, 1.0));
}
}  // namespace

float SegmentScorer::weightBelow(const Segment& s) const {
    Quartiles qb;
    if (!bandQuartiles(s, true, qb)) return static_cast<float>(params_.weight_floor);
    // Eq. 12: W_below = 1 - alpha ||Q_B - Q_S||.
    return clampWeight(1.0 - params_.alpha_below * static_cast<double>(quartileDistance(qb, seed_)),
                       params_.weight_floor);
}

float SegmentScorer::weightAbove(const Segment& s) const {
    Quartiles qa;
    if (!bandQuartiles(s, false, qa)) return static_cast<float>(params_.weight_floor);
    // Eq. 13: W_above = alpha ||Q_A - Q_S||.
    return clampWeight(params_.alpha_above * static_cast<double>(quartileDistance(qa, seed_)),
                       params_.weight_floor);
}

float SegmentScorer::weightColumn(const Segment& s) const {
    const int x0 = std::max(0, static_cast<int>(std::ceil(s.a.x)));
    const int x1 = std::min(size_.width - 1, static_cast<int>(std::floor(s.b.x)));
    int64_t in_range = 0;
    int64_t total = 0;
    for (int x = x0; x <= x1; ++x) {
        // Rows strictly below the segment down to the bottom of the image (eq. 15).
        const int y = std::clamp(static_cast<int>(std::floor(s.rowAt(static_cast<float>(x)))) + 1,
                                 0, size_.height);
        in_range += col_count_.ptr<int32_t>(y)[x];
        total += size_.height - y;
    }
    if (total == 0) return static_cast<float>(params_.weight_floor);
    return clampWeight(static_cast<double>(in_range) / static_cast<double>(total),
                       params_.weight_floor);
}

float SegmentScorer::weightDistance(const Segment& s, const HorizonLine& predicted) const {
    // Eq. 16: the mean over the segment's columns of a zero-mean Gaussian kernel (peak 1) of
    // the distance between the predicted horizon and the segment.
    const int x0 = static_cast<int>(std::ceil(s.a.x));
    const int x1 = static_cast<int>(std::floor(s.b.x));
    const double inv2s2 = 1.0 / (2.0 * params_.sigma_px * params_.sigma_px);
    const double sb = params_.sigma_below_px > 0.0 ? params_.sigma_below_px : params_.sigma_px;
    const double inv2s2_below = 1.0 / (2.0 * sb * sb);
    // d < 0: the segment lies below the prediction.
    auto kernel = [&](double d) { return std::exp(-d * d * (d < 0.0 ? inv2s2_below : inv2s2)); };
    double sum = 0.0;
    int n = 0;
    if (terrain_rows_ != nullptr) {
        // Over the terrain map: the same kernel around the per-column prediction, with its
        // own sigmas, mixed into the flat-ground one.
        const double st = params_.terrain_sigma_px;
        const double stb = params_.terrain_sigma_below_px > 0.0 ? params_.terrain_sigma_below_px : st;
        const double t_above = 1.0 / (2.0 * st * st), t_below = 1.0 / (2.0 * stb * stb);
        const double wt = params_.terrain_weight, wf = 1.0 - wt;
        const int last = size_.width - 1;
        auto mixed = [&](double x) {
            const auto xs = static_cast<float>(x);
            const double y = static_cast<double>(s.rowAt(xs));
            const int xi = std::clamp(static_cast<int>(std::lround(x)), 0, last);
            const double dt = static_cast<double>(terrain_rows_[xi]) - y;
            const double kt = std::exp(-dt * dt * (dt < 0.0 ? t_below : t_above));
            return wf > 0.0 ? wf * kernel(predicted.rowAt(x) - y) + wt * kt : kt;
        };
        for (int x = x0; x <= x1; ++x) {
            sum += mixed(x);
            ++n;
        }
        if (n == 0) {
            sum = mixed(0.5 * static_cast<double>(s.a.x + s.b.x));
            n = 1;
        }
        return clampWeight(sum / n, params_.weight_floor);
    }
    for (int x = x0; x <= x1; ++x) {
        sum += kernel(predicted.rowAt(x) - static_cast<double>(s.rowAt(static_cast<float>(x))));
        ++n;
    }
    if (n == 0) {
        const double xm = 0.5 * static_cast<double>(s.a.x + s.b.x);
        sum = kernel(predicted.rowAt(xm) - static_cast<double>(s.rowAt(static_cast<float>(xm))));
        n = 1;
    }
    return clampWeight(sum / n, params_.weight_floor);
}

float SegmentScorer::weightRegion(const Segment& s) const {
    // How well the segment splits its columns into a sky-like part above and a ground-like
    // part below. Eq. 12-15 compare only with the seed, and near snow often differs from a
    // shaded hill face as much as from the overcast sky, so an edge inside the terrain or at
    // a cloud scores as high as the horizon; the sky model is meant to separate them (above a
    // crest lies more ground, below a cloud edge more sky). Measured, it does only in part,
    // where sky and snow differ in gray level (src/vision/README.md), so it is off by default.
    if (!regions_) return 1.0F;
    const int x0 = std::max(0, static_cast<int>(std::ceil(s.a.x)));
    const int x1 = std::min(size_.width - 1, static_cast<int>(std::floor(s.b.x)));
    const int gap = params_.band_gap_px;
    int64_t sky = 0, n_above = 0, ground = 0, n_below = 0;
    for (int x = x0; x <= x1; ++x) {
        const int r = static_cast<int>(std::floor(s.rowAt(static_cast<float>(x))));
        const int ya = std::clamp(r - gap + 1, 0, size_.height);  // rows 0..ya-1 above
        const int yb = std::clamp(r + gap, 0, size_.height);      // rows yb.. below
        sky += sky_above_.ptr<int32_t>(ya)[x];
        n_above += ya;
        ground += ground_below_.ptr<int32_t>(yb)[x];
        n_below += size_.height - yb;
    }
    const double f_above = n_above > 0 ? static_cast<double>(sky) / static_cast<double>(n_above) : 1.0;
    const double f_below =
        n_below > 0 ? static_cast<double>(ground) / static_cast<double>(n_below) : 0.0;
    return clampWeight(std::pow(f_above * f_below, params_.region_exponent), params_.weight_floor);
}

float SegmentScorer::weightTexture(Segment& s) const {
    // The horizon is a texture boundary: on one side the land, on the other the sky, and the
    // two differ in how many edges they hold, while a crest inside the terrain has terrain
    // texture on both sides and a cloud edge cloud texture on both. Which side is smoother
    // depends on the scene: a clear sky is smooth above textured land (Horizon-UAV), but in
    // the simulator's overcast the far land is fogged smooth under a cloud-textured sky
    // (rho_A > rho_B on 14 of 20 true horizon segments in rolling-hills, 9 of 19 in
    // mountain-edge, where the land's top is the textured mountain ring), so the cue takes the contrast
    // |rho_A - rho_B|, not its sign. rho = Canny edge pixels per pixel of a band of
    // texture_band_px rows, band_gap_px off the segment; eps keeps the ratio defined where
    // both bands are smooth (W = 0.5^exponent there, between a texture boundary's 1 and a
    // crest's eps / (2 rho + 2 eps)).
    if (!edges_) return 1.0F;
    const int x0 = std::max(0, static_cast<int>(std::ceil(s.a.x)));
    const int x1 = std::min(size_.width - 1, static_cast<int>(std::floor(s.b.x)));
    const int gap = params_.band_gap_px;
    const int hb = params_.texture_band_px;
    const int h = size_.height;
    int64_t e_above = 0, n_above = 0, e_below = 0, n_below = 0;
    for (int x = x0; x <= x1; ++x) {
        const int r = static_cast<int>(std::floor(s.rowAt(static_cast<float>(x))));
        const Bands b = bandsAt(r, gap, hb, h);
        e_above += columnSum(edge_above_, b.a0, b.a1, x);
        n_above += b.a1 - b.a0;
        e_below += columnSum(edge_above_, b.b0, b.b1, x);
        n_below += b.b1 - b.b0;
    }
    s.rho_above = n_above > 0 ? static_cast<float>(e_above) / static_cast<float>(n_above) : 0.0F;
    s.rho_below = n_below > 0 ? static_cast<float>(e_below) / static_cast<float>(n_below) : 0.0F;
    const double eps = params_.texture_eps;
    const double ra = static_cast<double>(s.rho_above);
    const double rb = static_cast<double>(s.rho_below);
    return clampWeight(std::pow(textureRatio(ra, rb, eps), params_.texture_exponent),
                       params_.weight_floor);
}

float SegmentScorer::weightRise(Segment& s) const {
    // Eq. 13 asks the band above a segment to differ from the seed, which the gray fogged
    // terrain above a crest and the dark base of a cloud do more than the overcast sky just
    // above the horizon, nearly the seed's white (src/vision/README.md, branch horizon8).
    // What the sky has and those do not: nothing brighter above it. Above a crest the column
    // goes on up through the terrain into the brighter sky, above a cloud's base into the sky
    // around the cloud; above the horizon it is sky all the way (which darkens upward or
    // holds). So the weight falls with how much brighter the whole column above is than the
    // band A right above the segment; a darker column above (clouds over the horizon, a
    // darker sky over sunlit snow) costs nothing. Measured on the per-frame candidates, the
    // true horizon has the lower rise in 76-87 % of the wrongly seeded frames of three
    // scenarios and 96 % of the real ones.
    s.rise = 0.0F;
    if (params_.rise_levels <= 0.0 || !gray_prefix_) return 1.0F;
    const int x0 = std::max(0, static_cast<int>(std::ceil(s.a.x)));
    const int x1 = std::min(size_.width - 1, static_cast<int>(std::floor(s.b.x)));
    const int gap = params_.band_gap_px;
    const int hb = params_.band_height_px;
    const int h = size_.height;
    int64_t sum_band = 0, n_band = 0, sum_col = 0, n_col = 0;
    for (int x = x0; x <= x1; ++x) {
        const int r = static_cast<int>(std::floor(s.rowAt(static_cast<float>(x))));
        // Band A: rows [a0, a1); the column above: rows [0, a1).
        const Bands b = bandsAt(r, gap, hb, h);
        sum_band += columnSum(gray_above_, b.a0, b.a1, x);
        n_band += b.a1 - b.a0;
        sum_col += gray_above_.ptr<int32_t>(b.a1)[x];
        n_col += b.a1;
    }
    if (n_band == 0 || n_col == 0) return 1.0F;  // no band above: no evidence either way
    const double rise = static_cast<double>(sum_col) / static_cast<double>(n_col) -
                        static_cast<double>(sum_band) / static_cast<double>(n_band);
    s.rise = static_cast<float>(rise);
    return clampWeight(std::exp(-std::max(0.0, rise) / params_.rise_levels), params_.weight_floor);
}

int climbToBandTop(std::vector<float>& rows, const SegmentScorer& scorer, const ClimbParams& p,
                   std::vector<float>& scratch, const HorizonLine* predicted) {
    // The thesis' HL cuts the traversable foreground from "the sky, clouds and mountains", so
    // eq. 13 favours the foot of a distant mountain (dark above, the seed's snow below); the
    // land masks the bench scores against (and Horizon-UAV's) count the mountain as land. A
    // distant mountain is a smooth band darker than the sky above it and (fogged, unlit) than
    // the near snow below: the climb looks for the top of such a band right above the horizon.
    const cv::Mat& g = scorer.grayPrefix();
    const cv::Mat& e = scorer.edgePrefix();
    const int w = static_cast<int>(rows.size());
    const int h = g.rows - 1;
    if (p.max_px <= 0 || !scorer.hasGrayPrefix() || w == 0 || g.cols != w) return 0;
    const int k = std::max(0, p.median_halfwidth_px);  // the median window's half-width
    scratch.assign(static_cast<size_t>(2 * w + 2 * k + 1), 0.0F);
    float* climb = scratch.data();
    float* window = scratch.data() + w;
    const bool check_edges = scorer.hasEdges();
    const double bright_step = p.brighter_step_levels > 0.0 ? p.brighter_step_levels : p.step_levels;
    const auto mean = [](const cv::Mat& prefix, int y0, int y1, int x) {
        return static_cast<double>(columnSum(prefix, y0, y1, x)) / std::max(1, y1 - y0);
    };
    for (int x = 0; x < w; ++x) {
        const int r = static_cast<int>(std::floor(rows[static_cast<size_t>(x)]));
        if (r < 0 || r >= h) continue;
        if (predicted != nullptr && p.max_above_predicted_px > 0.0 &&
            static_cast<double>(rows[static_cast<size_t>(x)]) < predicted->rowAt(x) - p.max_above_predicted_px)
            continue;  // the line lies well above the far horizon: no ring to climb
        const Bands below = bandsAt(r, p.gap_px, p.band_px, h);
        if (below.b1 <= below.b0) continue;
        const double terrain = mean(g, below.b0, below.b1, x);
        // The rows with the largest step form a plateau 2 gap_px rows high around the
        // band's top (the bands skip gap_px rows either side): its middle is the top.
        double best = -1.0;
        int best_hi = -1, best_lo = -1;
        const int top = std::max(0, r - std::max(p.max_px, p.far_px));
        for (int y = r - 2 * p.gap_px - 1; y >= top; --y) {
            const bool far = y < r - p.max_px;  // above the near search: a strong step only
            const Bands sky_b = bandsAt(y, p.gap_px, p.band_px, h);
            if (sky_b.a1 - sky_b.a0 < p.band_px) break;  // no full sky band above
            // The band between: rows [y + gap, r - gap] (the horizon's own edge blur left out).
            const int m0 = y + p.gap_px;
            const int m1 = r - p.gap_px + 1;
            if (m1 <= m0) continue;
            const double band = mean(g, m0, m1, x);
            const double sky = mean(g, sky_b.a0, sky_b.a1, x);
            double step = sky - band;
            if (far && std::abs(step) < p.far_step_levels) continue;
            // Rows [y0, y1) of the band differ from the sky by at least frac of the step.
            const auto carries = [&](int y0, int y1, double frac) {
                return (sky - mean(g, y0, y1, x)) * (sky > band ? 1.0 : -1.0) >= frac * step;
            };
            if (step >= p.step_levels && terrain - band >= p.step_levels) {
                // A dark (fogged, rocky) mountain between the sky and the snow.
            } else if (p.brighter && -step >= bright_step) {
                step = -step;  // a snow-covered peak over a darker sky, as white as the snow
            } else {
                continue;
            }
            if (p.sit_frac > 0.0) {
                // A mountain stands on the horizon: the band's lowest rows differ from the sky
                // as the whole band does; a lit cloud or a sky gradient over a right line has
                // sky-coloured rows (or less of the step) next to the line.
                if (!carries(std::max(m0, m1 - p.band_px), m1, p.sit_frac)) continue;
            }
            // A far top is the top of a uniform band, not a point on a gradient.
            if (far && p.far_top_frac > 0.0 && !carries(m0, std::min(m1, m0 + p.band_px), p.far_top_frac))
                continue;
            if (check_edges && static_cast<double>(columnSum(e, m0, m1, x)) >
                                   p.max_edge_density * (m1 - m0))
                continue;
            if (step > best + 1e-9) {
                best = step;
                best_hi = best_lo = y;
            } else if (step > best - 1e-9 && y == best_lo - 1) {
                best_lo = y;
            }
        }
        if (best_hi >= 0)
            climb[x] = rows[static_cast<size_t>(x)] - 0.5F * static_cast<float>(best_hi + best_lo);
    }
    // Median over the column window: a lone column's climb is noise, a mountain spans many.
    int moved = 0;
    float* filtered = window + (2 * k + 1);
    for (int x = 0; x < w; ++x) {
        const int x0 = std::max(0, x - k);
        const int x1 = std::min(w - 1, x + k);
        const int n = x1 - x0 + 1;
        std::copy(climb + x0, climb + x1 + 1, window);
        std::nth_element(window, window + n / 2, window + n);
        filtered[x] = window[n / 2];
    }
    // A ring spans many columns; a narrower climbed run (a cloud's blob) is dropped.
    for (int x = 0; x < w && p.min_run_px > 0;) {
        if (filtered[x] <= 0.0F) {
            ++x;
            continue;
        }
        int x1 = x;
        while (x1 + 1 < w && filtered[x1 + 1] > 0.0F) ++x1;
        if (x1 - x + 1 < p.min_run_px) std::fill(filtered + x, filtered + x1 + 1, 0.0F);
        x = x1 + 1;
    }
    for (int x = 0; x < w; ++x) {
        if (filtered[x] <= 0.0F) continue;
        rows[static_cast<size_t>(x)] -= filtered[x];
        ++moved;
    }
    return moved;
}

void SegmentScorer::score(Segment& s, const HorizonLine& predicted) const {
    s.w_len = weightLength(s);
    s.w_below = weightBelow(s);
    s.w_above = weightAbove(s);
    s.w_column = weightColumn(s);
    s.w_dist = weightDistance(s, predicted);
    s.w_region = weightRegion(s);
    s.w_texture = weightTexture(s);
    s.w_rise = weightRise(s);
    s.weight = s.w_len * s.w_below * s.w_above * s.w_column * s.w_dist * s.w_region * s.w_texture *
               s.w_rise;
}

namespace {

// One direction of the greedy search. dir = +1 walks right from the segment's b, -1 walks
// left from its a. Appends the path points it adds (in walking order) to `path`.
int extendOneWay(const std::vector<Segment>& cands, int seed, int width, const ExtendParams& p,
                 int dir, cv::Point2f anchor, std::vector<cv::Point2f>& path,
                 std::vector<uint8_t>& used) {
    const float w_seed = std::max(cands[static_cast<size_t>(seed)].weight, 1e-12F);
    const auto inv_w = 1.0F / static_cast<float>(width);
    const float edge_x = dir > 0 ? static_cast<float>(width - 1) : 0.0F;
    const auto max_slope = static_cast<float>(p.max_slope);
    cv::Point2f pos =
        dir > 0 ? cands[static_cast<size_t>(seed)].b : cands[static_cast<size_t>(seed)].a;
    float slope = std::clamp(cands[static_cast<size_t>(seed)].slope(), -max_slope, max_slope);
    int joined = 0;
    constexpr float kOverlapPx = 1.0F;
    const float* guide = p.guide_rows;
    auto guideAt = [&](float x) {
        return guide[std::clamp(static_cast<int>(std::lround(x)), 0, width - 1)];
    };
    // The trajectory's row at column x from the current end point.
    auto traj = [&](float x) {
        return guide != nullptr ? pos.y + guideAt(x) - guideAt(pos.x) : pos.y + slope * (x - pos.x);
    };
    while ((edge_x - pos.x) * static_cast<float>(dir) > 0.5F) {
        int best = -1;
        float best_cost = 0.0F;
        for (size_t i = 0; i < cands.size(); ++i) {
            if (used[i] != 0) continue;
            const Segment& c = cands[i];
            const cv::Point2f near = dir > 0 ? c.a : c.b;
            const cv::Point2f far = dir > 0 ? c.b : c.a;
            // Only candidates ahead of the current end point.
            if ((near.x - pos.x) * static_cast<float>(dir) < -kOverlapPx) continue;
            if ((far.x - pos.x) * static_cast<float>(dir) < 1.0F) continue;
            const float traj_y = traj(near.x);
            const float conn = std::hypot(near.x - pos.x, near.y - pos.y);
            // How far the path would leave the trajectory: at the link and at the candidate's
            // far end (a candidate bending away from the trajectory redirects the horizon).
            const float jump = std::abs(near.y - traj_y) + std::abs(far.y - traj(far.x));
            // Connecting: the unsupported link plus its deviation from the trajectory, plus
            // the candidate's own course, which counts as supported only in proportion to its
            // weight relative to the seed's, minus that relative weight. A weak candidate thus
            // costs about as much as the unsupported extension it would replace and cannot
            // redirect the path; a strong one can.
            const float rel = std::min(1.0F, c.weight / w_seed);
            const float cost_connect =
                (conn + static_cast<float>(p.jump_penalty) * jump + (1.0F - rel) * c.length()) *
                    inv_w -
                static_cast<float>(p.support_gain) * rel;
            // Extending the trajectory, unsupported, to the candidate's far end point.
            const float ts = guide != nullptr && std::abs(far.x - pos.x) > 1e-3F
                                 ? (traj(far.x) - pos.y) / (far.x - pos.x)
                                 : slope;
            const float cost_extend = std::abs(far.x - pos.x) * std::sqrt(1.0F + ts * ts) * inv_w;
            if (cost_connect >= cost_extend) continue;
            if (best < 0 || cost_connect < best_cost) {
                best = static_cast<int>(i);
                best_cost = cost_connect;
            }
        }
        if (best < 0) {
            if (p.chord_slope && guide == nullptr && std::abs(pos.x - anchor.x) >= 1.0F)
                slope = std::clamp((pos.y - anchor.y) / (pos.x - anchor.x), -max_slope, max_slope);
            if (guide != nullptr) {
                // Along the prediction's course, every 4 columns, to the image edge.
                constexpr float kStepPx = 4.0F;
                for (float x = pos.x + kStepPx * static_cast<float>(dir);
                     (edge_x - x) * static_cast<float>(dir) > 0.5F; x += kStepPx * static_cast<float>(dir))
                    path.emplace_back(x, traj(x));
            }
            path.emplace_back(edge_x, traj(edge_x));
            break;
        }
        const Segment& c = cands[static_cast<size_t>(best)];
        used[static_cast<size_t>(best)] = 1;
        ++joined;
        const cv::Point2f near = dir > 0 ? c.a : c.b;
        const cv::Point2f far = dir > 0 ? c.b : c.a;
        // A slight overlap is cut at the current end point so x never goes backwards.
        if ((near.x - pos.x) * static_cast<float>(dir) > 0.0F) path.push_back(near);
        path.push_back(far);
        pos = far;
        slope = std::clamp(c.slope(), -max_slope, max_slope);
    }
    return joined;
}

}  // namespace

int extendHorizon(const std::vector<Segment>& candidates, int seed, int width,
                  const ExtendParams& params, std::vector<cv::Point2f>& path,
                  std::vector<uint8_t>& used) {
    path.clear();
    used.assign(candidates.size(), 0);
    if (seed < 0 || static_cast<size_t>(seed) >= candidates.size() || width < 2) return 0;
    used[static_cast<size_t>(seed)] = 1;
    const Segment& s = candidates[static_cast<size_t>(seed)];
    // Left part first (walking left), then reversed in place, then the seed and the right part.
    int joined = extendOneWay(candidates, seed, width, params, -1, s.b, path, used);
    std::reverse(path.begin(), path.end());
    path.push_back(s.a);
    path.push_back(s.b);
    joined += extendOneWay(candidates, seed, width, params, +1, path.front(), path, used);
    return joined;
}

void pathRows(const std::vector<cv::Point2f>& path, std::vector<float>& rows) {
    if (path.empty()) {
        std::fill(rows.begin(), rows.end(), 0.0F);
        return;
    }
    size_t k = 0;
    for (size_t x = 0; x < rows.size(); ++x) {
        const auto xf = static_cast<float>(x);
        while (k + 2 < path.size() && path[k + 1].x < xf) ++k;
        const cv::Point2f& p = path[k];
        const cv::Point2f& q = path[std::min(k + 1, path.size() - 1)];
        const float dx = q.x - p.x;
        const float t = dx > 1e-6F ? std::clamp((xf - p.x) / dx, 0.0F, 1.0F) : (xf < p.x ? 0.0F : 1.0F);
        rows[x] = p.y + t * (q.y - p.y);
    }
}

float pathTextureContrast(const std::vector<float>& rows, const cv::Mat& edge_prefix, int gap_px,
                          int band_px, double eps, int window_px) {
    if (rows.empty() || edge_prefix.type() != CV_32S || edge_prefix.rows < 2) return 0.0F;
    const int h = edge_prefix.rows - 1;
    const int w = std::min(edge_prefix.cols, static_cast<int>(rows.size()));
    const int win = std::max(1, window_px);
    double sum = 0.0;
    int n_win = 0;
    for (int x0 = 0; x0 < w; x0 += win) {
        int64_t ea = 0, na = 0, eb = 0, nb = 0;
        for (int x = x0; x < std::min(w, x0 + win); ++x) {
            const int r = static_cast<int>(std::floor(rows[static_cast<size_t>(x)]));
            const Bands b = bandsAt(r, gap_px, band_px, h);
            ea += columnSum(edge_prefix, b.a0, b.a1, x);
            na += b.a1 - b.a0;
            eb += columnSum(edge_prefix, b.b0, b.b1, x);
            nb += b.b1 - b.b0;
        }
        const double ra = na > 0 ? static_cast<double>(ea) / static_cast<double>(na) : 0.0;
        const double rb = nb > 0 ? static_cast<double>(eb) / static_cast<double>(nb) : 0.0;
        sum += textureRatio(ra, rb, eps);
        ++n_win;
    }
    return static_cast<float>(sum / n_win);
}

}  // namespace snomote::vision

namespace snomote::vision {

HorizonPath::HorizonPath(cv::Size size)
    : size_(size),
      box_(size.height + 1, size.width, CV_32S, cv::Scalar(0)),
      support_(size.width, size.height, CV_32F, cv::Scalar(0)),
      owner_(size.width, size.height, CV_32S, cv::Scalar(-1)),
      back_(size.width, size.height, CV_8S, cv::Scalar(0)),
      cost_prev_(static_cast<size_t>(size.height), 0.0F),
      cost_cur_(static_cast<size_t>(size.height), 0.0F) {}

void HorizonPath::computeTexture(const SegmentScorer& scorer, const PathParams& p) {
    const int w = size_.width;
    const int h = size_.height;
    if (!scorer.hasEdges()) return;
    // The edge prefix summed over a window of columns, so that a band's count is two lookups
    // and the density does not hinge on the few edge pixels of a single column.
    const int r = std::max(0, p.texture_halfwidth_px);
    const cv::Mat& pre = scorer.edgePrefix();
    for (int y = 0; y <= h; ++y) {
        const int32_t* src = pre.ptr<int32_t>(y);
        int32_t* dst = box_.ptr<int32_t>(y);
        int32_t run = 0;
        for (int x = 0; x < std::min(r, w); ++x) run += src[x];
        for (int x = 0; x < w; ++x) {
            if (x + r < w) run += src[x + r];
            if (x - r - 1 >= 0) run -= src[x - r - 1];
            dst[x] = run;
        }
    }
}

float HorizonPath::ratioAt(const SegmentScorer& scorer, const PathParams& p, int x, int y) const {
    // No texture table: a constant, which leaves the path to support and smoothness.
    if (!scorer.hasEdges()) return 0.5F;
    const int w = size_.width;
    const int h = size_.height;
    const int r = std::max(0, p.texture_halfwidth_px);
    const CueParams& c = scorer.params();
    const int gap = c.band_gap_px;
    const int hb = std::max(1, c.texture_band_px);
    // The bands of weightTexture for a segment through row y.
    const Bands b = bandsAt(y, gap, hb, h);
    // No band on one side (the first and last rows): as inside texture, so that the image
    // border is no cheap way round (a cut band still counts, as in the cue).
    if (b.a1 == b.a0 || b.b1 == b.b0) return 0.0F;
    const int ncols = std::min(w - 1, x + r) - std::max(0, x - r) + 1;
    const float ra = static_cast<float>(columnSum(box_, b.a0, b.a1, x)) /
                     static_cast<float>((b.a1 - b.a0) * ncols);
    const float rb = static_cast<float>(columnSum(box_, b.b0, b.b1, x)) /
                     static_cast<float>((b.b1 - b.b0) * ncols);
    return textureRatio(ra, rb, static_cast<float>(c.texture_eps));
}

int HorizonPath::solve(const std::vector<Segment>& cands, int seed, const SegmentScorer& scorer,
                       const PathParams& p, std::vector<float>& rows, std::vector<uint8_t>& used,
                       const std::vector<float>* prior) {
    const int w = size_.width;
    const int h = size_.height;
    if (seed < 0 || static_cast<size_t>(seed) >= cands.size() || w < 2 || h < 1 ||
        rows.size() < static_cast<size_t>(w) || p.max_step_px < 1)
        return -1;
    used.assign(cands.size(), 0);
    computeTexture(scorer, p);

    // Every candidate's pixels, with its weight relative to the seed's.
    std::fill(support_.ptr<float>(0), support_.ptr<float>(0) + support_.total(), 0.0F);
    std::fill(owner_.ptr<int32_t>(0), owner_.ptr<int32_t>(0) + owner_.total(), -1);
    const Segment& s = cands[static_cast<size_t>(seed)];
    const float w_seed = std::max(s.weight, 1e-12F);
    for (size_t i = 0; i < cands.size(); ++i) {
        const Segment& c = cands[i];
        const float rel = std::min(1.0F, c.weight / w_seed);
        if (!(rel > 0.0F)) continue;
        const int x0 = std::max(0, static_cast<int>(std::ceil(c.a.x)));
        const int x1 = std::min(w - 1, static_cast<int>(std::floor(c.b.x)));
        for (int x = x0; x <= x1; ++x) {
            const int y = static_cast<int>(std::lround(c.rowAt(static_cast<float>(x))));
            if (y < 0 || y >= h) continue;
            float& sup = support_.ptr<float>(x)[y];
            if (rel > sup) {
                sup = rel;
                owner_.ptr<int32_t>(x)[y] = static_cast<int32_t>(i);
            }
        }
    }
    // The seed's columns hold the seed's rows.
    const int sx0 = std::clamp(static_cast<int>(std::ceil(s.a.x)), 0, w - 1);
    const int sx1 = std::clamp(static_cast<int>(std::floor(s.b.x)), sx0, w - 1);
    auto seedRow = [&](int x) {
        return std::clamp(static_cast<int>(std::lround(s.rowAt(static_cast<float>(x)))), 0, h - 1);
    };

    constexpr float kInf = 1e30F;
    const auto tex = static_cast<float>(p.texture_cost);
    const auto gain = static_cast<float>(p.support_gain);
    const auto lambda = static_cast<float>(p.step_cost);
    const int k = p.max_step_px;
    // Only texture on both sides is charged (r < 0.5, a crest or the inside of the clouds):
    // a texture boundary and a smooth stretch (a faint whiteout horizon, r = 0.5) are free, so
    // the path is not pulled from a smooth horizon down to where the snow's relief begins.
    auto unary = [&](int x, int y) {
        const float r = ratioAt(scorer, p, x, y);
        return tex * std::max(0.0F, 1.0F - 2.0F * r) - gain * support_.ptr<float>(x)[y];
    };
    // The rows [lo, hi] a column may take: the seed's row on the seed's columns, the corridor
    // around the prior elsewhere (or the whole column). Only these are evaluated, which keeps
    // the corridor's cost at about 2 corridor_px + 1 rows per column.
    const bool corridor =
        prior != nullptr && p.corridor_px > 0 && prior->size() >= static_cast<size_t>(w);
    auto window = [&](int x, int& lo, int& hi) {
        if (x >= sx0 && x <= sx1) {
            lo = hi = seedRow(x);
        } else if (corridor) {
            const float c =
                std::clamp((*prior)[static_cast<size_t>(x)], -1.0F, static_cast<float>(h));
            lo = std::clamp(static_cast<int>(std::floor(c)) - p.corridor_px, 0, h - 1);
            hi = std::clamp(static_cast<int>(std::ceil(c)) + p.corridor_px, 0, h - 1);
        } else {
            lo = 0;
            hi = h - 1;
        }
    };
    int lo = 0;
    int hi = 0;
    window(0, lo, hi);
    std::fill(cost_prev_.begin(), cost_prev_.end(), kInf);
    for (int y = lo; y <= hi; ++y) cost_prev_[static_cast<size_t>(y)] = unary(0, y);
    for (int x = 1; x < w; ++x) {
        int8_t* back = back_.ptr<int8_t>(x);
        const float* prev = cost_prev_.data();
        const int32_t* own = owner_.ptr<int32_t>(x);
        const int32_t* own_prev = owner_.ptr<int32_t>(x - 1);
        std::fill(cost_cur_.begin(), cost_cur_.end(), kInf);
        window(x, lo, hi);
        for (int y = lo; y <= hi; ++y) {
            // From row y - d of column x - 1, d in [-k, k]; a step along one candidate is
            // free (its slope is measured), any other step costs lambda per row.
            float best = kInf;
            int best_d = 0;
            const int d_lo = std::max(-k, y - (h - 1));
            const int d_hi = std::min(k, y);
            const int32_t o = own[y];
            for (int d = d_lo; d <= d_hi; ++d) {
                const float step = o >= 0 && own_prev[y - d] == o
                                       ? 0.0F
                                       : lambda * static_cast<float>(d < 0 ? -d : d);
                const float c = prev[y - d] + step;
                if (c < best) {
                    best = c;
                    best_d = d;
                }
            }
            back[y] = static_cast<int8_t>(best_d);
            if (best < kInf) cost_cur_[static_cast<size_t>(y)] = best + unary(x, y);
        }
        std::swap(cost_prev_, cost_cur_);
    }
    int y = 0;
    for (int yy = 1; yy < h; ++yy)
        if (cost_prev_[static_cast<size_t>(yy)] < cost_prev_[static_cast<size_t>(y)]) y = yy;
    if (cost_prev_[static_cast<size_t>(y)] >= 0.5F * kInf) return -1;  // no feasible path

    used[static_cast<size_t>(seed)] = 1;
    int joined = 0;
    for (int x = w - 1; x >= 0; --x) {
        float row = static_cast<float>(y);
        const int o = owner_.ptr<int32_t>(x)[y];
        if (x >= sx0 && x <= sx1) {
            row = s.rowAt(static_cast<float>(x));
        } else if (o >= 0) {
            // On a candidate: its sub-pixel row, not the pixel grid's.
            row = cands[static_cast<size_t>(o)].rowAt(static_cast<float>(x));
            if (used[static_cast<size_t>(o)] == 0) {
                used[static_cast<size_t>(o)] = 1;
                ++joined;
            }
        }
        rows[static_cast<size_t>(x)] = row;
        if (x > 0) y -= back_.ptr<int8_t>(x)[y];
    }
    return joined;
}

}  // namespace snomote::vision
