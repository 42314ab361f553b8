#include "snomote/slam/visual_odometry.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>

#include <Eigen/Dense>

namespace snomote::slam {

namespace {

uint64_t nextRandom(uint64_t& s) {  // xorshift64*
    s ^= s >> 12;
    s ^= s << 25;
    s ^= s >> 27;
    return s * 2685821657736338717ull;
}

int hammingDistance(const Descriptor& a, const Descriptor& b) {
    int d = 0;
    for (size_t i = 0; i < a.size(); i += 8) {
        uint64_t x = 0, y = 0;
        std::memcpy(&x, a.data() + i, 8);
        std::memcpy(&y, b.data() + i, 8);
        d += std::popcount(x ^ y);
    }
    return d;
}

Eigen::Matrix2d rotation2d(double a) {
    const double c = std::cos(a), s = std::sin(a);
    return (Eigen::Matrix2d() << c, -s, s, c).finished();
}

}  // namespace

bool groundPoint(const CameraModel& camera, const VisualOdometryParams& p, double u_px, double v_px,
                 GroundPoint& out) {
    const Eigen::Vector3d d = camera.r_body_cam * camera.ray(Eigen::Vector2d(u_px, v_px));
    const double h = camera.t_body_m.z();
    if (!(h > 0.0) || !(d.z() < -1e-9)) return false;
    const double s = -h / d.z();
    const Eigen::Vector2d horiz = s * d.head<2>();  // from the camera, on the plane
    const double rho = horiz.norm();
    if (!(rho >= p.min_range_m && rho <= p.max_range_m)) return false;
    const Eigen::Vector2d e = horiz / rho, n(-e.y(), e.x());
    const double ang = p.pixel_sigma_px / camera.fy_px;
    // Independent per frame: the corner's pixel error and the rover's plane (its pitch on the
    // terrain) moving between frames. The terrain's tilt under the point is common to both
    // frames of a pair: a relative range error (rel_sigma) that scales the point's position
    // about the camera in both frames alike (estimateIncrement's pair covariance).
    const double sig_alpha2 = ang * ang + p.plane_sigma_rad * p.plane_sigma_rad;
    const double drho_dalpha = (h * h + rho * rho) / h;
    const double sig_r2 = drho_dalpha * drho_dalpha * sig_alpha2;
    out.rel_sigma = drho_dalpha * p.tilt_sigma_rad / rho;
    out.origin = camera.t_body_m.head<2>();
    out.height = h;
    out.ray = d.normalized();
    const double sig_l = std::sqrt(rho * rho + h * h) * p.pixel_sigma_px / camera.fx_px;
    out.p = camera.t_body_m.head<2>() + horiz;
    out.cov = sig_r2 * e * e.transpose() + sig_l * sig_l * n * n.transpose();
    return true;
}

namespace {

// The arc model: the body moves by d along the chord of a circular arc turning by yaw, so
// a = R(yaw) b + d u(yaw / 2) with u(x) = (cos x, sin x). Residual and its Jacobian in (d, yaw).
struct ArcResidual {
    Eigen::Vector2d r;
    Eigen::Matrix2d j;  // columns d/dd, d/dyaw
    Eigen::Matrix2d w;  // inverse covariance of r
};

// One hypothesis (d, yaw) with its trigonometry, shared by all pairs.
struct ArcModel {
    double d = 0.0;
    Eigen::Matrix2d r, dr;
    Eigen::Vector2d u, du;
    ArcModel(double d_m, double yaw) : d(d_m) {
        const double c = std::cos(yaw), s = std::sin(yaw), ch = std::cos(0.5 * yaw), sh = std::sin(0.5 * yaw);
        r << c, -s, s, c;
        dr << -s, -c, c, -s;
        u << ch, sh;
        du << -0.5 * sh, 0.5 * ch;
    }
};

ArcResidual arcResidual(const GroundPoint& a, const GroundPoint& b, const ArcModel& m, double rel_scale = 1.0) {
    // A common relative range error k of the pair (the terrain under it is not the plane)
    // moves both positions about the camera centre c: the residual then is (k - 1) v with
    // v = d u - (I - R) c, the camera's own displacement.
    ArcResidual out;
    out.r = a.p - m.r * b.p - m.d * m.u;
    out.j.col(0) = -m.u;
    out.j.col(1) = -m.dr * b.p - m.d * m.du;
    const Eigen::Vector2d v = m.d * m.u - (a.origin - m.r * b.origin);
    const double rel = rel_scale * std::max(a.rel_sigma, b.rel_sigma);
    out.w = (a.cov + m.r * b.cov * m.r.transpose() + (rel * rel) * v * v.transpose()).inverse();
    return out;
}

// The arc through one pair: Newton on yaw for "a - R(yaw) b along u(yaw / 2)", from yaw0.
bool arcFromPair(const GroundPoint& a, const GroundPoint& b, double yaw0, double& d, double& yaw) {
    yaw = yaw0;
    for (int it = 0; it < 6; ++it) {
        auto f = [&](double y) {
            const Eigen::Vector2d v = a.p - rotation2d(y) * b.p;
            return std::cos(0.5 * y) * v.y() - std::sin(0.5 * y) * v.x();
        };
        const double h = 1e-4, f0 = f(yaw), df = (f(yaw + h) - f(yaw - h)) / (2 * h);
        if (!(std::abs(df) > 1e-12)) return false;
        const double step = std::clamp(f0 / df, -0.2, 0.2);
        yaw -= step;
        if (std::abs(step) < 1e-9) break;
    }
    const Eigen::Vector2d v = a.p - rotation2d(yaw) * b.p;
    d = std::cos(0.5 * yaw) * v.x() + std::sin(0.5 * yaw) * v.y();
    return std::isfinite(d) && std::isfinite(yaw) && std::abs(yaw) < 0.6;
}

// The ground model's unknowns: x = (d, yaw, body pitch change, body roll change, terrain
// pitch tilt, terrain roll tilt, terrain curvature along x). Body 2 in body 1:
// R = Rz(yaw) Ry(pitch) Rx(roll), at the chord of the arc in yaw and pitch; the terrain is the plane n . X = 0, n = (-a, -b, 1)
// (z = a x + b y, through the previous body's origin), bent by c x^2 (kGroundCurve).
constexpr int kGroundUnknowns = 7;
using VectorG = Eigen::Matrix<double, kGroundUnknowns, 1>;
using MatrixG = Eigen::Matrix<double, kGroundUnknowns, kGroundUnknowns>;

struct GroundModel {
    Eigen::Matrix3d r;
    Eigen::Vector3d t, n;
    double c = 0.0;
    // tie: the curvature is the one the body's pitch change implies (kCurveFromPitch).
    GroundModel(const VectorG& x, bool tie) {
        const double cy = std::cos(x(1)), sy = std::sin(x(1)), cp = std::cos(x(2)), sp = std::sin(x(2));
        const double cr = std::cos(x(3)), sr = std::sin(x(3));
        r << cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
             sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
             -sp, cp * sr, cp * cr;
        const double ch = std::cos(0.5 * x(2));
        t << x(0) * std::cos(0.5 * x(1)) * ch, x(0) * std::sin(0.5 * x(1)) * ch, -x(0) * std::sin(0.5 * x(2));
        n << -x(4), -x(5), 1.0;
        // Over a crest the nose goes down (pitch change > 0 about y) and the ground falls away:
        // a surface of constant curvature whose tangent turns by the pitch change over d.
        c = tie ? -x(2) / (2.0 * std::max(x(0), 0.05)) : x(6);
    }
};

// The ray (c, u) on the surface n . X = curve x^2 (a plane when curve = 0); false when it
// does not descend to it in front.
bool onPlane(const Eigen::Vector3d& c, const Eigen::Vector3d& u, const Eigen::Vector3d& n, double curve,
             Eigen::Vector2d& out) {
    const double nu = n.dot(u);
    if (!(nu < -1e-6)) return false;
    double s = -n.dot(c) / nu;
    if (!(s > 0.0)) return false;
    for (int it = 0; it < 3 && curve != 0.0; ++it) {  // Newton along the ray from the plane's point
        const double x = c.x() + s * u.x();
        const double f = n.dot(c + s * u) - curve * x * x, df = nu - 2.0 * curve * x * u.x();
        if (!(df < -1e-6)) return false;
        s -= f / df;
    }
    if (!(s > 0.0) || !std::isfinite(s)) return false;
    out = (c + s * u).head<2>();
    return true;
}

// Previous frame's point minus the current one's, both on the model's terrain plane, in the
// previous body's (x, y): the arc residual's counterpart.
bool groundResidual(const GroundPoint& a, const GroundPoint& b, const GroundModel& m, Eigen::Vector2d& r) {
    Eigen::Vector2d xa, xb;
    const Eigen::Vector3d ca(a.origin.x(), a.origin.y(), a.height), cb(b.origin.x(), b.origin.y(), b.height);
    if (!onPlane(ca, a.ray, m.n, m.c, xa) || !onPlane(m.r * cb + m.t, m.r * b.ray, m.n, m.c, xb)) return false;
    // Brought back to the z = 0 plane's ranges, for which the covariances were made: in the
    // surface's own metres the solve favours a surface that shrinks the scene (every residual
    // shrinks with it; measured: -28 % distance). A range error grows as the range squared
    // along the ray and as the range across it: divided by k^2 and k, k = the surface's range
    // over the plane's.
    const Eigen::Vector2d ray = a.p - a.origin;
    const double rho0 = ray.norm(), rho = (xa - ca.head<2>()).norm();
    if (!(rho > 1e-6) || !(rho0 > 1e-6)) return false;
    const double k = rho / rho0;
    const Eigen::Vector2d e = ray / rho0, n(-e.y(), e.x()), d = xa - xb;
    r = (e.dot(d) / (k * k)) * e + (n.dot(d) / k) * n;
    return true;
}

// Gauss-Newton on the ground model's unknowns (those ground_dof frees; d and yaw always), from
// (d, yaw) and zero for the rest, inliers re-selected at each step. Forward-difference
// Jacobian: one model per free unknown and step, shared by all pairs. Returns the inliers used (0: failed).
int solveGround(std::span<const GroundPoint> a, std::span<const GroundPoint> b, const VisualOdometryParams& p,
                VectorG& x, MatrixG& h_out, double& chi2_out, std::span<uint8_t> inlier) {
    const int n = static_cast<int>(std::min(a.size(), b.size()));
    const double gate2 = p.inlier_sigma * p.inlier_sigma;
    const bool free[kGroundUnknowns] = {true, true, (p.ground_dof & kBodyPitch) != 0, (p.ground_dof & kBodyRoll) != 0,
                                        (p.ground_dof & kGroundPitch) != 0, (p.ground_dof & kGroundRoll) != 0,
                                        (p.ground_dof & kGroundCurve) != 0 && (p.ground_dof & kCurveFromPitch) == 0};
    VectorG prior_w = VectorG::Zero();
    const double tw = 1.0 / std::max(1e-6, p.body_turn_sigma_rad * p.body_turn_sigma_rad);
    const double gw = 1.0 / std::max(1e-6, p.ground_tilt_sigma_rad * p.ground_tilt_sigma_rad);
    const double cw = 1.0 / std::max(1e-9, p.ground_curve_sigma_per_m * p.ground_curve_sigma_per_m);
    prior_w << 0.0, 0.0, tw, tw, gw, gw, cw;
    constexpr double kStep = 1e-6;
    int used = 0;
    for (int iter = 0; iter <= p.ground_iterations; ++iter) {
        MatrixG h = MatrixG::Zero();
        VectorG g = VectorG::Zero();
        for (int j = 2; j < kGroundUnknowns; ++j) {
            h(j, j) = free[j] ? prior_w(j) : 1.0;
            g(j) = free[j] ? prior_w(j) * x(j) : 0.0;
        }
        const bool tie = (p.ground_dof & kCurveFromPitch) != 0;
        const GroundModel m0(x, tie);
        // The perturbed models; fixed unknowns get none.
        GroundModel mj[kGroundUnknowns] = {m0, m0, m0, m0, m0, m0, m0};
        for (int j = 0; j < kGroundUnknowns; ++j)
            if (free[j]) {
                VectorG xp = x;
                xp(j) += kStep;
                mj[j] = GroundModel(xp, tie);
            }
        const ArcModel arc(x(0), x(1));
        used = 0;
        double chi2 = 0.0;
        for (int k = 0; k < n; ++k) {
            const GroundPoint& pa = a[static_cast<size_t>(k)];
            const GroundPoint& pb = b[static_cast<size_t>(k)];
            Eigen::Vector2d r;
            bool in = groundResidual(pa, pb, m0, r);
            Eigen::Matrix2d w = Eigen::Matrix2d::Zero();
            double c2 = 0.0;
            if (in) {
                w = arcResidual(pa, pb, arc, p.ground_rel_scale).w;
                c2 = r.dot(w * r);
                in = c2 < gate2;
            }
            Eigen::Matrix<double, 2, kGroundUnknowns> jac = Eigen::Matrix<double, 2, kGroundUnknowns>::Zero();
            for (int j = 0; j < kGroundUnknowns && in; ++j) {
                if (!free[j]) continue;
                Eigen::Vector2d rp;
                if (!groundResidual(pa, pb, mj[j], rp)) in = false;
                else jac.col(j) = (rp - r) / kStep;
            }
            if (!inlier.empty() && static_cast<size_t>(k) < inlier.size()) inlier[static_cast<size_t>(k)] = in ? 1 : 0;
            if (!in) continue;
            h += jac.transpose() * w * jac;
            g += jac.transpose() * w * r;
            chi2 += c2;
            ++used;
        }
        if (used < p.min_inliers) return 0;
        h_out = h;
        chi2_out = chi2;
        if (iter == p.ground_iterations) break;
        const VectorG step = h.ldlt().solve(g);
        if (!step.allFinite()) return 0;
        x -= step;
    }
    return used;
}

}  // namespace

OdometryIncrement estimateIncrement(std::span<const GroundPoint> a, std::span<const GroundPoint> b,
                                    const VisualOdometryParams& p, double prior_d_m, double prior_yaw_rad,
                                    uint64_t& rng_state, std::span<uint8_t> inlier) {
    OdometryIncrement out;
    const int n = static_cast<int>(std::min(a.size(), b.size()));
    out.pairs = n;
    if (n < std::max(1, p.min_inliers)) return out;
    if (rng_state == 0) rng_state = 0x9e3779b97f4a7c15ull;
    const double gate2 = p.inlier_sigma * p.inlier_sigma;
    // 1-point RANSAC (MSAC score: truncated squared Mahalanobis residuals): each hypothesis
    // is the arc through one pair; every pair when there are few, else random ones.
    // The prior (the commanded motion) only bounds what is plausible: the tracks' slip is a few
    // per cent, so a consensus far from it (a static scene, a wrong set) is no fix.
    auto plausible = [&](double d, double yaw) {
        return std::abs(d - prior_d_m) <= p.prior_gate_frac * std::abs(prior_d_m) + p.prior_gate_m &&
               std::abs(std::remainder(yaw - prior_yaw_rad, 2.0 * std::numbers::pi)) <=
                   p.prior_gate_frac * std::abs(prior_yaw_rad) + p.prior_gate_yaw_rad;
    };
    const bool all = n <= p.ransac_iterations;
    const int hyps = all ? n : p.ransac_iterations;
    double best_score = std::numeric_limits<double>::infinity(), best_d = 0.0, best_yaw = 0.0;
    for (int it = 0; it < hyps; ++it) {
        const int i = all ? it : static_cast<int>(nextRandom(rng_state) % static_cast<uint64_t>(n));
        double d = 0.0, yaw = 0.0;
        if (!arcFromPair(a[static_cast<size_t>(i)], b[static_cast<size_t>(i)], prior_yaw_rad, d, yaw) ||
            !plausible(d, yaw))
            continue;
        double score = 0.0;
        const ArcModel model(d, yaw);
        for (int k = 0; k < n && score < best_score; ++k) {
            const ArcResidual e = arcResidual(a[static_cast<size_t>(k)], b[static_cast<size_t>(k)], model);
            score += std::min(gate2, e.r.dot(e.w * e.r));
        }
        if (score < best_score) {
            best_score = score;
            best_d = d;
            best_yaw = yaw;
        }
    }
    if (!std::isfinite(best_score)) return out;
    // Gauss-Newton on (d, yaw) over the inliers, re-selected at each step's estimate.
    Eigen::Vector2d x(best_d, best_yaw);
    Eigen::Matrix2d h = Eigen::Matrix2d::Zero();
    int used = 0;
    double chi2 = 0.0;
    for (int iter = 0; iter <= p.gauss_newton_iterations; ++iter) {
        h.setZero();
        Eigen::Vector2d g = Eigen::Vector2d::Zero();
        used = 0;
        chi2 = 0.0;
        const ArcModel model(x.x(), x.y());
        for (int k = 0; k < n; ++k) {
            const ArcResidual e = arcResidual(a[static_cast<size_t>(k)], b[static_cast<size_t>(k)], model);
            const double c2 = e.r.dot(e.w * e.r);
            const bool in = c2 < gate2;
            if (!inlier.empty() && static_cast<size_t>(k) < inlier.size()) inlier[static_cast<size_t>(k)] = in ? 1 : 0;
            if (!in) continue;
            h += e.j.transpose() * e.w * e.j;
            g += e.j.transpose() * e.w * e.r;
            chi2 += c2;
            ++used;
        }
        if (used < p.min_inliers) return out;
        if (iter == p.gauss_newton_iterations) break;
        x -= h.ldlt().solve(g);
    }
    Eigen::Matrix2d cov = h.inverse();
    // The ground model: the same pairs re-intersected with a tilted terrain plane, the body's
    // pitch / roll change free (ground_dof); only when the points carry their rays (a pair
    // whose rays do not descend to the plane, or are not finite, is no inlier).
    auto has_ray = [](const GroundPoint& g) { return !g.ray.isZero(); };
    const bool rays = std::any_of(a.begin(), a.begin() + n, has_ray) || std::any_of(b.begin(), b.begin() + n, has_ray);
    if (p.ground_dof != 0 && rays && cov.allFinite()) {
        VectorG xg = VectorG::Zero();
        xg.head<2>() = x;
        MatrixG hg;
        double chi2g = 0.0;
        const int ug = solveGround(a, b, p, xg, hg, chi2g, inlier);
        if (ug == 0 || !xg.allFinite()) return out;
        const MatrixG covg = hg.inverse();
        x = xg.head<2>();
        cov = covg.topLeftCorner<2, 2>();
        used = ug;
        chi2 = chi2g;
        out.dpitch_rad = xg(2);
        out.droll_rad = xg(3);
        out.ground_pitch = xg(4);
        out.ground_roll = xg(5);
        out.ground_curve = xg(6);
    }
    if (!cov.allFinite() || !x.allFinite() || !plausible(x.x(), x.y())) return out;
    // The pairs' errors are not all the assumed Gaussian (the terrain is not the plane): a
    // chi-square above its count widens the covariance.
    const double dof = std::max(1, 2 * used - 2);
    cov *= std::max(1.0, chi2 / dof);
    out.valid = true;
    const double ch = std::cos(0.5 * x.y()), sh = std::sin(0.5 * x.y());
    out.dx_m = x.x() * ch;
    out.dy_m = x.x() * sh;
    out.dyaw_rad = x.y();
    Eigen::Matrix<double, 3, 2> j;
    j << ch, -0.5 * x.x() * sh, sh, 0.5 * x.x() * ch, 0.0, 1.0;
    out.cov = j * cov * j.transpose();
    out.cov(1, 1) += p.lateral_sigma_m * p.lateral_sigma_m;  // side slip off the arc
    out.inliers = used;
    return out;
}

VisualOdometry::VisualOdometry(const VisualOdometryParams& params, const CameraModel& camera)
    : p_(params), camera_(camera), rng_(params.seed ? params.seed : 1) {
    const size_t cap = static_cast<size_t>(std::max(1, p_.capacity));
    prev_.resize(cap);
    cur_.resize(cap);
    best_of_cur_.resize(cap);
    best_d_prev_.resize(cap);
    pair_d_.resize(cap);
    pa_.resize(cap);
    pb_.resize(cap);
    inlier_.resize(cap);
}

const OdometryIncrement& VisualOdometry::update(std::span<const Observation> obs, double prior_dx_m,
                                                double prior_dyaw_rad) {
    return updateWithTruePoints(obs, {}, prior_dx_m, prior_dyaw_rad);
}

const OdometryIncrement& VisualOdometry::updateWithTruePoints(std::span<const Observation> obs,
                                                              std::span<const Eigen::Vector3f> body_points,
                                                              double prior_dx_m, double prior_dyaw_rad) {
    last_ = OdometryIncrement{};
    int n = 0;
    const size_t cap = cur_.size();
    for (size_t i = 0; i < obs.size(); ++i) {
        const Observation& o = obs[i];
        if (static_cast<size_t>(n) >= cap) break;
        Item& it = cur_[static_cast<size_t>(n)];
        if (!groundPoint(camera_, p_, o.u_px, o.v_px, it.g)) continue;
        if (!body_points.empty()) {
            if (i >= body_points.size() || !body_points[i].allFinite()) continue;
            it.g.p = body_points[i].head<2>().cast<double>();
            it.g.ray.setZero();  // a point known in 3-D: no ground model
        }
        it.d = o.descriptor;
        it.track = o.track_id;
        it.range = (it.g.p - camera_.t_body_m.head<2>()).norm();
        ++n;
    }
    if (have_prev_ && n > 0 && prev_n_ > 0) {
        // Where the prior puts each current point in the previous frame (chord of the arc).
        const Eigen::Matrix2d rp = rotation2d(prior_dyaw_rad);
        const Eigen::Vector2d tp(prior_dx_m * std::cos(0.5 * prior_dyaw_rad),
                                 prior_dx_m * std::sin(0.5 * prior_dyaw_rad));
        std::fill(best_d_prev_.begin(), best_d_prev_.begin() + prev_n_, 1 << 20);
        for (int k = 0; k < n; ++k) {
            const Item& c = cur_[static_cast<size_t>(k)];
            const Eigen::Vector2d pred = rp * c.g.p + tp;
            const double gate = p_.gate_m + p_.gate_range_frac * c.range;
            int best = -1, best_d = p_.max_descriptor_distance + 1;
            for (int j = 0; j < prev_n_; ++j) {
                const Item& q = prev_[static_cast<size_t>(j)];
                if (c.track != 0 && q.track == c.track) {  // the tracker's pairing
                    best = j;
                    best_d = -1;
                    break;
                }
                if ((q.g.p - pred).squaredNorm() > gate * gate) continue;
                const int d = hammingDistance(c.d, q.d);
                if (d < best_d) {
                    best_d = d;
                    best = j;
                }
            }
            best_of_cur_[static_cast<size_t>(k)] = best;
            if (best >= 0) best_d_prev_[static_cast<size_t>(best)] = std::min(best_d_prev_[static_cast<size_t>(best)], best_d);
            pair_d_[static_cast<size_t>(k)] = best_d;
        }
        int m = 0;
        for (int k = 0; k < n; ++k) {
            const int j = best_of_cur_[static_cast<size_t>(k)];
            if (j < 0) continue;
            // Unique: a previous point two current ones chose stays with the closer descriptor.
            if (pair_d_[static_cast<size_t>(k)] != best_d_prev_[static_cast<size_t>(j)]) continue;
            best_d_prev_[static_cast<size_t>(j)] = -(1 << 20);  // taken (ties: the first)
            best_of_cur_[static_cast<size_t>(m)] = k;
            pb_[static_cast<size_t>(m)] = cur_[static_cast<size_t>(k)].g;
            pa_[static_cast<size_t>(m)].p = prev_[static_cast<size_t>(j)].g.p;
            pa_[static_cast<size_t>(m)] = prev_[static_cast<size_t>(j)].g;
            ++m;
        }
        last_ = estimateIncrement(std::span<const GroundPoint>(pa_.data(), static_cast<size_t>(m)),
                                  std::span<const GroundPoint>(pb_.data(), static_cast<size_t>(m)), p_,
                                  prior_dx_m, prior_dyaw_rad, rng_, std::span<uint8_t>(inlier_.data(), static_cast<size_t>(m)));
    }
    std::swap(prev_, cur_);
    prev_n_ = n;
    have_prev_ = true;
    return last_;
}

}  // namespace snomote::slam
