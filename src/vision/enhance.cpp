#include "snomote/vision/enhance.h"

#include <opencv2/imgproc.hpp>

#include "snomote/core/config.h"

namespace snomote::vision {

EnhanceParams enhanceParamsFromConfig(const core::Config& cfg) {
    EnhanceParams p;
    p.clip_limit = cfg.enhance.clip_limit;
    p.tile_grid_cols = static_cast<int>(cfg.enhance.tile_grid_cols);
    p.tile_grid_rows = static_cast<int>(cfg.enhance.tile_grid_rows);
    return p;
}

struct Enhancer::Impl {
    cv::Ptr<cv::CLAHE> clahe;
};

Enhancer::Enhancer(const EnhanceParams& params, cv::Size frame_size)
    : impl_(std::make_unique<Impl>()), size_(frame_size), out_(frame_size, CV_8UC1, cv::Scalar(0)) {
    // OpenCV's CLAHE clips each tile histogram at clip_limit * (tile pixels / 256) (eq. 19),
    // redistributes the excess and interpolates the tile mappings bilinearly (eq. 20).
    impl_->clahe =
        cv::createCLAHE(params.clip_limit, cv::Size(params.tile_grid_cols, params.tile_grid_rows));
}

Enhancer::~Enhancer() = default;

bool Enhancer::apply(const cv::Mat& gray) {
    if (gray.type() != CV_8UC1 || gray.size() != size_ || gray.data == out_.data) return false;
    impl_->clahe->apply(gray, out_);
    return true;
}

}  // namespace snomote::vision
