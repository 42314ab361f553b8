#include "snomote/features/corner_extractor.h"

#include <bit>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "support/alloc_counter.h"
#include "test_images.h"

namespace snomote::features {
namespace {

using test::blobTexture;
using test::expectBelowAndSpread;

int hamming(const slam::Descriptor& a, const slam::Descriptor& b) {
    int d = 0;
    for (size_t i = 0; i < a.size(); ++i) d += std::popcount(static_cast<unsigned>(a[i] ^ b[i]));
    return d;
}

TEST(CornerExtractor, FindsTheCornersOfSquares) {
    cv::Mat img(240, 320, CV_8U, cv::Scalar(40));
    // Two bright squares; their eight corners are the only corners of the image.
    cv::rectangle(img, cv::Rect(60, 60, 50, 40), cv::Scalar(220), cv::FILLED);
    cv::rectangle(img, cv::Rect(190, 120, 60, 60), cv::Scalar(200), cv::FILLED);
    const std::vector<cv::Point2f> truth = {{60, 60},   {109, 60},  {60, 99},   {109, 99},
                                            {190, 120}, {249, 120}, {190, 179}, {249, 179}};
    CornerParams p;
    p.quality = 0.1;
    CornerExtractor cx(p, img.size());
    std::vector<slam::Observation> out(50);
    const size_t n = cx.extract(img, cv::Mat(), out);
    ASSERT_EQ(n, truth.size());
    for (const cv::Point2f& t : truth) {
        double best = 1e9;
        for (size_t i = 0; i < n; ++i)
            best = std::min(best, static_cast<double>(std::hypot(out[i].u_px - t.x, out[i].v_px - t.y)));
        EXPECT_LE(best, 1.5) << "no corner near (" << t.x << ", " << t.y << ")";
    }
}

// Same recipe as cv::goodFeaturesToTrack with the Harris measure (3x3 block and Sobel,
// k = 0.04, relative quality, minimum distance), on the frame smoothed as cv::GaussianBlur
// does: nearly every corner coincides.
void expectOpenCvsHarrisCorners(double smoothing_sigma_px) {
    const cv::Mat img = blobTexture(320, 240);
    CornerParams p;
    p.capacity = 400;
    p.oversample = 1;
    p.grid_cols = p.grid_rows = 1;  // no bucketing: the strongest, as OpenCV returns them
    p.smoothing_sigma_px = smoothing_sigma_px;
    CornerExtractor cx(p, img.size());
    std::vector<slam::Observation> out(400);
    const size_t n = cx.extract(img, cv::Mat(), out);
    ASSERT_GT(n, 200u);
    cv::Mat interior(img.size(), CV_8U, cv::Scalar(0));
    const int b = CornerExtractor::kBorderPx;
    interior(cv::Rect(b, b, img.cols - 2 * b, img.rows - 2 * b)).setTo(255);
    cv::Mat seen = img;
    if (smoothing_sigma_px > 0.0) cv::GaussianBlur(img, seen, cv::Size(0, 0), smoothing_sigma_px);
    std::vector<cv::Point2f> cv_corners;
    cv::goodFeaturesToTrack(seen, cv_corners, static_cast<int>(n), p.quality, p.min_distance_px,
                            interior, 3, 3, true, p.harris_k);
    int close = 0;
    for (size_t i = 0; i < n; ++i) {
        for (const cv::Point2f& c : cv_corners) {
            if (std::hypot(out[i].u_px - c.x, out[i].v_px - c.y) <= 1.0f) {
                ++close;
                break;
            }
        }
    }
    EXPECT_GE(close, static_cast<int>(0.9 * static_cast<double>(n))) << close << " of " << n;
}

TEST(CornerExtractor, AgreesWithOpenCvsHarrisCorners) { expectOpenCvsHarrisCorners(0.0); }

TEST(CornerExtractor, AgreesWithOpenCvsHarrisCornersOnTheSmoothedFrame) {
    expectOpenCvsHarrisCorners(1.0);
}

TEST(CornerExtractor, PositionsAreSubPixel) {
    // The same texture resampled at two sub-pixel offsets, (0.1, 0.2) and (0.5, -0.1): each
    // corner moves by (0.4, -0.3). Whole-pixel positions would be 0.3-0.6 px off on every one.
    const cv::Mat texture = blobTexture(320, 240);
    auto shifted = [&](double dx, double dy) {
        const cv::Matx23d m(1, 0, dx, 0, 1, dy);
        cv::Mat out;
        cv::warpAffine(texture, out, m, texture.size(), cv::INTER_CUBIC, cv::BORDER_REFLECT);
        return out;
    };
    const cv::Mat a = shifted(0.1, 0.2), b = shifted(0.5, -0.1);
    CornerParams p;
    CornerExtractor cx(p, a.size());
    std::vector<slam::Observation> oa(300), ob(300);
    const size_t na = cx.extract(a, cv::Mat(), oa), nb = cx.extract(b, cv::Mat(), ob);
    ASSERT_GT(na, 100u);
    double error_sum = 0.0;
    int pairs = 0;
    for (size_t i = 0; i < na; ++i) {
        for (size_t j = 0; j < nb; ++j) {
            const double du = static_cast<double>(ob[j].u_px - oa[i].u_px);
            const double dv = static_cast<double>(ob[j].v_px - oa[i].v_px);
            if (std::hypot(du - 0.4, dv + 0.3) <= 1.0) {
                error_sum += std::hypot(du - 0.4, dv + 0.3);
                ++pairs;
                break;
            }
        }
    }
    ASSERT_GT(pairs, static_cast<int>(na) / 2);
    EXPECT_LT(error_sum / pairs, 0.2) << pairs << " pairs";
}

TEST(CornerExtractor, SmoothingKeepsNoisyLowContrastCornersInPlace) {
    // Whiteout-like snow: a faint texture (a tenth of the blob texture's contrast) under
    // independent pixel noise in two frames, the second shifted by (4, 3) px. A corner repeats
    // when the second frame has one within 1 px of its shifted position; pixel noise moves
    // single-pixel maxima, the derivative scale of the smoothing keeps them.
    const cv::Mat texture = blobTexture(360, 280, 11);
    cv::Mat faint;
    texture.convertTo(faint, CV_32F, 0.1, 115.0);
    cv::RNG rng(5);
    auto frame = [&](int dx, int dy) {
        cv::Mat noise(240, 320, CV_32F);
        rng.fill(noise, cv::RNG::NORMAL, 0.0, 1.5);
        cv::Mat f = faint(cv::Rect(20 - dx, 20 - dy, 320, 240)) + noise, out;
        f.convertTo(out, CV_8U);
        return out;
    };
    const cv::Mat a = frame(0, 0), b = frame(4, 3);
    auto repeatability = [&](double sigma) {
        CornerParams p;
        p.smoothing_sigma_px = sigma;
        CornerExtractor cx(p, a.size());
        std::vector<slam::Observation> oa(300), ob(300);
        const size_t na = cx.extract(a, cv::Mat(), oa), nb = cx.extract(b, cv::Mat(), ob);
        int repeated = 0;
        for (size_t i = 0; i < na; ++i) {
            for (size_t j = 0; j < nb; ++j) {
                if (std::hypot(ob[j].u_px - oa[i].u_px - 4.0f, ob[j].v_px - oa[i].v_px - 3.0f) <= 1.0f) {
                    ++repeated;
                    break;
                }
            }
        }
        return na ? static_cast<double>(repeated) / static_cast<double>(na) : 0.0;
    };
    const double raw = repeatability(0.0), smoothed = repeatability(1.0);
    EXPECT_GT(smoothed, 1.3 * raw) << "raw " << raw << ", smoothed " << smoothed;
}

TEST(CornerExtractor, KeepsCapacityMaskAndSpread) {
    CornerParams p;
    p.capacity = 120;
    const cv::Mat img = blobTexture(640, 480);
    CornerExtractor cx(p, img.size());
    cv::Mat mask(480, 640, CV_8U, cv::Scalar(0));
    mask.rowRange(160, 480).setTo(255);  // ground below row 160
    std::vector<slam::Observation> out(500);
    const size_t n = cx.extract(img, mask, out);
    EXPECT_GT(n, 100u);
    EXPECT_LE(n, 120u);
    expectBelowAndSpread(std::span<const slam::Observation>(out.data(), n), 160.0f, 640);
    // A smaller output span caps the count too.
    EXPECT_EQ(cx.extract(img, mask, std::span<slam::Observation>(out.data(), 10)), 10u);
}

TEST(CornerExtractor, DescriptorsFollowTheTextureAndTellPatchesApart) {
    const cv::Mat img = blobTexture(320, 240, 11);
    // The same scene moved by (7, 5) pixels.
    const int dx = 7, dy = 5;
    cv::Mat moved(img.size(), CV_8U, cv::Scalar(0));
    img(cv::Rect(0, 0, img.cols - dx, img.rows - dy)).copyTo(moved(cv::Rect(dx, dy, img.cols - dx, img.rows - dy)));
    CornerParams p;
    p.capacity = 200;
    CornerExtractor cx(p, img.size());
    std::vector<slam::Observation> a(200), b(200);
    const size_t na = cx.extract(img, cv::Mat(), a);
    const size_t nb = cx.extract(moved, cv::Mat(), b);
    ASSERT_GT(na, 100u);
    ASSERT_GT(nb, 100u);
    int same = 0, compared = 0, nearest_right = 0, unrelated = 0, unrelated_pairs = 0;
    for (size_t i = 0; i < na; ++i) {
        // Away from the edges, where the shift brings in or drops pixels.
        if (a[i].u_px < 30 || a[i].v_px < 30 || a[i].u_px > img.cols - 40 || a[i].v_px > img.rows - 40)
            continue;
        int best = 1000;
        size_t best_j = nb;
        for (size_t j = 0; j < nb; ++j) {
            const int d = hamming(a[i].descriptor, b[j].descriptor);
            if (d < best) {
                best = d;
                best_j = j;
            }
            const bool partner = std::abs(b[j].u_px - a[i].u_px - dx) < 0.5f &&
                                 std::abs(b[j].v_px - a[i].v_px - dy) < 0.5f;
            if (partner) {
                ++compared;
                if (d == 0) ++same;
            } else if (std::hypot(b[j].u_px - a[i].u_px, b[j].v_px - a[i].v_px) > 40.0f) {
                unrelated += d;
                ++unrelated_pairs;
            }
        }
        if (best_j < nb && std::abs(b[best_j].u_px - a[i].u_px - dx) < 0.5f &&
            std::abs(b[best_j].v_px - a[i].v_px - dy) < 0.5f)
            ++nearest_right;
    }
    ASSERT_GT(compared, 40);
    // A moved patch gives the same bits; the nearest descriptor is the moved corner's.
    EXPECT_EQ(same, compared);
    EXPECT_GE(nearest_right, compared * 9 / 10);
    // Unrelated patches differ in about half their bits.
    ASSERT_GT(unrelated_pairs, 1000);
    const double mean_unrelated = static_cast<double>(unrelated) / unrelated_pairs;
    EXPECT_GT(mean_unrelated, 90.0);
    EXPECT_LT(mean_unrelated, 160.0);
}

TEST(CornerExtractor, RejectsWrongFramesAndFlatOnes) {
    CornerExtractor cx(CornerParams{}, cv::Size(320, 240));
    std::vector<slam::Observation> out(100);
    EXPECT_EQ(cx.extract(blobTexture(640, 480), cv::Mat(), out), 0u);                   // wrong size
    EXPECT_EQ(cx.extract(cv::Mat(240, 320, CV_16U, cv::Scalar(3)), cv::Mat(), out), 0u);  // type
    EXPECT_EQ(cx.extract(blobTexture(320, 240), cv::Mat(10, 10, CV_8U), out), 0u);      // mask size
    EXPECT_EQ(cx.extract(cv::Mat(240, 320, CV_8U, cv::Scalar(128)), cv::Mat(), out), 0u);  // flat
    EXPECT_EQ(cx.extract(blobTexture(320, 240), cv::Mat(240, 320, CV_8U, cv::Scalar(0)), out), 0u);
    EXPECT_GT(cx.extract(blobTexture(320, 240), cv::Mat(), out), 50u);
}

// White Gaussian noise of `sigma` around `mean` (a fixed generator per seed).
cv::Mat noiseFrame(int w, int h, double mean, double sigma, uint64_t seed) {
    cv::Mat img(h, w, CV_8U);
    cv::RNG rng(seed);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            img.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(mean + rng.gaussian(sigma));
    return img;
}

TEST(NoiseSigmaGray, MeasuresWhiteNoiseAndIgnoresShading) {
    for (const double sigma : {1.5, 3.0, 8.0}) {
        cv::Mat img = noiseFrame(320, 240, 120.0, sigma, 7);
        EXPECT_NEAR(noiseSigmaGray(img, cv::Mat()), sigma, 0.08 * sigma) << sigma;
        // A ramp of 0.3 gray levels per pixel under the same noise: the kernel cancels it.
        cv::Mat ramp(240, 320, CV_8U);
        for (int y = 0; y < 240; ++y)
            for (int x = 0; x < 320; ++x)
                ramp.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(60.0 + 0.3 * x + 0.2 * y + (img.at<uint8_t>(y, x) - 120.0));
        EXPECT_NEAR(noiseSigmaGray(ramp, cv::Mat()), sigma, 0.1 * sigma) << sigma;
    }
    // Only the mask counts: noisy left half, flat right half masked in.
    cv::Mat half = noiseFrame(320, 240, 120.0, 4.0, 9);
    half(cv::Rect(160, 0, 160, 240)).setTo(120);
    cv::Mat right(240, 320, CV_8U, cv::Scalar(0));
    right(cv::Rect(170, 0, 150, 240)).setTo(255);
    EXPECT_EQ(noiseSigmaGray(half, right), 0.0);
    cv::Mat left(240, 320, CV_8U, cv::Scalar(0));
    left(cv::Rect(0, 0, 150, 240)).setTo(255);
    EXPECT_NEAR(noiseSigmaGray(half, left), 4.0, 0.3);
    EXPECT_EQ(noiseSigmaGray(half, cv::Mat(240, 320, CV_8U, cv::Scalar(0))), 0.0);
}

// The absolute floor passes the stated share of a noise frame's local maxima (a frame of
// another seed than the calibration's), so that noise alone fills no capacity, while the
// relative threshold fills it; corners of a real texture over the same noise pass.
TEST(CornerExtractor, NoiseFloorPassesTheFalseAlarmRateOfNoise) {
    const cv::Size size(320, 240);
    const double interior = (size.width - 2.0 * CornerExtractor::kBorderPx) * (size.height - 2.0 * CornerExtractor::kBorderPx);
    for (const double alpha : {1e-2, 1e-3}) {
        CornerParams p;
        p.capacity = 3000;
        p.min_distance_px = 0.0;
        p.quality = 1e-9;
        p.noise_gray = 2.0;
        p.noise_false_alarm = alpha;
        CornerExtractor cx(p, size);
        ASSERT_GT(cx.unitFloor(), 0.0);
        EXPECT_GT(cx.noiseMaximaPerPixel(), 0.01);
        std::vector<slam::Observation> out(3000);
        double passed = 0.0;
        for (uint64_t seed = 1; seed <= 4; ++seed) {
            cx.extract(noiseFrame(size.width, size.height, 128.0, 2.0, seed), cv::Mat(), out);
            passed += static_cast<double>(cx.lastCandidates());
        }
        const double expected = 4.0 * alpha * cx.noiseMaximaPerPixel() * interior;
        EXPECT_GT(passed, 0.5 * expected) << alpha;
        EXPECT_LT(passed, 2.0 * expected + 3.0) << alpha;
    }
    // Relative threshold alone: noise fills the capacity.
    CornerParams rel;
    rel.capacity = 300;
    CornerExtractor cr(rel, size);
    std::vector<slam::Observation> out(300);
    EXPECT_EQ(cr.extract(noiseFrame(size.width, size.height, 128.0, 2.0, 5), cv::Mat(), out), 300u);
    // With the floor (alpha 1e-3), noise gives almost nothing, the texture over it plenty.
    CornerParams fl = rel;
    fl.noise_gray = 2.0;
    CornerExtractor cf(fl, size);
    EXPECT_LT(cf.extract(noiseFrame(size.width, size.height, 128.0, 2.0, 5), cv::Mat(), out), 30u);
    // A texture of 0.3 x the blobs' range over the same noise.
    const cv::Mat blobs = blobTexture(size.width, size.height);
    const cv::Mat noise = noiseFrame(size.width, size.height, 128.0, 2.0, 6);
    cv::Mat textured(size, CV_8U);
    for (int y = 0; y < size.height; ++y)
        for (int x = 0; x < size.width; ++x)
            textured.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(
                50.0 + 0.3 * blobs.at<uint8_t>(y, x) + (noise.at<uint8_t>(y, x) - 128.0));
    EXPECT_GT(cf.extract(textured, cv::Mat(), out), 200u);
    // Measured on the frame: a contrast stretch of the same noise passes as little.
    CornerParams mf = rel;
    mf.noise_from_frame = true;
    CornerExtractor cm(mf, size);
    cv::Mat stretched = noiseFrame(size.width, size.height, 128.0, 6.0, 5);
    EXPECT_LT(cm.extract(stretched, cv::Mat(), out), 30u);
    EXPECT_NEAR(cm.lastNoiseGray(), 6.0, 0.5);
}

TEST(CornerExtractor, DoesNotAllocate) {
    const cv::Mat img = blobTexture(640, 480);
    CornerExtractor cx(CornerParams{}, img.size());
    std::vector<slam::Observation> out(300);
    ASSERT_GT(cx.extract(img, cv::Mat(), out), 200u);
    uint64_t allocations = 0;
    size_t n = 0;
    {
        snomote::test::AllocCounter counter;
        n = cx.extract(img, cv::Mat(), out);
        allocations = counter.count();
    }
    EXPECT_GT(n, 200u);
    EXPECT_EQ(allocations, 0u);
    // With the absolute floor measured on the frame too.
    CornerParams p;
    p.noise_from_frame = true;
    CornerExtractor cf(p, img.size());
    ASSERT_GT(cf.extract(img, cv::Mat(), out), 200u);
    {
        snomote::test::AllocCounter counter;
        n = cf.extract(img, cv::Mat(), out);
        allocations = counter.count();
    }
    EXPECT_GT(n, 200u);
    EXPECT_EQ(allocations, 0u);
}

}  // namespace
}  // namespace snomote::features
