#pragma once
// Fixed-capacity landmark storage shared by all particles (thesis 4.3.5 database; the memory
// scheme is ours). Particles hold slot numbers; resampling copies slot numbers and bumps
// reference counts instead of deep-copying maps, and a particle about to change a landmark
// that others share takes its own copy first (copy on write). All storage is allocated in the
// constructor; no call allocates.

#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "snomote/slam/types.h"

namespace snomote::slam {

struct Landmark {
    Eigen::Vector3d anchor_m = Eigen::Vector3d::Zero();  // x_a, camera position at first sight
    Eigen::Vector3d y = Eigen::Vector3d::Zero();         // (theta, phi, rho), eq. 40
    Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
    // rayBasis(y): dm/dtheta, dm/dphi, m, refreshed whenever y changes, so the projection
    // passes (association, every proposal iteration, the EKF update) need no sin/cos.
    Eigen::Matrix3d ray = Eigen::Matrix3d::Zero();
    Descriptor descriptor{};
    uint32_t id = 0;    // same for all copies of one landmark
    uint32_t updates = 0;  // EKF updates since initialisation (proposal_min_landmark_updates)
    uint32_t track_id = 0;  // the feature track it follows (associate_by_track); 0 = none
    // Bench-only: the true world point of the feature it was made from (NaN = untagged;
    // FastSlam::setDiagnosticTruePoints), never read by the filter's estimates.
    Eigen::Vector3f diag_point = Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN());
    uint32_t refs = 0;  // particles holding this slot; 0 = free
};

class LandmarkPool {
public:
    static constexpr uint32_t kNone = 0xffffffffu;

    explicit LandmarkPool(uint32_t capacity);

    // A fresh slot with one reference, or kNone when the pool is full.
    uint32_t allocate();
    void retain(uint32_t slot) { ++slots_[slot].refs; }
    void release(uint32_t slot);
    // The slot the caller may modify: `slot` itself when it is the only holder, else a copy
    // (the caller's reference moves to it). kNone when a copy is needed and the pool is full.
    uint32_t makeUnique(uint32_t slot);

    Landmark& operator[](uint32_t slot) { return slots_[slot]; }
    const Landmark& operator[](uint32_t slot) const { return slots_[slot]; }
    uint32_t capacity() const { return static_cast<uint32_t>(slots_.size()); }
    uint32_t used() const { return capacity() - static_cast<uint32_t>(free_count_); }

private:
    std::vector<Landmark> slots_;
    std::vector<uint32_t> free_;  // stack of free slots
    size_t free_count_ = 0;
};

}  // namespace snomote::slam
