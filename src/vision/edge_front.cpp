#include "edge_front.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace snomote::vision::detail {

// ---------------------------------------------------------------- area reduction

void AreaReducer::makeTaps(int n_src, int n_dst, std::vector<Tap>& taps, std::vector<int>& begin) {
    const double s = static_cast<double>(n_src) / n_dst;
    taps.clear();
    begin.assign(static_cast<size_t>(n_dst) + 1, 0);
    for (int i = 0; i < n_dst; ++i) {
        begin[static_cast<size_t>(i)] = static_cast<int>(taps.size());
        const double a = i * s;
        const double b = std::min(static_cast<double>(n_src), (i + 1) * s);
        for (int j = static_cast<int>(std::floor(a)); j < n_src && j < b; ++j) {
            const double overlap = std::min(b, j + 1.0) - std::max(a, static_cast<double>(j));
            if (overlap > 1e-9) taps.push_back({j, static_cast<float>(overlap / s)});
        }
    }
    begin[static_cast<size_t>(n_dst)] = static_cast<int>(taps.size());
}

AreaReducer::AreaReducer(cv::Size src, cv::Size dst) : src_(src), dst_(dst) {
    makeTaps(src.width, dst.width, xtaps_, xbegin_);
    makeTaps(src.height, dst.height, ytaps_, ybegin_);
    hrows_.create(src.height, dst.width, CV_32F);
    acc_.assign(static_cast<size_t>(dst.width), 0.0F);
}

bool AreaReducer::apply(const cv::Mat& src, cv::Mat& dst) {
    if (src.type() != CV_8UC1 || src.size() != src_ || dst.type() != CV_8UC1 ||
        dst.size() != dst_)
        return false;
    if (src_.width == 2 * dst_.width && src_.height == 2 * dst_.height) {
        // The rover's case (640x480 to 320x240): the rounded mean of each 2x2 block.
        for (int y = 0; y < dst_.height; ++y) {
            const uint8_t* a = src.ptr<uint8_t>(2 * y);
            const uint8_t* b = src.ptr<uint8_t>(2 * y + 1);
            uint8_t* d = dst.ptr<uint8_t>(y);
            for (int x = 0; x < dst_.width; ++x)
                d[x] = static_cast<uint8_t>((a[2 * x] + a[2 * x + 1] + b[2 * x] + b[2 * x + 1] + 2) >> 2);
        }
        return true;
    }
    const Tap* xt = xtaps_.data();
    const int* xb = xbegin_.data();
    for (int y = 0; y < src_.height; ++y) {
        const uint8_t* s = src.ptr<uint8_t>(y);
        float* h = hrows_.ptr<float>(y);
        for (int x = 0; x < dst_.width; ++x) {
            float v = 0.0F;
            for (int k = xb[x]; k < xb[x + 1]; ++k) v += xt[k].weight * s[xt[k].index];
            h[x] = v;
        }
    }
    float* acc = acc_.data();
    for (int y = 0; y < dst_.height; ++y) {
        std::fill(acc, acc + dst_.width, 0.0F);
        for (int k = ybegin_[static_cast<size_t>(y)]; k < ybegin_[static_cast<size_t>(y) + 1]; ++k) {
            const Tap& t = ytaps_[static_cast<size_t>(k)];
            const float* h = hrows_.ptr<float>(t.index);
            for (int x = 0; x < dst_.width; ++x) acc[x] += t.weight * h[x];
        }
        uint8_t* d = dst.ptr<uint8_t>(y);
        for (int x = 0; x < dst_.width; ++x)
            d[x] = static_cast<uint8_t>(std::clamp(acc[x] + 0.5F, 0.0F, 255.0F));
    }
    return true;
}

// ---------------------------------------------------------------- Gaussian smoothing

GaussianSmoother::GaussianSmoother(cv::Size size, double sigma_px) : size_(size) {
    // cv::GaussianBlur's choice for 8-bit images: three sigmas either side.
    int n = static_cast<int>(std::lround(sigma_px * 3.0 * 2.0 + 1.0)) | 1;
    n = std::max(1, std::min(n, 2 * (std::min(size.width, size.height) - 1) - 1));
    n |= 1;
    std::vector<double> k(static_cast<size_t>(n));
    double sum = 0.0;
    for (int i = 0; i < n; ++i) {
        const double d = i - (n - 1) / 2.0;
        k[static_cast<size_t>(i)] = std::exp(-d * d / (2.0 * sigma_px * sigma_px));
        sum += k[static_cast<size_t>(i)];
    }
    kernel_.resize(static_cast<size_t>(n));
    int total = 0;
    for (int i = 0; i < n; ++i) {
        kernel_[static_cast<size_t>(i)] =
            static_cast<uint16_t>(std::lround(256.0 * k[static_cast<size_t>(i)] / sum));
        total += kernel_[static_cast<size_t>(i)];
    }
    kernel_[static_cast<size_t>(n / 2)] =
        static_cast<uint16_t>(kernel_[static_cast<size_t>(n / 2)] + (256 - total));
    padded_.assign(static_cast<size_t>(size.width + n), 0);
    acc_.assign(static_cast<size_t>(size.width), 0);
    hpass_.create(size, CV_16U);
}

namespace {
// Reflect-101 index into [0, n): -1 -> 1, n -> n - 2.
int reflect101(int i, int n) {
    if (n == 1) return 0;
    while (i < 0 || i >= n) i = i < 0 ? -i : 2 * n - 2 - i;
    return i;
}
}  // namespace

bool GaussianSmoother::apply(const cv::Mat& src, cv::Mat& dst) {
    if (src.type() != CV_8UC1 || src.size() != size_ || dst.type() != CV_8UC1 ||
        dst.size() != size_ || src.data == dst.data)
        return false;
    const int n = static_cast<int>(kernel_.size());
    const int r = n / 2;
    const int w = size_.width;
    const int h = size_.height;
    const uint16_t* k = kernel_.data();
    uint8_t* pad = padded_.data();
    for (int y = 0; y < h; ++y) {
        const uint8_t* s = src.ptr<uint8_t>(y);
        std::copy(s, s + w, pad + r);
        for (int i = 1; i <= r; ++i) {
            pad[r - i] = s[reflect101(-i, w)];
            pad[r + w - 1 + i] = s[reflect101(w - 1 + i, w)];
        }
        // Tap-outer loops over contiguous rows, so the compiler vectorises them; the sum
        // stays below 255 * 256 and fits 16 bits.
        uint16_t* o = hpass_.ptr<uint16_t>(y);
        std::fill(o, o + w, static_cast<uint16_t>(0));
        for (int j = 0; j < n; ++j) {
            const uint16_t kj = k[j];
            const uint8_t* pj = pad + j;
            for (int x = 0; x < w; ++x) o[x] = static_cast<uint16_t>(o[x] + kj * pj[x]);
        }
    }
    uint32_t* acc = acc_.data();
    for (int y = 0; y < h; ++y) {
        std::fill(acc, acc + w, 1U << 15);
        for (int j = 0; j < n; ++j) {
            const uint32_t kj = k[j];
            const uint16_t* row = hpass_.ptr<uint16_t>(reflect101(y - r + j, h));
            for (int x = 0; x < w; ++x) acc[x] += kj * row[x];
        }
        uint8_t* d = dst.ptr<uint8_t>(y);
        for (int x = 0; x < w; ++x) d[x] = static_cast<uint8_t>(std::min<uint32_t>(255U, acc[x] >> 16));
    }
    return true;
}

// ---------------------------------------------------------------- Canny

CannyDetector::CannyDetector(cv::Size size)
    : size_(size),
      mag_(size.height + 2, size.width + 2, CV_32S, cv::Scalar(0)),
      gx_(size, CV_16S),
      gy_(size, CV_16S),
      state_(size.height + 2, size.width + 2, CV_8U, cv::Scalar(0)) {
    stack_.reserve(static_cast<size_t>(size.area()));
}

bool CannyDetector::apply(const cv::Mat& src, cv::Mat& edges, double low, double high) {
    if (src.type() != CV_8UC1 || src.size() != size_ || edges.type() != CV_8UC1 ||
        edges.size() != size_ || size_.width < 2 || size_.height < 2)
        return false;
    if (low > high) std::swap(low, high);
    const int lo = static_cast<int>(std::floor(low));
    const int hi = static_cast<int>(std::floor(high));
    const int w = size_.width;
    const int h = size_.height;
    // 3x3 Sobel with replicated borders (as cv::Canny) and the L1 magnitude.
    for (int y = 0; y < h; ++y) {
        const uint8_t* p = src.ptr<uint8_t>(std::max(0, y - 1));
        const uint8_t* c = src.ptr<uint8_t>(y);
        const uint8_t* q = src.ptr<uint8_t>(std::min(h - 1, y + 1));
        int16_t* dx = gx_.ptr<int16_t>(y);
        int16_t* dy = gy_.ptr<int16_t>(y);
        int32_t* m = mag_.ptr<int32_t>(y + 1) + 1;
        auto at = [&](int x, int l, int r) {
            const int gx = (p[r] + 2 * c[r] + q[r]) - (p[l] + 2 * c[l] + q[l]);
            const int gy = (q[l] + 2 * q[x] + q[r]) - (p[l] + 2 * p[x] + p[r]);
            dx[x] = static_cast<int16_t>(gx);
            dy[x] = static_cast<int16_t>(gy);
            m[x] = std::abs(gx) + std::abs(gy);
        };
        at(0, 0, 1);
        for (int x = 1; x < w - 1; ++x) at(x, x - 1, x + 1);  // branch-free, vectorised
        at(w - 1, w - 2, w - 1);
    }
    // Non-maximum suppression (cv::Canny's direction test: tan 22.5 deg in 15-bit fixed point).
    constexpr int kShift = 15;
    constexpr int kTg22 = static_cast<int>(0.4142135623730950488 * (1 << kShift) + 0.5);
    const auto mstep = static_cast<std::ptrdiff_t>(mag_.step1());
    const auto sstep = static_cast<std::ptrdiff_t>(state_.step1());
    stack_.clear();
    for (int y = 0; y < h; ++y) {
        const int16_t* dx = gx_.ptr<int16_t>(y);
        const int16_t* dy = gy_.ptr<int16_t>(y);
        const int32_t* m = mag_.ptr<int32_t>(y + 1) + 1;
        uint8_t* st = state_.ptr<uint8_t>(y + 1) + 1;
        for (int x = 0; x < w; ++x) {
            st[x] = 0;
            const int v = m[x];
            if (v <= lo) continue;
            const int xs = dx[x];
            const int ys = dy[x];
            const int ax = std::abs(xs);
            const int ay = std::abs(ys) << kShift;
            const int tg22x = ax * kTg22;
            bool is_max = false;
            if (ay < tg22x) {
                is_max = v > m[x - 1] && v >= m[x + 1];
            } else {
                const int tg67x = tg22x + (ax << (kShift + 1));
                if (ay > tg67x) {
                    is_max = v > m[x - mstep] && v >= m[x + mstep];
                } else {
                    const int s = (xs ^ ys) < 0 ? -1 : 1;
                    is_max = v > m[x - mstep - s] && v > m[x + mstep + s];
                }
            }
            if (!is_max) continue;
            if (v > hi) {
                st[x] = 2;
                stack_.push_back(static_cast<int32_t>((y + 1) * sstep + x + 1));
            } else {
                st[x] = 1;
            }
        }
    }
    // Hysteresis: weak maxima 8-connected to an edge become edges. Each pixel enters the stack
    // at most once (when it turns 2), so the reserved capacity (the image area) suffices.
    uint8_t* base = state_.ptr<uint8_t>(0);
    const std::ptrdiff_t nb[8] = {-sstep - 1, -sstep, -sstep + 1, -1, 1, sstep - 1, sstep, sstep + 1};
    while (!stack_.empty()) {
        const std::ptrdiff_t o = stack_.back();
        stack_.pop_back();
        for (const std::ptrdiff_t d : nb) {
            uint8_t& s = base[o + d];
            if (s == 1) {
                s = 2;
                stack_.push_back(static_cast<int32_t>(o + d));
            }
        }
    }
    for (int y = 0; y < h; ++y) {
        const uint8_t* st = state_.ptr<uint8_t>(y + 1) + 1;
        uint8_t* e = edges.ptr<uint8_t>(y);
        for (int x = 0; x < w; ++x) e[x] = st[x] == 2 ? 255 : 0;
    }
    return true;
}

}  // namespace snomote::vision::detail
