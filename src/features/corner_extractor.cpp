#include "snomote/features/corner_extractor.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <functional>
#include <numeric>

#include "bucketing.h"

namespace snomote::features {

namespace {

constexpr int kTests = 256;  // descriptor bits: slam::Descriptor is 32 bytes
constexpr int kPatchRadius = 15;  // test points within a 31x31 patch, as ORB's
constexpr int kWindowRadius = 2;  // each test compares the sums of two 5x5 windows
static_assert(CornerExtractor::kBorderPx > kPatchRadius + kWindowRadius);
static_assert(kTests == 8 * std::tuple_size_v<slam::Descriptor>);

// The comparison pairs: an isotropic Gaussian around the corner (sigma = patch / 5, the
// BRIEF paper's best sampling, G II), clipped to the patch. Each test compares the sums of the
// 5x5 windows around its two points (as ORB's tests do), so single-pixel noise does not flip
// it; the sums come from an integral image at four lookups each. Drawn once from a fixed 64-bit LCG
// (Knuth's MMIX constants) with integer arithmetic only, so every build and platform gets the
// same pattern and descriptors stay comparable across recorded runs.
std::vector<int8_t> makePattern() {
    uint64_t state = 0x5eed5eed12345678ull;
    auto uniform = [&state]() {  // [0, 1)
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        return static_cast<double>(state >> 11) * (1.0 / 9007199254740992.0);
    };
    // Irwin-Hall: the sum of four uniforms, centred and scaled to unit variance.
    auto gaussian = [&uniform]() {
        return (uniform() + uniform() + uniform() + uniform() - 2.0) * std::sqrt(3.0);
    };
    const double sigma = (2.0 * kPatchRadius + 1.0) / 5.0;
    auto coordinate = [&]() {
        const long c = std::lround(gaussian() * sigma);
        return static_cast<int8_t>(std::clamp<long>(c, -kPatchRadius, kPatchRadius));
    };
    std::vector<int8_t> pattern;
    pattern.reserve(4 * kTests);
    while (pattern.size() < 4 * static_cast<size_t>(kTests)) {
        const int8_t ax = coordinate(), ay = coordinate(), bx = coordinate(), by = coordinate();
        if (ax == bx && ay == by) continue;  // a pixel compared with itself says nothing
        pattern.insert(pattern.end(), {ax, ay, bx, by});
    }
    return pattern;
}

// Offset of the vertex of the parabola through (-1, a), (0, b), (1, c) from 0, within half a
// pixel; 0 where b is not a strict maximum of the three (a plateau).
float peakOffset(float a, float b, float c) {
    const float curvature = a - 2.0f * b + c;
    if (!(curvature < 0.0f)) return 0.0f;
    return std::clamp(0.5f * (a - c) / curvature, -0.5f, 0.5f);
}

}  // namespace

CornerParams cornerParamsFromConfig(const core::Config& cfg) {
    CornerParams p;
    p.capacity = static_cast<int>(std::min(cfg.features.capacity, cfg.slam.max_observations));
    p.grid_cols = static_cast<int>(cfg.features.grid_cols);
    p.grid_rows = static_cast<int>(cfg.features.grid_rows);
    p.quality = cfg.features.quality;
    p.min_distance_px = cfg.features.min_distance_px;
    p.smoothing_sigma_px = cfg.features.smoothing_sigma_px;
    p.noise_gray = cfg.features.noise_gray;
    p.noise_false_alarm = cfg.features.noise_false_alarm;
    p.noise_from_frame = cfg.features.noise_from_frame;
    return p;
}

double noiseSigmaGray(const cv::Mat& image, const cv::Mat& mask) {
    if (image.type() != CV_8UC1 || image.rows < 3 || image.cols < 3) return 0.0;
    if (!mask.empty() && (mask.type() != CV_8UC1 || mask.size() != image.size())) return 0.0;
    constexpr int kMax = 16 * 255;  // |response| <= 16 * 255
    std::array<uint32_t, kMax + 1> hist{};
    uint64_t n = 0;
    for (int y = 1; y + 1 < image.rows; ++y) {
        const uint8_t* a = image.ptr<uint8_t>(y - 1);
        const uint8_t* b = image.ptr<uint8_t>(y);
        const uint8_t* c = image.ptr<uint8_t>(y + 1);
        const uint8_t* m = mask.empty() ? nullptr : mask.ptr<uint8_t>(y);
        for (int x = 1; x + 1 < image.cols; ++x) {
            if (m && !m[x]) continue;
            const int r = (a[x - 1] + a[x + 1] + c[x - 1] + c[x + 1]) - 2 * (a[x] + c[x] + b[x - 1] + b[x + 1]) + 4 * b[x];
            ++hist[static_cast<size_t>(std::abs(r))];
            ++n;
        }
    }
    if (n == 0) return 0.0;
    // Median with linear interpolation inside its bin (the responses are integers).
    const double half = 0.5 * static_cast<double>(n);
    double below = 0.0;
    for (int v = 0; v <= kMax; ++v) {
        const double here = hist[static_cast<size_t>(v)];
        if (below + here >= half) {
            const double med = here > 0 ? v - 0.5 + (half - below) / here : v;
            return std::max(0.0, med) / (6.0 * 0.6744897501960817);
        }
        below += here;
    }
    return 0.0;
}

CornerExtractor::CornerExtractor(const CornerParams& params, cv::Size frame_size)
    : p_(params), size_(frame_size) {
    p_.capacity = std::max(0, p_.capacity);
    p_.grid_cols = std::max(1, p_.grid_cols);
    p_.grid_rows = std::max(1, p_.grid_rows);
    p_.oversample = std::max(1, p_.oversample);
    const size_t w = static_cast<size_t>(std::max(0, size_.width));
    const size_t h = static_cast<size_t>(std::max(0, size_.height));
    response_.assign(w * h, 0.0f);
    products_.assign(3 * w, 0.0f);
    ring_.assign(9 * w, 0.0f);
    integral_.assign((w + 1) * (h + 1), 0);
    blocked_.assign(w * h, 0);
    // 3x3 local maxima are at least two pixels apart along each axis.
    candidates_.reserve((w / 2 + 1) * (h / 2 + 1));
    const size_t accepted = static_cast<size_t>(p_.capacity) * static_cast<size_t>(p_.oversample);
    accepted_.reserve(accepted);
    order_.resize(accepted);
    std::iota(order_.begin(), order_.end(), 0);
    taken_.assign(accepted, 0);
    kept_.reserve(static_cast<size_t>(p_.capacity));
    per_cell_.assign(static_cast<size_t>(p_.grid_cols * p_.grid_rows), 0);
    pattern_ = makePattern();
    if (p_.smoothing_sigma_px > 0.0) {
        // Taps out to 3 sigma in 8-bit fixed point; the centre takes the rounding remainder so
        // the sum is exactly 256 (a flat frame stays flat).
        const double sigma = p_.smoothing_sigma_px;
        const int radius = std::max(1, static_cast<int>(std::ceil(3.0 * sigma)));
        std::vector<double> g(static_cast<size_t>(2 * radius + 1));
        double sum = 0.0;
        for (int i = -radius; i <= radius; ++i)
            sum += g[static_cast<size_t>(i + radius)] = std::exp(-0.5 * i * i / (sigma * sigma));
        kernel_.resize(g.size());
        int total = 0;
        for (size_t i = 0; i < g.size(); ++i) {
            kernel_[i] = static_cast<uint32_t>(std::lround(256.0 * g[i] / sum));
            total += kernel_[i];
        }
        kernel_[static_cast<size_t>(radius)] = static_cast<uint32_t>(kernel_[static_cast<size_t>(radius)] + 256 - total);
        rows_.assign(w * h, 0);
        acc_.assign(w, 0);
        smoothed_.create(size_, CV_8UC1);
    }
    calibrateFloor();
}

void CornerExtractor::calibrateFloor() {
    const bool fixed = p_.noise_gray > 0.0;
    if ((!fixed && !p_.noise_from_frame) || !(p_.noise_false_alarm > 0.0) ||
        size_.width <= 2 * kBorderPx || size_.height <= 2 * kBorderPx)
        return;
    // A fixed sigma is calibrated at that sigma (the 8-bit rounding of the frame and of the
    // smoothed frame is then part of it); a measured one at 16 gray levels, where rounding is
    // negligible, and scaled by sigma^4.
    const double sigma = fixed && !p_.noise_from_frame ? p_.noise_gray : 16.0;
    const int w = size_.width, h = size_.height;
    cv::Mat noise(size_, CV_8UC1);
    uint64_t state = 0x0dd5eed5c0ffee11ull;
    auto uniform = [&state]() {  // (0, 1)
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        return (static_cast<double>(state >> 11) + 0.5) * (1.0 / 9007199254740992.0);
    };
    std::vector<float> maxima;
    long frames = 0;
    // Enough frames that at least 50 noise maxima lie above the quantile (at most 16).
    while (frames < 16 && (frames == 0 || p_.noise_false_alarm * static_cast<double>(maxima.size()) < 50.0)) {
        for (int y = 0; y < h; ++y) {
            uint8_t* row = noise.ptr<uint8_t>(y);
            for (int x = 0; x < w; ++x) {
                // Box-Muller.
                const double g = std::sqrt(-2.0 * std::log(uniform())) * std::cos(2.0 * 3.14159265358979323846 * uniform());
                row[x] = static_cast<uint8_t>(std::clamp(std::lround(128.0 + sigma * g), 0L, 255L));
            }
        }
        if (kernel_.empty()) {
            responses(noise, cv::Mat());
        } else {
            smooth(noise);
            responses(smoothed_, cv::Mat());
        }
        for (int y = kBorderPx; y < h - kBorderPx; ++y) {
            const float* r0 = response_.data() + static_cast<size_t>(y - 1) * static_cast<size_t>(w);
            const float* r1 = r0 + w;
            const float* r2 = r1 + w;
            for (int x = kBorderPx; x < w - kBorderPx; ++x) {
                const float v = r1[x];
                if (v <= 0.0f || v < r0[x - 1] || v < r0[x] || v < r0[x + 1] || v < r1[x - 1] ||
                    v < r1[x + 1] || v < r2[x - 1] || v < r2[x] || v < r2[x + 1])
                    continue;
                maxima.push_back(v);
            }
        }
        ++frames;
    }
    if (maxima.empty()) return;
    const size_t q = std::min(maxima.size() - 1,
                              static_cast<size_t>(p_.noise_false_alarm * static_cast<double>(maxima.size())));
    std::nth_element(maxima.begin(), maxima.begin() + static_cast<long>(q), maxima.end(), std::greater<float>());
    unit_floor_ = static_cast<double>(maxima[q]) / (sigma * sigma * sigma * sigma);
    noise_maxima_per_px_ = static_cast<double>(maxima.size()) /
                           (static_cast<double>(frames) * (w - 2 * kBorderPx) * (h - 2 * kBorderPx));
}

void CornerExtractor::smooth(const cv::Mat& image) {
    const int w = size_.width, h = size_.height;
    const int radius = static_cast<int>(kernel_.size() / 2);
    const uint32_t* k = kernel_.data() + radius;  // symmetric: k[0 .. radius]
    uint32_t* acc = acc_.data();
    // Horizontal pass into 16 bits (255 x 256 fits), edges replicated. Tap-outer loops over
    // whole rows, so the compiler can vectorise them.
    for (int y = 0; y < h; ++y) {
        const uint8_t* src = image.ptr<uint8_t>(y);
        uint16_t* dst = rows_.data() + static_cast<size_t>(y) * static_cast<size_t>(w);
        for (int x = 0; x < w; ++x) acc[x] = k[0] * src[x];
        for (int i = 1; i <= radius; ++i) {
            const uint32_t ki = k[i];
            for (int x = 0; x < i; ++x) acc[x] += ki * (src[0] + src[x + i]);
            for (int x = i; x < w - i; ++x) acc[x] += ki * (static_cast<uint32_t>(src[x - i]) + src[x + i]);
            for (int x = std::max(i, w - i); x < w; ++x) acc[x] += ki * (src[x - i] + src[w - 1]);
        }
        for (int x = 0; x < w; ++x) dst[x] = static_cast<uint16_t>(acc[x]);
    }
    // Vertical pass, rounded back to 8 bits.
    const size_t stride = static_cast<size_t>(w);
    auto row = [&](int y) { return rows_.data() + static_cast<size_t>(std::clamp(y, 0, h - 1)) * stride; };
    for (int y = 0; y < h; ++y) {
        const uint16_t* mid = row(y);
        for (int x = 0; x < w; ++x) acc[x] = k[0] * mid[x];
        for (int i = 1; i <= radius; ++i) {
            const uint16_t* up = row(y - i);
            const uint16_t* down = row(y + i);
            const uint32_t ki = k[i];
            for (int x = 0; x < w; ++x) acc[x] += ki * (static_cast<uint32_t>(up[x]) + down[x]);
        }
        uint8_t* dst = smoothed_.ptr<uint8_t>(y);
        for (int x = 0; x < w; ++x) dst[x] = static_cast<uint8_t>((acc[x] + 32768u) >> 16);
    }
}

void CornerExtractor::responses(const cv::Mat& image, const cv::Mat& mask) {
    const int w = size_.width, h = size_.height;
    const float k = static_cast<float>(p_.harris_k);
    float* gxx = products_.data();
    float* gyy = gxx + w;
    float* gxy = gyy + w;
    for (int y = 1; y + 1 < h; ++y) {
        const uint8_t* up = image.ptr<uint8_t>(y - 1);
        const uint8_t* mid = image.ptr<uint8_t>(y);
        const uint8_t* down = image.ptr<uint8_t>(y + 1);
        // 3x3 Sobel, then the structure tensor's products.
        for (int x = 1; x + 1 < w; ++x) {
            const int gx = (up[x + 1] + 2 * mid[x + 1] + down[x + 1]) - (up[x - 1] + 2 * mid[x - 1] + down[x - 1]);
            const int gy = (down[x - 1] + 2 * down[x] + down[x + 1]) - (up[x - 1] + 2 * up[x] + up[x + 1]);
            gxx[x] = static_cast<float>(gx * gx);
            gyy[x] = static_cast<float>(gy * gy);
            gxy[x] = static_cast<float>(gx * gy);
        }
        // Horizontal block sums of this row into its ring slot.
        float* slot = ring_.data() + static_cast<size_t>(y % 3) * 3 * static_cast<size_t>(w);
        for (int c = 0; c < 3; ++c) {
            const float* src = products_.data() + static_cast<size_t>(c) * static_cast<size_t>(w);
            float* dst = slot + static_cast<size_t>(c) * static_cast<size_t>(w);
            for (int x = 2; x + 2 < w; ++x) dst[x] = src[x - 1] + src[x] + src[x + 1];
        }
        // Row y - 1 has its three block rows now: its Harris response.
        const int yc = y - 1;
        if (yc < 2) continue;
        const float* r0 = ring_.data() + static_cast<size_t>((yc - 1) % 3) * 3 * static_cast<size_t>(w);
        const float* r1 = ring_.data() + static_cast<size_t>(yc % 3) * 3 * static_cast<size_t>(w);
        const float* r2 = ring_.data() + static_cast<size_t>((yc + 1) % 3) * 3 * static_cast<size_t>(w);
        float* out = response_.data() + static_cast<size_t>(yc) * static_cast<size_t>(w);
        const size_t yy = static_cast<size_t>(w), xy = 2 * static_cast<size_t>(w);
        for (int x = 2; x + 2 < w; ++x) {
            const float a = r0[x] + r1[x] + r2[x];
            const float b = r0[yy + x] + r1[yy + x] + r2[yy + x];
            const float c = r0[xy + x] + r1[xy + x] + r2[xy + x];
            out[x] = a * b - c * c - k * (a + b) * (a + b);
        }
    }
    // The best response where corners may be kept (the threshold is relative to it).
    max_response_ = 0.0f;
    for (int y = kBorderPx; y < h - kBorderPx; ++y) {
        const float* r = response_.data() + static_cast<size_t>(y) * static_cast<size_t>(w);
        const uint8_t* m = mask.empty() ? nullptr : mask.ptr<uint8_t>(y);
        for (int x = kBorderPx; x < w - kBorderPx; ++x)
            if ((!m || m[x]) && r[x] > max_response_) max_response_ = r[x];
    }
}

void CornerExtractor::integrate(const cv::Mat& image) {
    const size_t w = static_cast<size_t>(size_.width), h = static_cast<size_t>(size_.height);
    const size_t stride = w + 1;
    // Row 0 and column 0 stay zero (set by the constructor).
    for (size_t y = 0; y < h; ++y) {
        const uint8_t* src = image.ptr<uint8_t>(static_cast<int>(y));
        const uint32_t* above = integral_.data() + y * stride;
        uint32_t* row = integral_.data() + (y + 1) * stride;
        uint32_t run = 0;
        for (size_t x = 0; x < w; ++x) {
            run += src[x];
            row[x + 1] = above[x + 1] + run;
        }
    }
}

void CornerExtractor::describe(int x, int y, slam::Descriptor& d) const {
    const int stride = size_.width + 1;
    // Sum of the 5x5 window centred (dx, dy) from the corner.
    const uint32_t* origin = integral_.data() + static_cast<ptrdiff_t>(y) * stride + x;
    const int top = -kWindowRadius * stride - kWindowRadius;
    const int bottom = (kWindowRadius + 1) * stride - kWindowRadius;
    const int span = 2 * kWindowRadius + 1;
    auto window = [&](int dx, int dy) {
        const uint32_t* c = origin + dy * stride + dx;
        return c[bottom + span] - c[bottom] - c[top + span] + c[top];
    };
    d.fill(0);
    for (int i = 0; i < kTests; ++i) {
        const int8_t* t = pattern_.data() + 4 * i;
        if (window(t[0], t[1]) < window(t[2], t[3]))
            d[static_cast<size_t>(i / 8)] |= static_cast<uint8_t>(1u << (i % 8));
    }
}

size_t CornerExtractor::extract(const cv::Mat& image, const cv::Mat& mask,
                                std::span<slam::Observation> out) {
    candidates_.clear();
    accepted_.clear();
    kept_.clear();
    overflowed_ = false;
    const int w = size_.width, h = size_.height;
    if (image.type() != CV_8UC1 || image.size() != size_ || w <= 2 * kBorderPx ||
        h <= 2 * kBorderPx)
        return 0;
    if (!mask.empty() && (mask.type() != CV_8UC1 || mask.size() != size_)) return 0;
    const size_t cap = std::min(static_cast<size_t>(p_.capacity), out.size());
    if (cap == 0) return 0;

    if (kernel_.empty()) {
        responses(image, mask);
    } else {
        smooth(image);
        responses(smoothed_, mask);
    }
    if (!(max_response_ > 0.0f)) return 0;
    noise_ = p_.noise_from_frame ? noiseSigmaGray(image, mask) : p_.noise_gray;
    floor_ = static_cast<float>(unit_floor_ * noise_ * noise_ * noise_ * noise_);
    const float threshold = std::max(static_cast<float>(p_.quality) * max_response_, floor_);
    // 3x3 local maxima above the threshold (ties kept, as OpenCV's dilate-and-compare does).
    for (int y = kBorderPx; y < h - kBorderPx; ++y) {
        const float* r0 = response_.data() + static_cast<size_t>(y - 1) * static_cast<size_t>(w);
        const float* r1 = r0 + w;
        const float* r2 = r1 + w;
        const uint8_t* m = mask.empty() ? nullptr : mask.ptr<uint8_t>(y);
        for (int x = kBorderPx; x < w - kBorderPx; ++x) {
            const float v = r1[x];
            if (v <= threshold || (m && !m[x])) continue;
            if (v < r0[x - 1] || v < r0[x] || v < r0[x + 1] || v < r1[x - 1] || v < r1[x + 1] ||
                v < r2[x - 1] || v < r2[x] || v < r2[x + 1])
                continue;
            if (candidates_.size() == candidates_.capacity()) {
                overflowed_ = true;
                continue;
            }
            candidates_.push_back({v, x, y});
        }
    }
    std::sort(candidates_.begin(), candidates_.end(), [](const Candidate& a, const Candidate& b) {
        if (a.response != b.response) return a.response > b.response;
        return a.y != b.y ? a.y < b.y : a.x < b.x;
    });
    // Minimum distance, strongest first: a kept corner blocks the disc around it.
    std::fill(blocked_.begin(), blocked_.end(), 0);
    const double md = p_.min_distance_px;
    const int reach = md > 0.0 ? static_cast<int>(std::ceil(md)) : 0;
    const double md2 = md * md;
    for (const Candidate& c : candidates_) {
        if (accepted_.size() == accepted_.capacity()) break;
        uint8_t& here = blocked_[static_cast<size_t>(c.y) * static_cast<size_t>(w) + static_cast<size_t>(c.x)];
        if (here) continue;
        accepted_.push_back(c);
        for (int dy = -reach; dy <= reach; ++dy) {
            const int yy = c.y + dy;
            if (yy < 0 || yy >= h) continue;
            for (int dx = -reach; dx <= reach; ++dx) {
                const int xx = c.x + dx;
                if (xx < 0 || xx >= w || dx * dx + dy * dy >= md2) continue;
                blocked_[static_cast<size_t>(yy) * static_cast<size_t>(w) + static_cast<size_t>(xx)] = 1;
            }
        }
        here = 1;
    }
    detail::bucketStrongest(
        std::span<const int>(order_.data(), accepted_.size()),
        [this](int i) {
            const Candidate& c = accepted_[static_cast<size_t>(i)];
            return cv::Point2f(static_cast<float>(c.x), static_cast<float>(c.y));
        },
        size_, p_.grid_cols, p_.grid_rows, cap, per_cell_, taken_, kept_);
    if (kept_.empty()) return 0;

    integrate(image);
    for (size_t i = 0; i < kept_.size(); ++i) {
        const Candidate& c = accepted_[static_cast<size_t>(kept_[i])];
        // Sub-pixel position: the vertex of a parabola through the response and its two
        // neighbours along each axis (the RANSAC inlier test is 1 px; whole pixels spend half
        // of it on quantisation).
        const float* r = response_.data() + static_cast<size_t>(c.y) * static_cast<size_t>(w) +
                         static_cast<size_t>(c.x);
        out[i].u_px = static_cast<float>(c.x) + peakOffset(r[-1], r[0], r[1]);
        out[i].v_px = static_cast<float>(c.y) + peakOffset(r[-w], r[0], r[w]);
        describe(c.x, c.y, out[i].descriptor);
    }
    return kept_.size();
}

}  // namespace snomote::features
