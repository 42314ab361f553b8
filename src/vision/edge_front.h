#pragma once
// The image front end of the horizon-line extraction (thesis 3.1.4: "an edge detector similar to
// the Canny operation"): area reduction to the working resolution, Gaussian smoothing and Canny
// edges, written here so that the per-frame call allocates nothing. OpenCV's cv::resize,
// cv::GaussianBlur and cv::Canny each allocate scratch buffers on every call, even into
// preallocated outputs. Each class allocates all of its buffers in its constructor; the
// results match OpenCV's to within one gray level (resize, blur) and a few edge pixels (Canny),
// which tests/unit/vision/edge_front_test.cpp checks.

#include <cstdint>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace snomote::vision::detail {

// Pixel-area averaging from `src` to `dst` size, the same weights as cv::INTER_AREA for a
// reduction: every destination pixel is the mean of the source area it covers.
class AreaReducer {
  public:
    AreaReducer(cv::Size src, cv::Size dst);
    // Hot path. `src` CV_8UC1 of the constructor's size; `dst` must be preallocated CV_8UC1.
    // Returns false on wrong sizes or types.
    bool apply(const cv::Mat& src, cv::Mat& dst);

  private:
    struct Tap {
        int index;
        float weight;
    };
    // Taps of each destination column (x) and row (y) into the source, back to back.
    static void makeTaps(int n_src, int n_dst, std::vector<Tap>& taps, std::vector<int>& begin);
    cv::Size src_, dst_;
    std::vector<Tap> xtaps_, ytaps_;
    std::vector<int> xbegin_, ybegin_;
    cv::Mat hrows_;              // CV_32F src.height x dst.width: the horizontal pass
    std::vector<float> acc_;     // one destination row
};

// Separable Gaussian smoothing of CV_8UC1 with the kernel size cv::GaussianBlur picks for 8-bit
// images (round(6 sigma + 1), made odd), fixed-point weights summing to 256, and reflect-101
// borders as OpenCV's default.
class GaussianSmoother {
  public:
    GaussianSmoother(cv::Size size, double sigma_px);
    bool apply(const cv::Mat& src, cv::Mat& dst);  // hot path; dst preallocated
    int kernelSize() const { return static_cast<int>(kernel_.size()); }

  private:
    cv::Size size_;
    std::vector<uint16_t> kernel_;
    std::vector<uint8_t> padded_;  // one source row with its reflected borders
    std::vector<uint32_t> acc_;    // one output row of the vertical pass
    cv::Mat hpass_;                // CV_16U: horizontal pass, one row per source row
};

// Canny edges with the 3x3 Sobel gradient and the L1 magnitude |gx| + |gy| (cv::Canny with
// apertureSize 3, L2gradient false): non-maximum suppression along the gradient quantised to
// four directions, then hysteresis (8-connected) between `low` and `high`. Output 255 = edge.
class CannyDetector {
  public:
    explicit CannyDetector(cv::Size size);
    bool apply(const cv::Mat& src, cv::Mat& edges, double low, double high);  // hot path

  private:
    cv::Size size_;
    cv::Mat mag_;                // CV_32S (rows + 2) x (cols + 2), zero border
    cv::Mat gx_, gy_;            // CV_16S
    cv::Mat state_;              // CV_8U (rows + 2) x (cols + 2): 0 none, 1 weak, 2 edge
    std::vector<int32_t> stack_;  // offsets into state_ of edges whose neighbours are pending
};

}  // namespace snomote::vision::detail
