#include "snomote/slam/resample.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace snomote::slam {

double normaliseLogWeights(std::span<double> log_w, std::span<double> w) {
    const size_t n = log_w.size();
    if (n == 0) return 0.0;
    double best = -std::numeric_limits<double>::infinity();
    for (double l : log_w)
        if (std::isfinite(l)) best = std::max(best, l);
    if (!std::isfinite(best)) {
        for (size_t i = 0; i < n; ++i) {
            log_w[i] = 0.0;
            w[i] = 1.0 / static_cast<double>(n);
        }
        return static_cast<double>(n);
    }
    double sum = 0.0;
    for (size_t i = 0; i < n; ++i) {
        if (std::isfinite(log_w[i])) {
            log_w[i] -= best;
            w[i] = std::exp(log_w[i]);
        } else {
            log_w[i] = -std::numeric_limits<double>::infinity();
            w[i] = 0.0;
        }
        sum += w[i];
    }
    double sum2 = 0.0;
    for (size_t i = 0; i < n; ++i) {
        w[i] /= sum;
        sum2 += w[i] * w[i];
    }
    return 1.0 / sum2;
}

void systematicResample(std::span<const double> w, double u0, std::span<uint32_t> ancestors) {
    const size_t n = ancestors.size();
    if (n == 0 || w.empty()) return;
    const double step = 1.0 / static_cast<double>(n);
    double cumulative = w[0];
    size_t i = 0;
    for (size_t j = 0; j < n; ++j) {
        const double u = (static_cast<double>(j) + u0) * step;
        // The last index absorbs rounding in the cumulative sum.
        while (u > cumulative && i + 1 < w.size()) cumulative += w[++i];
        ancestors[j] = static_cast<uint32_t>(i);
    }
}

int addLogLikelihoods(std::span<double> log_w, std::span<const double> inc, double max_drop) {
    double best = -std::numeric_limits<double>::infinity();
    for (double l : inc)
        if (std::isfinite(l)) best = std::max(best, l);
    if (!std::isfinite(best)) return -1;
    const double floor = best - max_drop;
    int raised = 0;
    for (size_t i = 0; i < log_w.size(); ++i) {
        double l = inc[i];
        if (!std::isfinite(l) || l < floor) {
            l = floor;
            ++raised;
        }
        // Subtracting the best keeps the weights near 0 however many updates accumulate.
        log_w[i] += l - best;
    }
    return raised;
}

}  // namespace snomote::slam
