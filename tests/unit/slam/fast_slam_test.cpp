#include "snomote/slam/fast_slam.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>
#include <set>
#include <vector>

#include <gtest/gtest.h>

#include "slam/synthetic_world.h"
#include "snomote/msg/gps_fix.h"
#include "snomote/slam/inverse_depth.h"
#include "support/alloc_counter.h"

namespace snomote::slam {
namespace {

constexpr double kPi = std::numbers::pi;

Pose poseAt(double x, double y, double yaw = 0.0) {
    Pose p;
    p.position_m = Eigen::Vector3d(x, y, 0.0);
    p.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
    return p;
}

FastSlamParams smallParams(int particles) {
    FastSlamParams p;
    p.particles = particles;
    p.max_active_landmarks = 300;
    p.max_new_landmarks_per_frame = 15;
    p.max_observations = 80;
    p.camera = CameraModel::mounted(500, 500, 320, 240, 640, 480, 0.0, 0.5, 10.0 * kPi / 180);
    return p;
}

// The landmark of particle n at index i, as a world point.
Eigen::Vector3d landmarkPoint(const FastSlam& f, int n, int i) {
    const Landmark& lm = f.pool()[f.landmarkSlot(n, i)];
    return inverseDepthToPoint(lm.anchor_m, lm.y);
}

// A landmark on the ground `ahead_m` in front of a rover at the origin facing east, anchored at
// its camera.
Landmark groundLandmark(const FastSlam& f, double ahead_m, double left_m, uint8_t tag) {
    const CameraModel& cam = f.params().camera;
    Landmark lm;
    lm.anchor_m = cam.t_body_m;
    const Eigen::Vector3d d = Eigen::Vector3d(ahead_m, left_m, 0.0) - lm.anchor_m;
    lm.y.head<2>() = rayAngles(d);
    lm.y[2] = 1.0 / d.norm();
    lm.covariance = Eigen::Vector3d(1e-4, 1e-4, 1e-4).asDiagonal();
    lm.descriptor.fill(tag);
    return lm;
}

Observation featureOf(const FastSlam& f, const Pose& pose, const Landmark& lm) {
    const CameraModel& cam = f.params().camera;
    const Eigen::Matrix3d r_wb = pose.orientation.toRotationMatrix();
    Eigen::Vector2d uv;
    Eigen::Matrix<double, 2, 3> h;
    EXPECT_TRUE(predictInverseDepth(cam, (r_wb * cam.r_body_cam).transpose(),
                                    pose.position_m + r_wb * cam.t_body_m, lm.anchor_m, lm.y, uv, h));
    Observation o;
    o.u_px = static_cast<float>(uv.x());
    o.v_px = static_cast<float>(uv.y());
    o.descriptor = lm.descriptor;
    return o;
}

TEST(FastSlam, NotInitialisedDoesNothing) {
    FastSlam f(smallParams(4));
    EXPECT_FALSE(f.initialised());
    EXPECT_FALSE(f.predict(Control{1.0, 0.0}, 0.1));
    std::vector<Observation> none;
    EXPECT_FALSE(f.observe(none));
    EXPECT_FALSE(f.observeGpsEnu(Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()));
}

TEST(FastSlam, MotionModelFollowsCommandAndKeepsUnitQuaternions) {
    FastSlamParams p = smallParams(50);
    FastSlam f(p);
    f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    // 10 s at 1 m/s while turning 9 deg/s: a quarter circle of radius 6.37 m.
    for (int k = 0; k < 100; ++k) ASSERT_TRUE(f.predict(Control{1.0, kPi / 20}, 0.1));
    const double r = 1.0 / (kPi / 20);
    const Estimate e = f.estimate();
    EXPECT_NEAR(e.mean.position_m.x(), r, 0.6);
    EXPECT_NEAR(e.mean.position_m.y(), r, 0.6);
    EXPECT_NEAR(rollPitchYaw(e.mean.orientation)[2], kPi / 2, 0.1);
    for (int n = 0; n < f.particleCount(); ++n)
        EXPECT_NEAR(f.particlePose(n).orientation.norm(), 1.0, 1e-12);
    // The spread grows from the configured noise.
    EXPECT_GT(e.covariance(0, 0) + e.covariance(1, 1), 0.01);
    EXPECT_FALSE(f.predict(Control{1.0, 0.0}, 0.0));
    EXPECT_FALSE(f.predict(Control{std::nan(""), 0.0}, 0.1));
}

TEST(FastSlam, LandmarkEkfConvergesFromKnownStraightPath) {
    FastSlamParams p = smallParams(1);
    FastSlam f(p);
    f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    // In a 0.3 m dip below the ground plane the initialisation assumes: its ray meets the plane
    // at 12.6 m instead of 20.2 m, an inverse-depth error of 0.75 sigma of the prior (sigma =
    // init_inverse_depth_sigma_frac * 1 / 12.6 m). The truth then stays well inside the 3-sigma
    // gate at every step. (The point used to sit 0.2 m above the plane, 2.5 times too far:
    // exactly 3 sigma, on the gate's edge, so whether a step associated or made a second
    // landmark was decided by rounding, differently on aarch64.)
    test::SyntheticWorld world(3, 0, 0, 0, 0, 0.0, 0);
    world.add(Eigen::Vector3d(20.0, 3.0, -0.3));
    std::vector<Observation> obs;
    double first_error = -1.0;
    for (int k = 0; k <= 60; ++k) {
        const Pose pose = poseAt(0.2 * k, 0.0);
        f.setParticle(0, pose, 0.0);
        ASSERT_EQ(world.observe(p.camera, pose, 1.0, 100.0, 10, obs), 1u) << k;
        ASSERT_TRUE(f.observe(obs));
        ASSERT_EQ(f.landmarkCount(0), 1);
        if (k == 0) {
            first_error = (landmarkPoint(f, 0, 0) - world.points[0]).norm();
            EXPECT_EQ(f.health().new_landmarks, 1);
        } else {
            EXPECT_EQ(f.health().associations, 1) << k;
        }
    }
    const double error = (landmarkPoint(f, 0, 0) - world.points[0]).norm();
    EXPECT_GT(first_error, 6.0);  // converges from metres off, not from a lucky start
    EXPECT_LT(error, 0.3);
    ExportedLandmark out[4];
    ASSERT_EQ(f.exportConverged(out), 1u);
    EXPECT_LT(out[0].sigma_m, p.converged_sigma_m);
    EXPECT_LT((out[0].position_m - world.points[0]).norm(), 3.0 * out[0].sigma_m + 0.05);
}

// The bench-only diagnostic: the ranges given for the next frame replace the ground plane's
// depth of its new landmarks (the point in the 0.3 m dip starts at its true 20.2 m, not the
// plane's 12.6 m), and only for that frame.
TEST(FastSlam, DiagnosticTrueRangesReplaceThePlaneDepthForOneFrame) {
    FastSlamParams p = smallParams(1);
    FastSlam f(p);
    f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    test::SyntheticWorld world(3, 0, 0, 0, 0, 0.0, 0);
    world.add(Eigen::Vector3d(20.0, 3.0, -0.3));
    std::vector<Observation> obs;
    const Pose pose = poseAt(0, 0);
    ASSERT_EQ(world.observe(p.camera, pose, 1.0, 100.0, 10, obs), 1u);
    const Eigen::Vector3d x_c = p.camera.t_body_m;
    const float range = static_cast<float>((world.points[0] - x_c).norm());
    f.setDiagnosticTrueRanges(std::span<const float>(&range, 1));
    ASSERT_TRUE(f.observe(obs));
    ASSERT_EQ(f.landmarkCount(0), 1);
    const Landmark& lm = f.pool()[f.landmarkSlot(0, 0)];
    EXPECT_NEAR(lm.y[2], 1.0 / static_cast<double>(range), 1e-6);
    EXPECT_NEAR(std::sqrt(lm.covariance(2, 2)), 0.02 * lm.y[2], 1e-9);
    EXPECT_LT((landmarkPoint(f, 0, 0) - world.points[0]).norm(), 0.15);  // the pixel's ray, not the point's exact direction
    // The next frame (a new filter state, same feature seen as new) is back on the plane.
    f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    ASSERT_TRUE(f.observe(obs));
    ASSERT_EQ(f.landmarkCount(0), 1);
    EXPECT_GT((landmarkPoint(f, 0, 0) - world.points[0]).norm(), 6.0);
}

TEST(FastSlam, GpsWeightsParticlesByEnuDistanceAndResamples) {
    FastSlam f(smallParams(3));
    f.setParticle(0, poseAt(0, 0), 0.0);
    f.setParticle(1, poseAt(3, 4), 0.0);
    f.setParticle(2, poseAt(30, 0), 0.0);
    // Horizontal-only fix at the origin, 5 m sigma (eq. 48): -0.5 * d^2 / 25.
    ASSERT_TRUE(f.observeGpsEnu(Eigen::Vector3d::Zero(), Eigen::Vector3d(5, 5, 0)));
    EXPECT_NEAR(f.logWeight(0), 0.0, 1e-12);
    EXPECT_NEAR(f.logWeight(1), -0.5, 1e-12);
    EXPECT_NEAR(f.logWeight(2), -18.0, 1e-12);
    EXPECT_EQ(f.health().resamples, 0u);  // ESS 1.89 >= 0.5 * 3
    EXPECT_NEAR(f.health().ess, 2.5809 / 1.3679, 1e-3);
    // A 1 m fix at (30, 0): increments -450, -372.5, 0 are floored at -40 (the guard), so the
    // other particles survive with finite weights; then ESS ~ 1 forces resampling onto the
    // third particle.
    ASSERT_TRUE(f.observeGpsEnu(Eigen::Vector3d(30, 0, 0), Eigen::Vector3d(1, 1, 0)));
    EXPECT_EQ(f.health().resamples, 1u);
    EXPECT_EQ(f.health().guarded_updates, 1u);
    for (int n = 0; n < 3; ++n) {
        EXPECT_TRUE(f.particlePose(n).position_m.isApprox(Eigen::Vector3d(30, 0, 0))) << n;
        EXPECT_EQ(f.logWeight(n), 0.0);
    }
    EXPECT_FALSE(f.observeGpsEnu(Eigen::Vector3d(std::nan(""), 0, 0), Eigen::Vector3d::Ones()));
    EXPECT_EQ(f.health().gps_rejected, 1u);
}

TEST(FastSlam, GpsFixConvertsToLocalEnuWithDopSigmas) {
    FastSlam f(smallParams(2));
    msg::GpsFix fix;
    fix.mode = 3;
    fix.lat_deg = 58.5;
    fix.lon_deg = -134.4;
    fix.has_alt = true;
    fix.alt_m = 100.0;
    fix.geoid_sep_m = 10.0;
    fix.hdop = 1.2;
    fix.vdop = 2.0;
    Eigen::Vector3d enu, sigma;
    ASSERT_TRUE(f.fixToEnu(fix, enu, sigma));  // anchors the frame
    EXPECT_NEAR(enu.norm(), 0.0, 1e-6);
    EXPECT_TRUE(sigma.isApprox(Eigen::Vector3d(6.0, 6.0, 10.0)));  // DOP * 5 m (eq. 50)
    fix.lat_deg += 0.001;
    fix.alt_m += 2.0;
    fix.sigma_east_m = 2.0;
    fix.sigma_north_m = 3.0;
    fix.sigma_up_m = 4.0;
    ASSERT_TRUE(f.fixToEnu(fix, enu, sigma));
    EXPECT_NEAR(enu.x(), 0.0, 0.01);
    EXPECT_NEAR(enu.y(), 111.6, 0.5);  // one milli-degree of latitude at 58.5 N
    EXPECT_NEAR(enu.z(), 2.0, 0.01);
    EXPECT_TRUE(sigma.isApprox(Eigen::Vector3d(2.0, 3.0, 4.0)));
    fix.mode = 2;  // 2D: horizontal only
    ASSERT_TRUE(f.fixToEnu(fix, enu, sigma));
    EXPECT_EQ(sigma.z(), 0.0);
    fix.mode = 1;
    EXPECT_FALSE(f.fixToEnu(fix, enu, sigma));
    f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    EXPECT_FALSE(f.observeGps(fix));
    EXPECT_EQ(f.health().gps_rejected, 1u);
}

TEST(FastSlam, ResampledDuplicatesShareMapsAndCopyOnWrite) {
    FastSlam f(smallParams(4));
    f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    for (int n = 0; n < 4; ++n) {
        ASSERT_TRUE(f.addLandmark(n, groundLandmark(f, 10.0 + n, 0.5 * n, static_cast<uint8_t>(n))));
        f.setParticle(n, poseAt(0, 0), n == 2 ? 0.0 : -100.0);
    }
    EXPECT_EQ(f.pool().used(), 4u);
    f.resample();
    const uint32_t shared = f.landmarkSlot(0, 0);
    for (int n = 0; n < 4; ++n) {
        ASSERT_EQ(f.landmarkCount(n), 1);
        EXPECT_EQ(f.landmarkSlot(n, 0), shared);
    }
    EXPECT_EQ(f.pool()[shared].refs, 4u);
    EXPECT_EQ(f.pool().used(), 1u);  // the other three maps were released, nothing deep-copied
    const uint32_t id = f.pool()[shared].id;
    const Eigen::Vector3d before = f.pool()[shared].y;

    // Particle 0 drifts 5 cm left; all see the landmark 0.3 px off its prediction and update.
    f.setParticle(0, poseAt(0, 0.05), 0.0);
    Observation o = featureOf(f, poseAt(0, 0), f.pool()[shared]);
    o.u_px += 0.3f;
    std::vector<Observation> obs = {o};
    ASSERT_TRUE(f.observe(obs));
    std::set<uint32_t> slots;
    for (int n = 0; n < 4; ++n) {
        ASSERT_EQ(f.landmarkCount(n), 1);
        slots.insert(f.landmarkSlot(n, 0));
        EXPECT_EQ(f.pool()[f.landmarkSlot(n, 0)].id, id);
        EXPECT_EQ(f.pool()[f.landmarkSlot(n, 0)].refs, 1u);
    }
    EXPECT_EQ(slots.size(), 4u);
    EXPECT_EQ(f.pool().used(), 4u);
    const Eigen::Vector3d y0 = f.pool()[f.landmarkSlot(0, 0)].y;
    const Eigen::Vector3d y1 = f.pool()[f.landmarkSlot(1, 0)].y;
    EXPECT_FALSE(y1.isApprox(before));
    EXPECT_TRUE(f.pool()[f.landmarkSlot(2, 0)].y.isApprox(y1));
    EXPECT_TRUE(f.pool()[f.landmarkSlot(3, 0)].y.isApprox(y1));
    EXPECT_GT((y0 - y1).norm(), 1e-6);  // particle 0 updated its own copy differently
}

TEST(FastSlam, CullsLandmarksBehindTheCameraAndLongMissed) {
    FastSlamParams p = smallParams(1);
    p.cull_behind_m = 3.0;
    p.max_missed_frames = 5;
    FastSlam f(p);
    f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    ASSERT_TRUE(f.addLandmark(0, groundLandmark(f, 10.0, 0.0, 1)));   // in view
    ASSERT_TRUE(f.addLandmark(0, groundLandmark(f, -10.0, 0.0, 2)));  // far behind: culled
    ASSERT_TRUE(f.addLandmark(0, groundLandmark(f, -1.0, 0.0, 3)));   // behind, within 3 m
    Landmark sky = groundLandmark(f, -10.0, 0.0, 4);                  // at infinity, behind
    sky.y[2] = 0.0;
    ASSERT_TRUE(f.addLandmark(0, sky));
    Landmark side = groundLandmark(f, 2.0, 30.0, 5);  // ahead of the plane, out of the image
    ASSERT_TRUE(f.addLandmark(0, side));
    std::vector<Observation> none;
    ASSERT_TRUE(f.observe(none));
    ASSERT_EQ(f.landmarkCount(0), 3);
    std::set<uint8_t> tags;
    for (int i = 0; i < 3; ++i) tags.insert(f.pool()[f.landmarkSlot(0, i)].descriptor[0]);
    EXPECT_EQ(tags, (std::set<uint8_t>{1, 3, 5}));
    EXPECT_EQ(f.pool().used(), 3u);
    // The one in view is missed every frame and goes after max_missed_frames; the two not
    // expected in the image are not counted as missed.
    for (int k = 0; k < 3; ++k) ASSERT_TRUE(f.observe(none));
    EXPECT_EQ(f.landmarkCount(0), 3);
    ASSERT_TRUE(f.observe(none));
    EXPECT_EQ(f.landmarkCount(0), 2);
    // Driving 10 m east puts the landmark 1 m behind the rover more than 3 m behind the camera.
    f.setParticle(0, poseAt(10, 0), 0.0);
    ASSERT_TRUE(f.observe(none));
    EXPECT_EQ(f.landmarkCount(0), 0);
    EXPECT_EQ(f.pool().used(), 0u);
}

// Two landmarks whose gates hold the same feature (a duplicate): the newest takes it by
// default, the oldest with associate_oldest_first; removals then keep the creation order.
TEST(FastSlam, OldestLandmarkFirstTakesASharedFeature) {
    auto updated_tags = [](bool oldest_first) {
        FastSlamParams p = smallParams(1);
        p.associate_oldest_first = oldest_first;
        p.max_new_landmarks_per_frame = 0;
        FastSlam f(p);
        f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
        EXPECT_TRUE(f.addLandmark(0, groundLandmark(f, 10.0, 0.0, 1)));     // old
        EXPECT_TRUE(f.addLandmark(0, groundLandmark(f, -10.0, 0.0, 2)));    // behind: culled
        EXPECT_TRUE(f.addLandmark(0, groundLandmark(f, 12.0, 3.0, 3)));     // in view, missed
        Landmark dup = groundLandmark(f, 10.0, 0.02, 4);                    // new, 2 cm beside
        dup.descriptor.fill(1);
        dup.descriptor[0] = 4;
        EXPECT_TRUE(f.addLandmark(0, dup));
        std::vector<Observation> obs{featureOf(f, poseAt(0, 0), groundLandmark(f, 10.0, 0.0, 1))};
        EXPECT_TRUE(f.observe(obs));
        EXPECT_EQ(f.health().associations, 1);
        std::vector<int> order;  // tags in table order, negative when updated this frame
        for (int i = 0; i < f.landmarkCount(0); ++i) {
            const Landmark& lm = f.pool()[f.landmarkSlot(0, i)];
            order.push_back(lm.updates > 0 ? -lm.descriptor[0] : lm.descriptor[0]);
        }
        return order;
    };
    // Default: the duplicate (tag 4) takes the feature; the culled slot gets the last one.
    EXPECT_EQ(updated_tags(false), (std::vector<int>{1, -4, 3}));
    EXPECT_EQ(updated_tags(true), (std::vector<int>{-1, 3, 4}));
}

// descriptor_ratio: with two features in a landmark's gate, the best is taken only when its
// Hamming distance is clearly smaller than the other's; otherwise the landmark is ambiguous
// (not associated, and not counted as missed: it survives max_missed_frames such frames).
TEST(FastSlam, DescriptorRatioTestLeavesAmbiguousLandmarksUnmatchedButNotMissed) {
    auto run = [](double ratio, int best_bits, int second_bits, Health& h) {
        FastSlamParams p = smallParams(1);
        p.descriptor_ratio = ratio;
        p.max_new_landmarks_per_frame = 0;
        FastSlam f(p);
        f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
        const Landmark lm = groundLandmark(f, 10.0, 0.0, 0);
        EXPECT_TRUE(f.addLandmark(0, lm));
        auto flipped = [](Observation o, int bits) {
            for (int b = 0; b < bits; ++b) o.descriptor[static_cast<size_t>(b / 8)] |= static_cast<uint8_t>(1u << (b % 8));
            return o;
        };
        Observation near = flipped(featureOf(f, poseAt(0, 0), lm), best_bits);
        Observation other = flipped(featureOf(f, poseAt(0, 0), lm), second_bits);
        other.u_px += 1.0f;
        const std::vector<Observation> obs{near, other};
        int associations = 0;
        for (int k = 0; k <= p.max_missed_frames; ++k) {
            EXPECT_TRUE(f.observe(obs));
            associations += f.health().associations;
        }
        h = f.health();
        EXPECT_EQ(f.landmarkCount(0), 1);
        return associations;
    };
    Health h;
    const int frames = FastSlamParams{}.max_missed_frames + 1;
    EXPECT_EQ(run(0.0, 30, 32, h), frames);  // off: the nearer descriptor wins
    EXPECT_EQ(h.ambiguous_associations, 0u);
    EXPECT_EQ(run(0.8, 10, 40, h), frames);  // 10 <= 0.8 x 40: distinct
    EXPECT_EQ(h.ambiguous_associations, 0u);
    EXPECT_EQ(run(0.8, 30, 32, h), 0);       // 30 > 0.8 x 32: ambiguous every frame
    EXPECT_EQ(h.ambiguous_associations, static_cast<uint64_t>(frames));
}

// setDiagnosticTruePoints only counts: an association of a tagged landmark with a feature whose
// true point is elsewhere is wrong, one at the same point is not; the poses are unchanged.
TEST(FastSlam, DiagnosticTruePointsCountWrongAssociations) {
    auto run = [](bool tags, const Eigen::Vector3f& feature_point, Health& h) {
        FastSlamParams p = smallParams(1);
        p.max_new_landmarks_per_frame = 0;
        FastSlam f(p);
        f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
        Landmark lm = groundLandmark(f, 10.0, 0.0, 1);
        lm.diag_point = Eigen::Vector3f(10.0f, 0.0f, 0.0f);
        EXPECT_TRUE(f.addLandmark(0, lm));
        std::vector<Observation> obs{featureOf(f, poseAt(0, 0), lm)};
        const std::vector<Eigen::Vector3f> points{feature_point};
        if (tags) f.setDiagnosticTruePoints(points, f.params().camera.t_body_m, 0.01);
        EXPECT_TRUE(f.predict(Control{0.0, 0.0}, 0.5));
        EXPECT_TRUE(f.observe(obs));
        h = f.health();
        return f.particlePose(0).position_m;
    };
    Health plain, same, other;
    const Eigen::Vector3d p0 = run(false, Eigen::Vector3f::Zero(), plain);
    // 10 cm farther, 0.5 mrad off the ray from the camera; and 1 m to the side (0.1 rad).
    const Eigen::Vector3d p1 = run(true, Eigen::Vector3f(10.1f, 0.0f, 0.0f), same);
    const Eigen::Vector3d p2 = run(true, Eigen::Vector3f(10.0f, 1.0f, 0.0f), other);
    EXPECT_EQ(plain.diag_associations_checked, 0u);
    EXPECT_EQ(same.diag_associations_checked, 1u);
    EXPECT_EQ(same.diag_associations_wrong, 0u);
    EXPECT_EQ(other.diag_associations_checked, 1u);
    EXPECT_EQ(other.diag_associations_wrong, 1u);
    EXPECT_EQ(p0, p1);
    EXPECT_EQ(p0, p2);
}

// Exact ground landmarks (tiny covariance) 6-30 m ahead of a rover at the origin facing east,
// in particle n's map, and their features seen from the true pose.
// tag: each landmark carries its own point as the diagnostics' true-point tag.
void seedExactLandmarks(FastSlam& f, int n, std::vector<Observation>& obs, bool tag = false) {
    obs.clear();
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> ahead(6.0, 30.0), left(-6.0, 6.0);
    int added = 0;
    for (int i = 0; added < 40 && i < 400; ++i) {
        Landmark lm = groundLandmark(f, ahead(rng), left(rng), 0);
        for (size_t b = 0; b < lm.descriptor.size(); ++b)
            lm.descriptor[b] = static_cast<uint8_t>(rng());
        lm.covariance = Eigen::Matrix3d::Identity() * 1e-10;
        const Observation o = featureOf(f, poseAt(0, 0), lm);
        if (!f.params().camera.inImage(Eigen::Vector2d(o.u_px, o.v_px), 5.0)) continue;
        if (tag) lm.diag_point = inverseDepthToPoint(lm.anchor_m, lm.y).cast<float>();
        ASSERT_TRUE(f.addLandmark(n, lm));
        ++added;
        obs.push_back(o);
    }
}

FastSlamParams proposalParams(int particles, bool proposal) {
    FastSlamParams p = smallParams(particles);
    p.optimal_proposal = proposal;
    // A wide motion prior: 0.5 m and 2 deg per second, as on the simulator.
    p.position_sigma_m_per_sqrt_s = 0.5;
    p.yaw_sigma_rad_per_sqrt_s = 2.0 * kPi / 180;
    p.tilt_sigma_rad_per_sqrt_s = 0.5 * kPi / 180;
    p.z_sigma_m_per_sqrt_s = 0.1;
    return p;
}

// Every particle's map exact (the frame obs seen from the truth at the origin), every pose
// 0.3 m / 1 deg (1-sigma) off the truth.
void offsetParticlesWithExactMaps(FastSlam& f, int particles, std::vector<Observation>& obs,
                                  double scale = 1.0) {
    f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    std::vector<Observation> unused;
    for (int n = 0; n < particles; ++n) seedExactLandmarks(f, n, n == 0 ? obs : unused);
    std::mt19937_64 rng(3);
    std::normal_distribution<double> n01(0.0, 1.0);
    for (int n = 0; n < particles; ++n)
        f.setParticle(n, poseAt(scale * 0.3 * n01(rng), scale * 0.3 * n01(rng),
                                scale * 1.0 * kPi / 180 * n01(rng)),
                      0.0);
}

// FastSLAM 2.0's proposal: particles a known pose error off the truth, whose (exact) maps see
// the frame's features from the truth, are moved back to it, and their weights stay even.
TEST(FastSlam, ProposalMovesParticlesBackToTheTruthAndKeepsWeightsEven) {
    const int kN = 20;
    FastSlam f(proposalParams(kN, true));
    std::vector<Observation> obs;
    offsetParticlesWithExactMaps(f, kN, obs);
    ASSERT_GE(obs.size(), 30u);
    // One second standing still: no mean motion, the motion noise becomes the prior.
    ASSERT_TRUE(f.predict(Control{0.0, 0.0}, 1.0));
    EXPECT_NEAR(f.pendingCovariance(0)(0, 0), 0.25 + 1e-4, 1e-6);  // 0.5^2 m^2 + speed floor
    double before = 0.0;
    for (int n = 0; n < kN; ++n) before = std::max(before, f.particlePose(n).position_m.norm());
    EXPECT_GT(before, 0.3);
    ASSERT_TRUE(f.observe(obs));
    EXPECT_GE(f.health().associations, static_cast<int>(obs.size()) - 2);
    EXPECT_GT(f.health().ess, 0.5 * kN);  // maps agree with the frame once the pose is fixed
    EXPECT_EQ(f.health().resamples, 0u);
    // Moved from 0.3 m / 1 deg (1-sigma) errors to what the frame determines (a few cm along
    // the track from ground points 6-30 m ahead), sampled around it.
    double err = 0.0, yaw = 0.0;
    for (int n = 0; n < kN; ++n) {
        const Pose& q = f.particlePose(n);
        err += q.position_m.head<2>().norm() / kN;
        yaw += std::abs(rollPitchYaw(q.orientation)[2]) * 180 / kPi / kN;
        EXPECT_LT(q.position_m.head<2>().norm(), 0.2) << n;
        EXPECT_TRUE(f.pendingCovariance(n).isZero()) << n;
    }
    EXPECT_LT(err, 0.07);
    EXPECT_LT(yaw, 0.1);
}

// proposal_sample_scale: the pose sample is the mode plus that fraction of the proposal's draw
// (the same draws, so 0.5 lands exactly halfway between the mode and the full sample).
TEST(FastSlam, ProposalSampleScaleShrinksTheDrawAroundTheMode) {
    const int kN = 6;
    auto poses = [](double scale) {
        FastSlamParams p = proposalParams(kN, true);
        p.proposal_sample_scale = scale;
        FastSlam f(p);
        std::vector<Observation> obs;
        offsetParticlesWithExactMaps(f, kN, obs);
        EXPECT_TRUE(f.predict(Control{0.0, 0.0}, 1.0));
        EXPECT_TRUE(f.observe(obs));
        EXPECT_EQ(f.health().resamples, 0u);
        std::vector<Eigen::Matrix<double, 6, 1>> out;
        for (int n = 0; n < kN; ++n) {
            const Pose& q = f.particlePose(n);
            Eigen::Matrix<double, 6, 1> v;
            v << q.position_m, rollPitchYaw(q.orientation);
            out.push_back(v);
        }
        return out;
    };
    const auto mode = poses(0.0), half = poses(0.5), full = poses(1.0);
    double spread = 0.0;
    for (int n = 0; n < kN; ++n) {
        spread = std::max(spread, (full[n] - mode[n]).head<3>().norm());
        EXPECT_LT((half[n] - mode[n] - 0.5 * (full[n] - mode[n])).norm(), 1e-6) << n;
    }
    EXPECT_GT(spread, 1e-3);  // the full sample does move off the mode
}

// proposal_min_landmark_updates: landmarks never updated (the seeded maps, like new ones) do
// not move the pose on the first frame, which only updates them; on the second frame they have
// one update each and pull the particles back as without the delay.
TEST(FastSlam, YoungLandmarksDoNotMoveTheProposalsPose) {
    const int kN = 20;
    FastSlamParams params = proposalParams(kN, true);
    params.proposal_min_landmark_updates = 1;
    FastSlam f(params);
    std::vector<Observation> obs;
    offsetParticlesWithExactMaps(f, kN, obs);
    auto meanError = [&] {
        double err = 0.0;
        for (int n = 0; n < kN; ++n) err += f.particlePose(n).position_m.head<2>().norm() / kN;
        return err;
    };
    const double before = meanError();
    EXPECT_GT(before, 0.2);
    ASSERT_TRUE(f.predict(Control{0.0, 0.0}, 1.0));
    ASSERT_TRUE(f.observe(obs));
    EXPECT_GE(f.health().associations, static_cast<int>(obs.size()) - 2);
    // Only the prior's sample: no closer than before on average (0.5 m/sqrt(s) of noise).
    EXPECT_GT(meanError(), 0.2);
    // Seen from the true pose, the matches update the landmarks (the pose is set, so nothing
    // moves it): one update each.
    for (int n = 0; n < kN; ++n) f.setParticle(n, poseAt(0, 0), 0.0);
    ASSERT_TRUE(f.observe(obs));
    int updated = 0;
    for (int i = 0; i < f.landmarkCount(0); ++i) updated += f.pool()[f.landmarkSlot(0, i)].updates == 1;
    EXPECT_GE(updated, static_cast<int>(obs.size()) - 2);
    // Now they are old enough: the next frame from 0.3 m / 1 deg off pulls the poses in.
    std::mt19937_64 rng(5);
    std::normal_distribution<double> n01(0.0, 1.0);
    for (int n = 0; n < kN; ++n)
        f.setParticle(n, poseAt(0.3 * n01(rng), 0.3 * n01(rng), 1.0 * kPi / 180 * n01(rng)), 0.0);
    EXPECT_GT(meanError(), 0.2);
    ASSERT_TRUE(f.predict(Control{0.0, 0.0}, 1.0));
    ASSERT_TRUE(f.observe(obs));
    EXPECT_LT(meanError(), 0.07);
}

// One particle with the proposal's mode (no draw), the frame consensus at `gate`, an exact map
// of 40 ground landmarks (obs: their features from the truth) and a pose 0.2 m / 0.5 deg off.
std::unique_ptr<FastSlam> consensusFilter(double gate, bool reassociate, int reassociation_distance,
                                          int new_per_frame, std::vector<Observation>& obs) {
    FastSlamParams p = proposalParams(1, true);
    p.proposal_sample_scale = 0.0;
    p.consensus_gate_sigma = gate;
    p.consensus_reassociate = reassociate;
    p.consensus_max_descriptor_distance = reassociation_distance;
    p.max_new_landmarks_per_frame = new_per_frame;
    auto f = std::make_unique<FastSlam>(p);
    f->reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    seedExactLandmarks(*f, 0, obs);
    f->setParticle(0, poseAt(0.2, -0.1, 0.5 * kPi / 180), 0.0);
    return f;
}

void flipBits(Descriptor& d, int bits) {
    for (int b = 0; b < bits; ++b) d[static_cast<size_t>(b / 8)] ^= static_cast<uint8_t>(1u << (b % 8));
}

// consensus_gate_sigma: one landmark's gate holds its true feature and, 10 px away, a wrong
// neighbour with a closer descriptor (the neighbour wins the descriptor choice). The other 39
// associations agree on the pose correction; at it, the neighbour's innovation is 6.7 sigma off,
// so the consensus rejects it (the landmark missed, the feature free) and solves the pose again:
// the mode is then exactly the one of the frame without the neighbour, where without the
// consensus the wrong association pulls it.
TEST(FastSlam, FrameConsensusRejectsAWrongNeighbourWithACloserDescriptor) {
    struct Run {
        Pose pose;
        int associations = 0, created = 0;
        uint64_t rejected = 0, reassociated = 0;
        uint32_t missed = 0;
    };
    // features: 0 = landmark 0 not seen, 1 = its true feature only, 2 = true feature and the
    // wrong neighbour.
    auto run = [](double consensus, int features, bool reassociate = false) {
        std::vector<Observation> obs;
        const auto filter = consensusFilter(consensus, reassociate, 0, 5, obs);
        FastSlam& f = *filter;
        // Landmark 0's own feature with 20 bits flipped; the neighbour carries its descriptor.
        Observation wrong = obs[0];
        wrong.u_px += 10.0f;
        flipBits(obs[0].descriptor, 20);
        if (features == 0) obs.erase(obs.begin());
        if (features == 2) obs.push_back(wrong);
        EXPECT_TRUE(f.predict(Control{0.0, 0.0}, 1.0));
        EXPECT_TRUE(f.observe(obs));
        Run r;
        r.pose = f.particlePose(0);
        r.associations = f.health().associations;
        r.created = f.health().new_landmarks;
        r.rejected = f.health().consensus_rejections;
        r.reassociated = f.health().consensus_reassociations;
        // Landmark 0 (a landmark made from the freed neighbour has its descriptor too, later).
        for (int i = 0; i < f.landmarkCount(0); ++i) {
            if (f.pool()[f.landmarkSlot(0, i)].descriptor == wrong.descriptor) {
                r.missed = f.landmarkMissed(0, i);
                break;
            }
        }
        return r;
    };
    const Run off = run(0.0, 2), on = run(3.0, 2), unseen = run(0.0, 0), right = run(0.0, 1),
              right_on = run(3.0, 1);
    EXPECT_EQ(off.associations, 40);  // the neighbour taken in place of the true feature
    EXPECT_EQ(off.rejected, 0u);
    EXPECT_EQ(off.created, 1);        // the true feature left over
    EXPECT_EQ(on.associations, 39);
    EXPECT_EQ(on.rejected, 1u);
    EXPECT_EQ(on.missed, 1u);         // counted as missed ...
    EXPECT_EQ(on.created, 2);         // ... and its feature free again
    // The re-solved pose is the one of the frame without landmark 0 (the same 39 associations
    // from the same start), and the wrong association moved the pose without the consensus.
    EXPECT_EQ(on.pose.position_m, unseen.pose.position_m);
    EXPECT_EQ(on.pose.orientation.coeffs(), unseen.pose.orientation.coeffs());
    EXPECT_GT((off.pose.position_m - on.pose.position_m).norm(), 1e-4);
    EXPECT_LT(on.pose.position_m.head<2>().norm(), off.pose.position_m.head<2>().norm());
    // Right associations all pass: nothing rejected, the same pose as without the consensus.
    EXPECT_EQ(right_on.rejected, 0u);
    EXPECT_EQ(right_on.associations, 40);
    EXPECT_EQ(right_on.pose.position_m, right.pose.position_m);
    // consensus_reassociate: at the corrected pose the landmark looks again in its own ellipse
    // and takes its true feature (the neighbour is 6.7 sigma away); the pose is solved with it.
    const Run again = run(3.0, 2, true);
    EXPECT_EQ(again.rejected, 1u);
    EXPECT_EQ(again.reassociated, 1u);
    EXPECT_EQ(again.associations, 40);
    EXPECT_EQ(again.missed, 0u);
    EXPECT_EQ(again.created, 1);  // the neighbour
    EXPECT_LT((again.pose.position_m - right.pose.position_m).norm(), 1e-6);
    EXPECT_EQ(run(0.0, 2, true).reassociated, 0u);  // needs the consensus
}

// setDiagnosticOracleAssociation (bench-only): landmark 0's gate holds its true feature (20 bits
// off) and, 10 px away, a wrong neighbour with its exact descriptor whose true point is 1 m to the
// side. Without the oracle the neighbour wins the descriptor choice, and with the tags alone
// (oracle off) everything is bit-identical to the untagged filter; with the oracle the neighbour
// is refused and the pose is exactly the one of the frame holding only the true feature.
TEST(FastSlam, DiagnosticOracleAssociationRefusesTheWrongNeighbour) {
    struct Run {
        Estimate est;
        int associations = 0, created = 0;
        uint64_t checked = 0, wrong = 0;
    };
    // tags: feed the frame's true points; neighbour: add the wrong feature.
    auto run = [](bool tags, bool oracle, bool neighbour) {
        FastSlamParams p = proposalParams(1, true);
        p.proposal_sample_scale = 0.0;
        p.max_new_landmarks_per_frame = 5;
        FastSlam f(p);
        f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
        std::vector<Observation> obs;
        seedExactLandmarks(f, 0, obs, true);
        f.setParticle(0, poseAt(0.2, -0.1, 0.5 * kPi / 180), 0.0);
        f.setDiagnosticOracleAssociation(oracle);
        std::vector<Eigen::Vector3f> points;
        for (int i = 0; i < f.landmarkCount(0); ++i) points.push_back(f.pool()[f.landmarkSlot(0, i)].diag_point);
        Observation wrong = obs[0];
        wrong.u_px += 10.0f;
        flipBits(obs[0].descriptor, 20);
        if (neighbour) {
            obs.push_back(wrong);
            points.push_back(points[0] + Eigen::Vector3f(0.0f, 1.0f, 0.0f));
        }
        // The truth is the origin pose; "right" within 3 px (fx 500) of the tag's ray.
        if (tags) f.setDiagnosticTruePoints(points, f.params().camera.t_body_m, 3.0 / 500.0);
        EXPECT_TRUE(f.predict(Control{0.0, 0.0}, 1.0));
        EXPECT_TRUE(f.observe(obs));
        Run r;
        r.est = f.estimate();
        r.associations = f.health().associations;
        r.created = f.health().new_landmarks;
        r.checked = f.health().diag_associations_checked;
        r.wrong = f.health().diag_associations_wrong;
        return r;
    };
    const Run plain = run(false, false, true), tagged = run(true, false, true), oracle = run(true, true, true),
              untagged_oracle = run(false, true, true), clean = run(false, false, false);
    // Off: the neighbour taken, the tags only count it; estimates bit-identical to no tags.
    EXPECT_EQ(plain.associations, 40);
    EXPECT_EQ(plain.created, 1);  // the true feature left over
    EXPECT_EQ(tagged.checked, 40u);
    EXPECT_EQ(tagged.wrong, 1u);
    EXPECT_EQ(tagged.est.mean.position_m, plain.est.mean.position_m);
    EXPECT_EQ(tagged.est.mean.orientation.coeffs(), plain.est.mean.orientation.coeffs());
    EXPECT_EQ(tagged.est.covariance, plain.est.covariance);
    // The oracle without the frame's true points restricts nothing.
    EXPECT_EQ(untagged_oracle.est.mean.position_m, plain.est.mean.position_m);
    // On: the neighbour refused despite its closer descriptor; the true feature taken.
    EXPECT_EQ(oracle.associations, 40);
    EXPECT_EQ(oracle.checked, 40u);
    EXPECT_EQ(oracle.wrong, 0u);
    EXPECT_EQ(oracle.created, 1);  // the neighbour left over
    EXPECT_EQ(oracle.est.mean.position_m, clean.est.mean.position_m);
    EXPECT_EQ(oracle.est.mean.orientation.coeffs(), clean.est.mean.orientation.coeffs());
    EXPECT_GT((plain.est.mean.position_m - oracle.est.mean.position_m).norm(), 1e-4);
}

// consensus_max_descriptor_distance: a landmark whose true feature's descriptor is too far for
// the wide gate (100 bits > 80) is missed there; at the corrected pose its own small ellipse may
// accept up to the re-association's distance (120), so it is associated again.
TEST(FastSlam, ReassociationAtTheCorrectedPoseMayAcceptAWorseDescriptor) {
    auto run = [](int reassociation_distance, Health& h) {
        std::vector<Observation> obs;
        const auto filter = consensusFilter(3.0, true, reassociation_distance, 0, obs);
        FastSlam& f = *filter;
        flipBits(obs[0].descriptor, 100);
        EXPECT_TRUE(f.predict(Control{0.0, 0.0}, 1.0));
        EXPECT_TRUE(f.observe(obs));
        h = f.health();
        return f.landmarkMissed(0, 0);
    };
    Health h;
    EXPECT_EQ(run(0, h), 1u);  // the re-association with the gate's own 80: still missed
    EXPECT_EQ(h.associations, 39);
    EXPECT_EQ(h.consensus_reassociations, 0u);
    EXPECT_EQ(run(120, h), 0u);
    EXPECT_EQ(h.associations, 40);
    EXPECT_EQ(h.consensus_reassociations, 1u);
}

// descriptor_update: a matched landmark takes the feature's descriptor; off, it keeps its own.
TEST(FastSlam, DescriptorUpdateTakesTheMatchedFeaturesDescriptor) {
    auto run = [](bool update) {
        FastSlamParams p = smallParams(1);
        p.descriptor_update = update;
        p.max_new_landmarks_per_frame = 0;
        FastSlam f(p);
        f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
        const Landmark lm = groundLandmark(f, 10.0, 0.0, 7);
        EXPECT_TRUE(f.addLandmark(0, lm));
        Observation o = featureOf(f, poseAt(0, 0), lm);
        o.descriptor[3] = 0xff;  // a few bits changed: still the landmark's match
        const std::vector<Observation> obs{o};
        EXPECT_TRUE(f.observe(obs));
        EXPECT_EQ(f.health().associations, 1);
        return f.pool()[f.landmarkSlot(0, 0)].descriptor == o.descriptor;
    };
    EXPECT_FALSE(run(false));
    EXPECT_TRUE(run(true));
}

// The same particles without the proposal (FastSLAM 1.0, eq. 47 at the sampled pose): the
// frame's 30-40 associations make the weights collapse onto one or two particles.
TEST(FastSlam, WithoutProposalTheSameFrameCollapsesTheWeights) {
    const int kN = 20;
    FastSlam f(proposalParams(kN, false));
    std::vector<Observation> obs;
    offsetParticlesWithExactMaps(f, kN, obs);
    ASSERT_TRUE(f.observe(obs));
    EXPECT_LT(f.health().ess, 3.0);
}

// GPS with the proposal: a particle's pending position variance (4 m^2) and a 1 m fix 3 m
// away move it by K nu = 4 / 5 * 3 m, with the posterior spread sqrt(4 / 5) m.
TEST(FastSlam, GpsProposalPullsParticlesTowardTheFix) {
    const int kN = 400;
    FastSlamParams p = proposalParams(kN, true);
    p.position_sigma_m_per_sqrt_s = 2.0;
    p.speed_sigma_min_mps = 0.0;
    FastSlam f(p);
    f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    ASSERT_TRUE(f.predict(Control{0.0, 0.0}, 1.0));
    ASSERT_TRUE(f.observeGpsEnu(Eigen::Vector3d(3, 0, 0), Eigen::Vector3d(1, 1, 0)));
    double mean = 0.0, var = 0.0;
    for (int n = 0; n < kN; ++n) mean += f.particlePose(n).position_m.x() / kN;
    for (int n = 0; n < kN; ++n) var += std::pow(f.particlePose(n).position_m.x() - mean, 2) / kN;
    EXPECT_NEAR(mean, 2.4, 0.15);
    EXPECT_NEAR(std::sqrt(var), std::sqrt(0.8), 0.1);
    EXPECT_EQ(f.health().resamples, 0u);  // every particle equally likely: nothing to select
    for (int n = 0; n < kN; ++n) EXPECT_TRUE(f.pendingCovariance(n).isZero());
    const Estimate e = f.estimate();
    EXPECT_NEAR(e.covariance(0, 0), 0.8, 0.15);
}

// With the map-frame offset on, a fix moves the particle's offset (a Kalman filter of its map
// frame against ENU), not its pose, so the pose stays consistent with its map; the estimate
// is pose + offset with the offset's variance.
TEST(FastSlam, GpsWithMapOffsetMovesTheOffsetNotThePose) {
    FastSlamParams p = proposalParams(4, true);
    p.map_offset_sigma_m_per_sqrt_s = 0.1;
    p.map_offset_rate_sigma_mps_per_sqrt_s = 0.01;
    FastSlam f(p);
    f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    ASSERT_TRUE(f.predict(Control{0.0, 0.0}, 1.0));
    ASSERT_TRUE(f.observeGpsEnu(Eigen::Vector3d(3, 0, 0), Eigen::Vector3d(1, 1, 0)));
    // Offset variance 0.1^2 plus the pose's pending 0.5^2 + 1e-4 moved into it: K = P / (P + 1).
    const double pv = 0.01 + 0.25 + 1e-4, k = pv / (pv + 1.0);
    for (int n = 0; n < 4; ++n) {
        EXPECT_TRUE(f.particlePose(n).position_m.isZero()) << n;
        EXPECT_NEAR(f.particleOffset(n).x(), 3.0 * k, 1e-9) << n;
        EXPECT_NEAR(f.particleOffset(n).y(), 0.0, 1e-12) << n;
        EXPECT_TRUE((f.pendingCovariance(n).topLeftCorner<3, 3>().isZero())) << n;
    }
    const Estimate e = f.estimate();
    EXPECT_NEAR(e.mean.position_m.x(), 3.0 * k, 1e-9);
    EXPECT_NEAR(e.covariance(0, 0), pv * (1.0 - k), 1e-9);
    EXPECT_NEAR(e.best.position_m.x(), 3.0 * k, 1e-9);
}

// A start from one fix (the daemon's case): with the map frame on, reset puts the start's
// position and small heading uncertainty into every particle's map frame instead of spreading
// the poses, so frames (which resample) cannot lose it; later fixes refine it as a Kalman
// filter would.
TEST(FastSlam, StartUncertaintyLivesInTheMapFrameAndSurvivesFrames) {
    const int kN = 10;
    FastSlamParams p = proposalParams(kN, true);
    p.map_offset_sigma_m_per_sqrt_s = 0.01;
    p.map_yaw_sigma_rad_per_sqrt_s = 0.01 * kPi / 180;
    FastSlam f(p);
    const double yaw_sigma = 5.0 * kPi / 180;
    f.reset(poseAt(0, 0), (Eigen::Matrix<double, 6, 1>() << 5.0, 4.0, 1.0, 0.0, 0.0, yaw_sigma).finished());
    for (int n = 0; n < kN; ++n) {
        EXPECT_TRUE(f.particlePose(n).position_m.isZero()) << n;
        EXPECT_NEAR(rollPitchYaw(f.particlePose(n).orientation)[2], 0.0, 1e-12) << n;
    }
    Estimate e = f.estimate();
    EXPECT_NEAR(e.covariance(0, 0), 25.0, 1e-9);
    EXPECT_NEAR(e.covariance(1, 1), 16.0, 1e-9);
    EXPECT_NEAR(e.covariance(2, 2), 1.0, 1e-9);
    EXPECT_NEAR(e.covariance(5, 5), yaw_sigma * yaw_sigma, 1e-12);

    // Frames of exact maps seen from the start: whatever they do to the weights, the start's
    // uncertainty stays.
    std::vector<Observation> obs, unused;
    for (int n = 0; n < kN; ++n) seedExactLandmarks(f, n, n == 0 ? obs : unused);
    for (int k = 0; k < 5; ++k) {
        ASSERT_TRUE(f.predict(Control{0.0, 0.0}, 1.0));
        ASSERT_TRUE(f.observe(obs));
    }
    e = f.estimate();
    EXPECT_GE(e.covariance(0, 0), 25.0);
    EXPECT_GE(e.covariance(1, 1), 16.0);

    // One fix 3 m east with sigma 5 m: the offset moves by about half of it, the variance halves.
    ASSERT_TRUE(f.observeGpsEnu(Eigen::Vector3d(3, 0, 0), Eigen::Vector3d(5, 5, 0)));
    e = f.estimate();
    EXPECT_NEAR(e.mean.position_m.x(), 1.5, 0.2);
    EXPECT_NEAR(e.covariance(0, 0), 12.5, 0.5);
}

// The accelerometer's roll/pitch (observeAttitude): particles tilted up to 6 degrees either
// way converge on the measured roll and pitch within a few updates; their headings (a rotation
// about the vertical, which gravity does not see) stay where they were; the first update
// weights the particle closest to the measurement highest.
TEST(FastSlam, AttitudeMeasurementPullsRollPitchAndLeavesYaw) {
    const int kN = 25;
    FastSlamParams p = proposalParams(kN, true);
    p.tilt_sigma_rad_per_sqrt_s = 1.0 * kPi / 180;
    p.yaw_sigma_rad_per_sqrt_s = 3.0 * kPi / 180;  // heading far less certain than tilt
    p.resample_ess_frac = 0.0;                     // keep particle n = particle n
    FastSlam f(p);
    f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    const double deg = kPi / 180, roll_z = 2.0 * deg, pitch_z = -3.0 * deg, sigma = 0.5 * deg;
    std::vector<double> yaw0(kN);
    int closest = -1;
    double closest_d = 1e9;
    for (int n = 0; n < kN; ++n) {
        const double roll = (-6.0 + 12.0 * (n % 5) / 4.0) * deg;
        const double pitch = (-6.0 + 12.0 * (n / 5) / 4.0) * deg;
        yaw0[n] = (30.0 + 2.0 * (n % 3)) * deg;
        Pose pose = poseAt(1.0, 2.0);
        pose.orientation = Eigen::AngleAxisd(yaw0[n], Eigen::Vector3d::UnitZ()) *
                           Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                           Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX());
        f.setParticle(n, pose, 0.0);
        const double d = std::hypot(roll - roll_z, pitch - pitch_z);
        if (d < closest_d) closest_d = d, closest = n;
    }
    EXPECT_FALSE(f.observeAttitude(roll_z, pitch_z, 0.0));  // sigma 0: not a measurement
    for (int it = 0; it < 30; ++it) {
        ASSERT_TRUE(f.predict(Control{0.0, 0.0}, 0.5));
        ASSERT_TRUE(f.observeAttitude(roll_z, pitch_z, sigma));
        if (it == 0) {
            for (int n = 0; n < kN; ++n) EXPECT_LE(f.logWeight(n), f.logWeight(closest)) << n;
            EXPECT_LT(f.logWeight(0), f.logWeight(closest) - 10.0);  // 8.5 deg off
        }
    }
    for (int n = 0; n < kN; ++n) {
        const Eigen::Vector3d rpy = rollPitchYaw(f.particlePose(n).orientation);
        EXPECT_NEAR(rpy[0], roll_z, 0.3 * deg) << n;
        EXPECT_NEAR(rpy[1], pitch_z, 0.3 * deg) << n;
        // Heading untouched to first order (second order in an 8-degree tilt change: 0.6).
        EXPECT_NEAR(rpy[2], yaw0[n], 1.0 * deg) << n;
        EXPECT_NEAR(f.particlePose(n).orientation.norm(), 1.0, 1e-12);
        // The pending covariance is the posterior: roll and pitch tighter than one reading.
        const double sr = std::sin(rpy[0]), cr = std::cos(rpy[0]), tp = std::tan(rpy[1]);
        Eigen::Matrix<double, 2, 3> e;
        e << 1.0, sr * tp, cr * tp, 0.0, cr, -sr;
        const Eigen::Matrix2d rp = e * f.pendingCovariance(n).bottomRightCorner<3, 3>() * e.transpose();
        EXPECT_LT(rp(0, 0), std::pow(sigma, 2)) << n;
        EXPECT_LT(rp(1, 1), std::pow(sigma, 2)) << n;
    }
    EXPECT_EQ(f.health().attitude_updates, 30u);
}

// A level rover turning at 1 m/s and 0.3 rad/s: the accelerometer's roll is atan(v omega / g)
// = 1.75 deg though the chassis is level. With attitude_turn_compensation the filter removes
// the commanded turn's share and stays level; without it, it leans into the turn.
TEST(FastSlam, AttitudeMeasurementRemovesTheTurnsCentripetalAcceleration) {
    const double deg = kPi / 180, v = 1.0, w = 0.3;
    const double roll_meas = std::atan2(v * w / 9.80665, 1.0);
    EXPECT_GT(roll_meas, 1.7 * deg);
    for (const bool compensate : {true, false}) {
        FastSlamParams p = proposalParams(4, true);
        p.tilt_sigma_rad_per_sqrt_s = 1.0 * deg;
        p.attitude_turn_compensation = compensate;
        FastSlam f(p);
        f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
        for (int k = 0; k < 40; ++k) {
            ASSERT_TRUE(f.predict(Control{v, w}, 0.5));
            ASSERT_TRUE(f.observeAttitude(roll_meas, 0.0, 0.5 * deg));
        }
        const Eigen::Vector3d rpy = rollPitchYaw(f.estimate().mean.orientation);
        if (compensate) {
            EXPECT_NEAR(rpy[0], 0.0, 0.05 * deg);
            EXPECT_NEAR(rpy[1], 0.0, 0.05 * deg);
        } else {
            // Leaning into the turn; turning about a rolled body z also tilts the nose a little.
            EXPECT_NEAR(rpy[0], roll_meas, 0.1 * deg);
            EXPECT_NEAR(rpy[1], 0.0, 0.2 * deg);
        }
    }
}

// Exact odometry (no motion noise but a small position walk) and a map frame with offset, scale
// and yaw walks: only the fixes move the frame.
FastSlamParams mapFrameParams(int particles) {
    FastSlamParams p = proposalParams(particles, true);
    p.position_sigma_m_per_sqrt_s = 0.01;
    p.z_sigma_m_per_sqrt_s = 0.01;
    p.yaw_sigma_rad_per_sqrt_s = 0.0;
    p.yaw_rate_sigma_rps = 0.0;
    p.tilt_sigma_rad_per_sqrt_s = 0.0;
    p.speed_sigma_frac = 0.0;
    p.speed_sigma_min_mps = 0.0;
    p.map_offset_sigma_m_per_sqrt_s = 0.02;
    p.map_scale_sigma_per_sqrt_s = 0.002;
    p.map_yaw_sigma_rad_per_sqrt_s = 0.2 * kPi / 180;
    return p;
}

// The map frame's scale and yaw (map_scale_* / map_yaw_*): the particles' own map says the
// rover drove east at the commanded 1 m/s; the fixes (1 m sigma) show it 4 % faster on a
// heading 6 degrees left of that, then 90 degrees later (so offset rate, scale and yaw are
// told apart). The frame filter learns the scale and the yaw from the track, the estimate's
// heading and position follow, the poses stay in their map.
TEST(FastSlam, MapFrameLearnsScaleAndYawFromTheGpsTrack) {
    const int kN = 8;
    FastSlam f(mapFrameParams(kN));
    f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    std::mt19937_64 rng(3);
    std::normal_distribution<double> n01(0.0, 1.0);
    const double yaw_err = 6.0 * kPi / 180, scale = 1.04, dt = 0.1;
    Eigen::Vector2d truth(0, 0);
    double heading = 0.0;  // map heading
    for (int k = 1; k <= 1600; ++k) {
        const double w = (k > 600 && k <= 757) ? 0.1 : 0.0;  // a 90-degree left turn
        ASSERT_TRUE(f.predict(Control{1.0, w}, dt));
        heading += w * dt;
        truth += scale * dt * Eigen::Vector2d(std::cos(heading + yaw_err), std::sin(heading + yaw_err));
        if (k % 10 == 0) {
            ASSERT_TRUE(f.observeGpsEnu(Eigen::Vector3d(truth.x() + n01(rng), truth.y() + n01(rng), 0.0),
                                        Eigen::Vector3d(1, 1, 0)));
        }
    }
    for (int n = 0; n < kN; ++n) {
        EXPECT_NEAR(f.particleMapYaw(n), yaw_err, 1.0 * kPi / 180) << n;
        EXPECT_NEAR(f.particleMapScale(n), scale - 1.0, 0.01) << n;
        EXPECT_NEAR(rollPitchYaw(f.particlePose(n).orientation)[2], heading, 1e-9) << n;
    }
    const Estimate e = f.estimate();
    EXPECT_NEAR(std::remainder(rollPitchYaw(e.mean.orientation)[2] - heading - yaw_err, 2 * kPi), 0.0,
                1.0 * kPi / 180);
    EXPECT_LT((e.mean.position_m.head<2>() - truth).norm(), 1.0);
    EXPECT_GT(e.covariance(5, 5), 0.0);  // the frame's yaw variance is in the estimate
}

// An absolute heading (observeHeading) with the map frame on: the particles' map says the rover
// drives east; the true heading is 5 degrees left of that (the map's rotation against ENU), no
// fixes. Thirty 1 Hz headings of 0.5 deg noise teach the frame's yaw the 5 degrees; the poses
// stay in their map (their yaw untouched, exactly), the estimate's heading is the truth's, and
// resampled copies stay copies (the update is deterministic). Without the headings the frame
// holds its start (0).
TEST(FastSlam, HeadingMeasurementTurnsTheMapFrameNotThePose) {
    const double deg = kPi / 180;
    for (const bool compass : {true, false}) {
        const int kN = 6;
        FastSlam f(mapFrameParams(kN));
        Eigen::Matrix<double, 6, 1> sigma = Eigen::Matrix<double, 6, 1>::Zero();
        sigma[5] = 0.1;  // a 5.7-degree start heading sigma: in the map frame
        f.reset(poseAt(0, 0), sigma);
        std::mt19937_64 rng(5);
        std::normal_distribution<double> n01(0.0, 1.0);
        const double err = 5.0 * deg;
        for (int k = 1; k <= 300; ++k) {
            ASSERT_TRUE(f.predict(Control{1.0, 0.0}, 0.1));
            if (compass && k % 10 == 0) {
                ASSERT_TRUE(f.observeHeading(err + 0.5 * deg * n01(rng), 0.5 * deg));
            }
        }
        for (int n = 0; n < kN; ++n) EXPECT_NEAR(rollPitchYaw(f.particlePose(n).orientation)[2], 0.0, 1e-12) << n;
        if (!compass) {
            for (int n = 0; n < kN; ++n) EXPECT_EQ(f.particleMapYaw(n), 0.0) << n;
            EXPECT_EQ(f.health().heading_updates, 0u);
            continue;
        }
        EXPECT_EQ(f.health().heading_updates, 30u);
        for (int n = 0; n < kN; ++n) EXPECT_NEAR(f.particleMapYaw(n), err, 0.3 * deg) << n;
        const Estimate e = f.estimate();
        EXPECT_NEAR(rollPitchYaw(e.mean.orientation)[2], err, 0.3 * deg);
        // The frame's 5.7-degree start sigma is gone (what is left is mostly the pose's own
        // pending yaw-rate noise).
        EXPECT_LT(std::sqrt(e.covariance(5, 5)), 0.5 * deg);
        // Deterministic: the particles (all copies of the start) stay equal.
        for (int n = 1; n < kN; ++n) EXPECT_EQ(f.particleMapYaw(n), f.particleMapYaw(0)) << n;
        EXPECT_FALSE(f.observeHeading(0.0, 0.0));  // sigma 0: not a measurement
        EXPECT_FALSE(f.observeHeading(std::nan(""), deg));
    }
}

// Without the map frame the heading is a Kalman-type proposal on the pose's pending covariance
// (like observeAttitude): the motion model's yaw uncertainty (2 deg/sqrt(s) for 4 s and more)
// against a 1-degree heading 3 degrees off pulls each particle's yaw by the gain, its pending yaw
// variance falls under the reading's; with FastSLAM 1.0 it only weights (the particle nearest
// the reading the heaviest).
TEST(FastSlam, HeadingMeasurementWithoutTheMapFramePullsThePoseYaw) {
    const double deg = kPi / 180;
    {
        FastSlamParams p = proposalParams(4, true);
        p.resample_ess_frac = 0.0;
        FastSlam f(p);
        f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
        ASSERT_TRUE(f.predict(Control{0.0, 0.0}, 4.0));
        const double prior = f.pendingCovariance(0)(5, 5);
        EXPECT_GT(prior, 16.0 * deg * deg);  // (2 deg)^2 * 4 s and the yaw-rate term
        ASSERT_TRUE(f.observeHeading(3.0 * deg, 1.0 * deg));
        // The Kalman gain prior / (prior + 1 deg^2) on a level rover.
        for (int n = 0; n < 4; ++n) {
            EXPECT_NEAR(rollPitchYaw(f.particlePose(n).orientation)[2], 3.0 * deg * prior / (prior + deg * deg),
                        0.01 * deg) << n;
            EXPECT_LT(f.pendingCovariance(n)(5, 5), deg * deg) << n;
        }
    }
    FastSlamParams p = proposalParams(3, false);
    p.resample_ess_frac = 0.0;
    FastSlam f(p);
    f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    for (int n = 0; n < 3; ++n) f.setParticle(n, poseAt(0, 0, (1.0 + 2.0 * n) * deg), 0.0);
    ASSERT_TRUE(f.observeHeading(3.0 * deg, 1.0 * deg));
    EXPECT_GT(f.logWeight(1), f.logWeight(0));
    EXPECT_GT(f.logWeight(1), f.logWeight(2));
    for (int n = 0; n < 3; ++n)
        EXPECT_NEAR(rollPitchYaw(f.particlePose(n).orientation)[2], (1.0 + 2.0 * n) * deg, 1e-12) << n;
}

// Track slip shortens the executed turn like the executed distance (bicycle model: yaw rate =
// speed / radius). The map frame's scale learns the distance ratio from the fixes on the first
// straight; with turn_rate_from_map_scale the 180-degree turn that follows is predicted that
// much shorter, so the particles' heading in their map ends near the truth (without it: 5 %
// of 180 degrees, 9 degrees, over-turned).
TEST(FastSlam, MapScaleShortensTheCommandedTurn) {
    auto run = [](bool on) {
        const int kN = 6;
        FastSlamParams p = mapFrameParams(kN);
        p.turn_rate_from_map_scale = on;
        FastSlam f(p);
        f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
        std::mt19937_64 rng(4);
        std::normal_distribution<double> n01(0.0, 1.0);
        const double ratio = 0.95, dt = 0.1, turn_rps = 0.2;
        const int turn_steps = static_cast<int>(std::lround(kPi / (turn_rps * dt)));  // 180 deg commanded
        Eigen::Vector2d truth(0, 0);
        double heading = 0.0;  // the true heading
        for (int k = 1; k <= 1600; ++k) {
            const double w = (k > 1200 && k <= 1200 + turn_steps) ? turn_rps : 0.0;
            EXPECT_TRUE(f.predict(Control{1.0, w}, dt));
            heading += ratio * w * dt;
            truth += ratio * dt * Eigen::Vector2d(std::cos(heading), std::sin(heading));
            if (k % 10 == 0) {
                EXPECT_TRUE(f.observeGpsEnu(Eigen::Vector3d(truth.x() + n01(rng), truth.y() + n01(rng), 0.0),
                                            Eigen::Vector3d(1, 1, 0)));
            }
        }
        double worst = 0.0;
        for (int n = 0; n < kN; ++n) {
            const double err = std::remainder(rollPitchYaw(f.particlePose(n).orientation)[2] - heading, 2 * kPi);
            worst = std::max(worst, std::abs(err) * 180 / kPi);
        }
        return worst;
    };
    const double off = run(false), on = run(true);
    std::printf("map heading error after the turn: %.2f deg with the map scale, %.2f without\n", on, off);
    EXPECT_GT(off, 8.0);
    EXPECT_LT(on, 1.5);
}

// The map frame's rotation walks with the rover's turning: sigma^2 per radian turned, nothing
// on a straight, on top of the time walk.
TEST(FastSlam, MapYawWalksWithTheTurnedAngle) {
    auto yaw_var = [](double turn_sigma, double w) {
        FastSlamParams p = smallParams(4);
        p.map_offset_sigma_m_per_sqrt_s = 0.05;
        p.map_yaw_sigma_rad_per_sqrt_s = 0.5 * kPi / 180;
        p.map_yaw_turn_sigma_rad_per_sqrt_rad = turn_sigma;
        FastSlam f(p);
        f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
        for (int k = 0; k < 100; ++k) EXPECT_TRUE(f.predict(Control{1.0, w}, 0.1));
        return f.estimate().covariance(5, 5);
    };
    const double sigma = 3.5 * kPi / 180;
    // 10 s at 0.2 rad/s: 2 rad turned (either direction).
    EXPECT_NEAR(yaw_var(sigma, 0.2) - yaw_var(0.0, 0.2), sigma * sigma * 2.0, 1e-9);
    EXPECT_NEAR(yaw_var(sigma, -0.2) - yaw_var(0.0, -0.2), sigma * sigma * 2.0, 1e-9);
    EXPECT_EQ(yaw_var(sigma, 0.0), yaw_var(0.0, 0.0));
}

// Drives a synthetic traverse (straight, turn, straight) with a speed bias and a yaw-rate bias
// in the executed motion, camera frames at 5 Hz and noisy GPS at 1 Hz.
struct ClosedLoopResult {
    double filter_rmse_h_m = 0, gps_rmse_h_m = 0, final_yaw_error_deg = 0;
    double max_yaw_error_deg = 0;
    int max_active = 0;
    double mean_associations = 0;
};

ClosedLoopResult runClosedLoop(FastSlam& f, double seconds, uint64_t* allocs_after_warmup,
                               bool attitude = false) {
    test::SyntheticWorld world(11, -40, 100, -40, 100, 0.08, 40);
    std::mt19937_64 rng(5);
    std::normal_distribution<double> n01(0.0, 1.0);
    const double dt = 0.2, gps_sigma = 3.0;
    Pose truth = poseAt(0, 0);
    f.reset(truth, (Eigen::Matrix<double, 6, 1>() << 0.3, 0.3, 0.1, 0.01, 0.01, 0.02).finished());
    std::vector<Observation> obs;
    obs.reserve(200);
    ClosedLoopResult r;
    double se_f = 0, se_g = 0;
    int n_f = 0, n_g = 0;
    long assoc = 0;
    std::unique_ptr<snomote::test::AllocCounter> counter;
    const int steps = static_cast<int>(seconds / dt);
    for (int k = 1; k <= steps; ++k) {
        const double t = k * dt;
        const Control u{1.0, (t > 20 && t <= 40) ? 0.1 : 0.0};
        // Executed motion: 4% faster than commanded, 0.01 rad/s yaw-rate bias.
        const double v = 1.04 * u.speed_mps, w = u.yaw_rate_rps + 0.01;
        truth.position_m += truth.orientation.toRotationMatrix().col(0) * v * dt;
        truth.orientation = (truth.orientation *
                             Eigen::Quaterniond(Eigen::AngleAxisd(w * dt, Eigen::Vector3d::UnitZ())))
                                .normalized();
        world.observe(f.params().camera, truth, 1.0, 40.0, 80, obs);
        if (k == 25 && allocs_after_warmup) counter = std::make_unique<snomote::test::AllocCounter>();
        f.predict(u, dt);
        // Flat world: level, but the accelerometer also reads the executed turn's centripetal
        // acceleration (the filter removes the commanded one).
        if (attitude && k % 2 == 0) f.observeAttitude(std::atan2(v * w / 9.80665, 1.0), 0.0, 0.02);
        f.observe(obs);
        if (k % 5 == 0) {
            const Eigen::Vector3d gps = truth.position_m + Eigen::Vector3d(gps_sigma * n01(rng),
                                                                            gps_sigma * n01(rng),
                                                                            4.0 * n01(rng));
            f.observeGpsEnu(gps, Eigen::Vector3d(gps_sigma, gps_sigma, 4.0));
            se_g += (gps - truth.position_m).head<2>().squaredNorm();
            ++n_g;
        }
        const Estimate e = f.estimate();
        const Health h = f.health();
        if (counter) {
            *allocs_after_warmup = counter->count();
        }
        se_f += (e.mean.position_m - truth.position_m).head<2>().squaredNorm();
        ++n_f;
        assoc += h.associations;
        r.max_active = std::max(r.max_active, h.active_landmarks);
        double dyaw = rollPitchYaw(e.mean.orientation)[2] - rollPitchYaw(truth.orientation)[2];
        dyaw = std::remainder(dyaw, 2 * kPi) * 180 / kPi;
        r.max_yaw_error_deg = std::max(r.max_yaw_error_deg, std::abs(dyaw));
        r.final_yaw_error_deg = dyaw;
    }
    counter.reset();
    r.filter_rmse_h_m = std::sqrt(se_f / n_f);
    r.gps_rmse_h_m = std::sqrt(se_g / std::max(n_g, 1));
    r.mean_associations = static_cast<double>(assoc) / n_f;
    return r;
}

TEST(FastSlam, SyntheticClosedLoopBeatsGps) {
    FastSlam f(smallParams(30));
    const ClosedLoopResult r = runClosedLoop(f, 60.0, nullptr);
    std::printf("filter %.3f m, gps %.3f m, yaw max %.2f final %.2f deg, active %d, assoc %.1f\n",
                r.filter_rmse_h_m, r.gps_rmse_h_m, r.max_yaw_error_deg, r.final_yaw_error_deg,
                r.max_active, r.mean_associations);
    EXPECT_LT(r.filter_rmse_h_m, 0.5 * r.gps_rmse_h_m);
    EXPECT_LT(r.max_yaw_error_deg, 5.0);
    EXPECT_LE(r.max_active, f.params().max_active_landmarks);
    EXPECT_GT(r.mean_associations, 20.0);
    ExportedLandmark out[200];
    EXPECT_GT(f.exportConverged(out), 10u);
}

// Copies of one ancestor share the association pass and the Gauss-Newton solve of a frame;
// that must not change anything: the same run with and without the sharing ends with the same
// particles and weights, bit for bit (every draw happens in the same order).
TEST(FastSlam, SharedWorkOfResampledCopiesChangesNothing) {
    FastSlamParams p = smallParams(20);
    p.map_offset_sigma_m_per_sqrt_s = 0.05;  // fixes then draw nothing: copies stay copies
    p.map_offset_rate_sigma_mps_per_sqrt_s = 0.01;
    // Also with the frame consensus: copies replay its rejections (missed counters, freed features).
    // And with association by track id (the reservation of held tracks replayed by copies).
    for (const double consensus : {0.0, 2.0, -1.0}) {
        SCOPED_TRACE(consensus);
        p.consensus_gate_sigma = std::max(consensus, 0.0);
        p.associate_by_track = consensus < 0.0;
        FastSlamParams q = p;
        q.share_duplicate_work = false;
        FastSlam shared(p), plain(q);
        runClosedLoop(shared, 12.0, nullptr, true);
        runClosedLoop(plain, 12.0, nullptr, true);
        const Health hs = shared.health(), hp = plain.health();
        EXPECT_GT(hs.frame_resamples, 0u);
        EXPECT_GT(hs.shared_particle_updates, 0u);
        EXPECT_EQ(hp.shared_particle_updates, 0u);
        EXPECT_EQ(hs.resamples, hp.resamples);
        EXPECT_LT(hs.proposal_iterations, hp.proposal_iterations);  // copies reused the solve
        for (int n = 0; n < p.particles; ++n) {
            EXPECT_EQ(shared.particlePose(n).position_m, plain.particlePose(n).position_m) << n;
            EXPECT_EQ(shared.particlePose(n).orientation.coeffs(), plain.particlePose(n).orientation.coeffs()) << n;
            EXPECT_EQ(shared.logWeight(n), plain.logWeight(n)) << n;
            EXPECT_EQ(shared.landmarkCount(n), plain.landmarkCount(n)) << n;
        }
        if (consensus > 0.0) {
            EXPECT_GT(hs.consensus_rejections, 0u);
        }
    }
}

// One Gauss-Newton iteration when the first step is short: on the constructed frame (exact
// maps, poses 1 cm / 0.03 deg off, the pixel residuals linear over such a step) the pose after
// one iteration is the one after two within a fraction of a millimetre, and only one
// projection pass ran per particle.
TEST(FastSlam, SingleIterationShortcutGivesTheTwoIterationPose) {
    const int kN = 20;
    FastSlamParams p = proposalParams(kN, true);
    p.proposal_iterations = 2;
    FastSlamParams q = p;
    q.proposal_min_step_mahalanobis2 = 1e6;  // every first step counts as short
    FastSlam two(p), one(q);
    std::vector<Observation> obs, obs1;
    offsetParticlesWithExactMaps(two, kN, obs, 0.03);
    offsetParticlesWithExactMaps(one, kN, obs1, 0.03);
    ASSERT_TRUE(two.predict(Control{0.0, 0.0}, 1.0));
    ASSERT_TRUE(one.predict(Control{0.0, 0.0}, 1.0));
    ASSERT_TRUE(two.observe(obs));
    ASSERT_TRUE(one.observe(obs1));
    EXPECT_EQ(two.health().proposal_iterations, 2u * kN);
    EXPECT_EQ(one.health().proposal_iterations, 1u * kN);
    // The same draws: the difference is the mode's and the factor's.
    double max_dp = 0.0, max_dyaw = 0.0, max_dlw = 0.0;
    for (int n = 0; n < kN; ++n) {
        max_dp = std::max(max_dp, (two.particlePose(n).position_m - one.particlePose(n).position_m).norm());
        max_dyaw = std::max(max_dyaw, two.particlePose(n).orientation.angularDistance(one.particlePose(n).orientation));
        max_dlw = std::max(max_dlw, std::abs(two.logWeight(n) - one.logWeight(n)));
    }
    std::printf("one vs two iterations: %.2g m, %.2g deg, %.2g nats\n", max_dp, max_dyaw * 180 / kPi, max_dlw);
    EXPECT_LT(max_dp, 1e-3);
    EXPECT_LT(max_dyaw * 180 / kPi, 2e-3);
    EXPECT_LT(max_dlw, 0.05);
    // Poses 0.3 m / 1 deg off are not linear over the step: there the second iteration moves
    // the pose by centimetres, which is why the shortcut is off by default (src/slam/README.md).
    FastSlam two_far(p), one_far(q);
    offsetParticlesWithExactMaps(two_far, kN, obs);
    offsetParticlesWithExactMaps(one_far, kN, obs1);
    ASSERT_TRUE(two_far.predict(Control{0.0, 0.0}, 1.0));
    ASSERT_TRUE(one_far.predict(Control{0.0, 0.0}, 1.0));
    ASSERT_TRUE(two_far.observe(obs));
    ASSERT_TRUE(one_far.observe(obs1));
    double far_dp = 0.0;
    for (int n = 0; n < kN; ++n)
        far_dp = std::max(far_dp, (two_far.particlePose(n).position_m - one_far.particlePose(n).position_m).norm());
    EXPECT_GT(far_dp, 0.01);
}

// Tempering divides every particle's frame log likelihood, so the log-weight spread a frame
// causes shrinks by the divisor (same draws, no guard reached).
TEST(FastSlam, FrameTemperingScalesTheWeightSpread) {
    const int kN = 20;
    FastSlamParams p = proposalParams(kN, false);  // FastSLAM 1.0: a wide spread (test above)
    p.resample_ess_frac = 0.0;                     // keep the weights to compare them
    p.max_frame_log_weight_drop = 1000.0;
    FastSlamParams q = p;
    q.frame_log_likelihood_divisor = 8.0;
    FastSlam plain(p), tempered(q);
    std::vector<Observation> obs, obs1;
    offsetParticlesWithExactMaps(plain, kN, obs);
    offsetParticlesWithExactMaps(tempered, kN, obs1);
    ASSERT_TRUE(plain.observe(obs));
    ASSERT_TRUE(tempered.observe(obs1));
    double spread = 0.0;
    for (int n = 0; n < kN; ++n) {
        spread = std::max(spread, -plain.logWeight(n));
        EXPECT_NEAR(tempered.logWeight(n), plain.logWeight(n) / 8.0, 1e-9 * (1.0 + spread)) << n;
    }
    EXPECT_GT(spread, 8.0);
    EXPECT_GT(tempered.health().ess, plain.health().ess);
}

// The rate-independent frame weight: with frame_weight_reference_hz = 2 a frame 0.1 s after the
// last (10 Hz) counts a fifth, one 0.25 s after it a half, one 0.5 s or 1 s after it fully;
// the divisor follows the predict() time since the last frame, and multiplies the fixed one.
TEST(FastSlam, FrameWeightReferenceDividesByTheFrameRateOverTheReference) {
    const int kN = 20;
    FastSlamParams p = proposalParams(kN, false);
    p.resample_ess_frac = 0.0;
    p.max_frame_log_weight_drop = 1000.0;
    FastSlamParams q = p;
    q.frame_weight_reference_hz = 2.0;
    struct Case {
        double interval_s, fixed_divisor, expected_divisor;
        int predicts;
    };
    for (const Case c : {Case{0.1, 1.0, 5.0, 1}, Case{0.25, 1.0, 2.0, 1}, Case{0.25, 1.0, 2.0, 5},
                         Case{0.5, 1.0, 1.0, 2}, Case{1.0, 1.0, 1.0, 1}, Case{0.1, 3.0, 15.0, 2}}) {
        p.frame_log_likelihood_divisor = c.fixed_divisor;
        q.frame_log_likelihood_divisor = c.fixed_divisor;
        FastSlam plain(p), rated(q);
        std::vector<Observation> obs, obs1;
        offsetParticlesWithExactMaps(plain, kN, obs);
        offsetParticlesWithExactMaps(rated, kN, obs1);
        // The same draws in both (same seed, same calls): only the divisor differs.
        for (int k = 0; k < c.predicts; ++k) {
            ASSERT_TRUE(plain.predict(Control{0.0, 0.0}, c.interval_s / c.predicts));
            ASSERT_TRUE(rated.predict(Control{0.0, 0.0}, c.interval_s / c.predicts));
        }
        ASSERT_TRUE(plain.observe(obs));
        ASSERT_TRUE(rated.observe(obs1));
        const double ratio = c.expected_divisor / c.fixed_divisor;
        double spread = 0.0;
        for (int n = 0; n < kN; ++n) {
            spread = std::max(spread, -plain.logWeight(n));
            EXPECT_NEAR(rated.logWeight(n), plain.logWeight(n) / ratio, 1e-9 * (1.0 + spread))
                << c.interval_s << " s, particle " << n;
        }
        EXPECT_GT(spread, 1.0) << c.interval_s;
    }
}

// The speed ratio from the frames: the rover executes 95 % of the commanded speed and turn
// rate (slip); each frame's along-track pose step measures the shortfall, so every particle's
// ratio converges to 0.95, the predicted turn is scaled with it, and the pose error along the
// track stays smaller than with the plain command. Without the estimate the ratio stays 1.
struct SlipRun {
    double mean_scale = 0, min_scale = 10, max_scale = 0, final_error_m = 0, final_yaw_deg = 0;
};

SlipRun driveWithSlip(const FastSlamParams& params) {
    FastSlam f(params);
    test::SyntheticWorld world(13, -20, 120, -40, 40, 0.08, 40);
    const double dt = 0.1, slip = 0.95;
    Pose truth = poseAt(0, 0);
    f.reset(truth, Eigen::Matrix<double, 6, 1>::Zero());
    std::vector<Observation> obs;
    obs.reserve(200);
    for (int k = 1; k <= 400; ++k) {
        // 30 s straight, then 10 s of a 0.2 rad/s turn (commanded).
        const Control u{1.0, k > 300 ? 0.2 : 0.0};
        truth.position_m += truth.orientation.toRotationMatrix().col(0) * slip * u.speed_mps * dt;
        truth.orientation = (truth.orientation * Eigen::Quaterniond(Eigen::AngleAxisd(
                                                     slip * u.yaw_rate_rps * dt, Eigen::Vector3d::UnitZ())))
                                .normalized();
        f.predict(u, dt);
        if (k % 2 == 0) {
            world.observe(f.params().camera, truth, 1.0, 40.0, 80, obs);
            f.observe(obs);
        }
    }
    SlipRun r;
    for (int n = 0; n < f.particleCount(); ++n) {
        const double s = f.particleSpeedScale(n);
        r.mean_scale += s / f.particleCount();
        r.min_scale = std::min(r.min_scale, s);
        r.max_scale = std::max(r.max_scale, s);
    }
    const Estimate e = f.estimate();
    r.final_error_m = (e.mean.position_m - truth.position_m).head<2>().norm();
    r.final_yaw_deg = std::remainder(rollPitchYaw(e.mean.orientation)[2] - rollPitchYaw(truth.orientation)[2],
                                     2 * kPi) * 180 / kPi;
    return r;
}

TEST(FastSlam, FramesEstimateTheSpeedRatioAndScaleTheTurn) {
    FastSlamParams p = smallParams(10);
    p.position_sigma_m_per_sqrt_s = 0.02;
    p.speed_sigma_frac = 0.05;
    const SlipRun plain = driveWithSlip(p);
    EXPECT_NEAR(plain.mean_scale, 1.0, 1e-12);
    p.frame_speed_scale_sigma = 0.1;
    p.frame_speed_scale_sigma_per_sqrt_s = 0.002;
    const SlipRun est = driveWithSlip(p);
    std::printf("speed ratio %.4f (%.4f-%.4f), error %.3f m / %.2f deg (plain %.3f m / %.2f deg)\n",
                est.mean_scale, est.min_scale, est.max_scale, est.final_error_m, est.final_yaw_deg,
                plain.final_error_m, plain.final_yaw_deg);
    EXPECT_NEAR(est.mean_scale, 0.95, 0.015);
    EXPECT_GT(est.min_scale, 0.92);
    EXPECT_LT(est.max_scale, 0.98);
    EXPECT_LT(est.final_error_m, plain.final_error_m + 0.05);
    // The predicted turn is the commanded one times the particle's ratio.
    FastSlam g(p);
    g.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    ASSERT_TRUE(g.predict(Control{1.0, 0.5}, 0.1));
    EXPECT_NEAR(rollPitchYaw(g.particlePose(0).orientation)[2], 0.05 * g.particleSpeedScale(0), 1e-12);
}

// Visual odometry (branch vo14) on the synthetic straight and turn with 5 % slip: the frames'
// ground points give the metric step from the camera height, so less of the commanded speed's
// bias carries into the map.
TEST(FastSlam, VisualOdometryCorrectsTheSlippingCommand) {
    FastSlamParams p = smallParams(10);
    p.position_sigma_m_per_sqrt_s = 0.02;
    p.speed_sigma_frac = 0.05;
    const SlipRun plain = driveWithSlip(p);
    p.visual_odometry = true;
    p.vo.pixel_sigma_px = 1.0;
    p.vo.tilt_sigma_rad = 0.002;  // the synthetic ground is the plane
    const SlipRun vo = driveWithSlip(p);
    std::printf("visual odometry: error %.3f m / %.2f deg (plain %.3f m / %.2f deg)\n", vo.final_error_m,
                vo.final_yaw_deg, plain.final_error_m, plain.final_yaw_deg);
    // Measured: 1.12 m / -1.0 deg against 1.63 m / -1.3 deg (the map's landmarks, anchored on
    // the slipping poses before the first fix of the scale, keep part of the slip).
    EXPECT_LT(vo.final_error_m, 0.8 * plain.final_error_m);
    EXPECT_LT(std::abs(vo.final_yaw_deg), std::abs(plain.final_yaw_deg) + 0.2);
    // slam.vo_yaw_only (config/sim.toml since session 15, branch vofuse15: the odometry's
    // distance is the overconfident part on the daemon's mission, its turn is not): only the
    // turn is fused, so the distance keeps the command's slip (the error stays near the plain
    // filter's, above the full odometry's; measured 1.80 m) and the turn follows the frames.
    p.vo_yaw_only = true;
    const SlipRun yaw = driveWithSlip(p);
    std::printf("yaw only: error %.3f m / %.2f deg\n", yaw.final_error_m, yaw.final_yaw_deg);
    EXPECT_GT(yaw.final_error_m, vo.final_error_m + 0.2);
    EXPECT_GT(yaw.final_error_m, 0.8 * plain.final_error_m);
    EXPECT_LT(std::abs(yaw.final_yaw_deg), std::abs(plain.final_yaw_deg) + 0.2);
}

// observeOdometry alone on a straight without landmarks: the command says 0.5 m a frame, the
// measurement 0.45 m with 1 cm; the particles follow the measurement. Bad input is refused.
TEST(FastSlam, OdometryIncrementReplacesTheCommandedStep) {
    FastSlamParams p = proposalParams(4, true);
    p.resample_ess_frac = 0.0;
    FastSlam f(p);
    OdometryIncrement inc;
    inc.valid = true;
    inc.dx_m = 0.45;
    inc.cov = Eigen::Vector3d(1e-4, 1e-4, 1e-6).asDiagonal();
    EXPECT_FALSE(f.observeOdometry(inc));  // not initialised
    f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    for (int k = 0; k < 20; ++k) {
        ASSERT_TRUE(f.predict(Control{1.0, 0.0}, 0.5));
        ASSERT_TRUE(f.observeOdometry(inc));
        ASSERT_TRUE(f.observe({}));
    }
    for (int n = 0; n < 4; ++n) {
        EXPECT_NEAR(f.particlePose(n).position_m.x(), 9.0, 0.1) << n;
        EXPECT_NEAR(f.particlePose(n).position_m.y(), 0.0, 0.1) << n;
    }
    EXPECT_EQ(f.health().odometry_updates, 20u);
    OdometryIncrement bad = inc;
    bad.valid = false;
    EXPECT_FALSE(f.observeOdometry(bad));
    bad = inc;
    bad.dyaw_rad = std::nan("");
    EXPECT_FALSE(f.observeOdometry(bad));
    bad = inc;
    bad.cov(2, 2) = -1e-6;  // not a covariance
    EXPECT_FALSE(f.observeOdometry(bad));
    EXPECT_EQ(f.health().odometry_updates, 20u);
}

// The visual odometry's correlated scale error (branch vofuse15): on a straight the command says
// 0.5 m a frame and is right, the odometry says 0.55 m (a constant 10 % scale error, 1 cm
// claimed per pair). Fused as independent the filter follows the odometry to 22 m with a
// centimetre-sized ellipse (the truth far outside); with each particle's scale state the
// pairs are explained by the scale, the distance follows the command and the ellipse holds
// the truth.
struct ScaledVoRun {
    double x_m = 0.0, sigma_x_m = 0.0, mean_scale = 0.0;
};
ScaledVoRun driveWithScaledVo(double scale_sigma) {
    FastSlamParams p = smallParams(100);
    p.optimal_proposal = true;
    p.position_sigma_m_per_sqrt_s = 0.02;
    p.speed_sigma_frac = 0.05;
    p.vo_scale_sigma = scale_sigma;
    p.vo_bias_length_m = 50.0;
    FastSlam f(p);
    f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    OdometryIncrement inc;
    inc.valid = true;
    inc.dx_m = 0.55;
    inc.cov = Eigen::Vector3d(1e-4, 1e-4, 1e-6).asDiagonal();
    for (int k = 0; k < 40; ++k) {
        EXPECT_TRUE(f.predict(Control{1.0, 0.0}, 0.5));
        EXPECT_TRUE(f.observeOdometry(inc));
        EXPECT_TRUE(f.observe({}));
    }
    ScaledVoRun r;
    const Estimate e = f.estimate();
    r.x_m = e.mean.position_m.x();
    r.sigma_x_m = std::sqrt(e.covariance(0, 0));
    for (int n = 0; n < p.particles; ++n) r.mean_scale += f.particleVoBias(n)[0] / p.particles;
    return r;
}

TEST(FastSlam, VoScaleStateKeepsAScaledOdometryHonest) {
    const ScaledVoRun plain = driveWithScaledVo(0.0), model = driveWithScaledVo(0.15);
    std::printf("scaled odometry: independent %.2f +- %.2f m, scale state %.2f +- %.2f m (scale %.3f)\n",
                plain.x_m, plain.sigma_x_m, model.x_m, model.sigma_x_m, model.mean_scale);
    // Truth and command: 20 m.
    EXPECT_NEAR(plain.x_m, 22.0, 0.3);
    EXPECT_GT(std::abs(plain.x_m - 20.0), 3.0 * plain.sigma_x_m);
    EXPECT_NEAR(model.x_m, 20.0, 0.5);
    EXPECT_LT(std::abs(model.x_m - 20.0), 2.0 * model.sigma_x_m);
    EXPECT_NEAR(model.mean_scale, 0.10, 0.04);
}

// The scale and turn states walk as a Gauss-Markov process: drawn with their sigma at reset,
// the same spread after many correlation lengths without a pair; bad pairs are still refused.
TEST(FastSlam, VoBiasStatesKeepTheirStationarySpread) {
    FastSlamParams p = smallParams(400);
    p.optimal_proposal = true;
    p.resample_ess_frac = 0.0;
    p.vo_scale_sigma = 0.1;
    p.vo_yaw_bias_sigma_rad_per_m = 0.01;
    p.vo_bias_length_m = 2.0;
    FastSlam f(p);
    f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
    auto spread = [&](int i) {
        double m = 0.0, m2 = 0.0;
        for (int n = 0; n < p.particles; ++n) {
            const double b = f.particleVoBias(n)[i];
            m += b / p.particles;
            m2 += b * b / p.particles;
        }
        return std::sqrt(m2 - m * m);
    };
    EXPECT_NEAR(spread(0), 0.1, 0.015);
    EXPECT_NEAR(spread(1), 0.01, 0.0015);
    const Eigen::Vector2d first = f.particleVoBias(1);
    for (int k = 0; k < 100; ++k) {  // 50 m: 25 correlation lengths
        ASSERT_TRUE(f.predict(Control{1.0, 0.0}, 0.5));
        ASSERT_TRUE(f.observe({}));
    }
    EXPECT_NEAR(spread(0), 0.1, 0.015);
    EXPECT_NEAR(spread(1), 0.01, 0.0015);
    EXPECT_NE(f.particleVoBias(1)[0], first[0]);
    OdometryIncrement bad;
    bad.valid = true;
    bad.dx_m = std::nan("");
    bad.cov = Eigen::Matrix3d::Identity();
    EXPECT_FALSE(f.observeOdometry(bad));
    bad.dx_m = 0.5;
    bad.cov(0, 0) = 0.0;  // singular
    bad.cov(1, 1) = -1.0;
    EXPECT_FALSE(f.observeOdometry(bad));
    EXPECT_EQ(f.health().odometry_updates, 0u);
}

// The vertical offset's rate walk on its own: -1 follows the horizontal one exactly; a smaller
// one grows the vertical variance slower and leaves the horizontal alone.
TEST(FastSlam, VerticalOffsetRateHasItsOwnRandomWalk) {
    auto grown = [](double z_rate) {
        FastSlamParams p = smallParams(5);
        p.map_offset_sigma_m_per_sqrt_s = 0.05;
        p.map_offset_rate_sigma_mps_per_sqrt_s = 0.01;
        p.map_z_rate_sigma_mps_per_sqrt_s = z_rate;
        FastSlam f(p);
        f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
        for (int k = 0; k < 300; ++k) f.predict(Control{1.0, 0.0}, 0.1);
        return f.estimate().covariance;
    };
    const Eigen::Matrix<double, 6, 6> same = grown(-1.0), explicit_same = grown(0.01), slow = grown(0.002);
    EXPECT_EQ(same(2, 2), explicit_same(2, 2));
    // 30 s: the rate walk adds q t^3 / 3 to the offset's variance, 0.9 m^2 (0.01) or 0.036 m^2.
    EXPECT_NEAR(same(2, 2) - slow(2, 2), (0.01 * 0.01 - 0.002 * 0.002) * 30 * 30 * 30 / 3.0, 0.01);
    EXPECT_EQ(same(0, 0), slow(0, 0));
}

TEST(FastSlam, NoHeapAllocationPerUpdateAfterWarmUp) {
    FastSlam f(smallParams(10));
    uint64_t allocs = 99;
    runClosedLoop(f, 10.0, &allocs);
    EXPECT_EQ(allocs, 0u);
    // With the map frame filter (offset, rate, scale, yaw) and the accelerometer attitude.
    FastSlamParams p = smallParams(10);
    p.map_offset_sigma_m_per_sqrt_s = 0.05;
    p.map_offset_rate_sigma_mps_per_sqrt_s = 0.01;
    p.map_scale_sigma_per_sqrt_s = 0.004;
    p.map_yaw_sigma_rad_per_sqrt_s = 0.2 * kPi / 180;
    p.frame_speed_scale_sigma = 0.1;
    p.frame_speed_scale_sigma_per_sqrt_s = 0.002;
    FastSlam g(p);
    allocs = 99;
    runClosedLoop(g, 10.0, &allocs, true);
    EXPECT_EQ(allocs, 0u);
    EXPECT_GT(g.health().attitude_updates, 0u);
    // The turn rate from the map frame's scale instead of the frames' speed ratio.
    p.frame_speed_scale_sigma = 0.0;
    p.frame_speed_scale_sigma_per_sqrt_s = 0.0;
    p.turn_rate_from_map_scale = true;
    FastSlam t(p);
    allocs = 99;
    runClosedLoop(t, 10.0, &allocs, true);
    EXPECT_EQ(allocs, 0u);
    // With the frame consensus (rejection rounds and re-solves).
    FastSlamParams c = smallParams(10);
    c.consensus_gate_sigma = 2.0;
    c.consensus_rounds = 3;
    c.consensus_reassociate = true;
    c.consensus_max_descriptor_distance = 120;
    c.descriptor_update = true;
    FastSlam cf(c);
    allocs = 99;
    runClosedLoop(cf, 10.0, &allocs, true);
    EXPECT_EQ(allocs, 0u);
    EXPECT_GT(cf.health().consensus_rejections, 0u);
    // Association by track id (the synthetic world's features carry their point's id).
    FastSlamParams t2 = smallParams(10);
    t2.associate_by_track = true;
    FastSlam tf(t2);
    allocs = 99;
    runClosedLoop(tf, 10.0, &allocs, true);
    EXPECT_EQ(allocs, 0u);
    EXPECT_GT(tf.health().track_associations, 0u);
}

// associate_by_track: landmark A (track 7) sees two features in its gate: its own track's,
// 3 px off with a far descriptor (60 bits), and a neighbour (track 9) exactly on its
// prediction with its exact descriptor. By descriptor it takes the neighbour; by track it
// takes its own track's feature, and the neighbour becomes a new landmark. Its track's feature
// 40 px away (outside the gate) is rejected: A is missed, that feature is not made a landmark
// (a landmark holds its track), the neighbour is not taken by A either. With the track gone, A
// searches by descriptor (track_fallback) and then follows the neighbour's track, or is missed.
TEST(FastSlam, AssociationByTrackTakesTheSameIdFeatureInsideTheGateOnly) {
    struct Run {
        int associations = 0, created = 0;
        uint32_t missed = 0, a_track = 0, new_track = 0;
        Health h;
    };
    auto run = [](bool by_track, float own_offset_px, bool own_present, bool fallback = true) {
        FastSlamParams p = smallParams(1);
        p.associate_by_track = by_track;
        p.track_fallback = fallback;
        FastSlam f(p);
        f.reset(poseAt(0, 0), Eigen::Matrix<double, 6, 1>::Zero());
        Landmark a = groundLandmark(f, 10.0, 0.0, 1);
        a.track_id = 7;
        a.diag_point = Eigen::Vector3f(10.0f, 0.0f, 0.0f);
        EXPECT_TRUE(f.addLandmark(0, a));
        Observation own = featureOf(f, poseAt(0, 0), a), neighbour = own;
        own.u_px += own_offset_px;
        for (int b = 0; b < 60; ++b) own.descriptor[static_cast<size_t>(b / 8)] ^= static_cast<uint8_t>(1u << (b % 8));
        own.track_id = 7;
        neighbour.track_id = 9;
        std::vector<Observation> obs{neighbour};
        if (own_present) obs.push_back(own);
        // Bench diagnostic: A's tag is its own track's point, the neighbour's point lies 1 m off.
        std::vector<Eigen::Vector3f> points{Eigen::Vector3f(10.0f, 1.0f, 0.0f)};
        if (own_present) points.emplace_back(10.0f, 0.0f, 0.0f);
        f.setDiagnosticTruePoints(points, Eigen::Vector3d(0.0, 0.0, 0.5), 0.01);
        EXPECT_TRUE(f.observe(obs));
        Run r;
        r.h = f.health();
        r.associations = r.h.associations;
        r.created = r.h.new_landmarks;
        for (int i = 0; i < f.landmarkCount(0); ++i) {
            const Landmark& lm = f.pool()[f.landmarkSlot(0, i)];
            if (lm.id == 1) {
                r.missed = f.landmarkMissed(0, i);
                r.a_track = lm.track_id;
            } else {
                r.new_track = lm.track_id;
            }
        }
        return r;
    };
    const Run off = run(false, 3.0f, true), on = run(true, 3.0f, true);
    EXPECT_EQ(off.associations, 1);
    EXPECT_EQ(off.new_track, 7u);  // the neighbour taken, the own track's feature left over
    EXPECT_EQ(off.h.track_associations, 0u);
    EXPECT_EQ(on.associations, 1);
    EXPECT_EQ(on.new_track, 9u);   // its own track taken, the neighbour left over
    EXPECT_EQ(on.a_track, 7u);
    EXPECT_EQ(on.h.track_associations, 1u);
    // The diagnostic's split: by descriptor the neighbour (wrong), by track the own point.
    EXPECT_EQ(off.h.diag_associations_checked, 1u);
    EXPECT_EQ(off.h.diag_associations_wrong, 1u);
    EXPECT_EQ(off.h.diag_track_associations_checked, 0u);
    EXPECT_EQ(on.h.diag_track_associations_checked, 1u);
    EXPECT_EQ(on.h.diag_track_associations_wrong, 0u);
    const Run slid = run(true, 40.0f, true);
    EXPECT_EQ(slid.associations, 0);
    EXPECT_EQ(slid.missed, 1u);
    EXPECT_EQ(slid.h.track_gate_rejections, 1u);
    EXPECT_EQ(slid.created, 1);       // the neighbour only
    EXPECT_EQ(slid.new_track, 9u);
    const Run gone = run(true, 0.0f, false);
    EXPECT_EQ(gone.associations, 1);  // by descriptor: the neighbour
    EXPECT_EQ(gone.a_track, 9u);      // and it follows the neighbour's track now
    EXPECT_EQ(gone.h.track_lost, 1u);
    const Run gone_missed = run(true, 0.0f, false, false);
    EXPECT_EQ(gone_missed.associations, 0);
    EXPECT_EQ(gone_missed.missed, 1u);
}

}  // namespace
}  // namespace snomote::slam
