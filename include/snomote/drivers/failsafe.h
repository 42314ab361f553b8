#pragma once
// Failsafe reactions (DESIGN.md "Safety"): GPS lost, position too uncertain, rover stuck,
// battery low, outside the mission area. A pure class: the other stages fill
// FailsafeInputs once per tick, evaluate() returns the reaction the actuate stage applies.
// Each cause is logged once when it begins (with the values that triggered it) and once when
// it clears, and counted; nothing is logged while a cause persists.
//
// Reactions, by severity (the most severe active one wins):
//   slow  the motor duty is limited to failsafe.slow_duty_scale of its maximum
//   hold  the motor brakes and the servo holds; driving resumes when the cause clears
//   stop  outputs neutral and disarm (a human must re-arm)

#include <cstdint>
#include <string_view>

namespace snomote::core {
struct Config;
}

namespace snomote::drivers {

enum class Reaction : int { None = 0, Slow = 1, Hold = 2, Stop = 3 };
enum class FailsafeCause : int {
    GpsLost = 0,
    PositionUncertain,
    Stuck,
    BatteryLow,
    OutsideArea,
    kCount
};

const char* reactionName(Reaction r);
const char* causeName(FailsafeCause c);
// "stop", "hold", "slow", "none" (the config's choices).
bool parseReaction(std::string_view text, Reaction& out);

struct FailsafeInputs {
    int64_t now_ns = 0;
    bool gps_lost = false;              // the GPS stage's verdict (no sentence for its timeout)
    bool position_valid = false;        // the pose estimate exists
    double position_sigma_m = 0.0;      // horizontal 1-sigma of the pose estimate
    double distance_from_base_m = 0.0;  // horizontal distance of the pose from the base camp
    double commanded_duty = 0.0;        // the controller's motor duty, -1..1
    bool speed_valid = false;
    double speed_mps = 0.0;      // measured ground speed (GPS or visual odometry)
    bool battery_valid = false;  // a battery reading without an out-of-range flag
    double battery_v = 0.0;
};

struct FailsafeParams {
    Reaction reaction[static_cast<int>(FailsafeCause::kCount)] = {
        Reaction::Hold, Reaction::Slow, Reaction::Stop, Reaction::Stop, Reaction::Stop};
    double max_position_sigma_m = 25.0;
    int64_t stuck_time_ns = 10'000'000'000;
    double stuck_min_duty = 0.2;
    double stuck_max_speed_mps = 0.05;
    double battery_low_v = 6.2;
    int64_t battery_low_time_ns = 5'000'000'000;
    double mission_radius_m = 0.0;  // 0 = unlimited
    double slow_duty_scale = 0.4;
};
FailsafeParams failsafeParamsFromConfig(const core::Config& cfg);

struct FailsafeDecision {
    Reaction reaction = Reaction::None;
    uint32_t active = 0;      // bit i: FailsafeCause i is active
    double duty_scale = 1.0;  // to pass to Actuators::apply
};

class FailsafeEvaluator {
  public:
    explicit FailsafeEvaluator(const FailsafeParams& params) : params_(params) {}

    // Once per tick; no allocation. Logs only when a cause begins or clears.
    FailsafeDecision evaluate(const FailsafeInputs& in);

    bool active(FailsafeCause c) const { return (active_ >> static_cast<int>(c)) & 1u; }
    // How many times each cause began.
    uint64_t count(FailsafeCause c) const { return counts_[static_cast<int>(c)]; }
    const FailsafeParams& params() const { return params_; }

  private:
    void transition(FailsafeCause c, bool now_active, const FailsafeInputs& in);

    FailsafeParams params_;
    uint32_t active_ = 0;
    uint64_t counts_[static_cast<int>(FailsafeCause::kCount)] = {};
    int64_t stuck_since_ns_ = -1;
    int64_t battery_low_since_ns_ = -1;
};

}  // namespace snomote::drivers
