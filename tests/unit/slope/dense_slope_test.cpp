// Dense structure-tensor slope estimates (thesis 3.2.3) on synthetic oriented textures.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "snomote/core/config.h"
#include "snomote/slope/slope_map.h"

namespace snomote::slope {
namespace {

constexpr double kPi = std::numbers::pi;

// A sinusoidal grating whose lines run at `deg` clockwise on screen (image axes), plus noise.
cv::Mat grating(int w, int h, double deg, double period_px, double noise, uint64_t seed) {
    cv::Mat img(h, w, CV_8U);
    const double a = -deg * kPi / 180.0;  // clockwise on screen = counter-clockwise of -deg
    // Lines along (cos a, -sin a) in image axes; intensity varies along the normal.
    const double nx = std::sin(a);
    const double ny = std::cos(a);
    cv::RNG rng(seed);
    for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
            const double phase = 2.0 * kPi * (x * nx + y * ny) / period_px;
            const double v = 128.0 + 60.0 * std::sin(phase) + rng.gaussian(noise);
            img.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(v);
        }
    }
    return img;
}

// Noise smeared along direction `deg` (clockwise on screen): a texture like wind
// ripples, oriented but irregular. Smeared horizontally, then rotated (no staircase bias).
cv::Mat streaks(int w, int h, double deg, uint64_t seed) {
    const int big = 2 * std::max(w, h);
    cv::Mat noise(big, big, CV_32F);
    cv::RNG rng(seed);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, 40.0);
    cv::Mat smeared;
    cv::blur(noise, smeared, cv::Size(21, 1));
    cv::GaussianBlur(smeared, smeared, cv::Size(0, 0), 1.0);
    // getRotationMatrix2D: positive angles turn counter-clockwise on screen.
    const cv::Mat rot = cv::getRotationMatrix2D(cv::Point2f(big / 2.0f, big / 2.0f), -deg, 1.0);
    cv::Mat rotated;
    cv::warpAffine(smeared, rotated, rot, smeared.size(), cv::INTER_LINEAR);
    cv::Mat out;
    rotated(cv::Rect((big - w) / 2, (big - h) / 2, w, h)).convertTo(out, CV_8U, 6.0, 128.0);
    return out;
}

double signedAngleDiff(double a, double b) {
    double d = a - b;
    while (d > 90.0) d -= 180.0;
    while (d <= -90.0) d += 180.0;
    return d;
}
double angleDiff(double a, double b) {
    return std::abs(signedAngleDiff(a, b));
}

struct Errors {
    int valid = 0;
    double median = 0.0;
    double max = 0.0;
    double bias = 0.0;  // mean signed error
};

Errors orientationErrors(const SlopeGrid& g, double truth) {
    std::vector<double> e;
    Errors out;
    for (int r = 0; r < g.rows; ++r) {
        for (int c = 0; c < g.cols; ++c) {
            if (!g.valid.at<uint8_t>(r, c)) continue;
            const double d =
                signedAngleDiff(static_cast<double>(g.orientation_deg.at<float>(r, c)), truth);
            e.push_back(std::abs(d));
            out.bias += d;
        }
    }
    out.valid = static_cast<int>(e.size());
    if (e.empty()) return out;
    out.bias /= static_cast<double>(e.size());
    std::sort(e.begin(), e.end());
    out.median = e[e.size() / 2];
    out.max = e.back();
    return out;
}

TEST(DenseSlope, GratingOrientationAtKnownAngles) {
    DenseSlopeEstimator est;
    DenseParams p;
    ASSERT_TRUE(est.init(320, 240, p));
    SlopeGrid grid;
    for (const double deg : {-75.0, -40.0, -20.0, -5.0, 0.0, 3.0, 12.5, 30.0, 60.0, 90.0}) {
        const cv::Mat img = grating(320, 240, deg, 9.0, 4.0, 7);
        ASSERT_TRUE(est.estimate(img, cv::Mat(), grid));
        const Errors e = orientationErrors(grid, deg);
        EXPECT_GT(e.valid, grid.rows * grid.cols * 8 / 10) << deg;
        // A box window over a grating of non-integral period leaves ~0.5 degree of bias.
        EXPECT_LT(e.median, 0.8) << deg;
        EXPECT_LT(std::abs(e.bias), 0.2) << deg << " bias " << e.bias;
        EXPECT_LT(e.max, 2.0) << deg;
    }
}

TEST(DenseSlope, IrregularStreaksAtKnownAngles) {
    DenseSlopeEstimator est;
    DenseParams p;
    ASSERT_TRUE(est.init(320, 240, p));
    SlopeGrid grid;
    for (const double deg : {-30.0, -10.0, 0.0, 8.0, 25.0}) {
        const cv::Mat img = streaks(320, 240, deg, 11);
        ASSERT_TRUE(est.estimate(img, cv::Mat(), grid));
        const Errors e = orientationErrors(grid, deg);
        EXPECT_GT(e.valid, grid.rows * grid.cols / 2) << deg;
        // Irregular texture: each window scatters by a degree or two; the bias left is mostly
        // the bilinear rotation that made the texture.
        EXPECT_LT(e.median, 2.0) << deg;
        EXPECT_LT(std::abs(e.bias), 1.0) << deg << " bias " << e.bias << " median " << e.median;
    }
}

TEST(DenseSlope, CalibrationMapsOrientationToSlope) {
    DenseSlopeEstimator est;
    DenseParams p;
    p.calibration.gain = 0.8;
    p.calibration.offset_deg = 2.0;
    ASSERT_TRUE(est.init(160, 120, p));
    SlopeGrid grid;
    ASSERT_TRUE(est.estimate(grating(160, 120, 20.0, 8.0, 2.0, 3), cv::Mat(), grid));
    ASSERT_GT(grid.validCount(), 0);
    for (int r = 0; r < grid.rows; ++r) {
        for (int c = 0; c < grid.cols; ++c) {
            if (!grid.valid.at<uint8_t>(r, c)) continue;
            EXPECT_NEAR(grid.slope_deg.at<float>(r, c),
                        0.8 * static_cast<double>(grid.orientation_deg.at<float>(r, c)) + 2.0,
                        1e-4);
        }
    }
}

TEST(DenseSlope, MaskExcludesSkyAndTheHorizonEdge) {
    // A bright sky above a tilted horizon, a grating at -15 degrees below it: the horizon is the
    // strongest edge in the frame and must not pull the estimates toward its own angle.
    const int w = 320, h = 240;
    cv::Mat img = grating(w, h, -15.0, 8.0, 3.0, 5);
    cv::Mat mask(h, w, CV_8U, cv::Scalar(0));
    for (int x = 0; x < w; ++x) {
        const int horizon = 80 + x / 4;  // a 14 degree step edge, 1 degree off the texture
        for (int y = 0; y < h; ++y) {
            if (y < horizon)
                img.at<uint8_t>(y, x) = 250;
            else
                mask.at<uint8_t>(y, x) = 255;
        }
    }
    DenseSlopeEstimator est;
    DenseParams p;
    ASSERT_TRUE(est.init(w, h, p));
    SlopeGrid grid;
    ASSERT_TRUE(est.estimate(img, mask, grid));
    int valid = 0;
    for (int r = 0; r < grid.rows; ++r) {
        for (int c = 0; c < grid.cols; ++c) {
            if (!grid.valid.at<uint8_t>(r, c)) continue;
            ++valid;
            EXPECT_NE(mask.at<uint8_t>(grid.centerY(r), grid.centerX(c)), 0);
            EXPECT_LT(angleDiff(static_cast<double>(grid.orientation_deg.at<float>(r, c)), -15.0),
                      1.5);
        }
    }
    EXPECT_GT(valid, 300);
    // Every cell whose window is at least 60% ground near the border exists; cells in the sky
    // do not.
    EXPECT_EQ(grid.valid.at<uint8_t>(0, 0), 0);
}

TEST(DenseSlope, CoherenceSeparatesTextureFromNoise) {
    DenseSlopeEstimator est;
    DenseParams p;
    p.min_coherence = 0.0;
    ASSERT_TRUE(est.init(160, 120, p));
    SlopeGrid oriented, isotropic;
    ASSERT_TRUE(est.estimate(grating(160, 120, 10.0, 8.0, 2.0, 1), cv::Mat(), oriented));
    cv::Mat noise(120, 160, CV_8U);
    cv::RNG rng(9);
    rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
    ASSERT_TRUE(est.estimate(noise, cv::Mat(), isotropic));
    const double cOriented = cv::mean(oriented.confidence, oriented.valid)[0];
    const double cNoise = cv::mean(isotropic.confidence, isotropic.valid)[0];
    EXPECT_GT(cOriented, 0.9);
    EXPECT_LT(cNoise, 0.2);
    EXPECT_LT(cv::mean(oriented.variance_deg2, oriented.valid)[0],
              cv::mean(isotropic.variance_deg2, isotropic.valid)[0]);
}

// An isotropic band-limited texture (random cosines, wavelengths 12-36 cm, every direction)
// on a plane that falls to the right across the line of sight by `alpha_deg`, seen by a level
// camera `height_m` above it, tilted down by `tilt_deg`. Analytic ray casting, no renderer.
cv::Mat inclinedPlane(int w, int h, double fx, double tilt_deg, double height_m, double alpha_deg,
                      uint64_t seed, cv::Mat& mask) {
    const double tilt = tilt_deg * kPi / 180.0, alpha = alpha_deg * kPi / 180.0;
    // World: x forward, y right, z up. Camera axes (right, down, optical) in world coordinates.
    const cv::Vec3d right(0, 1, 0), down(-std::sin(tilt), 0, -std::cos(tilt)),
        fwd(std::cos(tilt), 0, -std::sin(tilt));
    // Plane through (0, 0, -height): normal tilted towards +y (falls to the right).
    const cv::Vec3d n(0, std::sin(alpha), std::cos(alpha));
    const cv::Vec3d p0(0, 0, -height_m);
    // In-plane orthonormal axes.
    const cv::Vec3d s1(1, 0, 0);
    const cv::Vec3d s2 = n.cross(s1);
    cv::RNG rng(seed);
    struct Wave {
        double kx, ky, phase;
    };
    // Directions stratified over the half circle so that no direction dominates.
    std::vector<Wave> waves(128);
    for (size_t i = 0; i < waves.size(); ++i) {
        Wave& wv = waves[i];
        const double dir = (static_cast<double>(i) + rng.uniform(0.0, 1.0)) * kPi /
                           static_cast<double>(waves.size());
        const double lambda = std::exp(rng.uniform(std::log(0.12), std::log(0.36)));
        wv = {2.0 * kPi * std::cos(dir) / lambda, 2.0 * kPi * std::sin(dir) / lambda,
              rng.uniform(0.0, 2.0 * kPi)};
    }
    cv::Mat img(h, w, CV_8U, cv::Scalar(0));
    mask = cv::Mat(h, w, CV_8U, cv::Scalar(0));
    const double cx = (w - 1) / 2.0, cy = (h - 1) / 2.0;
    for (int v = 0; v < h; ++v)
        for (int u = 0; u < w; ++u) {
            const cv::Vec3d d = fwd + ((u - cx) / fx) * right + ((v - cy) / fx) * down;
            const double dn = d.dot(n);
            if (dn >= -1e-6) continue;
            const double t = p0.dot(n) / dn;
            if (t * std::sqrt(d.dot(d)) > 4.0) continue;  // beyond 4 m the texture would alias
            const cv::Vec3d q = t * d - p0;
            const double a = q.dot(s1), b = q.dot(s2);
            double sum = 0.0;
            for (const Wave& wv : waves) sum += std::cos(wv.kx * a + wv.ky * b + wv.phase);
            img.at<uint8_t>(v, u) =
                cv::saturate_cast<uint8_t>(128.0 + 60.0 * sum / std::sqrt(waves.size()));
            mask.at<uint8_t>(v, u) = 255;
        }
    return img;
}

TEST(DenseSlope, GeometricInversionAtTheImageCentre) {
    // tan(alpha) = cos(tilt) tan(orientation) on the optical axis.
    const double tilt = 8.0 * kPi / 180.0;
    for (const double o : {-20.0, -5.0, 0.0, 7.0, 30.0}) {
        const double expected = std::atan(std::cos(tilt) * std::tan(o * kPi / 180.0)) * 180.0 / kPi;
        EXPECT_NEAR(slopeFromOrientationDeg(o, 0.0, 0.0, 560.0, 560.0, tilt), expected, 1e-9) << o;
    }
    // Flat ground: horizontal texture at the centre, tilted lines towards the bottom corners
    // (falling to the right at the bottom right, to the left at the bottom left) read zero.
    EXPECT_NEAR(slopeFromOrientationDeg(0.0, 0.0, 0.3, 560.0, 560.0, tilt), 0.0, 1e-9);
    const double x = 0.55, y = 0.43;  // bottom right of a 640x480 frame at f = 560
    const double zeroAt = [&] {
        double lo = -30.0, hi = 30.0;  // the orientation that reads zero slope
        for (int i = 0; i < 60; ++i) {
            const double mid = 0.5 * (lo + hi);
            (slopeFromOrientationDeg(mid, x, y, 560.0, 560.0, tilt) > 0.0 ? hi : lo) = mid;
        }
        return 0.5 * (lo + hi);
    }();
    EXPECT_GT(zeroAt, 5.0);
    EXPECT_LT(zeroAt, 15.0);
    EXPECT_NEAR(slopeFromOrientationDeg(-zeroAt, -x, y, 560.0, 560.0, tilt), 0.0, 1e-6);
}

TEST(DenseSlope, InclinedTexturedPlaneAtKnownAngles) {
    const int w = 320, h = 240;
    const double fx = 280.0, tilt = 8.0;
    DenseParams p;
    p.neighbourhood_px = 41;
    p.camera = {fx, fx, (w - 1) / 2.0, (h - 1) / 2.0, w, tilt};
    DenseSlopeEstimator est;
    ASSERT_TRUE(est.init(w, h, p));
    DenseParams raw = p;
    raw.camera = SlopeCamera{};
    DenseSlopeEstimator estRaw;
    ASSERT_TRUE(estRaw.init(w, h, raw));
    SlopeGrid grid, gridRaw;
    for (const double alpha : {-12.0, -4.0, 0.0, 6.0, 15.0}) {
        std::vector<double> err, errRaw;
        for (const uint64_t seed : {5u, 6u, 7u}) {
            cv::Mat mask;
            const cv::Mat img = inclinedPlane(w, h, fx, tilt, 0.45, alpha, seed, mask);
            ASSERT_TRUE(est.estimate(img, mask, grid));
            ASSERT_TRUE(estRaw.estimate(img, mask, gridRaw));
            for (int r = 0; r < grid.rows; ++r)
                for (int c = 0; c < grid.cols; ++c) {
                    if (!grid.valid.at<uint8_t>(r, c)) continue;
                    // The plane's inclination across this pixel's line of sight: a ray turned by
                    // psi to the right sees atan(tan(alpha) cos(psi)).
                    const double xn = (grid.centerX(c) - (w - 1) / 2.0) / fx;
                    const double yn = (grid.centerY(r) - (h - 1) / 2.0) / fx;
                    const double t = tilt * kPi / 180.0;
                    const double psi = std::atan2(xn, std::cos(t) - yn * std::sin(t));
                    const double truth =
                        std::atan(std::tan(alpha * kPi / 180.0) * std::cos(psi)) * 180.0 / kPi;
                    err.push_back(static_cast<double>(grid.slope_deg.at<float>(r, c)) - truth);
                    errRaw.push_back(static_cast<double>(gridRaw.slope_deg.at<float>(r, c)) -
                                     truth);
                }
        }
        ASSERT_GT(err.size(), 100u) << alpha;
        std::sort(err.begin(), err.end());
        std::sort(errRaw.begin(), errRaw.end());
        const double med = err[err.size() / 2];
        // The texture is random: single windows scatter by a few degrees; the median is the
        // geometry's.
        EXPECT_LT(std::abs(med), 1.0) << alpha;
        const double iqr = err[err.size() * 3 / 4] - err[err.size() / 4];
        EXPECT_LT(iqr, 8.0) << alpha;
        // Without the inversion the perspective tilt towards the image's sides spreads the
        // errors more (the estimator is not merely reading the angle off the texture).
        const double iqrRaw = errRaw[errRaw.size() * 3 / 4] - errRaw[errRaw.size() / 4];
        EXPECT_GT(iqrRaw, iqr) << alpha;
    }
}

// The inversion for a tilted chassis against an independent forward model: rotate the camera
// like the simulator (ZYX roll, pitch; the camera pitched down by the mount tilt), take a
// plane's least-foreshortened direction n x d, project it, and invert its image orientation.
TEST(DenseSlope, GeometricInversionWithChassisAttitude) {
    using V = std::array<double, 3>;
    auto crossV = [](const V& a, const V& b) {
        return V{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
    };
    auto dot = [](const V& a, const V& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
    auto unit = [&](const V& a) {
        const double n = std::sqrt(dot(a, a));
        return V{a[0] / n, a[1] / n, a[2] / n};
    };
    const double fx = 560.0, fy = 560.0, tilt = 8.0 * kPi / 180.0;
    double maxLevelError = 0.0;
    for (const double rollDeg : {-12.0, 0.0, 7.0}) {
        for (const double pitchDeg : {-9.0, 0.0, 5.0}) {
            const double ro = rollDeg * kPi / 180.0, pi = pitchDeg * kPi / 180.0;
            // World <- body: Ry(pitch) Rx(roll) applied to a body vector.
            auto toWorld = [&](const V& b) {
                const V r1{b[0], std::cos(ro) * b[1] - std::sin(ro) * b[2],
                           std::sin(ro) * b[1] + std::cos(ro) * b[2]};
                return V{std::cos(pi) * r1[0] + std::sin(pi) * r1[2], r1[1],
                         -std::sin(pi) * r1[0] + std::cos(pi) * r1[2]};
            };
            const V cx = toWorld({0.0, -1.0, 0.0});
            const V cy = toWorld({-std::sin(tilt), 0.0, -std::cos(tilt)});
            const V cz = toWorld({std::cos(tilt), 0.0, -std::sin(tilt)});
            // Planes inclined across each line of sight by alpha (no slope along it, the
            // inversion's model: one orientation measures one angle).
            for (const double alphaDeg : {-15.0, -4.0, 9.0}) {
                const double al = alphaDeg * kPi / 180.0;
                for (const double x : {-0.5, 0.0, 0.4}) {
                    for (const double y : {0.1, 0.25, 0.42}) {
                        const V d{x * cx[0] + y * cy[0] + cz[0], x * cx[1] + y * cy[1] + cz[1],
                                  x * cx[2] + y * cy[2] + cz[2]};
                        const V r = unit(crossV(d, V{0.0, 0.0, 1.0}));
                        const V n{std::sin(al) * r[0], std::sin(al) * r[1], std::cos(al) + std::sin(al) * r[2]};
                        const V t = crossV(n, d);
                        const V tc{dot(t, cx), dot(t, cy), dot(t, cz)};
                        const double o =
                            std::atan2(fy * (tc[1] - y * tc[2]), fx * (tc[0] - x * tc[2])) * 180.0 / kPi;
                        EXPECT_NEAR(slopeFromOrientationDeg(o, x, y, fx, fy, tilt, ro, pi), alphaDeg, 1e-6)
                            << rollDeg << " " << pitchDeg << " " << x << " " << y;
                        // The level-chassis inversion plus the roll: what it replaces.
                        maxLevelError = std::max(
                            maxLevelError, std::abs(slopeFromOrientationDeg(o, x, y, fx, fy, tilt) + rollDeg - alphaDeg));
                    }
                }
            }
        }
    }
    EXPECT_GT(maxLevelError, 1.0);
}

TEST(DenseSlope, EstimateWithAttitudeUsesTheInversionPerCell) {
    const int w = 320, h = 240;
    DenseParams p;
    p.neighbourhood_px = 31;
    p.min_depression_deg = 0.0;
    p.camera = {280.0, 280.0, (w - 1) / 2.0, (h - 1) / 2.0, w, 8.0};
    DenseSlopeEstimator est;
    ASSERT_TRUE(est.init(w, h, p));
    const cv::Mat img = grating(w, h, 12.0, 7.0, 2.0, 4);
    SlopeGrid level, tilted, again;
    ASSERT_TRUE(est.estimate(img, cv::Mat(), level));
    ASSERT_TRUE(est.estimate(img, cv::Mat(), 6.0, -4.0, tilted));
    ASSERT_TRUE(est.estimate(img, cv::Mat(), 0.0, 0.0, again));
    ASSERT_GT(tilted.validCount(), 100);
    const double t = 8.0 * kPi / 180.0;
    for (int r = 0; r < tilted.rows; ++r) {
        for (int c = 0; c < tilted.cols; ++c) {
            if (!tilted.valid.at<uint8_t>(r, c)) continue;
            const double x = (tilted.centerX(c) - (w - 1) / 2.0) / 280.0;
            const double y = (tilted.centerY(r) - (h - 1) / 2.0) / 280.0;
            const double o = tilted.orientation_deg.at<float>(r, c);
            EXPECT_NEAR(tilted.slope_deg.at<float>(r, c),
                        slopeFromOrientationDeg(o, x, y, 280.0, 280.0, t, 6.0 * kPi / 180.0, -4.0 * kPi / 180.0),
                        1e-3);
            // Zero attitude is the level inversion.
            EXPECT_NEAR(again.slope_deg.at<float>(r, c), level.slope_deg.at<float>(r, c), 1e-5);
        }
    }
}

TEST(DenseSlope, NoEstimatesNearTheHorizon) {
    // Level camera tilted 8 degrees down at f = 280: the horizon is row 119.5 - 280 tan(8 deg)
    // = 80.1; a 2 degree depression is row 80.1 + ~9.8 = 89.9 (as atan: 119.5 + 280 tan(-6 deg)).
    const int w = 320, h = 240;
    DenseParams p;
    p.neighbourhood_px = 15;
    p.min_ground_fraction = 0.0;
    p.camera = {280.0, 280.0, (w - 1) / 2.0, (h - 1) / 2.0, w, 8.0};
    p.min_depression_deg = 2.0;
    DenseSlopeEstimator est;
    ASSERT_TRUE(est.init(w, h, p));
    SlopeGrid grid;
    ASSERT_TRUE(est.estimate(grating(w, h, 0.0, 6.0, 1.0, 2), cv::Mat(), grid));
    const double limitRow = (h - 1) / 2.0 + 280.0 * std::tan(-6.0 * kPi / 180.0);
    for (int r = 0; r < grid.rows; ++r) {
        const bool far = grid.centerY(r) < limitRow;
        for (int c = 0; c < grid.cols; ++c)
            EXPECT_EQ(grid.valid.at<uint8_t>(r, c) != 0, !far) << r << " " << c;
    }
    // Reloadable: 0 estimates up to the horizon (row 84, 0.8 degrees below it), not above.
    p.min_depression_deg = 0.0;
    est.setTuning(p);
    ASSERT_TRUE(est.estimate(grating(w, h, 0.0, 6.0, 1.0, 2), cv::Mat(), grid));
    EXPECT_TRUE(grid.valid.at<uint8_t>(10, grid.cols / 2));
    EXPECT_FALSE(grid.valid.at<uint8_t>(9, grid.cols / 2));
}

TEST(DenseSlope, WindowSpansAFixedGroundPatch) {
    // f = 280, 0.45 m high, tilt 8 deg: side = 280 * 0.5 * sin(depression) / 0.45, clamped to
    // [21, 61], and near the bottom no more than 2 * rows-to-border + 21.
    const int w = 320, h = 240;
    DenseParams p;
    p.neighbourhood_px = 61;
    p.min_window_px = 21;
    p.window_ground_m = 0.5;
    p.min_depression_deg = 0.0;
    p.camera = {280.0, 280.0, (w - 1) / 2.0, (h - 1) / 2.0, w, 8.0, 0.45};
    DenseSlopeEstimator est;
    ASSERT_TRUE(est.init(w, h, p));
    const int c = w / p.spacing_px / 2;
    int last = 0;
    bool grew = false, capped = false;
    for (int r = 0; r < h / p.spacing_px; ++r) {
        const int v = p.spacing_px / 2 + r * p.spacing_px;
        const double x = (p.spacing_px / 2 + c * p.spacing_px - (w - 1) / 2.0) / 280.0;
        const double y = (v - (h - 1) / 2.0) / 280.0;
        // Depression of the ray (x, y, 1) for the level camera tilted 8 degrees down.
        const double t = 8.0 * kPi / 180.0;
        const double dep = std::max(0.0, (y * std::cos(t) + std::sin(t)) / std::sqrt(x * x + y * y + 1.0));
        int side = std::clamp(static_cast<int>(280.0 * 0.5 * dep / 0.45), 21, 61);
        const int room = std::min(v, h - 1 - v);
        side = std::max(21, std::min(side, 2 * room + 21));
        EXPECT_EQ(est.windowSidePx(r, c), 2 * (side / 2) + 1) << r;
        if (v < 200) {
            EXPECT_GE(est.windowSidePx(r, c), last) << r;
            grew = grew || est.windowSidePx(r, c) > last;
        } else if (est.windowSidePx(r, c) < last) {
            capped = true;
        }
        last = est.windowSidePx(r, c);
    }
    EXPECT_TRUE(grew);
    EXPECT_TRUE(capped);
    EXPECT_EQ(est.windowSidePx(2, c), 21);  // near the horizon: the smallest window
    // A smaller window sees a small patch of another orientation the large one outvotes.
    cv::Mat img = grating(w, h, 0.0, 6.0, 1.0, 5);
    grating(24, 24, 40.0, 6.0, 1.0, 6).copyTo(img(cv::Rect(148, 100, 24, 24)));
    SlopeGrid grid;
    ASSERT_TRUE(est.estimate(img, cv::Mat(), grid));
    const int rr = 112 / p.spacing_px, cc = 160 / p.spacing_px;
    ASSERT_TRUE(grid.valid.at<uint8_t>(rr, cc));
    const double small = std::abs(static_cast<double>(grid.orientation_deg.at<float>(rr, cc)));
    DenseParams fixed = p;
    fixed.window_ground_m = 0.0;
    DenseSlopeEstimator big;
    ASSERT_TRUE(big.init(w, h, fixed));
    ASSERT_TRUE(big.estimate(img, cv::Mat(), grid));
    EXPECT_LT(est.windowSidePx(rr, cc), big.windowSidePx(rr, cc));
    EXPECT_GT(small, std::abs(static_cast<double>(grid.orientation_deg.at<float>(rr, cc))) + 3.0);
}

TEST(DenseSlope, HorizonClearanceBelowACrest) {
    // Sky above row 60 except a crest whose top is row 120 in columns 200-239: with clearance
    // 1 (15 px for a 31 px window) cells within 15 rows below the lowest top among their
    // window's columns give no estimate; without, they do.
    const int w = 320, h = 240;
    DenseParams p;
    p.neighbourhood_px = 31;
    p.min_ground_fraction = 0.3;
    p.min_depression_deg = 0.0;
    cv::Mat mask(h, w, CV_8U, cv::Scalar(0));
    mask.rowRange(60, h).setTo(255);
    mask(cv::Rect(200, 60, 40, 60)).setTo(0);
    const cv::Mat img = grating(w, h, 0.0, 6.0, 1.0, 3);
    SlopeGrid off, on;
    DenseSlopeEstimator a;
    ASSERT_TRUE(a.init(w, h, p));
    ASSERT_TRUE(a.estimate(img, mask, off));
    p.horizon_clearance = 1.0;
    DenseSlopeEstimator b;
    ASSERT_TRUE(b.init(w, h, p));
    ASSERT_TRUE(b.estimate(img, mask, on));
    int cut = 0;
    for (int r = 0; r < on.rows; ++r)
        for (int c = 0; c < on.cols; ++c) {
            const int u = on.centerX(c), v = on.centerY(r);
            const int x0 = std::max(0, u - 15), x1 = std::min(w, u + 16);
            const int top = (x1 > 200 && x0 < 240) ? 120 : 60;
            if (v - top < 15) {
                EXPECT_FALSE(on.valid.at<uint8_t>(r, c)) << r << " " << c;
                cut += off.valid.at<uint8_t>(r, c) ? 1 : 0;
            } else {
                EXPECT_EQ(on.valid.at<uint8_t>(r, c), off.valid.at<uint8_t>(r, c)) << r << " " << c;
            }
        }
    EXPECT_GT(cut, 10);
    // Reloadable: 0 turns it off.
    p.horizon_clearance = 0.0;
    b.setTuning(p);
    ASSERT_TRUE(b.estimate(img, mask, on));
    EXPECT_EQ(cv::countNonZero(on.valid != off.valid), 0);
}

TEST(DenseSlope, GradientNormKeepsAStrongEdgeFromDominating) {
    // A faint grating at 10 degrees plus one bright bar at 40 degrees through the window:
    // energy weighting (0) is pulled towards the bar, one vote per pixel (2) much less.
    const int w = 96, h = 96;
    cv::Mat img = grating(w, h, 10.0, 5.0, 0.5, 9);
    img.convertTo(img, CV_8U, 0.15, 128.0 * 0.85);
    cv::line(img, cv::Point(10, 10), cv::Point(86, 10 + static_cast<int>(76 * std::tan(40.0 * kPi / 180.0))),
             cv::Scalar(255), 3);
    double err[3] = {0, 0, 0};
    for (int norm = 0; norm <= 2; ++norm) {
        DenseParams p;
        p.spacing_px = 48;
        p.neighbourhood_px = 81;
        p.min_gradient_energy = 0.0;
        p.gradient_norm = norm;
        DenseSlopeEstimator est;
        ASSERT_TRUE(est.init(w, h, p));
        SlopeGrid grid;
        ASSERT_TRUE(est.estimate(img, cv::Mat(), grid));
        ASSERT_TRUE(grid.valid.at<uint8_t>(0, 0));
        err[norm] = angleDiff(grid.orientation_deg.at<float>(0, 0), 10.0);
    }
    EXPECT_LT(err[2], err[0]);
    EXPECT_LE(err[1], err[0]);
    EXPECT_LT(err[2], 5.0);
    // Out of range.
    DenseParams bad;
    bad.gradient_norm = 3;
    DenseSlopeEstimator est;
    EXPECT_FALSE(est.init(w, h, bad));
}

TEST(DenseSlope, TexturelessAndBadInput) {
    DenseSlopeEstimator est;
    ASSERT_TRUE(est.init(160, 120, DenseParams{}));
    SlopeGrid grid;
    const cv::Mat flat(120, 160, CV_8U, cv::Scalar(200));
    ASSERT_TRUE(est.estimate(flat, cv::Mat(), grid));
    EXPECT_EQ(grid.validCount(), 0);
    EXPECT_FALSE(est.estimate(cv::Mat(100, 160, CV_8U, cv::Scalar(0)), cv::Mat(), grid));
    EXPECT_FALSE(est.estimate(cv::Mat(120, 160, CV_8UC3, cv::Scalar(0)), cv::Mat(), grid));
    EXPECT_FALSE(est.estimate(flat, cv::Mat(120, 100, CV_8U), grid));
    DenseParams bad;
    bad.neighbourhood_px = 323;
    EXPECT_FALSE(DenseSlopeEstimator().init(160, 120, bad));
}

TEST(DenseSlope, ParamsFromConfig) {
    core::Config cfg;
    cfg.slope.grid_spacing_px = 12;
    cfg.slope.calib_gain = 0.9;
    const DenseParams p = denseParamsFromConfig(cfg);
    EXPECT_EQ(p.spacing_px, 12);
    EXPECT_DOUBLE_EQ(p.calibration.gain, 0.9);
}

TEST(SlopeGrid, LookupNearestCell) {
    SlopeGrid g;
    g.allocate(64, 48, 8);
    EXPECT_EQ(g.rows, 6);
    EXPECT_EQ(g.cols, 8);
    g.valid.at<uint8_t>(2, 3) = 1;
    g.slope_deg.at<float>(2, 3) = 7.5f;
    g.confidence.at<float>(2, 3) = 0.5f;
    float s = 0.0f, c = 0.0f;
    EXPECT_TRUE(g.lookup(3 * 8 + 1.0, 2 * 8 + 7.9, s, c));
    EXPECT_FLOAT_EQ(s, 7.5f);
    EXPECT_FALSE(g.lookup(4 * 8 + 0.1, 2 * 8, s, c));
    EXPECT_FALSE(g.lookup(-1.0, 0.0, s, c));
    EXPECT_FALSE(g.lookup(64.0, 10.0, s, c));
}

}  // namespace
}  // namespace snomote::slope
