#include "snomote/features/corner_tracker.h"

#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "features/test_images.h"
#include "support/alloc_counter.h"

namespace snomote::features {
namespace {

// The texture shifted by (dx, dy) px (bilinear): what a camera panning by a sub-pixel amount sees.
cv::Mat shifted(const cv::Mat& img, double dx, double dy) {
    const cv::Matx23d m(1, 0, dx, 0, 1, dy);
    cv::Mat out;
    cv::warpAffine(img, out, m, img.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT_101);
    return out;
}

TrackerParams klt() {
    TrackerParams t;
    t.enabled = true;
    return t;
}

// A textured frame shifted by (2.3, -1.7) px: every surviving track moves by that within 0.1 px
// and keeps its id; nearly all survive; ids are unique and non-zero.
TEST(CornerTracker, FollowsASubPixelShiftAndKeepsIds) {
    const cv::Mat img = test::blobTexture(640, 480);
    CornerTracker tracker(CornerParams{}, klt(), img.size(), 1);
    std::vector<slam::Observation> a(300), b(300);
    const size_t na = tracker.track(img, cv::Mat(), a);
    ASSERT_GT(na, 150u);
    std::map<uint32_t, cv::Point2f> first;
    for (size_t i = 0; i < na; ++i) {
        EXPECT_NE(a[i].track_id, 0u);
        first[a[i].track_id] = cv::Point2f(a[i].u_px, a[i].v_px);
    }
    EXPECT_EQ(first.size(), na);  // unique
    const double dx = 2.3, dy = -1.7;
    const size_t nb = tracker.track(shifted(img, dx, dy), cv::Mat(), b);
    const CornerTracker::Stats& s = tracker.lastStats();
    EXPECT_EQ(s.offered, na);
    EXPECT_GT(s.survived, na * 9 / 10);
    ASSERT_GE(nb, s.survived);
    double worst = 0.0;
    for (size_t i = 0; i < s.survived; ++i) {
        const auto it = first.find(b[i].track_id);
        ASSERT_NE(it, first.end()) << "survivor " << i << " has a new id";
        const double ex = static_cast<double>(b[i].u_px - it->second.x) - dx;
        const double ey = static_cast<double>(b[i].v_px - it->second.y) - dy;
        worst = std::max(worst, std::hypot(ex, ey));
    }
    EXPECT_LT(worst, 0.1);
    // The new corners of the frame have new ids.
    for (size_t i = s.survived; i < nb; ++i) EXPECT_EQ(first.count(b[i].track_id), 0u);
}

// A track whose new position leaves the mask is dropped; none is reported outside it.
TEST(CornerTracker, DropsTracksThatLeaveTheMask) {
    const cv::Mat img = test::blobTexture(640, 480);
    CornerTracker tracker(CornerParams{}, klt(), img.size(), 1);
    std::vector<slam::Observation> a(300), b(300);
    const size_t na = tracker.track(img, cv::Mat(), a);
    ASSERT_GT(na, 150u);
    cv::Mat mask(img.size(), CV_8U, cv::Scalar(255));
    mask.colRange(0, 320).setTo(0);
    size_t left = 0;
    for (size_t i = 0; i < na; ++i) left += a[i].u_px + 1.0f < 320.0f ? 1 : 0;
    ASSERT_GT(left, 50u);
    const size_t nb = tracker.track(shifted(img, 1.0, 0.0), mask, b);
    EXPECT_GE(tracker.lastStats().lost_mask, left - 5);
    for (size_t i = 0; i < nb; ++i) EXPECT_GE(b[i].u_px, 319.5f) << i;
}

// Top-up only in empty cells: with one corner per bucketing cell (capacity = cells), new
// corners of the second frame lie only in cells that hold no surviving track.
TEST(CornerTracker, NewCornersOnlyInCellsWithoutALiveTrack) {
    const cv::Mat img = test::blobTexture(640, 480);
    CornerParams cp;
    cp.grid_cols = 8;
    cp.grid_rows = 6;
    cp.capacity = 48;
    CornerTracker tracker(cp, klt(), img.size(), 1);
    std::vector<slam::Observation> a(48), b(48);
    const size_t na = tracker.track(img, cv::Mat(), a);
    ASSERT_GT(na, 30u);
    // Frame 2: the right third masked out, so its tracks die and its cells empty; the rest
    // shifted by 20 px (tracks move across cell borders).
    cv::Mat mask(img.size(), CV_8U, cv::Scalar(255));
    mask.colRange(400, 640).setTo(0);
    const size_t nb = tracker.track(shifted(img, 20.0, 0.0), mask, b);
    const size_t survived = tracker.lastStats().survived;
    ASSERT_GT(survived, 10u);
    auto cell = [](const slam::Observation& o) {
        return static_cast<int>(o.v_px * 6.0f / 480.0f) * 8 + static_cast<int>(o.u_px * 8.0f / 640.0f);
    };
    std::set<int> live;
    for (size_t i = 0; i < survived; ++i) live.insert(cell(b[i]));
    std::set<int> fresh;
    for (size_t i = survived; i < nb; ++i) {
        EXPECT_EQ(live.count(cell(b[i])), 0u) << "new corner in an occupied cell";
        EXPECT_TRUE(fresh.insert(cell(b[i])).second) << "two new corners in one cell";
    }
    EXPECT_GT(nb, survived);  // the cells the shift emptied were topped up
}

// features.tracker = "none": the extractor's corners unchanged, track ids 0.
TEST(CornerTracker, OffIsTheLevelExtractor) {
    const cv::Mat img = test::blobTexture(640, 480);
    CornerTracker tracker(CornerParams{}, TrackerParams{}, img.size(), 1);
    LevelCornerExtractor lx(CornerParams{}, img.size(), 1);
    std::vector<slam::Observation> a(300), b(300);
    const size_t na = tracker.track(img, cv::Mat(), a);
    ASSERT_EQ(lx.extract(img, cv::Mat(), b), na);
    for (size_t i = 0; i < na; ++i) {
        EXPECT_EQ(a[i].u_px, b[i].u_px);
        EXPECT_EQ(a[i].v_px, b[i].v_px);
        EXPECT_EQ(a[i].descriptor, b[i].descriptor);
        EXPECT_EQ(a[i].track_id, 0u);
    }
    core::Config cfg;
    TrackerParams tp;
    std::string error;
    EXPECT_TRUE(trackerParamsFromConfig(cfg, tp, error));
    EXPECT_FALSE(tp.enabled);
    cfg.features.tracker = "klt";
    EXPECT_TRUE(trackerParamsFromConfig(cfg, tp, error));
    EXPECT_TRUE(tp.enabled);
    cfg.features.tracker = "kltx";
    EXPECT_FALSE(trackerParamsFromConfig(cfg, tp, error));
}

// Heap allocations per tracked frame (OpenCV's LK allocates internally: reported, not zero).
// Counted on the calling thread with OpenCV's threads off, so all of LK's work is counted.
TEST(CornerTracker, AllocationsPerFrame) {
    const cv::Mat img = test::blobTexture(640, 480);
    const cv::Mat next = shifted(img, 1.3, 0.4);
    cv::Mat mask(img.size(), CV_8U, cv::Scalar(255));
    CornerTracker tracker(CornerParams{}, klt(), img.size(), 1);
    std::vector<slam::Observation> out(300);
    tracker.track(img, mask, out);
    tracker.track(next, mask, out);
    const int threads = cv::getNumThreads();
    cv::setNumThreads(0);
    uint64_t allocations = 0, largest = 0;
    {
        snomote::test::AllocCounter counter;
        tracker.track(img, mask, out);
        allocations = counter.count();
        largest = counter.largest();
    }
    cv::setNumThreads(threads);
    std::printf("CornerTracker: %llu heap allocations per frame (largest %llu bytes)\n",
                static_cast<unsigned long long>(allocations), static_cast<unsigned long long>(largest));
    RecordProperty("allocations_per_frame", static_cast<int>(allocations));
    EXPECT_LT(allocations, 40u);  // a handful inside OpenCV's calc(), none of ours
}

}  // namespace
}  // namespace snomote::features
