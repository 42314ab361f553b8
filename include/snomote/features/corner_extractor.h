#pragma once
// Harris corners with upright BRIEF descriptors for the loop's localizer (thesis 4.2), written
// by hand because the loop allocates nothing after start-up (DESIGN.md "Memory and time") and
// OpenCV's detectors and descriptors allocate on every call (FeatureExtractor, which the
// benchmark uses to compare OpenCV's detectors).
//
// The recipe is FeatureExtractor's default (Detector::Harris, src/features/README.md): 3x3
// Sobel gradients, their products summed over a 3x3 block, Harris response det - k trace^2,
// 3x3 local maxima above `quality` times the frame's best response inside the mask, a minimum
// distance between corners (strongest first), the strongest per cell of a grid first so that
// texture-poor parts of the image still give measurements, then the strongest of the rest.
// Each kept corner gets 256 intensity comparisons of 5x5 window sums inside a 31x31 patch
// (BRIEF with ORB's test windows; upright, the rover stays nearly level), packed into
// slam::Descriptor for the filter's Hamming association.
// `snomote-bench features --detectors harris,corner` compares the two on the same frames.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "snomote/core/config.h"
#include "snomote/slam/types.h"

namespace snomote::features {

struct CornerParams {
    int capacity = 300;            // corners per frame, at most
    int grid_cols = 8;             // bucketing grid
    int grid_rows = 6;
    int oversample = 4;            // candidates considered for bucketing: capacity * oversample
    double quality = 0.001;        // response threshold relative to the frame's best
    double min_distance_px = 3.0;  // between kept corners
    double harris_k = 0.04;
    // Gaussian smoothing of the frame before the Sobel derivatives (Harris' derivative scale;
    // 0 = none, the plain 3x3 Sobel of OpenCV's recipe). The descriptor reads the unsmoothed
    // frame. On low-contrast snow, pixel noise moves single-pixel corners between frames.
    double smoothing_sigma_px = 1.0;
    // Absolute floor from sensor noise (off by default): a corner's response must also exceed
    // what a frame of pure Gaussian noise of `noise_gray` (gray levels, standard deviation)
    // gives at its 3x3 local maxima with probability `noise_false_alarm`. The floor is
    // calibrated once by the constructor on a synthetic noise frame through this extractor's
    // own smoothing and response (the Harris response is quartic in the gray levels, so it is
    // c(alpha) * sigma^4). `noise_from_frame` replaces `noise_gray` by the noise measured on
    // each frame inside the mask (noiseSigmaGray), so the floor follows a contrast stretch.
    double noise_gray = 0.0;         // 0 = no floor (unless noise_from_frame)
    double noise_false_alarm = 1e-3;
    bool noise_from_frame = false;
};

// Standard deviation of white noise in `image` (CV_8UC1) where `mask` is non-zero and 1 px
// from the edge (empty mask = everywhere): the median absolute response of the 3x3 kernel
// [1 -2 1; -2 4 -2; 1 -2 1] (Immerkaer 1996; it cancels planes and ramps, so smooth shading
// and gradients do not count), over 6 x 0.6745 (the kernel's norm times the normal's median
// absolute deviation). Texture finer than 3 px counts as noise, so on textured frames it is
// an upper bound. 0 for an empty region. No heap allocation.
double noiseSigmaGray(const cv::Mat& image, const cv::Mat& mask);

// [features] keys.
CornerParams cornerParamsFromConfig(const core::Config& cfg);

class CornerExtractor {
public:
    // Corners no closer to the image edge than this: the descriptor's patch fits inside.
    static constexpr int kBorderPx = 18;

    // Allocates every buffer for frames of `frame_size`.
    CornerExtractor(const CornerParams& params, cv::Size frame_size);

    // Hot path: corners of `image` (CV_8UC1 of the constructor's size) where `mask` is
    // non-zero (an empty mask = everywhere), written to `out` (at most min(capacity,
    // out.size())), strongest first within the bucketing passes. Returns how many; 0 on a
    // frame of the wrong size or type, or one without any corner. No heap allocation.
    size_t extract(const cv::Mat& image, const cv::Mat& mask, std::span<slam::Observation> out);

    const CornerParams& params() const { return p_; }
    cv::Size frameSize() const { return size_; }
    // Corners that passed the threshold and the minimum distance on the last frame (before
    // bucketing), and whether the candidate table overflowed (its weakest were not seen).
    size_t lastCandidates() const { return accepted_.size(); }
    // Harris response of the last frame's corner i (as written to `out`; diagnostics).
    float lastResponse(size_t i) const { return accepted_[static_cast<size_t>(kept_[i])].response; }
    bool lastOverflowed() const { return overflowed_; }
    // The absolute response floor used on the last frame (0 = none), its noise sigma, and the
    // response of a unit-sigma noise frame at the false-alarm rate (c(alpha); 0 = no floor).
    float lastFloor() const { return floor_; }
    double lastNoiseGray() const { return noise_; }
    double unitFloor() const { return unit_floor_; }
    // 3x3 local maxima (interior, positive response) of the noise frame the floor was
    // calibrated on, per frame pixel: alpha times it is the floor's false corners per pixel.
    double noiseMaximaPerPixel() const { return noise_maxima_per_px_; }

private:
    struct Candidate {
        float response;
        int x, y;
    };
    void smooth(const cv::Mat& image);
    void responses(const cv::Mat& image, const cv::Mat& mask);
    void integrate(const cv::Mat& image);
    void describe(int x, int y, slam::Descriptor& d) const;
    void calibrateFloor();

    CornerParams p_;
    cv::Size size_;
    std::vector<float> response_;          // W x H
    std::vector<float> products_;          // 3 products x W: gx^2, gy^2, gx gy of one row
    std::vector<float> ring_;              // 3 rows x 3 products x W: horizontal block sums
    std::vector<uint32_t> integral_;       // (W + 1) x (H + 1) integral image for the tests
    std::vector<uint8_t> blocked_;         // W x H, inside min_distance of a kept corner
    std::vector<Candidate> candidates_;    // local maxima above the threshold
    std::vector<Candidate> accepted_;      // after the minimum distance, strongest first
    std::vector<int> order_, kept_, per_cell_;
    std::vector<uint8_t> taken_;
    std::vector<int8_t> pattern_;          // 256 tests x (ax, ay, bx, by)
    std::vector<uint32_t> kernel_;         // smoothing taps, fixed point (sum 256); empty = off
    std::vector<uint16_t> rows_;           // W x H, the horizontal smoothing pass
    std::vector<uint32_t> acc_;            // W, one row's sums
    cv::Mat smoothed_;                     // CV_8UC1, the frame the responses see
    float max_response_ = 0.0f;
    double unit_floor_ = 0.0;      // c(alpha): the floor for sigma = 1 gray level
    double noise_maxima_per_px_ = 0.0;
    double noise_ = 0.0;           // sigma behind the last floor
    float floor_ = 0.0f;
    bool overflowed_ = false;
};

}  // namespace snomote::features
