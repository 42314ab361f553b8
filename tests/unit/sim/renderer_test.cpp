#include "snomote/sim/renderer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "snomote/sim/terrain.h"

using namespace snomote::sim;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// A centred pinhole, width x height, fx = fy = 0.875 width (a 60-degree horizontal field).
CameraIntrinsics cameraOf(int width, int height) {
    CameraIntrinsics k;
    k.width = width;
    k.height = height;
    k.fx = k.fy = 0.875 * width;
    k.cx = 0.5 * (width - 1);
    k.cy = 0.5 * (height - 1);
    return k;
}

CameraIntrinsics smallCamera() { return cameraOf(160, 120); }

// The default procedural terrain on 200 m x 200 m around the origin.
Terrain procedural200() {
    TerrainParams p;
    p.size_m = 200;
    p.origin_east_m = -100;
    p.origin_north_m = -100;
    return Terrain::procedural(p);
}

AppearanceParams noMountains() {
    AppearanceParams a;
    a.mountain_ring_deg = 0.0;
    return a;
}

// Flat plane: the horizon is the row where the ray is horizontal, v = cy - fy tan(tilt).
TEST(RendererTest, FlatHorizonMatchesAnalyticForTiltedCamera) {
    const Terrain flat = Terrain::plane(-300, -300, 600, 1.0, 0.0, 0.0, 0.0);
    const CameraIntrinsics k = smallCamera();
    Renderer r(flat, k, noMountains(), 2);
    for (double tilt : {-10.0, 0.0, 8.0, 20.0}) {
        CameraMount m;
        m.tilt_deg = tilt;
        const Pose body = makePose(0, Eigen::Vector3d(0, 0, 0), 0.0, 0.0, 0.7);
        cv::Mat gray;
        GroundTruth gt;
        r.render(cameraPose(body, m), 1, gray, &gt);
        const double expected = k.cy - k.fy * std::tan(tilt * kDeg);
        for (int u = 0; u < k.width; u += 7) {
            EXPECT_NEAR(gt.horizon_row[static_cast<size_t>(u)], expected, 0.05) << "tilt " << tilt << " u " << u;
            // The mask agrees with the line: first land row = ceil(horizon).
            const int v_land = static_cast<int>(std::ceil(expected));
            if (v_land > 0 && v_land < k.height) {
                EXPECT_EQ(gt.land_mask.at<uint8_t>(v_land, u), 255);
                EXPECT_EQ(gt.land_mask.at<uint8_t>(v_land - 1, u), 0);
            }
        }
    }
}

// A rolled camera over a flat plane: the horizon is a tilted line through the point where the
// optical axis' horizontal direction projects.
TEST(RendererTest, FlatHorizonRolledCamera) {
    const Terrain flat = Terrain::plane(-300, -300, 600, 1.0, 0.0, 0.0, 0.0);
    const CameraIntrinsics k = smallCamera();
    Renderer r(flat, k, noMountains(), 1);
    CameraMount m;
    m.tilt_deg = 0.0;
    const double roll = 10.0 * kDeg;
    const Pose body = makePose(0, Eigen::Vector3d(0, 0, 0), roll, 0.0, 0.0);
    cv::Mat gray;
    GroundTruth gt;
    r.render(cameraPose(body, m), 1, gray, &gt);
    // Roll right side down: the horizon appears rotated, v = cy - (u - cx) * tan(roll)... the
    // image is rotated by -roll, so the horizon rises to the right: v = cy - (u - cx) tan(roll).
    for (int u = 10; u < k.width - 10; u += 9) {
        const double expected = k.cy - (u - k.cx) * std::tan(roll);
        EXPECT_NEAR(gt.horizon_row[static_cast<size_t>(u)], expected, 0.1) << u;
    }
}

TEST(RendererTest, WorldPointsReprojectToTheirPixels) {
    TerrainParams p;
    p.size_m = 300;
    p.origin_east_m = -150;
    p.origin_north_m = -150;
    const Terrain t = Terrain::procedural(p);
    const CameraIntrinsics k = smallCamera();
    Renderer r(t, k, AppearanceParams{}, 2);
    const Pose body = makePose(0, Eigen::Vector3d(0, 0, t.height(0, 0)), 0.05, -0.03, 1.1);
    const CameraPose cam = cameraPose(body, CameraMount{});
    cv::Mat gray;
    GroundTruth gt;
    r.render(cam, 3, gray, &gt);
    int checked = 0;
    for (int v = 0; v < k.height; v += 3)
        for (int u = 0; u < k.width; u += 3) {
            if (gt.terrain_mask.at<uint8_t>(v, u) == 0) continue;
            const cv::Vec3f w = gt.world_enu.at<cv::Vec3f>(v, u);
            const Eigen::Vector3d pw(w[0], w[1], w[2]);
            Eigen::Vector2d px;
            ASSERT_TRUE(project(k, cam, pw, px));
            EXPECT_NEAR(px.x(), u, 0.05);
            EXPECT_NEAR(px.y(), v, 0.05);
            // And the point lies on the surface (when inside the grid).
            // (Points on the plain beyond the grid lie at its border height, not on the grid.)
            if (t.contains(pw.x() - 1.0, pw.y() - 1.0) && t.contains(pw.x() + 1.0, pw.y() + 1.0)) {
                EXPECT_NEAR(pw.z(), t.height(pw.x(), pw.y()), 0.02);
            }
            ++checked;
        }
    EXPECT_GT(checked, 500);
}

// Thesis 3.2.2 / figure 29: the slope across the line of sight. A plane rising to the north,
// seen looking east: the left of the image is higher, the slope is +atan(s) everywhere.
TEST(RendererTest, TrueSlopeAcrossLineOfSight) {
    const double s = 0.2;
    const Terrain t = Terrain::plane(-300, -300, 600, 1.0, 0.0, 0.0, s);
    const CameraIntrinsics k = smallCamera();
    Renderer r(t, k, noMountains(), 2);
    const Pose east = makePose(0, Eigen::Vector3d(0, 0, 0), 0.0, 0.0, 0.0);
    cv::Mat gray;
    GroundTruth gt;
    r.render(cameraPose(east, CameraMount{}), 1, gray, &gt);
    int n = 0;
    for (int v = k.height / 2; v < k.height; v += 5)
        for (int u = 0; u < k.width; u += 5) {
            if (gt.terrain_mask.at<uint8_t>(v, u) == 0) continue;
            const cv::Vec3f w = gt.world_enu.at<cv::Vec3f>(v, u);
            if (!t.contains(w[0], w[1])) continue;
            // Rays off-axis see the plane's rise partly along the line of sight: the expected
            // value is the rise across the ray's horizontal direction.
            const Eigen::Vector3d d = pixelRay(k, gt.camera, u, v);
            const Eigen::Vector2d h = Eigen::Vector2d(d.x(), d.y()).normalized();
            const double left_rise = s * h.x();  // left of h is (-h.y, h.x): rise = s * h.x
            EXPECT_NEAR(gt.slope_deg.at<float>(v, u), std::atan(left_rise) / kDeg, 0.05);
            ++n;
        }
    EXPECT_GT(n, 50);
    // Looking north (up the slope) the cross slope is zero on the optical axis.
    const Pose north = makePose(0, Eigen::Vector3d(0, 0, 0), 0.0, 0.0, 90.0 * kDeg);
    r.render(cameraPose(north, CameraMount{}), 2, gray, &gt);
    EXPECT_NEAR(gt.slope_deg.at<float>(k.height - 10, static_cast<int>(k.cx + 0.5)), 0.0, 0.3);
}

TEST(RendererTest, DeterministicAndThreadIndependent) {
    const Terrain t = procedural200();
    const CameraIntrinsics k = smallCamera();
    Renderer r1(t, k, AppearanceParams{}, 1), r2(t, k, AppearanceParams{}, 2);
    const CameraPose cam = cameraPose(makePose(0, Eigen::Vector3d(0, 0, 0), 0.02, 0.01, 2.0), CameraMount{});
    cv::Mat a, b, c;
    r1.render(cam, 7, a, nullptr);
    r2.render(cam, 7, b, nullptr);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
    r2.render(cam, 8, c, nullptr);  // different noise
    EXPECT_GT(cv::norm(a, c, cv::NORM_INF), 0.0);
    // Snow is bright and the frame has texture.
    cv::Scalar mean, sd;
    cv::meanStdDev(a, mean, sd);
    EXPECT_GT(mean[0], 150.0);
    EXPECT_GT(sd[0], 1.0);
}

// sim.highlight_knee_gray: gray levels under the knee are those of the linear exposure, the
// ones above it are compressed monotonically below 255 (nothing clips), and the frame's
// highlights lose contrast.
TEST(RendererTest, HighlightKneeCompressesOnlyAboveTheKnee) {
    const Terrain t = procedural200();
    const CameraIntrinsics k = smallCamera();
    AppearanceParams lin;
    lin.exposure = 1.15;  // so that a good share of the snow clips without the knee
    AppearanceParams kn = lin;
    kn.highlight_knee_gray = 200.0;
    Renderer r1(t, k, lin, 1), r2(t, k, kn, 1);
    const CameraPose cam = cameraPose(makePose(0, Eigen::Vector3d(0, 0, 0), 0.02, 0.01, 2.0), CameraMount{});
    cv::Mat a, b;
    r1.render(cam, 7, a, nullptr);
    r2.render(cam, 7, b, nullptr);
    int below = 0, above = 0, clipped = 0;
    for (int y = 0; y < a.rows; ++y)
        for (int x = 0; x < a.cols; ++x) {
            const int va = a.at<uint8_t>(y, x), vb = b.at<uint8_t>(y, x);
            if (va < 200) {
                ++below;
                EXPECT_EQ(vb, va) << x << "," << y;
            } else {
                ++above;
                EXPECT_LE(vb, va) << x << "," << y;
                EXPECT_GE(vb, 199) << x << "," << y;
                EXPECT_LT(vb, 255) << x << "," << y;
            }
            clipped += va == 255;
        }
    EXPECT_GT(below, 0);
    EXPECT_GT(above, a.rows * a.cols / 4);
    EXPECT_GT(clipped, 0);
    cv::Mat hi = a >= 200;
    cv::Scalar ma, sa, mb, sb;
    cv::meanStdDev(a, ma, sa, hi);
    cv::meanStdDev(b, mb, sb, hi);
    EXPECT_LT(sb[0], 0.8 * sa[0]);
}

// sim.relief_patchiness: the relief's amplitude varies over the ground in a log-normal field,
// so the blocks of the ground with the crispest texture are far crisper than the typical one,
// the typical one stays as it was, and everything else of the seed (sky, clouds) is unchanged.
TEST(RendererTest, ReliefPatchinessGivesAHeavyTailOfCrispPatches) {
    const Terrain t = procedural200();
    const CameraIntrinsics k = cameraOf(320, 240);
    AppearanceParams a;
    a.whiteout = 0.7;
    a.direct_light = 0.1;
    a.noise_gray = 0.0;
    AppearanceParams patchy = a;
    patchy.relief_patchiness = 0.7;
    Renderer uniform_r(t, k, a, 1), patchy_r(t, k, patchy, 1);
    const CameraPose cam = cameraPose(makePose(0, Eigen::Vector3d(0, 0, 0), 0.0, 0.0, 0.3), CameraMount{});
    cv::Mat u, v;
    uniform_r.render(cam, 1, u, nullptr);
    patchy_r.render(cam, 1, v, nullptr);
    // Sky: the same pixels.
    EXPECT_EQ(cv::norm(u.rowRange(0, 40), v.rowRange(0, 40), cv::NORM_INF), 0.0);
    // Ground (the bottom third): the standard deviation of each 16x16 block, patchy over
    // uniform. Same geometry and texture, so the ratio is the patch factor there.
    std::vector<double> ratio;
    for (int y = u.rows * 2 / 3; y + 16 <= u.rows; y += 16)
        for (int x = 0; x + 16 <= u.cols; x += 16) {
            cv::Scalar m, sd_u, sd_v;
            cv::meanStdDev(u(cv::Rect(x, y, 16, 16)), m, sd_u);
            cv::meanStdDev(v(cv::Rect(x, y, 16, 16)), m, sd_v);
            ASSERT_GT(sd_u[0], 0.3) << "the whiteout still shows some relief";
            ratio.push_back(sd_v[0] / sd_u[0]);
        }
    ASSERT_GT(ratio.size(), 50u);
    std::sort(ratio.begin(), ratio.end());
    auto q = [&](double f) { return ratio[static_cast<size_t>(f * static_cast<double>(ratio.size() - 1))]; };
    EXPECT_NEAR(q(0.5), 1.0, 0.35);  // the typical patch as before
    EXPECT_GT(q(0.9), 1.5);          // crisp patches
    EXPECT_LT(q(0.1), 0.75);         // and softer ones
}

// sim.pixel_samples: K x K samples per pixel on the terrain's tangent plane give what a K-times
// finer point-sampled camera averaged over each K x K block gives (a camera integrating over
// its pixel, whose texture blurs with range instead of fading out), and leave the sky alone.
TEST(RendererTest, PixelSamplesIntegrateOverThePixel) {
    const Terrain t = procedural200();
    const CameraIntrinsics k = cameraOf(160, 120);
    CameraIntrinsics fine = cameraOf(640, 480);
    fine.fx = fine.fy = 4.0 * k.fx;
    fine.cx = 4.0 * (k.cx + 0.5) - 0.5;
    fine.cy = 4.0 * (k.cy + 0.5) - 0.5;
    AppearanceParams point = noMountains();
    point.noise_gray = 0.0;
    AppearanceParams integrated = point;
    integrated.pixel_samples = 4;
    Renderer r1(t, k, point, 1), r4(t, k, integrated, 1), rf(t, fine, point, 1);
    const CameraPose cam = cameraPose(makePose(0, Eigen::Vector3d(0, 0, 0), 0.0, 0.0, 0.3), CameraMount{});
    cv::Mat a, b, big, avg;
    GroundTruth truth;
    r1.render(cam, 1, a, &truth);
    r4.render(cam, 1, b, nullptr);
    rf.render(cam, 1, big, nullptr);
    cv::resize(big, avg, cv::Size(k.width, k.height), 0, 0, cv::INTER_AREA);
    // Terrain pixels away from the horizon (sub-samples there may see the sky).
    cv::Mat ground;
    cv::erode(truth.terrain_mask, ground, cv::Mat::ones(5, 5, CV_8U));
    ASSERT_GT(cv::countNonZero(ground), k.width * k.height / 3);
    cv::Mat da, db;
    cv::absdiff(a, avg, da);
    cv::absdiff(b, avg, db);
    const double point_err = cv::mean(da, ground)[0], integrated_err = cv::mean(db, ground)[0];
    EXPECT_LT(integrated_err, 0.6);
    EXPECT_GT(point_err, 2.0 * integrated_err);
    EXPECT_GT(cv::norm(a, b, cv::NORM_INF, ground), 0.0);
    // Sky: the same pixels.
    cv::Mat sky = truth.land_mask == 0;
    ASSERT_GT(cv::countNonZero(sky), 0);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF, sky), 0.0);
}

}  // namespace
