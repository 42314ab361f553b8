#pragma once
// CLAHE contrast enhancement of the gray frame (thesis 3.2.1, equations 17-20), computed once
// per frame and shared by the slope map and the feature tracker.

#include <memory>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

namespace snomote::core {
struct Config;
}

namespace snomote::vision {

struct EnhanceParams {
    double clip_limit = 2.0;  // C_max of eq. 19 as a multiple of the mean bin count; 0 = AHE
    int tile_grid_cols = 8;   // contextual regions across
    int tile_grid_rows = 8;   // contextual regions down
};

// The [enhance] section of the configuration.
EnhanceParams enhanceParamsFromConfig(const core::Config& cfg);

// Owns the CLAHE state and the output buffer. Not thread-safe; one instance per loop.
class Enhancer {
  public:
    // `frame_size` is the size of the frames apply() will see; the output is allocated here.
    Enhancer(const EnhanceParams& params, cv::Size frame_size);
    ~Enhancer();
    Enhancer(const Enhancer&) = delete;
    Enhancer& operator=(const Enhancer&) = delete;

    // Hot path. Enhances `gray` (CV_8UC1, the size given at construction) into output().
    // Returns false, leaving output() unchanged, when `gray` has the wrong type or size.
    bool apply(const cv::Mat& gray);

    // The last enhanced frame (CV_8UC1). The buffer never moves, so readers may keep a
    // reference; it is overwritten by the next apply().
    const cv::Mat& output() const { return out_; }

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;  // holds the cv::CLAHE object
    cv::Size size_;
    cv::Mat out_;
};

}  // namespace snomote::vision
