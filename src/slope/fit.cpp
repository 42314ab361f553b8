// Least-squares line fit, used to calibrate and to evaluate the slope estimates.
#include <algorithm>
#include <cmath>

#include "snomote/slope/slope_map.h"

namespace snomote::slope {

LinearFit fitLine(const std::vector<double>& x, const std::vector<double>& y) {
    LinearFit f;
    const size_t n = std::min(x.size(), y.size());
    f.n = static_cast<int64_t>(n);
    if (n < 2) return f;
    double mx = 0.0, my = 0.0;
    for (size_t i = 0; i < n; ++i) {
        mx += x[i];
        my += y[i];
    }
    mx /= static_cast<double>(n);
    my /= static_cast<double>(n);
    double sxx = 0.0, syy = 0.0, sxy = 0.0;
    for (size_t i = 0; i < n; ++i) {
        const double dx = x[i] - mx;
        const double dy = y[i] - my;
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    if (sxx <= 0.0) return f;
    f.slope = sxy / sxx;
    f.intercept = my - f.slope * mx;
    f.r = syy > 0.0 ? sxy / std::sqrt(sxx * syy) : 0.0;
    return f;
}

}  // namespace snomote::slope
