#include "snomote/slam/resample.h"

#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

namespace snomote::slam {
namespace {

TEST(Resample, AllEqualWeights) {
    std::vector<double> lw(8, -3.5), w(8);
    EXPECT_NEAR(normaliseLogWeights(lw, w), 8.0, 1e-12);
    for (int i = 0; i < 8; ++i) {
        EXPECT_DOUBLE_EQ(lw[i], 0.0);
        EXPECT_NEAR(w[i], 0.125, 1e-15);
    }
    std::vector<uint32_t> anc(8);
    systematicResample(w, 0.5, anc);
    for (uint32_t i = 0; i < 8; ++i) EXPECT_EQ(anc[i], i);
}

TEST(Resample, OneDominantWeight) {
    std::vector<double> lw = {-900, -1000, 0.0, -800}, w(4);
    EXPECT_NEAR(normaliseLogWeights(lw, w), 1.0, 1e-9);
    EXPECT_NEAR(w[2], 1.0, 1e-12);
    std::vector<uint32_t> anc(4);
    systematicResample(w, 0.01, anc);
    for (uint32_t a : anc) EXPECT_EQ(a, 2u);
    systematicResample(w, 0.99, anc);
    for (uint32_t a : anc) EXPECT_EQ(a, 2u);
}

TEST(Resample, HandComputedSystematicDraw) {
    // u = (j + 0.5) / 4 = 0.125, 0.375, 0.625, 0.875 against cumulative 0.5, 0.75, 1.
    const std::vector<double> w = {0.5, 0.25, 0.25};
    std::vector<uint32_t> anc(4);
    systematicResample(w, 0.5, anc);
    EXPECT_EQ(anc, (std::vector<uint32_t>{0, 0, 1, 2}));
}

TEST(Resample, EffectiveSampleSizeOfTwoEqualParticles) {
    const double ninf = -std::numeric_limits<double>::infinity();
    std::vector<double> lw = {std::log(0.5), ninf, std::log(0.5), std::nan("")}, w(4);
    EXPECT_NEAR(normaliseLogWeights(lw, w), 2.0, 1e-12);
    EXPECT_EQ(w[1], 0.0);
    EXPECT_EQ(w[3], 0.0);
    std::vector<double> all(3, ninf), w3(3);
    EXPECT_NEAR(normaliseLogWeights(all, w3), 3.0, 1e-12);  // nothing known: uniform
}

TEST(Resample, GuardKeepsOneMeasurementFromAnnihilatingTheSet) {
    std::vector<double> lw = {0, 0, 0, 0};
    const std::vector<double> inc = {-10.0, -2000.0, -std::numeric_limits<double>::infinity(), -11.0};
    EXPECT_EQ(addLogLikelihoods(lw, inc, 40.0), 2);
    EXPECT_DOUBLE_EQ(lw[0], 0.0);
    EXPECT_DOUBLE_EQ(lw[1], -40.0);
    EXPECT_DOUBLE_EQ(lw[2], -40.0);
    EXPECT_DOUBLE_EQ(lw[3], -1.0);
    const std::vector<double> none(4, std::nan(""));
    EXPECT_EQ(addLogLikelihoods(lw, none, 40.0), -1);
    EXPECT_DOUBLE_EQ(lw[3], -1.0);
}

}  // namespace
}  // namespace snomote::slam
