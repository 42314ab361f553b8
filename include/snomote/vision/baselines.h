#pragma once
// The ground segmentation baselines the thesis measures the horizon line against (3.1.1,
// 3.1.2): the adaptive histogram threshold (AHT) of the EREA project, the same threshold from
// the seed trapezoid only (AHT-S), and region growing from the seed trapezoid (RG, eq. 2).

#include <cstdint>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "snomote/vision/horizon_cues.h"

namespace snomote::core {
struct Config;
}

namespace snomote::vision {

struct BaselineParams {
    // Seed trapezoid, as HorizonParams (fractions of the image size).
    double seed_top_frac = 0.78;
    double seed_bottom_frac = 0.98;
    double seed_top_width_frac = 0.30;
    double seed_bottom_width_frac = 0.50;
    // AHT: the peak's boundaries are where the smoothed histogram falls below this fraction
    // of the peak height.
    double aht_peak_frac = 0.05;
    // RG: eq. 2 accepts mu +- k sigma, k = 2 in the thesis.
    double rg_k_sigma = 2.0;
};

// The [horizon] section's seed keys and the baseline keys of the configuration.
BaselineParams baselineParamsFromConfig(const core::Config& cfg);

// Intensity interval [lo, hi] of the largest histogram peak: the histogram is smoothed over 5
// bins and walked outward from its maximum until it falls below peak_frac times the maximum.
// Returns false for an empty histogram.
bool histogramPeakBounds(const Histogram& hist, double peak_frac, int& lo, int& hi);

// Owns the buffers of the three baselines; one instance per frame size. Not thread-safe.
class GroundBaselines {
  public:
    GroundBaselines(const BaselineParams& params, cv::Size frame_size);

    // Each fills mask() (CV_8UC1, 255 = ground) from `gray` (CV_8UC1, the constructor's
    // size); false on a wrong frame.
    bool aht(const cv::Mat& gray);         // whole-image histogram peak (3.1.1)
    bool ahtSeed(const cv::Mat& gray);     // seed-trapezoid histogram peak (AHT-S)
    bool regionGrow(const cv::Mat& gray);  // 4-connected growth from the seed, eq. 2

    const cv::Mat& mask() const { return mask_; }
    const Trapezoid& seedRegion() const { return seed_; }

  private:
    bool check(const cv::Mat& gray) const;

    BaselineParams params_;
    cv::Size size_;
    Trapezoid seed_;
    cv::Mat mask_;
    cv::Mat gx_;
    cv::Mat gy_;
    cv::Mat grad_;  // CV_32S |dI/dx| + |dI/dy|
    std::vector<int32_t> queue_;
};

}  // namespace snomote::vision
