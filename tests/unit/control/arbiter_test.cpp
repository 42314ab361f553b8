// DAMN arbiter: combination, vetoes, smoothing and peak interpolation on constructed votes.
#include <gtest/gtest.h>

#include <cmath>

#include "snomote/control/arbiter.h"

namespace snomote::control {
namespace {

TEST(Arbiter, CandidatesSpanTheRange) {
    Arbiter a;
    EXPECT_FALSE(a.init(2, 1.0));
    EXPECT_FALSE(a.init(5, 0.0));
    ASSERT_TRUE(a.init(5, 0.4));
    EXPECT_DOUBLE_EQ(a.yawRate(0), -0.4);
    EXPECT_DOUBLE_EQ(a.yawRate(2), 0.0);
    EXPECT_DOUBLE_EQ(a.yawRate(4), 0.4);
    EXPECT_DOUBLE_EQ(a.spacing(), 0.2);
}

TEST(Arbiter, WeightedCombination) {
    Arbiter a;
    ASSERT_TRUE(a.init(5, 1.0));
    const int g = a.addBehaviour(1.0);
    const int s = a.addBehaviour(3.0);
    const double gv[5] = {0.0, 0.2, 1.0, 0.2, 0.0};
    const double sv[5] = {1.0, 0.8, 0.4, 0.6, 0.0};
    for (int i = 0; i < 5; ++i) {
        a.votes(g).value[static_cast<size_t>(i)] = static_cast<float>(gv[i]);
        a.votes(s).value[static_cast<size_t>(i)] = static_cast<float>(sv[i]);
    }
    a.arbitrate();
    for (int i = 0; i < 5; ++i)
        EXPECT_NEAR(a.combined()[static_cast<size_t>(i)], (1.0 * gv[i] + 3.0 * sv[i]) / 4.0, 1e-6);
    // Reweighting (a reload) changes the winner: goal alone picks straight ahead.
    a.setWeight(s, 0.0);
    const Decision d = a.arbitrate();
    EXPECT_EQ(d.index, 2);
    EXPECT_NEAR(d.yaw_rate_rps, 0.0, 1e-9);
    EXPECT_EQ(a.addBehaviour(1.0), 2);
    EXPECT_EQ(a.addBehaviour(1.0), 3);
    EXPECT_EQ(a.addBehaviour(1.0), -1);
}

TEST(Arbiter, ParabolicPeakInterpolation) {
    Arbiter a;
    ASSERT_TRUE(a.init(9, 0.8));  // spacing 0.2
    const int b = a.addBehaviour(1.0);
    // Votes sampled from a parabola peaking at candidate 5.3: the interpolation is exact.
    for (int i = 0; i < 9; ++i)
        a.votes(b).value[static_cast<size_t>(i)] = static_cast<float>(1.0 - 0.02 * (i - 5.3) * (i - 5.3));
    const Decision d = a.arbitrate();
    EXPECT_EQ(d.index, 5);
    EXPECT_NEAR(d.yaw_rate_rps, a.yawRate(5) + 0.3 * 0.2, 1e-5);
    EXPECT_NEAR(d.vote, 1.0, 1e-5);
}

TEST(Arbiter, GaussianSmoothing) {
    Arbiter a;
    ASSERT_TRUE(a.init(11, 1.0));
    const int b = a.addBehaviour(1.0);
    a.votes(b).reset(0.0f);
    a.votes(b).value[5] = 1.0f;
    a.setSmoothing(1.0);
    a.arbitrate();
    // s_i = K(i - 5) / sum of the kernel taps that fall on candidates (all 7 for i in 3..7; at
    // i = 2 the tap on candidate -1 is missing).
    double ksum = 0.0;
    for (int k = -3; k <= 3; ++k) ksum += std::exp(-0.5 * k * k);
    for (int i = 3; i <= 7; ++i)
        EXPECT_NEAR(a.smoothed()[static_cast<size_t>(i)], std::exp(-0.5 * (i - 5) * (i - 5)) / ksum, 1e-6);
    EXPECT_NEAR(a.smoothed()[2], std::exp(-4.5) / (ksum - std::exp(-4.5)), 1e-6);
    EXPECT_NEAR(a.smoothed()[1], 0.0, 1e-7);
    // At the edge the kernel is renormalised over the candidates that exist.
    a.votes(b).reset(1.0f);
    a.arbitrate();
    EXPECT_NEAR(a.smoothed()[0], 1.0, 1e-6);
    EXPECT_NEAR(a.smoothed()[10], 1.0, 1e-6);
}

TEST(Arbiter, SmoothingPrefersTheBroadPeak) {
    // A narrow spike beside a broad hill: unsmoothed the spike wins, smoothed the hill does
    // (the discretisation artefact DAMN's smoothing exists for).
    Arbiter a;
    ASSERT_TRUE(a.init(21, 1.0));
    const int b = a.addBehaviour(1.0);
    a.votes(b).reset(0.0f);
    a.votes(b).value[3] = 1.0f;
    for (int i = 11; i <= 17; ++i) a.votes(b).value[static_cast<size_t>(i)] = 0.9f;
    a.setSmoothing(0.0);
    EXPECT_EQ(a.arbitrate().index, 3);
    a.setSmoothing(1.5);
    const Decision d = a.arbitrate();
    EXPECT_EQ(d.index, 14);
    EXPECT_NEAR(d.yaw_rate_rps, a.yawRate(14), 1e-6);  // symmetric: no offset
}

TEST(Arbiter, VetoesExcludeCandidates) {
    Arbiter a;
    ASSERT_TRUE(a.init(7, 0.6));
    const int g = a.addBehaviour(1.0);
    const int s = a.addBehaviour(1.0);
    a.votes(g).reset(0.0f);
    a.votes(g).value[3] = 1.0f;
    a.votes(s).reset(1.0f);
    a.votes(s).veto[3] = 1;
    a.setSmoothing(0.0);
    Decision d = a.arbitrate();
    EXPECT_NE(d.index, 3);
    EXPECT_FALSE(d.all_vetoed);
    // Smoothing does not leak a vetoed candidate's vote into its neighbours.
    a.setSmoothing(1.0);
    a.votes(s).reset(0.0f);
    a.votes(g).reset(0.0f);
    a.votes(g).value[3] = 1.0f;
    a.votes(s).veto[3] = 1;
    a.arbitrate();
    EXPECT_NEAR(a.smoothed()[2], 0.0, 1e-7);
    EXPECT_TRUE(std::isinf(a.smoothed()[3]));
    // A switched-off behaviour's vetoes do not count.
    a.setWeight(s, 0.0);
    d = a.arbitrate();
    EXPECT_EQ(d.index, 3);
    a.setWeight(s, 1.0);
    for (auto& v : a.votes(s).veto) v = 1;
    d = a.arbitrate();
    EXPECT_TRUE(d.all_vetoed);
    EXPECT_EQ(d.index, 3);  // the least bad, vetoes ignored
}

}  // namespace
}  // namespace snomote::control
