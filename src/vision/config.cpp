// The vision module's parameters from the daemon's configuration ([enhance], [horizon]).
#include "snomote/core/config.h"
#include "snomote/vision/baselines.h"
#include "snomote/vision/horizon.h"

namespace snomote::vision {

HorizonParams horizonParamsFromConfig(const core::Config& cfg) {
    const auto& h = cfg.horizon;
    HorizonParams p;
    p.work_width_px = static_cast<int>(h.work_width_px);
    p.seed_top_frac = h.seed_top_frac;
    p.seed_bottom_frac = h.seed_bottom_frac;
    p.seed_top_width_frac = h.seed_top_width_frac;
    p.seed_bottom_width_frac = h.seed_bottom_width_frac;
    p.blur_sigma_px = h.blur_sigma_px;
    p.canny_low = h.canny_low;
    p.canny_high = h.canny_high;
    p.rdp_epsilon_px = h.rdp_epsilon_px;
    p.min_segment_px = h.min_segment_px;
    p.max_segment_slope = h.max_segment_slope;
    p.max_segments = static_cast<int>(h.max_segments);
    p.cues.band_gap_px = static_cast<int>(h.band_gap_px);
    p.cues.band_height_px = static_cast<int>(h.band_height_px);
    p.cues.alpha_below = h.alpha_below_per_level;
    p.cues.alpha_above = h.alpha_above_per_level;
    p.cues.column_margin = h.column_margin_levels;
    p.cues.weight_floor = h.weight_floor;
    p.cues.region_exponent = h.region_exponent;
    p.sky_band_frac = h.sky_band_frac;
    p.predicted_sigma_frac = h.predicted_sigma_frac;
    p.below_sigma_frac = h.below_sigma_frac;
    p.cues.texture_band_px = static_cast<int>(h.texture_band_px);
    p.cues.texture_eps = h.texture_eps;
    p.cues.texture_exponent = h.texture_exponent;
    p.cues.rise_levels = h.rise_levels;
    p.path_extension = h.extension == "path";
    p.path.step_cost = h.path_step_cost;
    p.path.texture_cost = h.path_texture_cost;
    p.path.texture_halfwidth_px = static_cast<int>(h.path_texture_halfwidth_px);
    p.path.support_gain = h.path_support_gain;
    p.path.corridor_px = static_cast<int>(h.path_corridor_px);
    p.rerank_count = static_cast<int>(h.rerank_count);
    p.rerank_exponent = h.rerank_exponent;
    p.rerank_window_px = static_cast<int>(h.rerank_window_px);
    p.extend.jump_penalty = h.jump_penalty;
    p.extend.support_gain = h.support_gain;
    p.extend.chord_slope = h.extend_chord_slope;
    p.extend.max_slope = h.max_segment_slope;
    p.climb.max_px = static_cast<int>(h.mountain_climb_px);
    p.climb.step_levels = h.mountain_step_levels;
    p.climb.max_edge_density = h.mountain_max_edge_density;
    p.climb.brighter = h.mountain_brighter;
    p.climb.brighter_step_levels = h.mountain_brighter_step_levels;
    p.climb.median_halfwidth_px = static_cast<int>(h.mountain_median_halfwidth_px);
    p.climb.sit_frac = h.mountain_sit_frac;
    p.climb.far_px = h.mountain_far_climb_px;
    p.climb.far_step_levels = h.mountain_far_step_levels;
    p.climb.far_top_frac = h.mountain_far_top_frac;
    p.climb.min_run_px = static_cast<int>(h.mountain_min_run_px);
    p.climb_max_above_predicted_frac = h.mountain_max_above_predicted_frac;
    p.min_confidence = h.min_confidence;
    p.prior_weight = h.prior_weight;
    p.prior_sigma_frac = h.prior_sigma_frac;
    p.prior_agree_frac = h.prior_agree_frac;
    p.prior_decay = h.prior_decay;
    p.prior_min_strength = h.prior_min_strength;
    p.prior_min_confidence = h.prior_min_confidence;
    p.dem_sigma_frac = h.dem_sigma_frac;
    p.dem_sigma_below_frac = h.dem_sigma_below_frac;
    p.dem_weight = h.dem_weight;
    p.dem_follow_extension = h.dem_follow_extension;
    p.dem_band_frac = h.dem_band_frac;
    return p;
}

BaselineParams baselineParamsFromConfig(const core::Config& cfg) {
    const auto& h = cfg.horizon;
    BaselineParams p;
    p.seed_top_frac = h.seed_top_frac;
    p.seed_bottom_frac = h.seed_bottom_frac;
    p.seed_top_width_frac = h.seed_top_width_frac;
    p.seed_bottom_width_frac = h.seed_bottom_width_frac;
    p.aht_peak_frac = h.aht_peak_frac;
    p.rg_k_sigma = h.rg_k_sigma;
    return p;
}

}  // namespace snomote::vision
