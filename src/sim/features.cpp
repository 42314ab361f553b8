#include "snomote/sim/features.h"

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

namespace snomote::sim {

FeatureCounts countSiftFeatures(const cv::Mat& gray, const cv::Mat& mask) {
    FeatureCounts c;
    cv::Ptr<cv::SIFT> sift = cv::SIFT::create();
    std::vector<cv::KeyPoint> kp;
    sift->detect(gray, kp, mask);
    c.raw = static_cast<int>(kp.size());
    cv::Mat enhanced;
    cv::createCLAHE(2.0, cv::Size(8, 8))->apply(gray, enhanced);
    kp.clear();
    sift->detect(enhanced, kp, mask);
    c.clahe = static_cast<int>(kp.size());
    return c;
}

}  // namespace snomote::sim
