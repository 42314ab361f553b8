#pragma once
// Ray-casting renderer of the simulated glacier (thesis 2.3) with per-frame ground truth.
//
// The terrain is cast per pixel against the height field (coarse steps over per-tile maxima,
// then fine steps and bisection); beyond the grid lies a plain at the border height and a ring
// of distant mountains under an overcast sky with clouds. Snow appearance is a world-anchored
// relief of grain, wind ripples, roughness, sastrugi, hummocks and drifts at six scales (so it can
// be tracked, and its projection changes with the terrain slope), bare blue-ice patches, diffuse plus directional
// light, distance haze, a `whiteout` amount, fixed exposure and sensor noise.

#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "snomote/sim/camera_model.h"

namespace snomote::core {
struct Config;
}

namespace snomote::sim {

class Terrain;

struct AppearanceParams {
    uint64_t seed = 1;
    double whiteout = 0.0;          // 0..1
    double sun_elevation_deg = 25.0;
    double sun_azimuth_deg = 135.0;  // clockwise from north
    double direct_light = 0.35;      // share of directional light
    double ice_fraction = 0.06;
    double texture_contrast = 1.0;
    // Log-normal sigma of the relief amplitude over the ground (mean 1); 0 = uniform.
    double relief_patchiness = 0.0;
    double exposure = 1.0;
    double noise_gray = 1.2;
    // Highlight shoulder of the camera's tone curve (gray level where it starts; 0 = none, the
    // linear exposure clipped at 255): above the knee, gray = knee + (255 - knee)(1 - e^-x) with
    // x = (linear - knee) / (255 - knee), slope 1 at the knee, never clipping.
    double highlight_knee_gray = 0.0;
    // Terrain texture samples per pixel along each axis (1 = one point sample at the pixel
    // centre): K x K rays spread over the pixel, intersected with the terrain's tangent plane at
    // the centre ray's hit, shaded and averaged before the sensor noise (a camera integrates
    // the radiance over its pixel). The relief layers then fade against the sub-sample's
    // footprint, so texture finer than the pixel blurs instead of disappearing. The ground
    // truth stays the centre ray's.
    int pixel_samples = 1;
    double mountain_ring_deg = 3.0;  // 0 = no mountains
    // Scale of the directional relief (wind ripples, sastrugi) against its default share;
    // 0 = isotropic snow only (the slope estimator's controlled experiment).
    double directional_relief = 1.0;
    static AppearanceParams fromConfig(const core::Config& cfg);
};

// Pixel classes of GroundTruth::label.
enum PixelClass : uint8_t { kSky = 0, kMountain = 1, kTerrain = 2 };

// Ground truth of one rendered frame. Images are preallocated on the first render and reused.
struct GroundTruth {
    CameraPose camera;
    // Per column: the sub-pixel row of the sky/land boundary (land = terrain or mountains,
    // the horizon-uav convention); rows v >= horizon_row[u] are land. height = all sky, 0 =
    // land up to the top edge.
    std::vector<float> horizon_row;
    cv::Mat label;         // CV_8U PixelClass
    cv::Mat land_mask;     // CV_8U 255 = terrain or mountains, 0 = sky
    cv::Mat terrain_mask;  // CV_8U 255 = terrain (world point and slope valid)
    // CV_32F, degrees, NaN off terrain: the terrain's inclination across the line of sight
    // (thesis 3.2.2, figure 29): atan((h_left - h_right) / 2d) with the heights sampled
    // d = kSlopeHalfBaseM either side of the hit point, horizontally perpendicular to the ray.
    // Positive when the terrain falls to the right in the image, the sign of the roll a rover
    // driving along the line of sight would get.
    cv::Mat slope_deg;
    cv::Mat world_enu;     // CV_32FC3 ENU point under each pixel, NaN off terrain
    cv::Mat range_m;       // CV_32F distance from the optical centre, +inf off terrain
};

constexpr double kSlopeHalfBaseM = 0.5;

class Renderer {
public:
    // Precomputes the textures, the sky panorama and the ice map (about a second).
    // `threads` 1 or 2 (the renderer's own worker pool). The terrain must outlive the renderer.
    Renderer(const Terrain& terrain, const CameraIntrinsics& intrinsics,
             const AppearanceParams& appearance, int threads);
    ~Renderer();
    Renderer(const Renderer&) = delete;
    Renderer& operator=(const Renderer&) = delete;

    // Renders one 8-bit gray frame into `gray` (allocated at the intrinsics' size on the first
    // call, reused after). `frame_index` seeds the sensor noise, so a frame is a pure function
    // of pose, appearance and index. Fills `truth` when non-null. Hot path after warm-up: no
    // allocation.
    void render(const CameraPose& cam, uint64_t frame_index, cv::Mat& gray, GroundTruth* truth);

    // Casts one ray against the height field from `origin` along the unit `dir`, starting at
    // distance `t_start`. Returns true with the hit distance in `t_hit` when it meets the grid.
    bool castTerrain(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_start,
                     double& t_hit) const;
    // Classifies a ray the way render() does (terrain inside the grid, the plain beyond it,
    // mountains, sky); `t` gets the distance for terrain.
    PixelClass classify(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                        double t_start, double& t) const;

    const CameraIntrinsics& intrinsics() const { return k_; }
    const Terrain& terrain() const { return terrain_; }
    // The distant mountain ring: its top's elevation angle (deg) at azimuth `az_rad`
    // (clockwise from north, as classify() sees it from any camera; 0 without mountains) and
    // the distance it stands at (m). For benches that build a DEM of the scene.
    double mountainRingDeg(double az_rad) const;
    static double mountainRingDistanceM();

private:
    struct Impl;
    void renderColumns(int u0, int u1);
    const Terrain& terrain_;
    CameraIntrinsics k_;
    AppearanceParams a_;
    std::unique_ptr<Impl> impl_;
};

// The true slope at a terrain point seen along `ray_dir` (definition at GroundTruth::slope_deg).
double trueSlopeDeg(const Terrain& terrain, const Eigen::Vector3d& point_enu,
                    const Eigen::Vector3d& ray_dir);

}  // namespace snomote::sim
