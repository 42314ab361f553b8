#include "snomote/capture/image_folder_camera.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "snomote/core/clock.h"

namespace snomote::capture {
namespace {

namespace fs = std::filesystem;

class ImageFolderCameraTest : public ::testing::Test {
  protected:
    void SetUp() override {
        dir_ =
            fs::temp_directory_path() /
            ("snomote_replay_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
             "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(dir_);
        fs::create_directories(dir_);
        // Frame i is uniformly 10 * (i + 1); 32x24 frames, delivered at 64x48.
        for (int i = 0; i < 5; ++i)
            cv::imwrite((dir_ / ("f" + std::to_string(i) + ".png")).string(),
                        cv::Mat(24, 32, CV_8UC1, cv::Scalar(10 * (i + 1))));
        std::ofstream(dir_ / "notes.txt") << "not an image\n";
    }
    void TearDown() override { fs::remove_all(dir_); }

    std::unique_ptr<ImageFolderCamera> open(bool loop = false) {
        ImageFolderOptions o;
        o.dir = dir_.string();
        o.size = cv::Size(64, 48);
        o.rate_hz = 10.0;
        o.loop = loop;
        std::string err;
        auto cam = ImageFolderCamera::open(o, clock_, err);
        EXPECT_TRUE(cam) << err;
        return cam;
    }

    fs::path dir_;
    core::SimClock clock_{1'000'000'000};
    cv::Mat gray_ = cv::Mat(48, 64, CV_8UC1);
    int64_t t_ = 0;
};

TEST_F(ImageFolderCameraTest, DeliversFramesAtTheReplayRateAndCountsStaleOnes) {
    auto cam = open();
    ASSERT_TRUE(cam);
    EXPECT_EQ(cam->frameCount(), 5u);
    const uchar* buffer = gray_.data;
    ASSERT_TRUE(cam->grab(gray_, t_));
    EXPECT_EQ(gray_.at<uint8_t>(10, 10), 10);
    EXPECT_EQ(t_, 1'000'000'000);
    EXPECT_FALSE(cam->grab(gray_, t_));  // nothing new yet
    clock_.advanceNs(100'000'000);
    ASSERT_TRUE(cam->grab(gray_, t_));
    EXPECT_EQ(gray_.at<uint8_t>(47, 63), 20);
    EXPECT_EQ(t_, 1'100'000'000);
    clock_.advanceNs(250'000'000);  // frames 2 and 3 fell due, 3 is the newest
    ASSERT_TRUE(cam->grab(gray_, t_));
    EXPECT_EQ(gray_.at<uint8_t>(0, 0), 40);
    EXPECT_EQ(cam->framesDropped(), 1u);
    EXPECT_EQ(gray_.data, buffer);  // into the caller's buffer
    clock_.advanceNs(1'000'000'000);
    EXPECT_FALSE(cam->grab(gray_, t_));  // past the end: frame 4 was never delivered
    EXPECT_TRUE(cam->finished());
    EXPECT_EQ(cam->framesDropped(), 2u);
    EXPECT_EQ(cam->framesDelivered(), 3u);
}

TEST_F(ImageFolderCameraTest, LoopsAndSkipsCorruptImages) {
    std::ofstream(dir_ / "f2.png", std::ios::trunc | std::ios::binary)
        << "\x89PNG\r\n\x1a\ntruncated";
    auto cam = open(true);
    ASSERT_TRUE(cam);
    int delivered = 0;
    for (int i = 0; i < 10; ++i) {
        if (cam->grab(gray_, t_)) ++delivered;
        clock_.advanceNs(100'000'000);
    }
    EXPECT_EQ(delivered, 8);
    EXPECT_EQ(cam->framesCorrupt(), 2u);
    EXPECT_EQ(cam->framesDropped(), 2u);
    EXPECT_FALSE(cam->finished());
}

TEST_F(ImageFolderCameraTest, RejectsWrongBuffersAndBadFolders) {
    auto cam = open();
    ASSERT_TRUE(cam);
    cv::Mat wrong(48, 64, CV_8UC3);
    EXPECT_FALSE(cam->grab(wrong, t_));
    ImageFolderOptions o;
    std::string err;
    o.dir = (dir_ / "missing").string();
    EXPECT_FALSE(ImageFolderCamera::open(o, clock_, err));
    EXPECT_NE(err.find("not a directory"), std::string::npos);
    fs::create_directories(dir_ / "empty");
    o.dir = (dir_ / "empty").string();
    EXPECT_FALSE(ImageFolderCamera::open(o, clock_, err));
    EXPECT_NE(err.find("no .jpg"), std::string::npos);
    o.dir = dir_.string();
    o.rate_hz = 0.0;
    EXPECT_FALSE(ImageFolderCamera::open(o, clock_, err));
}

}  // namespace
}  // namespace snomote::capture
