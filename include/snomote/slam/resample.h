#pragma once
// Particle weights (thesis algorithm 1, last step): log weights, effective sample size and
// systematic resampling. No allocation.

#include <cstdint>
#include <span>

namespace snomote::slam {

// Shifts log weights so their maximum is 0 (the "normalised by max" form that cannot
// underflow), writes the normalised linear weights (sum 1) and returns the effective sample
// size 1 / sum(w^2). Non-finite log weights get weight 0; when none is finite every particle
// gets 1/N. Sizes must match.
double normaliseLogWeights(std::span<double> log_weights, std::span<double> weights);

// Systematic resampling: ancestors[j] = the particle whose cumulative weight interval holds
// (j + u0) / N, for normalised weights and u0 in [0, 1). Ancestors come out sorted.
void systematicResample(std::span<const double> weights, double u0,
                        std::span<uint32_t> ancestors);

// Adds one measurement's per-particle log likelihoods to the log weights with the guard that
// keeps one bad measurement from annihilating the set: increments that are not finite or lie
// more than `max_drop` below the best one are raised to best - max_drop. Returns how many
// increments were raised, or -1 (log_weights unchanged) when no increment is finite.
int addLogLikelihoods(std::span<double> log_weights, std::span<const double> increments,
                       double max_drop);

}  // namespace snomote::slam
