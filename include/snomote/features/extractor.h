#pragma once
// Keypoints and descriptors for the localizer (thesis 4.2): a detector run on the
// CLAHE-enhanced frame, only inside the ground mask (sky, mountains and clouds excluded as in
// the thesis), spread over the image by bucketing, at most `capacity` per frame.
//
// The detectors are the ones Debian's OpenCV 4.6 ships (no non-free SURF); the default is the
// one `snomote-bench features` found best in inliers per millisecond (src/features/README.md).
//
// OpenCV's detectors allocate internally on every call; the extractor's own buffers are
// reused, so its steady-state allocations are OpenCV's alone.

#include <memory>
#include <span>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "snomote/features/corner_extractor.h"
#include "snomote/slam/types.h"

namespace snomote::features {

// Detector and the descriptor it is paired with.
enum class Detector {
    Orb,     // ORB: FAST corners with Harris score over an 8-level pyramid, oriented rBRIEF 256 bit
    Gftt,    // Shi-Tomasi minimum eigenvalue corners, upright ORB descriptor (rBRIEF at angle 0)
    Harris,  // Harris corners (GFTT with the Harris measure), upright ORB descriptor
    Sift,    // SIFT keypoints and 128-float SIFT descriptors (L2; not usable by slam::Observation)
    Akaze,   // AKAZE keypoints (nonlinear scale space), MLDB descriptor truncated to 256 bit
    Mser,    // MSER region centres, upright ORB descriptor
    HarrisBrief,  // the loop's own Harris corners + upright BRIEF, allocation-free
                  // (CornerExtractor, corner_extractor.h); compared here with OpenCV's
};

// "orb", "gftt", "harris", "sift", "akaze", "mser", "harris-brief".
std::string_view detectorName(Detector d);
// Parses a name of detectorName(); false when unknown.
bool detectorFromName(std::string_view name, Detector& out);
// True when the detector's descriptors are 32-byte binary (slam::Descriptor, Hamming distance).
bool binaryDescriptor(Detector d);

struct ExtractorParams {
    Detector detector = Detector::HarrisBrief;  // the loop's; snomote-bench features: src/features/README.md
    int capacity = 300;        // features per frame, at most
    int grid_cols = 8;         // bucketing grid
    int grid_rows = 6;
    int oversample = 4;        // the detector is asked for capacity * oversample candidates
    double clahe_clip = 2.0;   // CLAHE clip limit (thesis 4.2.1)
    int clahe_tiles = 8;       // CLAHE tiles per side
    int fast_threshold = 10;   // ORB's FAST threshold (low-contrast snow needs a low one)
    double gftt_quality = 0.001;  // GFTT/Harris: corner quality relative to the frame's best
    double gftt_min_distance_px = 5.0;
    // HarrisBrief: CornerParams' absolute noise floor (off by default).
    double noise_gray = 0.0;
    double noise_false_alarm = 1e-3;
    bool noise_from_frame = false;
};

class FeatureExtractor {
public:
    explicit FeatureExtractor(const ExtractorParams& params);

    const ExtractorParams& params() const { return p_; }
    // HarrisBrief's extractor once a frame was given (its floor figures), else null.
    const CornerExtractor* corners() const { return corners_.get(); }

    // CLAHE enhancement of a gray frame into `out` (reused).
    void enhance(const cv::Mat& gray, cv::Mat& out);

    // Detects on `image` (normally the enhanced frame) where `mask` is non-zero (empty mask =
    // everywhere), keeps the strongest per grid cell (capacity / cells each, then the
    // strongest of the rest up to capacity), and describes them: `keypoints[i]` has descriptor
    // row i of `descriptors` (CV_8U 32 bytes per row for binary detectors, CV_32F 128 for
    // SIFT). Returns the number kept (<= capacity).
    size_t detectAndDescribe(const cv::Mat& image, const cv::Mat& mask,
                             std::vector<cv::KeyPoint>& keypoints, cv::Mat& descriptors);

    // As detectAndDescribe, writing pixel + 256-bit descriptor into `out`. Returns how many
    // were written (<= min(capacity, out.size())); 0 for a detector whose descriptor is not
    // binary (SIFT), which the filter cannot associate.
    size_t extract(const cv::Mat& image, const cv::Mat& mask, std::span<slam::Observation> out);

private:
    // detectAndDescribe with at most `cap` kept.
    size_t run(const cv::Mat& image, const cv::Mat& mask, size_t cap,
               std::vector<cv::KeyPoint>& keypoints, cv::Mat& descriptors);
    // Detector::HarrisBrief: the CornerExtractor into corner_out_.
    size_t runCorners(const cv::Mat& image, const cv::Mat& mask, size_t cap);
    // Keeps indices of candidates_ (sorted strongest first) per the bucketing rule.
    void bucket(const cv::Size& size, size_t cap);

    ExtractorParams p_;
    cv::Ptr<cv::Feature2D> detector_;    // detects (and, for ORB/SIFT/AKAZE, describes)
    cv::Ptr<cv::Feature2D> describer_;   // upright single-level ORB for GFTT/Harris/MSER
    cv::Ptr<cv::CLAHE> clahe_;
    std::vector<cv::KeyPoint> candidates_;
    std::vector<int> order_, kept_idx_, per_cell_;
    std::vector<uint8_t> taken_;
    cv::Mat all_descriptors_;
    std::vector<cv::KeyPoint> kept_;
    cv::Mat descriptors_;
    // Detector::HarrisBrief: sized on the first frame (and again if the frame size changes).
    std::unique_ptr<CornerExtractor> corners_;
    std::vector<slam::Observation> corner_out_;
};

}  // namespace snomote::features
