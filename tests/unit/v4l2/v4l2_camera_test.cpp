#include "snomote/v4l2/v4l2_camera.h"

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include <opencv2/core.hpp>

#include "snomote/core/clock.h"

namespace snomote::v4l2 {
namespace {

TEST(V4l2Camera, AbsentDeviceIsRetriedWithBackOff) {
    core::SimClock clock(0);
    V4l2Options o;
    o.device = "/dev/snomote-no-such-video";
    std::string err;
    auto cam = V4l2Camera::open(o, clock, err);
    ASSERT_TRUE(cam) << err;
    cv::Mat gray(o.size, CV_8UC1);
    int64_t t = 0;
    EXPECT_FALSE(cam->grab(gray, t));
    EXPECT_FALSE(cam->isOpen());
    EXPECT_EQ(cam->openAttempts(), 1u);
    EXPECT_NE(cam->lastError().find("open"), std::string::npos);
    EXPECT_FALSE(cam->grab(gray, t));  // within the back-off: no new attempt
    EXPECT_EQ(cam->openAttempts(), 1u);
    clock.advanceNs(600'000'000);
    EXPECT_FALSE(cam->grab(gray, t));
    EXPECT_EQ(cam->openAttempts(), 2u);
    clock.advanceNs(600'000'000);  // the back-off doubled to 1 s
    EXPECT_FALSE(cam->grab(gray, t));
    EXPECT_EQ(cam->openAttempts(), 2u);
}

TEST(V4l2Camera, RejectsBadOptions) {
    core::SimClock clock;
    std::string err;
    V4l2Options o;
    o.buffers = 1;
    EXPECT_FALSE(V4l2Camera::open(o, clock, err));
    o = V4l2Options{};
    o.rate_hz = 0.0;
    EXPECT_FALSE(V4l2Camera::open(o, clock, err));
}

TEST(V4l2Camera, StreamsFromARealDevice) {
    if (!std::filesystem::exists("/dev/video0")) GTEST_SKIP() << "no /dev/video0 on this host";
    core::MonotonicClock clock;
    V4l2Options o;
    std::string err;
    auto cam = V4l2Camera::open(o, clock, err);
    ASSERT_TRUE(cam) << err;
    cv::Mat gray(o.size, CV_8UC1);
    int64_t t = 0;
    bool got = false;
    for (int i = 0; i < 300 && !got; ++i) {
        got = cam->grab(gray, t);
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (!cam->isOpen() && !got) GTEST_SKIP() << "/dev/video0 not usable: " << cam->lastError();
    EXPECT_TRUE(got);
    EXPECT_GT(t, 0);
}

}  // namespace
}  // namespace snomote::v4l2
