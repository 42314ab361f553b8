#pragma once
// The localizer's corners found on a pyramid level of the frame, returned in the frame's own
// pixels (features.pyramid_level; src/slam/README.md, branch slam10).
//
// Level L averages 2^L x 2^L blocks of the enhanced frame (cv::INTER_AREA's box filter, written
// by hand so the hot path allocates nothing) and keeps a level pixel of the mask only where all
// of its frame pixels are inside. CornerExtractor runs on that image unchanged; each corner is
// mapped back to the frame as u = 2^L u_L + (2^L - 1) / 2 (a level pixel's centre is the centre
// of its block), so the filter, the horizon and the slope stages share one camera model, the
// calibration of the real camera ([slam] camera_* keys at the size it delivers). A corner found
// on level L is 2^L times less precise in frame pixels: FastSlamParams::fromConfig scales
// slam.pixel_sigma_px (a corner's error in the pixels it is found in) by the same factor.
// Level 0 is the frame itself (the extractor on the frame, bit-identical to before).

#include <cstddef>
#include <span>

#include <opencv2/core/mat.hpp>

#include "snomote/core/config.h"
#include "snomote/features/corner_extractor.h"
#include "snomote/slam/types.h"

namespace snomote::features {

// Frame size of pyramid level `level` (each level halves, rounding down).
cv::Size pyramidLevelSize(cv::Size frame_size, int level);

// 2 x 2 block average of `src` (CV_8UC1) into `dst` (CV_8UC1, src / 2 rounded down, allocated
// by the caller; rounds to nearest); with `all_inside` a pixel is 255 only where all four source
// pixels are non-zero, else 0 (masks). No heap allocation.
void halveImage(const cv::Mat& src, cv::Mat& dst, bool all_inside = false);

class LevelCornerExtractor {
public:
    // Allocates the extractor and the level buffers for frames of `frame_size`. `level` in
    // [0, 3].
    LevelCornerExtractor(const CornerParams& params, cv::Size frame_size, int level);

    // Hot path: as CornerExtractor::extract on the frame, with positions in frame pixels.
    // No heap allocation.
    size_t extract(const cv::Mat& image, const cv::Mat& mask, std::span<slam::Observation> out);

    int level() const { return level_; }
    cv::Size frameSize() const { return frame_size_; }
    const CornerExtractor& extractor() const { return corners_; }

private:
    int level_;
    cv::Size frame_size_;
    CornerExtractor corners_;
    // images_[l] / masks_[l]: level l + 1.
    cv::Mat images_[3], masks_[3];
};

// The level for the localizer's corners: [features] pyramid_level.
int pyramidLevelFromConfig(const core::Config& cfg);

}  // namespace snomote::features
