#include "snomote/drivers/failsafe.h"

#include <gtest/gtest.h>

#include "snomote/core/config.h"

using namespace snomote::drivers;

namespace {

constexpr int64_t kS = 1'000'000'000;

FailsafeInputs healthy(int64_t t) {
    FailsafeInputs in;
    in.now_ns = t;
    in.position_valid = true;
    in.position_sigma_m = 5.0;
    in.distance_from_base_m = 100.0;
    in.commanded_duty = 0.5;
    in.speed_valid = true;
    in.speed_mps = 1.0;
    in.battery_valid = true;
    in.battery_v = 7.4;
    return in;
}

FailsafeParams params() {
    FailsafeParams p;
    p.mission_radius_m = 1000.0;
    return p;
}

TEST(Failsafe, HealthyInputsNeedNoReaction) {
    FailsafeEvaluator f(params());
    for (int i = 0; i < 100; ++i) {
        const FailsafeDecision d = f.evaluate(healthy(i * kS / 10));
        EXPECT_EQ(d.reaction, Reaction::None);
        EXPECT_EQ(d.active, 0u);
        EXPECT_EQ(d.duty_scale, 1.0);
    }
}

TEST(Failsafe, EachCauseGetsItsConfiguredReactionAndIsCountedOnce) {
    FailsafeEvaluator f(params());
    int64_t t = 0;
    FailsafeInputs in = healthy(t);

    in.gps_lost = true;
    for (int i = 0; i < 10; ++i) {
        in.now_ns = t += kS / 10;
        const FailsafeDecision d = f.evaluate(in);
        EXPECT_EQ(d.reaction, Reaction::Hold) << "default for gps_lost";
        EXPECT_EQ(d.duty_scale, 0.0);
    }
    EXPECT_EQ(f.count(FailsafeCause::GpsLost), 1u) << "counted once per onset, not per tick";
    in.gps_lost = false;
    in.now_ns = t += kS / 10;
    EXPECT_EQ(f.evaluate(in).reaction, Reaction::None);
    in.gps_lost = true;
    in.now_ns = t += kS / 10;
    f.evaluate(in);
    EXPECT_EQ(f.count(FailsafeCause::GpsLost), 2u);
    in.gps_lost = false;

    in.position_sigma_m = 40.0;
    in.now_ns = t += kS / 10;
    FailsafeDecision d = f.evaluate(in);
    EXPECT_EQ(d.reaction, Reaction::Slow);
    EXPECT_DOUBLE_EQ(d.duty_scale, 0.4);
    EXPECT_TRUE(f.active(FailsafeCause::PositionUncertain));
    in.position_sigma_m = 5.0;
    in.position_valid = false;  // no estimate at all is uncertain too
    in.now_ns = t += kS / 10;
    EXPECT_EQ(f.evaluate(in).reaction, Reaction::Slow);
    EXPECT_EQ(f.count(FailsafeCause::PositionUncertain), 1u) << "still the same episode";
    in.position_valid = true;

    in.distance_from_base_m = 1500.0;
    in.now_ns = t += kS / 10;
    d = f.evaluate(in);
    EXPECT_EQ(d.reaction, Reaction::Stop);
    EXPECT_EQ(d.active, 1u << static_cast<int>(FailsafeCause::OutsideArea));
}

TEST(Failsafe, MostSevereReactionWins) {
    FailsafeEvaluator f(params());
    FailsafeInputs in = healthy(0);
    in.gps_lost = true;           // hold
    in.position_sigma_m = 100.0;  // slow
    const FailsafeDecision d = f.evaluate(in);
    EXPECT_EQ(d.reaction, Reaction::Hold);
    EXPECT_EQ(__builtin_popcount(d.active), 2);
}

TEST(Failsafe, StuckNeedsCommandedMotionWithoutMovementForTheConfiguredTime) {
    FailsafeParams p = params();
    p.stuck_time_ns = 3 * kS;
    FailsafeEvaluator f(p);
    FailsafeInputs in = healthy(0);
    in.speed_mps = 0.0;
    int64_t t = 0;
    for (; t < 3 * kS; t += kS / 10) {
        in.now_ns = t;
        EXPECT_EQ(f.evaluate(in).reaction, Reaction::None) << t;
    }
    in.now_ns = t;
    EXPECT_EQ(f.evaluate(in).reaction, Reaction::Stop);
    EXPECT_EQ(f.count(FailsafeCause::Stuck), 1u);
    // Commanding nothing is not being stuck.
    in.commanded_duty = 0.0;
    in.now_ns = t += kS;
    EXPECT_EQ(f.evaluate(in).reaction, Reaction::None);
    // Moving resets the timer.
    in.commanded_duty = 0.5;
    for (int i = 0; i < 20; ++i) {
        in.speed_mps = i % 10 == 9 ? 0.5 : 0.0;
        in.now_ns = t += kS / 5;
        EXPECT_EQ(f.evaluate(in).reaction, Reaction::None);
    }
}

TEST(Failsafe, BatteryMustStayLow) {
    FailsafeParams p = params();
    p.battery_low_time_ns = 2 * kS;
    FailsafeEvaluator f(p);
    FailsafeInputs in = healthy(0);
    in.battery_v = 5.9;  // below 6.2
    in.now_ns = 0;
    EXPECT_EQ(f.evaluate(in).reaction, Reaction::None);
    in.battery_v = 7.0;  // a sag under load recovers
    in.now_ns = kS;
    EXPECT_EQ(f.evaluate(in).reaction, Reaction::None);
    in.battery_v = 5.9;
    in.now_ns = 2 * kS;
    EXPECT_EQ(f.evaluate(in).reaction, Reaction::None);
    in.battery_valid = false;  // a flagged reading neither starts nor resets the timer
    in.now_ns = 3 * kS;
    EXPECT_EQ(f.evaluate(in).reaction, Reaction::None);
    in.now_ns = 4 * kS;
    EXPECT_EQ(f.evaluate(in).reaction, Reaction::Stop);
    EXPECT_TRUE(f.active(FailsafeCause::BatteryLow));
}

TEST(Failsafe, ReactionsComeFromTheConfig) {
    snomote::core::Config cfg;
    cfg.failsafe.gps_lost = "stop";
    cfg.failsafe.outside_area = "none";
    cfg.failsafe.mission_radius_m = 10.0;
    FailsafeEvaluator f(failsafeParamsFromConfig(cfg));
    FailsafeInputs in = healthy(0);
    in.distance_from_base_m = 50.0;
    EXPECT_EQ(f.evaluate(in).reaction, Reaction::None) << "'none': counted, no reaction";
    EXPECT_EQ(f.count(FailsafeCause::OutsideArea), 1u);
    in.gps_lost = true;
    EXPECT_EQ(f.evaluate(in).reaction, Reaction::Stop);
    Reaction r;
    EXPECT_TRUE(parseReaction("slow", r));
    EXPECT_EQ(r, Reaction::Slow);
    EXPECT_FALSE(parseReaction("panic", r));
}

}  // namespace
