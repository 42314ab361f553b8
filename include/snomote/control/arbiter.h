#pragma once
// The DAMN arbiter (thesis 3.3, figure 35; Rosenblatt's Distributed Architecture for Mobile
// Navigation): n candidate yaw rates spanning the rover's range; every behaviour votes on
// every candidate (a value in [0, 1] and an optional veto); the arbiter combines the votes
// with per-behaviour weights, smooths them across neighbouring candidates and interpolates the
// peak between candidates. All storage is sized by init(); arbitrate() does not allocate.

#include <array>
#include <cstdint>
#include <vector>

namespace snomote::control {

// One behaviour's ballot: value[i] in [0, 1] for candidate i, veto[i] != 0 forbids it.
struct Votes {
    std::vector<float> value;
    std::vector<uint8_t> veto;
    void reset(float v = 0.0f);  // every value to v, no veto; no allocation
};

struct Decision {
    double yaw_rate_rps = 0.0;  // interpolated peak
    double vote = 0.0;          // smoothed combined vote at the peak, in [0, 1]
    int index = -1;             // candidate nearest the peak
    // Every candidate was vetoed; the decision is then the best unsmoothed combined vote,
    // vetoes ignored (the caller decides whether to creep along it or to stop).
    bool all_vetoed = false;
};

class Arbiter {
public:
    static constexpr int kMaxBehaviours = 4;
    static constexpr int kMaxKernelRadius = 16;

    // Candidates yaw_i = -max + 2 max i / (n - 1), i = 0..n-1 (n odd keeps "straight" one of
    // them). Returns false for n < 3 or max <= 0. Allocates; call at start-up.
    bool init(int candidates, double max_yaw_rate_rps);
    // Registers a behaviour with its weight; returns its id, or -1 when kMaxBehaviours are
    // already registered. Start-up only.
    int addBehaviour(double weight);
    // Reloadable: weight of behaviour `id` (>= 0; 0 ignores it) and the smoothing width, the
    // standard deviation of a Gaussian across candidates (0 = no smoothing, at most
    // kMaxKernelRadius / 3).
    void setWeight(int id, double weight);
    void setSmoothing(double sigma_candidates);

    int candidates() const { return n_; }
    double maxYawRate() const { return max_; }
    double spacing() const { return step_; }
    double yawRate(int i) const { return -max_ + step_ * i; }
    Votes& votes(int id) { return votes_[static_cast<size_t>(id)]; }
    const Votes& votes(int id) const { return votes_[static_cast<size_t>(id)]; }

    // Combines the ballots: c_i = sum_b w_b v_b,i / sum_b w_b, vetoed candidates excluded;
    // s = c smoothed by the Gaussian (renormalised over the candidates that exist and are not
    // vetoed); the peak of s refined by a parabola through it and its two neighbours. Hot path.
    Decision arbitrate();
    const std::vector<float>& combined() const { return combined_; }
    const std::vector<float>& smoothed() const { return smoothed_; }

private:
    int n_ = 0;
    double max_ = 0.0;
    double step_ = 0.0;
    int behaviours_ = 0;
    std::array<double, kMaxBehaviours> weight_{};
    std::array<Votes, kMaxBehaviours> votes_;
    std::array<float, 2 * kMaxKernelRadius + 1> kernel_{};
    int kernelRadius_ = 0;
    std::vector<float> combined_;
    std::vector<float> smoothed_;
    std::vector<uint8_t> vetoed_;
};

}  // namespace snomote::control
