// Slope avoidance behaviour (thesis 3.3.2, equation 27, figure 37).
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "snomote/control/behaviours.h"
#include "snomote/slope/slope_map.h"

namespace snomote::control {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr double kRadToDeg = 180.0 / std::numbers::pi;

// Ground point of the arc with yaw rate w at time t, speed v, from the rover's start pose.
Eigen::Vector3d arcPoint(double v, double w, double t) {
    if (std::abs(w) < 1e-9) return {v * t, 0.0, 0.0};
    return {v * std::sin(w * t) / w, v * (1.0 - std::cos(w * t)) / w, 0.0};
}

// Time at which the arc first leaves the image after having entered it; t_max if it never
// leaves, a negative value if it is never visible.
double exitTime(const CameraGeometry& cam, double v, double w, double dt, double t_max) {
    bool seen = false;
    double u = 0.0, px = 0.0;
    for (double t = 0.0; t <= t_max; t += dt) {
        const bool visible = cam.project(arcPoint(v, w, t), u, px);
        if (visible) seen = true;
        if (seen && !visible) return t;
    }
    return seen ? t_max : -1.0;
}

}  // namespace

bool SlopeAvoidance::init(const CameraGeometry& cam, const Arbiter& arbiter,
                          const SlopeAvoidanceParams& p) {
    if (!(p.speed_mps > 0.0) || !(p.sample_step_m > 0.0) || !(p.arc_time_max_s > 0.0) ||
        p.arc_time_min_s > p.arc_time_max_s || arbiter.candidates() < 1 || cam.fx <= 0.0 ||
        cam.fy <= 0.0)
        return false;
    params_ = p;
    camera_ = cam;
    const int n = arbiter.candidates();
    yawRates_.resize(static_cast<size_t>(n));
    for (int i = 0; i < n; ++i) yawRates_[static_cast<size_t>(i)] = arbiter.yawRate(i);
    cellRows_ = cellCols_ = cellSpacing_ = -1;
    const double v = p.speed_mps;
    const double dt = p.sample_step_m / v;

    // The common time: when the extreme arcs leave the image (thesis), within the bounds.
    double t = p.arc_time_max_s;
    for (const int i : {0, n - 1}) {
        const double te = exitTime(cam, v, arbiter.yawRate(i), dt, p.arc_time_max_s);
        if (te >= 0.0) t = std::min(t, te);
    }
    arc_time_s_ = std::clamp(t, p.arc_time_min_s, p.arc_time_max_s);

    pixels_.clear();
    arcBegin_.assign(1, 0);
    arcLength_.assign(static_cast<size_t>(n), 0.0);
    for (int i = 0; i < n; ++i) {
        const double w = arbiter.yawRate(i);
        int lastU = -1, lastV = -1;
        int samples = 0;
        double yawSum = 0.0;
        for (double ts = 0.0; ts <= arc_time_s_; ts += dt) {
            double u = 0.0, px = 0.0;
            if (!cam.project(arcPoint(v, w, ts), u, px)) continue;
            const int iu = static_cast<int>(u);
            const int iv = static_cast<int>(px);
            const bool fresh = static_cast<int>(pixels_.size()) == arcBegin_.back() ||
                               iu != lastU || iv != lastV;
            if (fresh) {
                if (samples > 0) pixels_.back().yaw_rad = yawSum / samples;
                ArcPixel a;
                a.u = iu + 0.5;
                a.v = iv + 0.5;
                pixels_.push_back(a);
                samples = 0;
                yawSum = 0.0;
                lastU = iu;
                lastV = iv;
            }
            pixels_.back().length_m += p.sample_step_m;
            yawSum += w * ts;
            ++samples;
        }
        if (samples > 0) pixels_.back().yaw_rad = yawSum / samples;
        for (size_t k = static_cast<size_t>(arcBegin_.back()); k < pixels_.size(); ++k) {
            ArcPixel& a = pixels_[k];
            const Eigen::Vector3d d = cam.ray(a.u, a.v);
            const double gamma = std::atan2(d.y(), d.x());
            a.cos_rel = std::cos(gamma - a.yaw_rad);
            a.sin_rel = std::sin(gamma - a.yaw_rad);
            arcLength_[static_cast<size_t>(i)] += a.length_m;
        }
        arcBegin_.push_back(static_cast<int>(pixels_.size()));
    }
    avgRoll_.assign(static_cast<size_t>(n), 0.0f);
    maxRoll_.assign(static_cast<size_t>(n), 0.0f);
    coverage_.assign(static_cast<size_t>(n), 0.0f);
    return true;
}

void SlopeAvoidance::setTuning(const SlopeAvoidanceParams& p) {
    params_.model = p.model;
    params_.plane_range_m = p.plane_range_m;
    params_.heading_horizon_s = p.heading_horizon_s;
    params_.pitch_weight = p.pitch_weight;
    params_.roll_max_deg = p.roll_max_deg;
    params_.roll_free_deg = p.roll_free_deg;
    params_.veto_roll_deg = p.veto_roll_deg;
    params_.veto_pitch_deg = p.veto_pitch_deg;
    params_.veto_length_m = p.veto_length_m;
    params_.min_confidence = p.min_confidence;
}

void SlopeAvoidance::vote(const slope::SlopeGrid& grid, double slope_offset_deg, Votes& out) {
    if (params_.model == SlopeModel::Plane) {
        votePlane(grid, slope_offset_deg, out);
    } else {
        voteArcPixels(grid, slope_offset_deg, out);
    }
}

void SlopeAvoidance::cacheCells(const slope::SlopeGrid& grid) {
    if (grid.rows == cellRows_ && grid.cols == cellCols_ && grid.spacing_px == cellSpacing_) return;
    cellRows_ = grid.rows;
    cellCols_ = grid.cols;
    cellSpacing_ = grid.spacing_px;
    const auto cells = static_cast<size_t>(std::max(0, grid.rows * grid.cols));
    cellSin_.assign(cells, 0.0f);
    cellCos_.assign(cells, 1.0f);
    cellRange_.assign(cells, -1.0f);
    // The grid may be for another resolution than the camera geometry: scale the pixel.
    const double su = grid.image_width > 0 ? static_cast<double>(camera_.width) / grid.image_width : 1.0;
    const double sv = grid.image_height > 0 ? static_cast<double>(camera_.height) / grid.image_height : 1.0;
    for (int r = 0; r < grid.rows; ++r) {
        for (int c = 0; c < grid.cols; ++c) {
            const Eigen::Vector3d d = camera_.ray((grid.centerX(c) + 0.5) * su, (grid.centerY(r) + 0.5) * sv);
            const double h = std::hypot(d.x(), d.y());
            const auto k = static_cast<size_t>(r * grid.cols + c);
            if (d.z() > -1e-3 || h < 1e-9) continue;
            cellSin_[k] = static_cast<float>(d.y() / h);
            cellCos_[k] = static_cast<float>(d.x() / h);
            cellRange_[k] = static_cast<float>(camera_.height_m / -d.z() * h);
        }
    }
}

void SlopeAvoidance::votePlane(const slope::SlopeGrid& grid, double slope_offset_deg, Votes& out) {
    const int n = static_cast<int>(yawRates_.size());
    cacheCells(grid);
    // Normal equations of tan(alpha) = a gx + b gy, a = -sin(gamma), b = cos(gamma).
    double saa = 0.0, sab = 0.0, sbb = 0.0, sat = 0.0, sbt = 0.0, sw = 0.0;
    int used = 0;
    const float range = static_cast<float>(params_.plane_range_m);
    const float minConf = static_cast<float>(params_.min_confidence);
    const bool haveVar = !grid.variance_deg2.empty();
    for (int r = 0; r < grid.rows; ++r) {
        const auto* valid = grid.valid.ptr<uint8_t>(r);
        const auto* slope = grid.slope_deg.ptr<float>(r);
        const auto* conf = grid.confidence.ptr<float>(r);
        const float* var = haveVar ? grid.variance_deg2.ptr<float>(r) : nullptr;
        for (int c = 0; c < grid.cols; ++c) {
            const auto k = static_cast<size_t>(r * grid.cols + c);
            if (!valid[c] || conf[c] < minConf) continue;
            const float rg = cellRange_[k];
            if (rg < 0.0f || rg > range) continue;
            const double w = static_cast<double>(conf[c]) / (1.0 + (var ? static_cast<double>(std::max(0.0f, var[c])) / 4.0 : 0.0));
            const double t = std::tan((static_cast<double>(slope[c]) + slope_offset_deg) * kDegToRad);
            const double a = -cellSin_[k], b = cellCos_[k];
            saa += w * a * a;
            sab += w * a * b;
            sbb += w * b * b;
            sat += w * a * t;
            sbt += w * b * t;
            sw += w;
            ++used;
        }
    }
    plane_cells_ = used;
    // A light ridge keeps gx (seen only through the azimuth spread) finite on narrow views.
    saa += 1e-3 * sw;
    sbb += 1e-3 * sw;
    if (pitch_valid_ && params_.pitch_weight > 0.0 && used > 0) {
        // gx = -tan(pitch): nose down is the terrain falling ahead.
        const double wp = params_.pitch_weight * sw;
        saa += wp;
        sat += wp * -std::tan(pitch_deg_ * kDegToRad);
    }
    const double det = saa * sbb - sab * sab;
    if (used < 8 || !(det > 1e-12)) {
        plane_gx_ = plane_gy_ = 0.0;
        for (int i = 0; i < n; ++i) {
            const auto si = static_cast<size_t>(i);
            out.value[si] = 1.0f;
            out.veto[si] = 0;
            avgRoll_[si] = -1.0f;
            maxRoll_[si] = 0.0f;
            coverage_[si] = 0.0f;
        }
        return;
    }
    const double gx = (sbb * sat - sab * sbt) / det;
    const double gy = (saa * sbt - sab * sat) / det;
    plane_gx_ = gx;
    plane_gy_ = gy;

    const double freeDeg = std::max(0.0, params_.roll_free_deg);
    const double span = std::max(1e-6, params_.roll_max_deg - freeDeg);
    const double vetoRoll = params_.veto_roll_deg;
    const double vetoPitch = params_.veto_pitch_deg;
    constexpr int kSteps = 12;
    double horizon = std::max(0.0, params_.heading_horizon_s);
    if (distance_left_m_ >= 0.0) horizon = std::min(horizon, distance_left_m_ / params_.speed_mps);
    for (int i = 0; i < n; ++i) {
        const auto si = static_cast<size_t>(i);
        const double w = yawRates_[si];
        double sum = 0.0, rollMax = 0.0;
        bool veto = false;
        for (int m = 0; m < kSteps; ++m) {
            const double psi = w * horizon * (m + 0.5) / kSteps;
            const double sp = std::sin(psi), cp = std::cos(psi);
            const double cl = -gx * sp + gy * cp;
            const double bl = gx * cp + gy * sp;
            const double roll = std::atan(std::abs(cl) / std::sqrt(1.0 + bl * bl)) * kRadToDeg;
            const double pitch = std::atan(std::abs(bl)) * kRadToDeg;
            sum += roll;
            rollMax = std::max(rollMax, roll);
            veto = veto || roll > vetoRoll || pitch > vetoPitch;
        }
        const double avg = sum / kSteps;
        avgRoll_[si] = static_cast<float>(avg);
        maxRoll_[si] = static_cast<float>(rollMax);
        coverage_[si] = 1.0f;
        out.veto[si] = veto ? 1 : 0;
        out.value[si] = static_cast<float>(std::clamp(1.0 - std::max(0.0, avg - freeDeg) / span, 0.0, 1.0));
    }
}

void SlopeAvoidance::voteArcPixels(const slope::SlopeGrid& grid, double slope_offset_deg, Votes& out) {
    const int n = arcs();
    const double freeDeg = std::max(0.0, params_.roll_free_deg);
    const double span = std::max(1e-6, params_.roll_max_deg - freeDeg);
    const double vetoRollSin = std::sin(std::min(params_.veto_roll_deg, 90.0) * kDegToRad);
    const double vetoPitchTan = std::tan(std::min(params_.veto_pitch_deg, 89.9) * kDegToRad);
    double voteSum = 0.0;
    int voted = 0;
    // The arcs' pixels are in driving order: stop summing at the goal (setDistanceLeftM).
    const double limitM = distance_left_m_ >= 0.0 ? distance_left_m_ : std::numeric_limits<double>::infinity();
    for (int i = 0; i < n; ++i) {
        const ArcPixel* px = arcPixels(i);
        const int count = arcPixelCount(i);
        double used = 0.0, rollSum = 0.0, rollMax = 0.0, overRoll = 0.0, overPitch = 0.0;
        double along = 0.0;
        // Consecutive trajectory pixels mostly share a grid cell: reuse its sine and cosine.
        float lastSlope = std::numeric_limits<float>::quiet_NaN();
        double sa = 0.0, ca = 1.0;
        for (int k = 0; k < count; ++k) {
            if (along >= limitM) break;
            along += px[k].length_m;
            float s = 0.0f, conf = 0.0f;
            if (!grid.lookup(px[k].u, px[k].v, s, conf) || static_cast<double>(conf) < params_.min_confidence) continue;
            if (s != lastSlope) {
                const double a = (static_cast<double>(s) + slope_offset_deg) * kDegToRad;
                sa = std::sin(a);
                ca = std::cos(a);
                lastSlope = s;
            }
            const double len = px[k].length_m;
            const double sinRoll = std::min(1.0, std::abs(sa * px[k].cos_rel));
            const double roll = std::asin(sinRoll) * kRadToDeg;
            used += len;
            rollSum += len * roll;
            rollMax = std::max(rollMax, roll);
            if (sinRoll > vetoRollSin) overRoll += len;
            // tan(pitch) = tan(alpha) sin(gamma - psi)
            if (std::abs(sa * px[k].sin_rel) > vetoPitchTan * std::abs(ca)) overPitch += len;
        }
        const auto si = static_cast<size_t>(i);
        const double total = std::min(arcLength_[si], limitM);
        coverage_[si] = total > 0.0 ? static_cast<float>(used / total) : 0.0f;
        maxRoll_[si] = static_cast<float>(rollMax);
        const bool veto = (overRoll > 0.0 && overRoll >= params_.veto_length_m) ||
                          (overPitch > 0.0 && overPitch >= params_.veto_length_m);
        out.veto[si] = veto ? 1 : 0;
        if (used > 0.0) {
            const double avg = rollSum / used;
            avgRoll_[si] = static_cast<float>(avg);
            const double v = std::clamp(1.0 - std::max(0.0, avg - freeDeg) / span, 0.0, 1.0);
            out.value[si] = static_cast<float>(v);
            voteSum += v;
            ++voted;
        } else {
            avgRoll_[si] = -1.0f;  // unknown
            out.value[si] = -1.0f;
        }
    }
    const float abstain = voted > 0 ? static_cast<float>(voteSum / voted) : 1.0f;
    for (int i = 0; i < n; ++i) {
        if (out.value[static_cast<size_t>(i)] < 0.0f) out.value[static_cast<size_t>(i)] = abstain;
    }
}

}  // namespace snomote::control
