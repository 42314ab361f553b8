#include "snomote/vision/skyline_compass.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace snomote::vision {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;
constexpr float kNan = std::numeric_limits<float>::quiet_NaN();

}  // namespace

SkylineCompass::SkylineCompass(const SkylineCompassParams& params) : p_(params) {
    p_.column_step_px = std::max(1, p_.column_step_px);
    p_.bin_deg = std::clamp(p_.bin_deg, 0.01, 5.0);
    // Camera axes (x right, y down, z optical) in body axes (x forward, y left, z up), the
    // optical axis tilted down.
    const double c = std::cos(p_.tilt_down_rad), s = std::sin(p_.tilt_down_rad);
    r_body_cam_.col(0) = Eigen::Vector3d(0.0, -1.0, 0.0);
    r_body_cam_.col(1) = Eigen::Vector3d(-s, 0.0, -c);
    r_body_cam_.col(2) = Eigen::Vector3d(c, 0.0, -s);
    const size_t cols = static_cast<size_t>((std::max(p_.width_px, 1) + p_.column_step_px - 1) / p_.column_step_px);
    az_.assign(cols, kNan);
    el_.assign(cols, kNan);
    const size_t bins = static_cast<size_t>(std::lround(360.0 / p_.bin_deg));
    pano_el_.assign(bins, kNan);
    pano_x_.assign(bins, 0.0f);
    pano_y_.assign(bins, 0.0f);
    costs_.assign(static_cast<size_t>(2 * std::lround(p_.search_deg / p_.bin_deg) + 1), 0.0);
}

void SkylineCompass::reset() {
    std::fill(pano_el_.begin(), pano_el_.end(), kNan);
    fix_ = CompassFix{};
}

int SkylineCompass::filledBins() const {
    int n = 0;
    for (float e : pano_el_) n += std::isfinite(e) ? 1 : 0;
    return n;
}

bool SkylineCompass::tooFar(size_t bin) const {
    if (!(p_.max_baseline_m > 0.0)) return false;
    const double dx = position_.x() - static_cast<double>(pano_x_[bin]);
    const double dy = position_.y() - static_cast<double>(pano_y_[bin]);
    return dx * dx + dy * dy > p_.max_baseline_m * p_.max_baseline_m;
}

double SkylineCompass::panoAt(double az, double& slope) const {
    const int bins = static_cast<int>(pano_el_.size());
    const double bin = p_.bin_deg * kDeg;
    double x = az / bin;
    x -= std::floor(x / bins) * bins;
    const int i0 = std::min(static_cast<int>(x), bins - 1), i1 = (i0 + 1) % bins;
    const float e0 = pano_el_[static_cast<size_t>(i0)], e1 = pano_el_[static_cast<size_t>(i1)];
    if (!std::isfinite(e0) || !std::isfinite(e1)) return std::numeric_limits<double>::quiet_NaN();
    if (tooFar(static_cast<size_t>(i0)) || tooFar(static_cast<size_t>(i1))) return std::numeric_limits<double>::quiet_NaN();
    const double a = x - std::floor(x);
    slope = (static_cast<double>(e1) - static_cast<double>(e0)) / bin;
    return (1.0 - a) * static_cast<double>(e0) + a * static_cast<double>(e1);
}

double SkylineCompass::cost(double offset, int& inliers) const {
    const double lim = p_.inlier_deg * kDeg, lim2 = lim * lim;
    double sum = 0.0;
    int held = 0;
    inliers = 0;
    for (size_t i = 0; i < el_.size(); ++i) {
        if (!std::isfinite(el_[i])) continue;
        double slope = 0.0;
        const double pe = panoAt(prior_yaw_ + static_cast<double>(az_[i]) + offset, slope);
        if (!std::isfinite(pe)) continue;
        ++held;
        const double r = static_cast<double>(el_[i]) - pe;
        if (std::abs(r) < lim) {
            sum += r * r;
            ++inliers;
        } else {
            sum += lim2;
        }
    }
    return held > 0 ? sum / held : std::numeric_limits<double>::infinity();
}

const CompassFix& SkylineCompass::update(const cv::Mat& gray, double roll, double pitch, double yaw,
                                         const Eigen::Vector2d& position) {
    fix_ = CompassFix{};
    prior_yaw_ = yaw;
    position_ = position;
    std::fill(az_.begin(), az_.end(), kNan);
    std::fill(el_.begin(), el_.end(), kNan);
    if (gray.type() != CV_8UC1 || gray.cols != p_.width_px || gray.rows != p_.height_px) return fix_;
    // Level frame: the body's roll and pitch, no yaw (azimuths relative to the heading).
    const Eigen::Matrix3d r_level_body =
        (Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
            .toRotationMatrix();
    const Eigen::Matrix3d r = r_level_body * r_body_cam_;
    // The band's rows at the image centre and a margin for the roll across the width.
    const double axis_up = p_.tilt_down_rad + pitch;  // optical axis below the level, rad
    const double margin = 0.5 * p_.width_px * std::abs(std::tan(roll)) + 3.0;
    const int v_top = std::max(2, static_cast<int>(std::floor(
                                      p_.cy_px - p_.fy_px * std::tan(p_.max_elevation_deg * kDeg + axis_up) - margin)));
    const int v_bot = std::min(p_.height_px - 3, static_cast<int>(std::ceil(
                                                     p_.cy_px - p_.fy_px * std::tan(p_.min_elevation_deg * kDeg + axis_up) + margin)));
    const double step = p_.min_step_gray;
    for (size_t i = 0; i < az_.size(); ++i) {
        const int u = static_cast<int>(i) * p_.column_step_px;
        for (int v = v_top; v <= v_bot; ++v) {
            const double a2 = gray.at<uint8_t>(v - 2, u), a1 = gray.at<uint8_t>(v - 1, u);
            const double c0 = gray.at<uint8_t>(v, u), b1 = gray.at<uint8_t>(v + 1, u), b2 = gray.at<uint8_t>(v + 2, u);
            // A sharp step from the sky to darker land, the sky not darker just above.
            if (a1 - b1 < step || a2 - b2 < step || a2 < a1 - 0.5 * step) continue;
            const double t = std::clamp((a1 - c0) / (a1 - b1), 0.0, 1.0);
            const double row = v + 0.5 - t;
            const Eigen::Vector3d d =
                r * Eigen::Vector3d((u - p_.cx_px) / p_.fx_px, (row - p_.cy_px) / p_.fy_px, 1.0);
            const double el = std::atan2(d.z(), std::hypot(d.x(), d.y()));
            if (el > p_.max_elevation_deg * kDeg) continue;  // still above the band (roll margin)
            if (el >= p_.min_elevation_deg * kDeg) {
                az_[i] = static_cast<float>(std::atan2(d.y(), d.x()));
                el_[i] = static_cast<float>(el);
                ++fix_.columns;
            }
            break;  // the topmost step only: below it lies land, not sky
        }
    }
    const int need = std::max(3, static_cast<int>(std::ceil(p_.min_columns_frac * static_cast<double>(az_.size()))));
    const double bin = p_.bin_deg * kDeg;
    const int half = static_cast<int>(std::lround(p_.search_deg / p_.bin_deg));
    double best = std::numeric_limits<double>::infinity();
    int best_k = 0, held_at_zero = 0;
    cost(0.0, held_at_zero);
    // Overlap with the panorama at the prior: any column whose azimuth it holds.
    int overlap = 0;
    for (size_t i = 0; i < el_.size(); ++i) {
        double slope = 0.0;
        if (std::isfinite(el_[i]) && std::isfinite(panoAt(prior_yaw_ + static_cast<double>(az_[i]), slope))) ++overlap;
    }
    bool have_fix = false;
    double offset = 0.0;
    fix_.reason = fix_.columns < need ? CompassFix::kFewColumns
                  : overlap < need    ? CompassFix::kNoOverlap
                                      : CompassFix::kFix;
    if (fix_.reason == CompassFix::kFix) {
        for (int k = -half; k <= half; ++k) {
            int inl = 0;
            const double c = cost(k * bin, inl);
            costs_[static_cast<size_t>(k + half)] = c;
            if (c < best) {
                best = c;
                best_k = k;
            }
        }
        // The best other local minimum farther than ambiguity_deg: a second match of the
        // profile (a smooth profile's cost rises slowly beside its minimum, which is no rival).
        double second = std::numeric_limits<double>::infinity();
        const int gap = static_cast<int>(std::lround(p_.ambiguity_deg / p_.bin_deg));
        for (int k = -half + 1; k < half; ++k) {
            const size_t j = static_cast<size_t>(k + half);
            if (std::abs(k - best_k) <= gap || costs_[j] > costs_[j - 1] || costs_[j] > costs_[j + 1]) continue;
            second = std::min(second, costs_[j]);
        }
        const double eps = std::pow(p_.sigma_floor_deg * kDeg, 2);
        const bool edge = std::abs(best_k) == half;
        const bool unique = second + eps > p_.ambiguity_ratio * (best + eps);
        // Until the refinement below holds enough inliers, a unique minimum is kFewInliers.
        fix_.reason = edge ? CompassFix::kWindowEdge : !unique ? CompassFix::kAmbiguous : CompassFix::kFewInliers;
        if (!edge && unique) {
            // Gauss-Newton on the inliers' residuals over the profile's slope.
            offset = best_k * bin;
            const double lim = p_.inlier_deg * kDeg;
            double sr2 = 0.0, sj2 = 0.0;
            int n = 0;
            for (int it = 0; it < 3; ++it) {
                double sjr = 0.0;
                sr2 = sj2 = 0.0;
                n = 0;
                for (size_t i = 0; i < el_.size(); ++i) {
                    if (!std::isfinite(el_[i])) continue;
                    double slope = 0.0;
                    const double pe = panoAt(prior_yaw_ + static_cast<double>(az_[i]) + offset, slope);
                    if (!std::isfinite(pe)) continue;
                    const double res = static_cast<double>(el_[i]) - pe;
                    if (std::abs(res) >= lim) continue;
                    sjr += slope * res;
                    sj2 += slope * slope;
                    sr2 += res * res;
                    ++n;
                }
                if (!(sj2 > 0.0)) break;
                if (it < 2) offset += std::clamp(sjr / sj2, -bin, bin);
            }
            if (n >= need && sj2 > 0.0) {
                have_fix = true;
                fix_.matched = n;
                fix_.rms_deg = std::sqrt(sr2 / n) / kDeg;
                const double var_r = sr2 / std::max(1, n - 1);
                fix_.sigma_rad = std::max(p_.sigma_scale * std::sqrt(var_r / sj2), p_.sigma_floor_deg * kDeg);
                fix_.yaw_rad = std::remainder(prior_yaw_ + offset, 2.0 * kPi);
                fix_.offset_deg = offset / kDeg;
                fix_.valid = true;
                fix_.reason = CompassFix::kFix;
            }
        }
    }
    // Write the bins the panorama does not hold (or holds from too far) with the fix's heading;
    // without any overlap the prior's heading starts a new stretch. A failed match writes nothing.
    if (!(have_fix || (overlap < need && fix_.columns >= need))) return fix_;
    const double write_yaw = prior_yaw_ + offset;
    const int bins = static_cast<int>(pano_el_.size());
    const double max_gap = 3.0 * p_.column_step_px / p_.fx_px / bin;  // bins between neighbouring columns
    for (size_t i = 0; i + 1 < el_.size(); ++i) {
        if (!std::isfinite(el_[i]) || !std::isfinite(el_[i + 1])) continue;
        if (std::abs(el_[i] - el_[i + 1]) > static_cast<float>(0.5 * kDeg)) continue;  // a break in the skyline
        double x0 = (write_yaw + static_cast<double>(az_[i])) / bin, x1 = (write_yaw + static_cast<double>(az_[i + 1])) / bin;
        if (x1 < x0) std::swap(x0, x1);
        if (x1 - x0 > max_gap) continue;  // not neighbours in azimuth (wrap or a jump)
        const double e0 = static_cast<double>(az_[i]) < static_cast<double>(az_[i + 1]) ? el_[i] : el_[i + 1];
        const double e1 = static_cast<double>(az_[i]) < static_cast<double>(az_[i + 1]) ? el_[i + 1] : el_[i];
        for (int k = static_cast<int>(std::ceil(x0)); k <= static_cast<int>(std::floor(x1)); ++k) {
            const int b = ((k % bins) + bins) % bins;
            const size_t bi = static_cast<size_t>(b);
            if (std::isfinite(pano_el_[bi]) && !tooFar(bi)) continue;
            const double a = x1 > x0 ? (k - x0) / (x1 - x0) : 0.0;
            pano_el_[bi] = static_cast<float>((1.0 - a) * e0 + a * e1);
            pano_x_[bi] = static_cast<float>(position_.x());
            pano_y_[bi] = static_cast<float>(position_.y());
            ++fix_.written;
        }
    }
    return fix_;
}

}  // namespace snomote::vision
