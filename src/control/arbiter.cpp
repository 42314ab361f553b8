// DAMN arbiter: weighted vote combination, smoothing and peak interpolation (thesis 3.3).
#include <algorithm>
#include <cmath>
#include <limits>

#include "snomote/control/arbiter.h"

namespace snomote::control {

void Votes::reset(float v) {
    std::fill(value.begin(), value.end(), v);
    std::fill(veto.begin(), veto.end(), uint8_t{0});
}

bool Arbiter::init(int candidates, double max_yaw_rate_rps) {
    if (candidates < 3 || !(max_yaw_rate_rps > 0.0)) return false;
    n_ = candidates;
    max_ = max_yaw_rate_rps;
    step_ = 2.0 * max_ / (n_ - 1);
    const auto n = static_cast<size_t>(n_);
    for (Votes& v : votes_) {
        v.value.assign(n, 0.0f);
        v.veto.assign(n, 0);
    }
    combined_.assign(n, 0.0f);
    smoothed_.assign(n, 0.0f);
    vetoed_.assign(n, 0);
    behaviours_ = 0;
    weight_.fill(0.0);
    setSmoothing(0.0);
    return true;
}

int Arbiter::addBehaviour(double weight) {
    if (behaviours_ >= kMaxBehaviours) return -1;
    weight_[static_cast<size_t>(behaviours_)] = std::max(0.0, weight);
    return behaviours_++;
}

void Arbiter::setWeight(int id, double weight) {
    if (id >= 0 && id < behaviours_) weight_[static_cast<size_t>(id)] = std::max(0.0, weight);
}

void Arbiter::setSmoothing(double sigma_candidates) {
    kernel_.fill(0.0f);
    if (!(sigma_candidates > 0.0)) {
        kernelRadius_ = 0;
        kernel_[0] = 1.0f;
        return;
    }
    kernelRadius_ = std::min(kMaxKernelRadius, static_cast<int>(std::ceil(3.0 * sigma_candidates)));
    for (int k = -kernelRadius_; k <= kernelRadius_; ++k) {
        kernel_[static_cast<size_t>(k + kernelRadius_)] = static_cast<float>(
            std::exp(-0.5 * k * k / (sigma_candidates * sigma_candidates)));
    }
}

Decision Arbiter::arbitrate() {
    Decision d;
    double wsum = 0.0;
    for (int b = 0; b < behaviours_; ++b) wsum += weight_[static_cast<size_t>(b)];
    for (int i = 0; i < n_; ++i) {
        double c = 0.0;
        uint8_t veto = 0;
        for (int b = 0; b < behaviours_; ++b) {
            const Votes& v = votes_[static_cast<size_t>(b)];
            const double w = weight_[static_cast<size_t>(b)];
            // A behaviour with weight 0 is switched off entirely, its vetoes included.
            if (w <= 0.0) continue;
            c += w * static_cast<double>(v.value[static_cast<size_t>(i)]);
            veto |= v.veto[static_cast<size_t>(i)];
        }
        combined_[static_cast<size_t>(i)] = wsum > 0.0 ? static_cast<float>(c / wsum) : 0.0f;
        vetoed_[static_cast<size_t>(i)] = veto ? 1 : 0;
    }
    const float kNone = -std::numeric_limits<float>::infinity();
    int best = -1;
    for (int i = 0; i < n_; ++i) {
        if (vetoed_[static_cast<size_t>(i)]) {
            smoothed_[static_cast<size_t>(i)] = kNone;
            continue;
        }
        double s = 0.0;
        double k = 0.0;
        for (int j = -kernelRadius_; j <= kernelRadius_; ++j) {
            const int m = i + j;
            if (m < 0 || m >= n_ || vetoed_[static_cast<size_t>(m)]) continue;
            const auto kw = static_cast<double>(kernel_[static_cast<size_t>(j + kernelRadius_)]);
            s += kw * static_cast<double>(combined_[static_cast<size_t>(m)]);
            k += kw;
        }
        smoothed_[static_cast<size_t>(i)] = static_cast<float>(s / k);
        if (best < 0 || smoothed_[static_cast<size_t>(i)] > smoothed_[static_cast<size_t>(best)])
            best = i;
    }
    if (best < 0) {
        // Every candidate vetoed: report it, and rank them as if none were, so the caller can
        // still pick the least bad one.
        d.all_vetoed = true;
        for (int i = 0; i < n_; ++i) {
            smoothed_[static_cast<size_t>(i)] = combined_[static_cast<size_t>(i)];
            if (best < 0 || combined_[static_cast<size_t>(i)] > combined_[static_cast<size_t>(best)])
                best = i;
        }
        d.index = best;
        d.yaw_rate_rps = yawRate(best);
        d.vote = std::clamp(static_cast<double>(combined_[static_cast<size_t>(best)]), 0.0, 1.0);
        return d;
    }
    d.index = best;
    const auto s0 = static_cast<double>(smoothed_[static_cast<size_t>(best)]);
    double offset = 0.0;
    double peak = s0;
    if (best > 0 && best < n_ - 1 && !vetoed_[static_cast<size_t>(best - 1)] &&
        !vetoed_[static_cast<size_t>(best + 1)]) {
        const auto sm = static_cast<double>(smoothed_[static_cast<size_t>(best - 1)]);
        const auto sp = static_cast<double>(smoothed_[static_cast<size_t>(best + 1)]);
        const double curvature = sm - 2.0 * s0 + sp;
        if (curvature < 0.0) {
            offset = std::clamp(0.5 * (sm - sp) / curvature, -0.5, 0.5);
            peak = s0 - 0.25 * (sm - sp) * offset;
        }
    }
    d.yaw_rate_rps = std::clamp(yawRate(best) + offset * step_, -max_, max_);
    d.vote = std::clamp(peak, 0.0, 1.0);
    return d;
}

}  // namespace snomote::control
