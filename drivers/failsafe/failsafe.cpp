#include "snomote/drivers/failsafe.h"

#include <cmath>

#include "snomote/core/config.h"
#include "snomote/core/log.h"

namespace snomote::drivers {
namespace {
constexpr const char* kLog = "failsafe";

Reaction reactionFrom(const std::string& s) {
    Reaction r = Reaction::None;
    parseReaction(s, r);  // the schema admits only the four names
    return r;
}
}  // namespace

const char* reactionName(Reaction r) {
    switch (r) {
        case Reaction::None:
            return "none";
        case Reaction::Slow:
            return "slow";
        case Reaction::Hold:
            return "hold";
        case Reaction::Stop:
            return "stop";
    }
    return "?";
}

const char* causeName(FailsafeCause c) {
    switch (c) {
        case FailsafeCause::GpsLost:
            return "gps_lost";
        case FailsafeCause::PositionUncertain:
            return "position_uncertain";
        case FailsafeCause::Stuck:
            return "stuck";
        case FailsafeCause::BatteryLow:
            return "battery_low";
        case FailsafeCause::OutsideArea:
            return "outside_area";
        case FailsafeCause::kCount:
            break;
    }
    return "?";
}

bool parseReaction(std::string_view text, Reaction& out) {
    for (Reaction r : {Reaction::None, Reaction::Slow, Reaction::Hold, Reaction::Stop})
        if (text == reactionName(r)) {
            out = r;
            return true;
        }
    return false;
}

FailsafeParams failsafeParamsFromConfig(const core::Config& cfg) {
    FailsafeParams p;
    p.reaction[static_cast<int>(FailsafeCause::GpsLost)] = reactionFrom(cfg.failsafe.gps_lost);
    p.reaction[static_cast<int>(FailsafeCause::PositionUncertain)] =
        reactionFrom(cfg.failsafe.position_uncertain);
    p.reaction[static_cast<int>(FailsafeCause::Stuck)] = reactionFrom(cfg.failsafe.stuck);
    p.reaction[static_cast<int>(FailsafeCause::BatteryLow)] =
        reactionFrom(cfg.failsafe.battery_low);
    p.reaction[static_cast<int>(FailsafeCause::OutsideArea)] =
        reactionFrom(cfg.failsafe.outside_area);
    p.max_position_sigma_m = cfg.failsafe.max_position_sigma_m;
    p.stuck_time_ns = static_cast<int64_t>(cfg.failsafe.stuck_time_s * 1e9);
    p.stuck_min_duty = cfg.failsafe.stuck_min_duty;
    p.stuck_max_speed_mps = cfg.failsafe.stuck_max_speed_mps;
    p.battery_low_v = cfg.failsafe.battery_low_v;
    p.battery_low_time_ns = static_cast<int64_t>(cfg.failsafe.battery_low_time_s * 1e9);
    p.mission_radius_m = cfg.failsafe.mission_radius_m;
    p.slow_duty_scale = cfg.failsafe.slow_duty_scale;
    return p;
}

void FailsafeEvaluator::transition(FailsafeCause c, bool now_active, const FailsafeInputs& in) {
    const uint32_t bit = 1u << static_cast<int>(c);
    const bool was = active_ & bit;
    if (now_active == was) return;
    const char* reaction = reactionName(params_.reaction[static_cast<int>(c)]);
    if (!now_active) {
        active_ &= ~bit;
        SNOMOTE_INFO(kLog, "%s cleared", causeName(c));
        return;
    }
    active_ |= bit;
    ++counts_[static_cast<int>(c)];
    const auto n = static_cast<unsigned long long>(counts_[static_cast<int>(c)]);
    switch (c) {
        case FailsafeCause::GpsLost:
            SNOMOTE_WARN(kLog, "gps_lost: no GPS fix (reaction %s, #%llu)", reaction, n);
            break;
        case FailsafeCause::PositionUncertain:
            if (!in.position_valid)
                SNOMOTE_WARN(kLog, "position_uncertain: no pose estimate (reaction %s, #%llu)",
                             reaction, n);
            else
                SNOMOTE_WARN(kLog,
                             "position_uncertain: 1-sigma %.1f m > %.1f m (reaction %s, #%llu)",
                             in.position_sigma_m, params_.max_position_sigma_m, reaction, n);
            break;
        case FailsafeCause::Stuck:
            SNOMOTE_WARN(
                kLog,
                "stuck: duty %.2f commanded for %.1f s but speed %.2f m/s (reaction %s, #%llu)",
                in.commanded_duty, static_cast<double>(params_.stuck_time_ns) * 1e-9, in.speed_mps,
                reaction, n);
            break;
        case FailsafeCause::BatteryLow:
            SNOMOTE_WARN(kLog, "battery_low: %.2f V < %.2f V for %.1f s (reaction %s, #%llu)",
                         in.battery_v, params_.battery_low_v,
                         static_cast<double>(params_.battery_low_time_ns) * 1e-9, reaction, n);
            break;
        case FailsafeCause::OutsideArea:
            SNOMOTE_WARN(kLog, "outside_area: %.0f m from base camp > %.0f m (reaction %s, #%llu)",
                         in.distance_from_base_m, params_.mission_radius_m, reaction, n);
            break;
        case FailsafeCause::kCount:
            break;
    }
}

FailsafeDecision FailsafeEvaluator::evaluate(const FailsafeInputs& in) {
    transition(FailsafeCause::GpsLost, in.gps_lost, in);

    const bool uncertain = !in.position_valid || !std::isfinite(in.position_sigma_m) ||
                           in.position_sigma_m > params_.max_position_sigma_m;
    transition(FailsafeCause::PositionUncertain, uncertain, in);

    // Stuck: motion commanded, none measured, for stuck_time. No speed measurement: unknown,
    // the timer holds still rather than guessing.
    const bool pushing = std::fabs(in.commanded_duty) >= params_.stuck_min_duty;
    if (!pushing) {
        stuck_since_ns_ = -1;
    } else if (in.speed_valid) {
        if (std::fabs(in.speed_mps) > params_.stuck_max_speed_mps)
            stuck_since_ns_ = -1;
        else if (stuck_since_ns_ < 0)
            stuck_since_ns_ = in.now_ns;
    }
    transition(FailsafeCause::Stuck,
               stuck_since_ns_ >= 0 && in.now_ns - stuck_since_ns_ >= params_.stuck_time_ns, in);

    // Battery: motor current sags the voltage briefly, so it must stay low for a while.
    if (in.battery_valid && in.battery_v < params_.battery_low_v) {
        if (battery_low_since_ns_ < 0) battery_low_since_ns_ = in.now_ns;
    } else if (in.battery_valid) {
        battery_low_since_ns_ = -1;
    }
    transition(FailsafeCause::BatteryLow,
               battery_low_since_ns_ >= 0 &&
                   in.now_ns - battery_low_since_ns_ >= params_.battery_low_time_ns,
               in);

    transition(FailsafeCause::OutsideArea,
               params_.mission_radius_m > 0.0 && in.position_valid &&
                   in.distance_from_base_m > params_.mission_radius_m,
               in);

    FailsafeDecision d;
    d.active = active_;
    for (int c = 0; c < static_cast<int>(FailsafeCause::kCount); ++c)
        if ((active_ >> c) & 1u && params_.reaction[c] > d.reaction)
            d.reaction = params_.reaction[c];
    if (d.reaction == Reaction::Slow) d.duty_scale = params_.slow_duty_scale;
    if (d.reaction >= Reaction::Hold) d.duty_scale = 0.0;
    return d;
}

}  // namespace snomote::drivers
