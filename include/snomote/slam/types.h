#pragma once
// Value types the localizer (snomote::slam) takes and gives. Frames: world = local East-North-Up
// anchored at base camp; body = x forward, y left, z up, origin at the ground contact point;
// camera = x right, y down, z along the optical axis (as OpenCV).

#include <array>
#include <cstdint>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace snomote::slam {

// A binary feature descriptor (ORB, or AKAZE with 256-bit descriptors), compared by Hamming
// distance.
using Descriptor = std::array<uint8_t, 32>;

// One image feature of the current frame (thesis 4.2), in pixels of the undistorted image.
struct Observation {
    float u_px = 0.0f;
    float v_px = 0.0f;
    Descriptor descriptor{};
    // The corner's track (features::CornerTracker): the same non-zero id in every frame it was
    // followed through; 0 = untracked (re-detected).
    uint32_t track_id = 0;
};

// Rover pose: position of the body origin in the world, orientation body -> world.
struct Pose {
    Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
    Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
};

// The commanded motion of the last interval (thesis 4.3.2: u_t = (v, omega)).
struct Control {
    double speed_mps = 0.0;
    double yaw_rate_rps = 0.0;  // about the body z axis, counter-clockwise positive
};

// The filter's output.
struct Estimate {
    Pose mean;  // weighted mean (quaternions sign-aligned, averaged and normalised)
    // Covariance of (east, north, up, rotation vector of mean^-1 * particle in body axes):
    // m^2 and rad^2.
    Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
    Pose best;  // the particle with the highest weight
};

// Figures for the failsafes.
struct Health {
    double ess = 0.0;                 // effective sample size after the last update
    int particles = 0;
    int active_landmarks = 0;         // in the best particle's map
    int associations = 0;             // best particle, last frame
    int new_landmarks = 0;            // best particle, last frame
    int observations = 0;             // features offered in the last frame
    int pool_used = 0;                // landmark pool slots in use (all particles, shared once)
    int pool_capacity = 0;
    uint64_t frames = 0;
    uint64_t gps_updates = 0;
    uint64_t gps_rejected = 0;        // fixes without a usable position
    uint64_t attitude_updates = 0;    // accelerometer roll/pitch measurements
    uint64_t heading_updates = 0;     // absolute heading measurements (observeHeading)
    uint64_t odometry_updates = 0;    // visual-odometry increments (observeOdometry)
    uint64_t resamples = 0;
    uint64_t frame_resamples = 0;     // resamples caused by a camera frame
    uint64_t shared_particle_updates = 0;  // particle frame updates that reused a twin's association
    uint64_t proposal_iterations = 0; // Gauss-Newton passes, all particles and frames
    uint64_t guarded_updates = 0;     // updates whose likelihood would have annihilated particles
    uint64_t pool_exhausted = 0;      // new landmarks not created for lack of slots
    uint64_t observations_dropped = 0;  // features beyond max_observations
    // Landmarks whose gate failed the ratio test (descriptor_ratio), in the association passes
    // (copies replay theirs).
    uint64_t ambiguous_associations = 0;
    // Associations rejected by the frame consensus (consensus_gate_sigma), in the association
    // passes (copies replay theirs).
    uint64_t consensus_rejections = 0;
    uint64_t consensus_reassociations = 0;  // landmarks associated again at the corrected pose
    // Bench-only (setDiagnosticTruePoints): associations of tagged landmarks with tagged
    // features in the association passes (copies replay theirs), and those whose true points
    // differ.
    uint64_t diag_associations_checked = 0, diag_associations_wrong = 0;
    // Of those, the associations by track id (associate_by_track: the feature carries the
    // landmark's track) and those whose true points differ.
    uint64_t diag_track_associations_checked = 0, diag_track_associations_wrong = 0;
    // associate_by_track, in the association passes (copies replay theirs): landmarks that took
    // their track's feature, whose track's feature lay outside the gate, and whose track was
    // gone (then searched by descriptor when track_fallback).
    uint64_t track_associations = 0, track_gate_rejections = 0, track_lost = 0;
};

// A landmark whose position has converged, for the terrain map (thesis 4.3.5).
struct ExportedLandmark {
    Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
    double sigma_m = 0.0;  // largest 1-sigma axis of its position ellipsoid
    uint32_t id = 0;
    Descriptor descriptor{};
};

// Roll, pitch, yaw (rad; ZYX convention, yaw counter-clockwise from east) of a body->world
// orientation.
Eigen::Vector3d rollPitchYaw(const Eigen::Quaterniond& q);

}  // namespace snomote::slam
