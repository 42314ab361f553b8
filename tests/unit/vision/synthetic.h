#pragma once
// Synthetic scenes with a known horizon for the vision tests.
#include <cmath>
#include <functional>

#include <opencv2/core.hpp>

namespace snomote::vision::test {

// Sky above `horizon(x)` (mean sky, sd sky_sd), ground below (mean ground, sd ground_sd).
inline cv::Mat scene(cv::Size size, const std::function<double(double)>& horizon, double sky,
                     double sky_sd, double ground, double ground_sd, uint64_t seed = 1) {
    cv::Mat img(size, CV_8UC1);
    cv::RNG rng(seed);
    for (int y = 0; y < size.height; ++y) {
        for (int x = 0; x < size.width; ++x) {
            const bool is_ground = y > horizon(x);
            const double v =
                is_ground ? ground + rng.gaussian(ground_sd) : sky + rng.gaussian(sky_sd);
            img.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(v);
        }
    }
    return img;
}

}  // namespace snomote::vision::test
