#include "snomote/vision/baselines.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace snomote::vision {

bool histogramPeakBounds(const Histogram& hist, double peak_frac, int& lo, int& hi) {
    std::array<double, 256> smooth{};
    double total = 0.0;
    for (int i = 0; i < 256; ++i) {
        double s = 0.0;
        for (int k = std::max(0, i - 2); k <= std::min(255, i + 2); ++k)
            s += hist[static_cast<size_t>(k)];
        smooth[static_cast<size_t>(i)] = s;
        total += hist[static_cast<size_t>(i)];
    }
    if (total <= 0.0) return false;
    const auto peak =
        static_cast<int>(std::max_element(smooth.begin(), smooth.end()) - smooth.begin());
    const double floor = peak_frac * smooth[static_cast<size_t>(peak)];
    lo = peak;
    hi = peak;
    while (lo > 0 && smooth[static_cast<size_t>(lo - 1)] >= floor) --lo;
    while (hi < 255 && smooth[static_cast<size_t>(hi + 1)] >= floor) ++hi;
    return true;
}

GroundBaselines::GroundBaselines(const BaselineParams& params, cv::Size frame_size)
    : params_(params), size_(frame_size) {
    seed_.top_row = static_cast<int>(std::lround(params.seed_top_frac * frame_size.height));
    seed_.bottom_row =
        std::min(frame_size.height - 1,
                 static_cast<int>(std::lround(params.seed_bottom_frac * frame_size.height)));
    seed_.centre_x = 0.5 * (frame_size.width - 1);
    seed_.top_half_width = 0.5 * params.seed_top_width_frac * frame_size.width;
    seed_.bottom_half_width = 0.5 * params.seed_bottom_width_frac * frame_size.width;
    mask_ = cv::Mat(frame_size, CV_8UC1, cv::Scalar(0));
    gx_.create(frame_size, CV_16S);
    gy_.create(frame_size, CV_16S);
    grad_.create(frame_size, CV_32S);
    queue_.reserve(static_cast<size_t>(frame_size.area()));
}

bool GroundBaselines::check(const cv::Mat& gray) const {
    return gray.type() == CV_8UC1 && gray.size() == size_;
}

bool GroundBaselines::aht(const cv::Mat& gray) {
    if (!check(gray)) return false;
    Histogram hist;
    hist.fill(0);
    for (int y = 0; y < gray.rows; ++y) {
        const uint8_t* row = gray.ptr<uint8_t>(y);
        for (int x = 0; x < gray.cols; ++x) ++hist[row[x]];
    }
    int lo = 0;
    int hi = 255;
    histogramPeakBounds(hist, params_.aht_peak_frac, lo, hi);
    cv::inRange(gray, cv::Scalar(lo), cv::Scalar(hi), mask_);
    return true;
}

bool GroundBaselines::ahtSeed(const cv::Mat& gray) {
    if (!check(gray)) return false;
    Histogram hist;
    trapezoidHistogram(gray, seed_, hist);
    int lo = 0;
    int hi = 255;
    histogramPeakBounds(hist, params_.aht_peak_frac, lo, hi);
    cv::inRange(gray, cv::Scalar(lo), cv::Scalar(hi), mask_);
    return true;
}

bool GroundBaselines::regionGrow(const cv::Mat& gray) {
    if (!check(gray)) return false;
    cv::Sobel(gray, gx_, CV_16S, 1, 0, 3);
    cv::Sobel(gray, gy_, CV_16S, 0, 1, 3);
    const int w = size_.width;
    const int h = size_.height;
    for (int y = 0; y < h; ++y) {
        const int16_t* dx = gx_.ptr<int16_t>(y);
        const int16_t* dy = gy_.ptr<int16_t>(y);
        int32_t* g = grad_.ptr<int32_t>(y);
        for (int x = 0; x < w; ++x) g[x] = std::abs(dx[x]) + std::abs(dy[x]);
    }
    // Mean and standard deviation of intensity and gradient inside the seed region R.
    double si = 0.0, sii = 0.0, sg = 0.0, sgg = 0.0;
    int64_t n = 0;
    for (int y = std::max(0, seed_.top_row); y <= std::min(h - 1, seed_.bottom_row); ++y) {
        int x0 = 0;
        int x1 = 0;
        if (!seed_.rowSpan(y, w, x0, x1)) continue;
        const uint8_t* row = gray.ptr<uint8_t>(y);
        const int32_t* g = grad_.ptr<int32_t>(y);
        for (int x = x0; x <= x1; ++x) {
            si += row[x];
            sii += static_cast<double>(row[x]) * row[x];
            sg += g[x];
            sgg += static_cast<double>(g[x]) * g[x];
            ++n;
        }
    }
    mask_.setTo(0);
    if (n == 0) return true;
    const double mi = si / static_cast<double>(n);
    const double mg = sg / static_cast<double>(n);
    const double sdi = std::sqrt(std::max(0.0, sii / static_cast<double>(n) - mi * mi));
    const double sdg = std::sqrt(std::max(0.0, sgg / static_cast<double>(n) - mg * mg));
    const double k = params_.rg_k_sigma;
    // Eq. 2: pixel (i, j) joins R iff mu_I - k sigma_I < I(i, j) < mu_I + k sigma_I and
    // mu_G - k sigma_G < G(i, j) < mu_G + k sigma_G (k = 2).
    const double ilo = mi - k * sdi, ihi = mi + k * sdi;
    const double glo = mg - k * sdg, ghi = mg + k * sdg;
    auto accept = [&](int idx) {
        const int y = idx / w;
        const int x = idx - y * w;
        const double i = gray.ptr<uint8_t>(y)[x];
        const double g = grad_.ptr<int32_t>(y)[x];
        return i > ilo && i < ihi && g > glo && g < ghi;
    };
    queue_.clear();
    for (int y = std::max(0, seed_.top_row); y <= std::min(h - 1, seed_.bottom_row); ++y) {
        int x0 = 0;
        int x1 = 0;
        if (!seed_.rowSpan(y, w, x0, x1)) continue;
        uint8_t* m = mask_.ptr<uint8_t>(y);
        for (int x = x0; x <= x1; ++x) {
            m[x] = 255;
            queue_.push_back(y * w + x);
        }
    }
    uint8_t* m = mask_.data;
    for (size_t head = 0; head < queue_.size(); ++head) {
        const int idx = queue_[head];
        const int y = idx / w;
        const int x = idx - y * w;
        const int nb[4] = {x > 0 ? idx - 1 : -1, x < w - 1 ? idx + 1 : -1, y > 0 ? idx - w : -1,
                           y < h - 1 ? idx + w : -1};
        for (const int j : nb) {
            if (j < 0 || m[j] != 0 || !accept(j)) continue;
            m[j] = 255;
            queue_.push_back(j);
        }
    }
    return true;
}

}  // namespace snomote::vision
