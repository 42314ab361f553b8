#include "snomote/vision/horizon.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "edge_front.h"

namespace snomote::vision {

HorizonLine predictHorizonFlatGround(double pitch_rad, double roll_rad, double fx_px, double fy_px,
                                     double cx_px, double cy_px) {
    // Camera axes (x right, y down, z forward) in the level camera frame: pitch about x, then
    // roll about the pitched z. The horizon is the set of image points whose ray is
    // perpendicular to "up": n . K^-1 [u v 1]^T = 0 with n = up in camera coordinates.
    const Eigen::Matrix3d r = (Eigen::AngleAxisd(pitch_rad, Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitZ()))
                                  .toRotationMatrix();
    const Eigen::Vector3d n = r.transpose() * Eigen::Vector3d(0.0, -1.0, 0.0);
    return predictHorizonFromUp(cv::Vec3d(n.x(), n.y(), n.z()), fx_px, fy_px, cx_px, cy_px);
}

HorizonLine predictHorizonFromUp(const cv::Vec3d& n, double fx_px, double fy_px, double cx_px,
                                 double cy_px) {
    HorizonLine line;
    if (std::abs(n[1]) < 1e-9 * cv::norm(n) || cv::norm(n) == 0.0) {
        // Horizon vertical in the image (or no up given): no y(x) form.
        line.row0_px = cy_px;
        line.slope = 0.0;
        return line;
    }
    // n.x (u - cx)/fx + n.y (v - cy)/fy + n.z = 0, solved for v.
    line.slope = -fy_px * n[0] / (fx_px * n[1]);
    line.row0_px = cy_px - fy_px * (n[2] - n[0] * cx_px / fx_px) / n[1];
    return line;
}

namespace {

Trapezoid makeSeed(const HorizonParams& p, cv::Size size) {
    Trapezoid t;
    t.top_row = static_cast<int>(std::lround(p.seed_top_frac * size.height));
    t.bottom_row =
        std::min(size.height - 1, static_cast<int>(std::lround(p.seed_bottom_frac * size.height)));
    t.centre_x = 0.5 * (size.width - 1);
    t.top_half_width = 0.5 * p.seed_top_width_frac * size.width;
    t.bottom_half_width = 0.5 * p.seed_bottom_width_frac * size.width;
    return t;
}

}  // namespace

HorizonDetector::HorizonDetector(const HorizonParams& params, cv::Size frame_size)
    : params_(params), size_(frame_size) {
    scale_ = frame_size.width > params.work_width_px
                 ? static_cast<double>(params.work_width_px) / frame_size.width
                 : 1.0;
    work_size_ = cv::Size(std::max(8, static_cast<int>(std::lround(frame_size.width * scale_))),
                          std::max(8, static_cast<int>(std::lround(frame_size.height * scale_))));
    params_.cues.sigma_px = std::max(1.0, params.predicted_sigma_frac * work_size_.height);
    params_.cues.sky_band_rows =
        static_cast<int>(std::lround(params.sky_band_frac * work_size_.height));
    params_.climb.gap_px = params.cues.band_gap_px;
    params_.climb.band_px = params.cues.band_height_px;
    params_.climb.max_above_predicted_px = params.climb_max_above_predicted_frac * work_size_.height;
    params_.cues.gray_prefix = params.climb.max_px > 0;
    params_.cues.sigma_below_px =
        params.below_sigma_frac > 0.0 ? std::max(1.0, params.below_sigma_frac * work_size_.height)
                                      : 0.0;
    params_.cues.terrain_sigma_px = std::max(1.0, params.dem_sigma_frac * work_size_.height);
    params_.cues.terrain_sigma_below_px =
        params.dem_sigma_below_frac > 0.0
            ? std::max(1.0, params.dem_sigma_below_frac * work_size_.height)
            : 0.0;
    params_.cues.terrain_weight = std::clamp(params.dem_weight, 0.0, 1.0);
    seed_full_ = makeSeed(params_, size_);
    seed_work_ = makeSeed(params_, work_size_);
    small_.create(work_size_, CV_8UC1);
    blurred_.create(work_size_, CV_8UC1);
    edges_.create(work_size_, CV_8UC1);
    if (scale_ < 1.0) reducer_ = std::make_unique<detail::AreaReducer>(size_, work_size_);
    smoother_ = std::make_unique<detail::GaussianSmoother>(work_size_, params_.blur_sigma_px);
    canny_ = std::make_unique<detail::CannyDetector>(work_size_);
    scorer_ = std::make_unique<SegmentScorer>(work_size_);
    const auto area = static_cast<size_t>(work_size_.area());
    chain_points_.reserve(area);
    chain_end_.reserve(area / 2);
    keep_.reserve(area);
    rdp_stack_.reserve(area);
    const auto max_seg = static_cast<size_t>(std::max(1, params.max_segments));
    segments_.reserve(max_seg);
    // The segments' end points, or a guided extension's point every 4 columns (ExtendParams).
    path_.reserve(2 * max_seg + static_cast<size_t>(work_size_.width) + 8);
    params_.path.max_step_px =
        std::max(1, static_cast<int>(std::ceil(params.max_segment_slope - 1e-9)));
    if (params_.path_extension) path_dp_ = std::make_unique<HorizonPath>(work_size_);
    path_rows_.assign(static_cast<size_t>(work_size_.width), 0.0F);
    prior_rows_.assign(static_cast<size_t>(work_size_.width), 0.0F);
    last_rows_.assign(static_cast<size_t>(work_size_.width), 0.0F);
    temporal_.assign(static_cast<size_t>(work_size_.width), 0.0F);
    terrain_work_.assign(static_cast<size_t>(work_size_.width), 0.0F);
    used_.reserve(max_seg);
    order_.reserve(max_seg);
    trial_rows_.assign(static_cast<size_t>(work_size_.width), 0.0F);
    climb_scratch_.reserve(static_cast<size_t>(2 * work_size_.width + 2 * std::max(0, params.climb.median_halfwidth_px) + 1));
    result_.rows.assign(static_cast<size_t>(size_.width), 0.0F);
    result_.terrain_rows.assign(static_cast<size_t>(size_.width), 0.0F);
    result_.ground_mask = cv::Mat(size_, CV_8UC1, cv::Scalar(0));
    result_.terrain_mask = cv::Mat(size_, CV_8UC1, cv::Scalar(0));
    first_ground_.assign(static_cast<size_t>(size_.width), 0);
}

HorizonDetector::~HorizonDetector() = default;

void HorizonDetector::buildSegments() {
    segments_.clear();
    result_.dropped = 0;
    const int min_points = std::max(2, static_cast<int>(params_.min_segment_px));
    traceEdgeChains(edges_, min_points, chain_points_, chain_end_);
    const auto min_len = static_cast<float>(params_.min_segment_px);
    const auto max_slope = static_cast<float>(params_.max_segment_slope);
    int begin = 0;
    for (const int end : chain_end_) {
        const cv::Point* pts = chain_points_.data() + begin;
        const int n = end - begin;
        begin = end;
        simplifyRdp(pts, n, params_.rdp_epsilon_px, keep_, rdp_stack_);
        for (size_t k = 1; k < keep_.size(); ++k) {
            cv::Point2f p(pts[keep_[k - 1]]);
            cv::Point2f q(pts[keep_[k]]);
            if (q.x < p.x) std::swap(p, q);
            const float dx = q.x - p.x;
            const float dy = q.y - p.y;
            if (dx * dx + dy * dy < min_len * min_len) continue;
            if (std::abs(dy) > max_slope * dx) continue;
            if (segments_.size() == segments_.capacity()) {
                ++result_.dropped;
                continue;
            }
            Segment s;
            s.a = p;
            s.b = q;
            segments_.push_back(s);
        }
    }
}

bool HorizonDetector::detect(const cv::Mat& gray, const HorizonLine& predicted) {
    return runFrame(gray, predicted, 0.0, nullptr);
}

bool HorizonDetector::detect(const cv::Mat& gray, const HorizonLine& predicted,
                             double prior_shift_x_px) {
    return runFrame(gray, predicted, prior_shift_x_px, nullptr);
}

bool HorizonDetector::detectOverTerrain(const cv::Mat& gray, const HorizonLine& predicted,
                                        const std::vector<float>& terrain_rows,
                                        double prior_shift_x_px) {
    if (static_cast<int>(terrain_rows.size()) != size_.width) return false;
    return runFrame(gray, predicted, prior_shift_x_px, &terrain_rows);
}

void HorizonDetector::resetPrior() {
    prior_valid_ = false;
    prior_strength_ = 0.0;
    prior_lambda_ = 0.0;
}

bool HorizonDetector::runFrame(const cv::Mat& gray, const HorizonLine& predicted,
                               double prior_shift_x_px, const std::vector<float>* terrain_rows) {
    // Neither detect() calls the other: callgrind's --toggle-collect='...::detect*' (the
    // budget command of tests/bench/README.md) would stop collecting in a nested match.
    if (gray.type() != CV_8UC1 || gray.size() != size_) return false;
    const cv::Mat* src = &gray;
    // The front end is the project's own (edge_front.h): OpenCV's resize, GaussianBlur and
    // Canny allocate scratch memory on every call.
    if (reducer_) {
        reducer_->apply(gray, small_);
        src = &small_;
    }
    smoother_->apply(*src, blurred_);
    canny_->apply(blurred_, edges_, params_.canny_low, params_.canny_high);

    // Seed statistics Q_S from the trapezoid's histogram.
    Histogram hist;
    trapezoidHistogram(blurred_, seed_work_, hist);
    Quartiles q_s;
    const HorizonLine pred_work{predicted.row0_px * scale_, predicted.slope};
    result_.candidates = 0;
    result_.joined = 0;
    result_.confidence = 0.0;
    if (params_.prior_weight > 0.0 && prior_valid_) movePrior(pred_work, prior_shift_x_px * scale_);
    if (!quartilesFromHistogram(hist, q_s)) {
        result_.fallback = true;
        fillFallback(predicted, terrain_rows);
        fillMask();
        updatePrior(false, -1, pred_work);
        return true;
    }
    scorer_->setFrame(blurred_, q_s, params_.cues);
    params_.extend.guide_rows = nullptr;
    if (terrain_rows != nullptr) {
        workTerrainRows(*terrain_rows);
        scorer_->setPredictedRows(terrain_work_.data());
        if (params_.dem_follow_extension) params_.extend.guide_rows = terrain_work_.data();
    }
    scorer_->setRegionModels(hist);
    scorer_->setEdges(edges_);
    buildSegments();
    int best = -1;
    for (size_t i = 0; i < segments_.size(); ++i) {
        scorer_->score(segments_[i], pred_work);
        if (best < 0 || segments_[i].weight > segments_[static_cast<size_t>(best)].weight)
            best = static_cast<int>(i);
    }
    result_.candidates = static_cast<int>(segments_.size());
    result_.confidence =
        best >= 0 ? static_cast<double>(segments_[static_cast<size_t>(best)].weight) : 0.0;
    const bool accepted = best >= 0 && result_.confidence >= params_.min_confidence;
    if (!accepted) {
        // Nothing credible (full whiteout): say so and keep the predicted horizon. The
        // temporal prior is not asked: it may only choose among credible candidates.
        result_.fallback = true;
        fillFallback(predicted, terrain_rows);
    } else {
        result_.fallback = false;
        const int seed = applyPrior(best);
        extend(rerank(seed));
        // The near terrain's edge first; the mountain climb then moves the horizon (land's
        // edge) up over a distant range, which is land but not ground to drive or map on.
        fillRows(path_, result_.terrain_rows);
        if (climb(pred_work)) fillRows(path_, result_.rows);
        else result_.rows = result_.terrain_rows;
        if (terrain_rows != nullptr && params_.dem_band_frac > 0.0) {
            const auto band = static_cast<float>(params_.dem_band_frac * size_.height);
            for (std::vector<float>* out : {&result_.rows, &result_.terrain_rows})
                for (int x = 0; x < size_.width; ++x) {
                    const float t = (*terrain_rows)[static_cast<size_t>(x)];
                    float& r = (*out)[static_cast<size_t>(x)];
                    r = std::clamp(r, t - band, t + band);
                }
        }
    }
    fillMask();
    updatePrior(accepted, best, pred_work);
    return true;
}

float HorizonDetector::priorKernel(const Segment& s) const {
    // Eq. 16's kernel around the temporal prior's rows instead of the predicted line.
    const double sigma = std::max(1.0, params_.prior_sigma_frac * work_size_.height);
    const double inv2s2 = 1.0 / (2.0 * sigma * sigma);
    const int w = work_size_.width;
    const int x0 = std::clamp(static_cast<int>(std::ceil(s.a.x)), 0, w - 1);
    const int x1 = std::clamp(static_cast<int>(std::floor(s.b.x)), x0, w - 1);
    double sum = 0.0;
    for (int x = x0; x <= x1; ++x) {
        const double d = static_cast<double>(temporal_[static_cast<size_t>(x)] -
                                             s.rowAt(static_cast<float>(x)));
        sum += std::exp(-d * d * inv2s2);
    }
    return static_cast<float>(sum / (x1 - x0 + 1));
}

void HorizonDetector::movePrior(const HorizonLine& pred_work, double shift_work) {
    // The last horizon moved into this frame: shifted by the heading change and by the
    // change of the predicted horizon (roll and pitch), per column; beyond the last frame's
    // edges its edge row.
    const int w = work_size_.width;
    for (int x = 0; x < w; ++x) {
        const double xs = std::clamp(static_cast<double>(x) - shift_work, 0.0,
                                     static_cast<double>(w - 1));
        const int i0 = static_cast<int>(xs);
        const int i1 = std::min(i0 + 1, w - 1);
        const auto t = static_cast<float>(xs - i0);
        const float prev = last_rows_[static_cast<size_t>(i0)] * (1.0F - t) +
                           last_rows_[static_cast<size_t>(i1)] * t;
        const double dy = pred_work.rowAt(x) - last_pred_work_.rowAt(xs);
        temporal_[static_cast<size_t>(x)] = prev + static_cast<float>(dy);
    }
}

int HorizonDetector::applyPrior(int best_flat) {
    prior_lambda_ = 0.0;
    if (params_.prior_weight <= 0.0 || !prior_valid_) return best_flat;
    prior_lambda_ = std::clamp(params_.prior_weight * prior_strength_, 0.0, 1.0);
    const auto lambda = static_cast<float>(prior_lambda_);
    const auto min_conf = static_cast<float>(params_.min_confidence);
    int best = -1;
    for (size_t i = 0; i < segments_.size(); ++i) {
        Segment& s = segments_[i];
        const float flat = s.weight;
        const float mixed = (1.0F - lambda) * s.w_dist + lambda * priorKernel(s);
        // Only the eq. 16 factor changes; the other factors' product is the weight / w_dist.
        s.weight = s.w_dist > 0.0F ? flat / s.w_dist * mixed : 0.0F;
        s.w_dist = mixed;
        // A candidate that is not credible on its own may not seed: the prior chooses among
        // the candidates, it never invents one.
        if (flat >= min_conf && (best < 0 || s.weight > segments_[static_cast<size_t>(best)].weight))
            best = static_cast<int>(i);
    }
    return best >= 0 ? best : best_flat;
}

void HorizonDetector::updatePrior(bool accepted, int best_flat, const HorizonLine& pred_work) {
    if (params_.prior_weight <= 0.0) return;
    if (!accepted || result_.confidence < params_.prior_min_confidence) {
        // A fallback frame (or one not confident enough to teach the prior) carries the prior
        // on, moved into this frame and weaker.
        if (prior_valid_) {
            last_rows_.swap(temporal_);
            last_pred_work_ = pred_work;
            prior_strength_ *= params_.prior_decay;
            if (prior_strength_ < params_.prior_min_strength) resetPrior();
        }
        return;
    }
    pathRows(path_, last_rows_);
    last_pred_work_ = pred_work;
    // Did eq. 16 alone agree with the result? (The heaviest candidate without the prior lies
    // on the found horizon.) If the prior overruled it, the prior weakens: a wrong lock is
    // released after a few frames that contradict it.
    bool agree = true;
    if (prior_valid_ && best_flat >= 0) {
        const Segment& s = segments_[static_cast<size_t>(best_flat)];
        const int w = work_size_.width;
        const int x0 = std::clamp(static_cast<int>(std::ceil(s.a.x)), 0, w - 1);
        const int x1 = std::clamp(static_cast<int>(std::floor(s.b.x)), x0, w - 1);
        double dev = 0.0;
        for (int x = x0; x <= x1; ++x)
            dev += std::abs(static_cast<double>(last_rows_[static_cast<size_t>(x)] -
                                                s.rowAt(static_cast<float>(x))));
        agree = dev / (x1 - x0 + 1) <= params_.prior_agree_frac * work_size_.height;
    }
    prior_strength_ = !prior_valid_ || agree ? 1.0 : prior_strength_ * params_.prior_decay;
    prior_valid_ = prior_strength_ >= params_.prior_min_strength;
    if (!prior_valid_) resetPrior();
}

bool HorizonDetector::extend(int seed) {
    const int greedy_joined =
        extendHorizon(segments_, seed, work_size_.width, params_.extend, path_, used_);
    if (path_dp_) {
        const std::vector<float>* prior = nullptr;
        if (params_.path.corridor_px > 0) {
            // The greedy path's row at every working column: the corridor's centre.
            size_t k = 0;
            for (int x = 0; x < work_size_.width; ++x) {
                const auto xf = static_cast<float>(x);
                while (k + 2 < path_.size() && path_[k + 1].x < xf) ++k;
                const cv::Point2f& p = path_[k];
                const cv::Point2f& q = path_[std::min(k + 1, path_.size() - 1)];
                const float dx = q.x - p.x;
                const float t = dx > 1e-6F ? std::clamp((xf - p.x) / dx, 0.0F, 1.0F) : 1.0F;
                prior_rows_[static_cast<size_t>(x)] = p.y + t * (q.y - p.y);
            }
            prior = &prior_rows_;
        }
        const int joined =
            path_dp_->solve(segments_, seed, *scorer_, params_.path, path_rows_, used_, prior);
        if (joined >= 0) {
            result_.joined = joined;
            path_.clear();
            for (size_t x = 0; x < path_rows_.size(); ++x)
                path_.emplace_back(static_cast<float>(x), path_rows_[x]);
            return true;
        }
    }
    // The thesis' greedy search (also when the path has no feasible solution).
    result_.joined = greedy_joined;
    return false;
}

int HorizonDetector::rerank(int best) {
    // The thesis seeds the extension with the heaviest segment, whose weight says nothing of
    // the line it leads to; here each of the few heaviest is extended and the whole line's
    // texture contrast (a horizon separates two textures over its whole width, a crest or a
    // cloud edge only where it was found) re-weighs them.
    const int k = std::min(params_.rerank_count, static_cast<int>(segments_.size()));
    if (k <= 1 || !scorer_->hasEdges()) return best;
    order_.clear();
    for (size_t i = 0; i < segments_.size(); ++i) order_.push_back(static_cast<int>(i));
    std::partial_sort(order_.begin(), order_.begin() + k, order_.end(), [&](int a, int b) {
        return segments_[static_cast<size_t>(a)].weight > segments_[static_cast<size_t>(b)].weight;
    });
    double best_score = -1.0;
    int chosen = best;
    for (int j = 0; j < k; ++j) {
        const int i = order_[static_cast<size_t>(j)];
        const double w = segments_[static_cast<size_t>(i)].weight;
        if (w < params_.min_confidence) break;
        extendHorizon(segments_, i, work_size_.width, params_.extend, path_, used_);
        pathRows(path_, trial_rows_);
        const CueParams& c = params_.cues;
        const double cov = pathTextureContrast(trial_rows_, scorer_->edgePrefix(), c.band_gap_px,
                                               c.texture_band_px, c.texture_eps,
                                               params_.rerank_window_px);
        const double score = w * std::pow(cov, params_.rerank_exponent);
        if (score > best_score) {
            best_score = score;
            chosen = i;
        }
    }
    return chosen;
}

bool HorizonDetector::climb(const HorizonLine& pred_work) {
    if (params_.climb.max_px <= 0) return false;
    pathRows(path_, trial_rows_);
    if (climbToBandTop(trial_rows_, *scorer_, params_.climb, climb_scratch_, &pred_work) == 0) return false;
    path_.clear();
    for (size_t x = 0; x < trial_rows_.size(); ++x)
        path_.emplace_back(static_cast<float>(x), trial_rows_[x]);
    return true;
}

void HorizonDetector::fillRows(const std::vector<cv::Point2f>& path_work, std::vector<float>& out) {
    // Piecewise-linear interpolation of the (x-sorted) path at every frame column, mapping
    // pixel centres between the two resolutions.
    const auto s = static_cast<float>(scale_);
    size_t k = 0;
    for (int x = 0; x < size_.width; ++x) {
        const float xw = (static_cast<float>(x) + 0.5F) * s - 0.5F;
        while (k + 2 < path_work.size() && path_work[k + 1].x < xw) ++k;
        float yw = path_work.empty() ? 0.0F : path_work[k].y;
        if (path_work.size() >= 2) {
            const cv::Point2f& p = path_work[k];
            const cv::Point2f& q = path_work[k + 1];
            const float dx = q.x - p.x;
            const float t = dx > 1e-6F ? std::clamp((xw - p.x) / dx, 0.0F, 1.0F) : 1.0F;
            yw = p.y + t * (q.y - p.y);
        }
        out[static_cast<size_t>(x)] = (yw + 0.5F) / s - 0.5F;
    }
}

void HorizonDetector::fillFallback(const HorizonLine& line, const std::vector<float>* terrain_rows) {
    if (terrain_rows == nullptr) fillRowsFromLine(line);
    else std::copy(terrain_rows->begin(), terrain_rows->end(), result_.rows.begin());
    result_.terrain_rows = result_.rows;  // no climb without a credible line
}

void HorizonDetector::workTerrainRows(const std::vector<float>& rows) {
    // Frame rows to working rows: pixel centres map as x_w = (x + 0.5) s - 0.5 both ways.
    const auto s = static_cast<float>(scale_);
    const int last = size_.width - 1;
    for (int xw = 0; xw < work_size_.width; ++xw) {
        const float xf = std::clamp((static_cast<float>(xw) + 0.5F) / s - 0.5F, 0.0F,
                                    static_cast<float>(last));
        const int i = std::min(static_cast<int>(xf), std::max(0, last - 1));
        const float a = std::min(xf - static_cast<float>(i), 1.0F);
        const float r = rows[static_cast<size_t>(i)] * (1.0F - a) +
                        rows[static_cast<size_t>(std::min(i + 1, last))] * a;
        terrain_work_[static_cast<size_t>(xw)] = (r + 0.5F) * s - 0.5F;
    }
}

void HorizonDetector::fillRowsFromLine(const HorizonLine& line) {
    for (int x = 0; x < size_.width; ++x)
        result_.rows[static_cast<size_t>(x)] = static_cast<float>(line.rowAt(x));
}

void HorizonDetector::fillMask() {
    fillBelow(result_.rows, result_.ground_mask);
    // The terrain's mask differs only where the climb moved the horizon.
    if (result_.terrain_rows == result_.rows) result_.ground_mask.copyTo(result_.terrain_mask);
    else fillBelow(result_.terrain_rows, result_.terrain_mask);
}

void HorizonDetector::fillBelow(const std::vector<float>& rows, cv::Mat& mask) {
    // Ground = pixel centre strictly below the row.
    for (int x = 0; x < size_.width; ++x) {
        const float r = rows[static_cast<size_t>(x)];
        const float f = std::floor(std::clamp(r, -1.0F, static_cast<float>(size_.height)));
        first_ground_[static_cast<size_t>(x)] = static_cast<int>(f) + 1;
    }
    const int* g = first_ground_.data();
    for (int y = 0; y < size_.height; ++y) {
        uint8_t* m = mask.ptr<uint8_t>(y);
        for (int x = 0; x < size_.width; ++x) m[x] = y >= g[x] ? 255 : 0;
    }
}

}  // namespace snomote::vision
