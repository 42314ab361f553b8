#pragma once
// The two DAMN behaviours of thesis 3.3: goal pursuit (3.3.1) and slope avoidance (3.3.2).

#include <vector>

#include "snomote/control/arbiter.h"
#include "snomote/control/camera_geometry.h"

namespace snomote::slope {
struct SlopeGrid;
}

namespace snomote::control {

// Rover pose in the local East-North-Up frame; yaw counter-clockwise from east.
struct Pose2D {
    double east_m = 0.0;
    double north_m = 0.0;
    double yaw_rad = 0.0;
};

struct GoalPursuitParams {
    double gain_per_s = 0.5;              // desired yaw rate per radian of error angle
    // sigma^2 of the Gaussian vote, with yaw rates measured in units of the candidates' range
    // (the largest candidate = 1). The thesis' 1.5 does not state its unit; in these units it
    // makes goal pursuit a broad preference that slope avoidance can outvote, which is the
    // behaviour the thesis reports (switch-backs, 17-77% less roll).
    double vote_variance = 1.5;
};

// Goal pursuit (3.3.1, equation 26): error angle e between the rover's heading and the bearing
// to the goal; desired yaw rate K e (clamped to the candidates' range); the vote is a unit
// Gaussian around it, weight(w) = exp(-((w - K e) / w_max)^2 / (2 sigma^2)).
class GoalPursuit {
public:
    void setParams(const GoalPursuitParams& p) { params_ = p; }
    // Writes one value per candidate of `arbiter` into `out`. Hot path.
    void vote(const Pose2D& pose, double goal_east_m, double goal_north_m, const Arbiter& arbiter,
              Votes& out);
    double errorRad() const { return error_rad_; }
    double desiredYawRate() const { return desired_rps_; }

private:
    GoalPursuitParams params_;
    double error_rad_ = 0.0;
    double desired_rps_ = 0.0;
};

// How slope avoidance predicts each candidate's roll from the slope map.
//   ArcPixels: the thesis' per-pixel prediction along the projected arcs (3.3.2, figure 37).
//   Plane: one local plane fitted to the slope map (see SlopeAvoidance), each candidate's roll
//          predicted along its heading over heading_horizon_s.
enum class SlopeModel { ArcPixels, Plane };

struct SlopeAvoidanceParams {
    SlopeModel model = SlopeModel::ArcPixels;
    double plane_range_m = 10.0;      // Plane: grid cells farther than this on flat ground are ignored
    double heading_horizon_s = 6.0;   // Plane: time each candidate's yaw rate is held
    // Plane: weight of the chassis' measured pitch as a measurement of the slope along the
    // heading (gx), relative to the sum of the cell weights; 0 = the map alone.
    double pitch_weight = 0.0;
    double speed_mps = 1.0;         // speed the candidate arcs are simulated at
    double arc_time_min_s = 2.0;    // bounds on the common simulation time
    double arc_time_max_s = 12.0;
    double sample_step_m = 0.02;    // integration step along the arcs
    double roll_max_deg = 15.0;     // roll_max of equation 27
    double roll_free_deg = 0.0;     // the roll/path knob: average roll below this costs nothing
    double veto_roll_deg = 25.0;    // platform limits: an arc exceeding either over
    double veto_pitch_deg = 25.0;   //   veto_length_m of its length is vetoed
    double veto_length_m = 0.3;
    double min_confidence = 0.05;   // slope estimates below this coherence are ignored
};

// Slope avoidance (3.3.2, equation 27, figure 37).
//
// At start-up each candidate arc is simulated forward on a plane for a common time (the time
// the extreme arcs need to leave the image, bounded by arc_time_min_s/max_s) and projected
// into the image; every trajectory pixel stores the distance it spans and the rover's yaw at
// its centre, and the direction of its camera ray. Per frame, at each trajectory pixel the
// terrain is taken as the ground plane rotated by the slope estimate alpha about the camera
// ray (its horizontal projection: the slope is the inclination across the line of sight, so
// this plane reproduces it exactly); the chassis normal is that plane's normal and the yaw
// comes from the arc, so
//     roll  = asin(sin(alpha) cos(gamma - psi)),   pitch = atan(tan(alpha) sin(gamma - psi))
// (gamma the ray's azimuth, psi the rover's yaw, both in the rover's start frame). The
// distance-weighted average |roll| over the arc gives the vote
//     weight(w) = 1 - max(0, roll_avg - roll_free) / (roll_max - roll_free)      (eq. 27)
// clamped to [0, 1] (roll_free = 0 is the thesis). roll_free is the knob that trades roll
// for path length: the rover accepts that much average roll before it turns off its course.
// Arcs without any usable estimate abstain (they get the mean vote of the others).
//
// The Plane model (beyond the thesis). One image's slope is the inclination across each line
// of sight only; the pixel model above assumes no slope along the ray, so a candidate that
// turns the rover towards the fall line is predicted at best half the benefit, and the short
// arcs that stay in view (the extreme ones leave the image within about two seconds) barely
// differ: the votes hardly discriminate. But rays at different azimuths gamma see the same
// local plane z = gx x + gy y (rover frame, x ahead, y left) as
//     tan(alpha(gamma)) = -gx sin(gamma) + gy cos(gamma),
// so a weighted least-squares fit over the grid cells within plane_range_m (on flat ground)
// recovers the whole gradient, the slope along the line of sight included. Each candidate
// holds its yaw rate w for heading_horizon_s; along that heading psi(t) = w t the chassis sees
//     c = -gx sin(psi) + gy cos(psi),  b = gx cos(psi) + gy sin(psi),
//     roll = atan(c / sqrt(1 + b^2)),  pitch = atan(b)
// and the time-averaged |roll| enters eq. 27 as above; a candidate whose roll or pitch exceeds
// the platform limit within the horizon is vetoed. Cells weigh by confidence / (1 + variance /
// 4 deg^2), so the noisy visual estimates count less than true slopes. Fewer than 8 usable
// cells: every candidate abstains (vote 1).
class SlopeAvoidance {
public:
    struct ArcPixel {
        double u = 0.0;
        double v = 0.0;
        double length_m = 0.0;
        double yaw_rad = 0.0;
        double cos_rel = 0.0;  // cos(gamma - psi)
        double sin_rel = 0.0;  // sin(gamma - psi)
    };

    // Precomputes the arcs for the candidates of `arbiter`. Allocates; call at start-up and
    // whenever the number of candidates changes. Returns false on invalid parameters.
    bool init(const CameraGeometry& camera, const Arbiter& arbiter, const SlopeAvoidanceParams& p);
    // Reloadable thresholds (roll_max, roll_free, veto limits, min_confidence).
    void setTuning(const SlopeAvoidanceParams& p);
    // Votes from a slope grid. slope_offset_deg is added to every estimate: the camera's own
    // roll (right side down positive) turns image-relative visual slopes into
    // gravity-relative ones; 0 for true slopes. Hot path.
    void vote(const slope::SlopeGrid& grid, double slope_offset_deg, Votes& out);

    double arcTime() const { return arc_time_s_; }
    int arcs() const { return static_cast<int>(arcBegin_.size()) - 1; }
    int arcPixelCount(int i) const { return arcBegin_[i + 1] - arcBegin_[i]; }
    const ArcPixel* arcPixels(int i) const { return pixels_.data() + arcBegin_[i]; }
    // Results of the last vote(), per candidate.
    float avgRollDeg(int i) const { return avgRoll_[static_cast<size_t>(i)]; }
    float maxRollDeg(int i) const { return maxRoll_[static_cast<size_t>(i)]; }
    float coverage(int i) const { return coverage_[static_cast<size_t>(i)]; }  // usable length fraction
    const SlopeAvoidanceParams& params() const { return params_; }
    // Plane model: the chassis pitch (nose down positive, from an inclinometer), used as a
    // measurement of gx with weight pitch_weight; valid = false drops it. The visual map sees
    // gx only through the azimuth spread of its estimates, which its errors swamp.
    void setChassisPitch(double pitch_deg, bool valid) {
        pitch_deg_ = pitch_deg;
        pitch_valid_ = valid;
    }
    // The distance left to drive (to the goal's radius), metres; < 0 = unlimited. Roll beyond
    // the goal is never driven, so the prediction stops there: the plane model holds each
    // candidate for min(heading_horizon_s, distance / speed_mps), the arc-pixel model sums its
    // arcs up to that length. Near the goal every candidate then predicts about today's roll,
    // and goal pursuit decides the approach (without it a rover passing a goal that lies on a
    // side slope turns away from it, along the fall line, and orbits it). Set per tick.
    void setDistanceLeftM(double m) { distance_left_m_ = m; }
    // Plane model: the gradient of the last fit (rover frame) and the cells it used.
    double planeGradX() const { return plane_gx_; }
    double planeGradY() const { return plane_gy_; }
    int planeCells() const { return plane_cells_; }

private:
    void voteArcPixels(const slope::SlopeGrid& grid, double slope_offset_deg, Votes& out);
    void votePlane(const slope::SlopeGrid& grid, double slope_offset_deg, Votes& out);
    // Per grid cell: sin and cos of the ray's azimuth and the flat-ground range (< 0: sky).
    // Sized on the first grid of a new geometry (warm-up), reused afterwards.
    void cacheCells(const slope::SlopeGrid& grid);

    SlopeAvoidanceParams params_;
    CameraGeometry camera_;
    std::vector<double> yawRates_;
    int cellRows_ = -1, cellCols_ = -1, cellSpacing_ = -1;
    std::vector<float> cellSin_, cellCos_, cellRange_;
    double plane_gx_ = 0.0, plane_gy_ = 0.0;
    double pitch_deg_ = 0.0;
    bool pitch_valid_ = false;
    double distance_left_m_ = -1.0;
    int plane_cells_ = 0;
    double arc_time_s_ = 0.0;
    std::vector<ArcPixel> pixels_;
    std::vector<int> arcBegin_;  // arc i is pixels_[arcBegin_[i], arcBegin_[i + 1])
    std::vector<double> arcLength_;
    std::vector<float> avgRoll_;
    std::vector<float> maxRoll_;
    std::vector<float> coverage_;
};

}  // namespace snomote::control
