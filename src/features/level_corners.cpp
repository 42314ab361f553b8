#include "snomote/features/level_corners.h"

#include <algorithm>
#include <cstdint>

namespace snomote::features {

cv::Size pyramidLevelSize(cv::Size frame_size, int level) {
    cv::Size s = frame_size;
    for (int l = 0; l < level; ++l) s = cv::Size(s.width / 2, s.height / 2);
    return s;
}

void halveImage(const cv::Mat& src, cv::Mat& dst, bool all_inside) {
    const int w = dst.cols, h = dst.rows;
    for (int y = 0; y < h; ++y) {
        const uint8_t* a = src.ptr<uint8_t>(2 * y);
        const uint8_t* b = src.ptr<uint8_t>(2 * y + 1);
        uint8_t* d = dst.ptr<uint8_t>(y);
        if (all_inside) {
            for (int x = 0; x < w; ++x)
                d[x] = (a[2 * x] && a[2 * x + 1] && b[2 * x] && b[2 * x + 1]) ? 255 : 0;
        } else {
            for (int x = 0; x < w; ++x)
                d[x] = static_cast<uint8_t>((a[2 * x] + a[2 * x + 1] + b[2 * x] + b[2 * x + 1] + 2) >> 2);
        }
    }
}

LevelCornerExtractor::LevelCornerExtractor(const CornerParams& params, cv::Size frame_size,
                                           int level)
    : level_(std::clamp(level, 0, 3)),
      frame_size_(frame_size),
      corners_(params, pyramidLevelSize(frame_size, level_)) {
    for (int l = 0; l < level_; ++l) {
        const cv::Size s = pyramidLevelSize(frame_size, l + 1);
        images_[l] = cv::Mat(s, CV_8UC1, cv::Scalar(0));
        masks_[l] = cv::Mat(s, CV_8UC1, cv::Scalar(0));
    }
}

size_t LevelCornerExtractor::extract(const cv::Mat& image, const cv::Mat& mask,
                                     std::span<slam::Observation> out) {
    if (level_ == 0) return corners_.extract(image, mask, out);
    if (image.type() != CV_8UC1 || image.size() != frame_size_) return 0;
    const bool has_mask = !mask.empty();
    if (has_mask && (mask.type() != CV_8UC1 || mask.size() != frame_size_)) return 0;
    for (int l = 0; l < level_; ++l) {
        halveImage(l == 0 ? image : images_[l - 1], images_[l]);
        if (has_mask) halveImage(l == 0 ? mask : masks_[l - 1], masks_[l], true);
    }
    const size_t n = corners_.extract(images_[level_ - 1],
                                      has_mask ? masks_[level_ - 1] : cv::Mat(), out);
    const float scale = static_cast<float>(1 << level_);
    const float offset = 0.5f * (scale - 1.0f);
    for (size_t i = 0; i < n; ++i) {
        out[i].u_px = scale * out[i].u_px + offset;
        out[i].v_px = scale * out[i].v_px + offset;
    }
    return n;
}

int pyramidLevelFromConfig(const core::Config& cfg) {
    return static_cast<int>(cfg.features.pyramid_level);
}

}  // namespace snomote::features
