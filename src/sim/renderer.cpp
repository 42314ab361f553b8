#include "snomote/sim/renderer.h"

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <limits>
#include <mutex>
#include <thread>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "rng.h"
#include "snomote/core/config.h"
#include "snomote/sim/terrain.h"

namespace snomote::sim {

AppearanceParams AppearanceParams::fromConfig(const core::Config& cfg) {
    AppearanceParams a;
    a.seed = static_cast<uint64_t>(cfg.sim.seed);
    a.whiteout = cfg.sim.whiteout;
    a.sun_elevation_deg = cfg.sim.sun_elevation_deg;
    a.sun_azimuth_deg = cfg.sim.sun_azimuth_deg;
    a.direct_light = cfg.sim.direct_light;
    a.ice_fraction = cfg.sim.ice_fraction;
    a.texture_contrast = cfg.sim.texture_contrast;
    a.relief_patchiness = cfg.sim.relief_patchiness;
    a.exposure = cfg.sim.exposure;
    a.noise_gray = cfg.sim.noise_gray;
    a.highlight_knee_gray = cfg.sim.highlight_knee_gray;
    a.pixel_samples = static_cast<int>(cfg.sim.pixel_samples);
    a.mountain_ring_deg = cfg.sim.mountain_ring_deg;
    return a;
}

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr double kRingDistanceM = 5000.0;  // where the distant mountains stand
constexpr double kCloudBaseM = 1200.0;
constexpr double kGain = 1.18;  // radiance -> gray/255 at exposure 1 (flat snow ~ 225)
constexpr int kTexN = 512;      // texture tiles are kTexN x kTexN (power of two: wrap by mask)
constexpr int kPanoAz = 2048;
constexpr int kReliefLayers = 6;
constexpr double kCavityGain = 1.0;  // diffuse-light contrast per unit of relief curvature
constexpr double kPanoElMin = -30.0, kPanoElMax = 90.0, kPanoElStep = 0.1;

double smoothstep(double x) {
    x = std::clamp(x, 0.0, 1.0);
    return x * x * (3.0 - 2.0 * x);
}

// A periodic random field from a shaped random spectrum (so tiles wrap without seams).
// `shape(fx, fy)` is the amplitude at spatial frequency (cycles per tile).
template <typename Shape>
cv::Mat spectralField(Rng& rng, Shape shape) {
    cv::Mat spec(kTexN, kTexN, CV_32FC2);
    for (int y = 0; y < kTexN; ++y) {
        const double fy = y <= kTexN / 2 ? y : y - kTexN;
        for (int x = 0; x < kTexN; ++x) {
            const double fx = x <= kTexN / 2 ? x : x - kTexN;
            const double a = (x == 0 && y == 0) ? 0.0 : shape(fx, fy);
            spec.at<cv::Vec2f>(y, x) = {static_cast<float>(a * rng.normal()),
                                        static_cast<float>(a * rng.normal())};
        }
    }
    cv::Mat out;
    cv::dft(spec, out, cv::DFT_INVERSE | cv::DFT_SCALE);
    cv::Mat planes[2];
    cv::split(out, planes);
    cv::Mat field = planes[0];
    cv::Scalar mean, sd;
    cv::meanStdDev(field, mean, sd);
    field = (field - mean[0]) / std::max(sd[0], 1e-12);
    return field;
}

// Periodic central-difference gradient (per texel) scaled to an RMS slope of `rms`.
cv::Mat periodicGradient(const cv::Mat& h, double rms) {
    cv::Mat g(kTexN, kTexN, CV_32FC2);
    double sum = 0.0;
    for (int y = 0; y < kTexN; ++y)
        for (int x = 0; x < kTexN; ++x) {
            const float gx = 0.5f * (h.at<float>(y, (x + 1) & (kTexN - 1)) -
                                     h.at<float>(y, (x - 1) & (kTexN - 1)));
            const float gy = 0.5f * (h.at<float>((y + 1) & (kTexN - 1), x) -
                                     h.at<float>((y - 1) & (kTexN - 1), x));
            g.at<cv::Vec2f>(y, x) = {gx, gy};
            sum += static_cast<double>(gx * gx + gy * gy);
        }
    const double cur = std::sqrt(sum / (kTexN * kTexN));
    g *= rms / std::max(cur, 1e-12);
    return g;
}

// Slope and curvature of one relief layer: channels (dz/de, dz/dn) scaled to an RMS slope of
// `rms`, and the periodic Laplacian scaled to an RMS of `rms` too (the cavity term).
cv::Mat reliefTexture(const cv::Mat& h, double rms) {
    const cv::Mat g = periodicGradient(h, rms);
    cv::Mat lap(kTexN, kTexN, CV_32F);
    double sum = 0.0;
    for (int y = 0; y < kTexN; ++y)
        for (int x = 0; x < kTexN; ++x) {
            const float l = h.at<float>(y, (x + 1) & (kTexN - 1)) + h.at<float>(y, (x - 1) & (kTexN - 1)) +
                            h.at<float>((y + 1) & (kTexN - 1), x) + h.at<float>((y - 1) & (kTexN - 1), x) -
                            4.0f * h.at<float>(y, x);
            lap.at<float>(y, x) = l;
            sum += static_cast<double>(l * l);
        }
    lap *= rms / std::max(std::sqrt(sum / (kTexN * kTexN)), 1e-12);
    cv::Mat planes[2];
    cv::split(g, planes);
    const cv::Mat all[3] = {planes[0], planes[1], lap};
    cv::Mat out;
    cv::merge(all, 3, out);
    return out;
}

// Bilinear sample of a wrapping kTexN x kTexN texture at texel coordinates.
inline cv::Vec3f sampleWrap3(const cv::Mat& t, double x, double y) {
    const double fx0 = std::floor(x), fy0 = std::floor(y);
    const int x0 = static_cast<int>(static_cast<int64_t>(fx0) & (kTexN - 1));
    const int y0 = static_cast<int>(static_cast<int64_t>(fy0) & (kTexN - 1));
    const int x1 = (x0 + 1) & (kTexN - 1), y1 = (y0 + 1) & (kTexN - 1);
    const float ax = static_cast<float>(x - fx0), ay = static_cast<float>(y - fy0);
    const cv::Vec3f* r0 = t.ptr<cv::Vec3f>(y0);
    const cv::Vec3f* r1 = t.ptr<cv::Vec3f>(y1);
    return (1.0f - ay) * ((1.0f - ax) * r0[x0] + ax * r0[x1]) +
           ay * ((1.0f - ax) * r1[x0] + ax * r1[x1]);
}

inline float sampleWrap1(const cv::Mat& t, double x, double y) {
    const double fx0 = std::floor(x), fy0 = std::floor(y);
    const int x0 = static_cast<int>(static_cast<int64_t>(fx0) & (kTexN - 1));
    const int y0 = static_cast<int>(static_cast<int64_t>(fy0) & (kTexN - 1));
    const int x1 = (x0 + 1) & (kTexN - 1), y1 = (y0 + 1) & (kTexN - 1);
    const float ax = static_cast<float>(x - fx0), ay = static_cast<float>(y - fy0);
    const float* r0 = t.ptr<float>(y0);
    const float* r1 = t.ptr<float>(y1);
    return (1.0f - ay) * ((1.0f - ax) * r0[x0] + ax * r0[x1]) +
           ay * ((1.0f - ax) * r1[x0] + ax * r1[x1]);
}

// One scale of snow relief: a wrapping gradient texture of `tile_m` metres.
struct ReliefLayer {
    cv::Mat grad;        // CV_32FC3 slope (dz/de, dz/dn) and curvature (reliefTexture)
    double texel_m = 0;  // metres per texel
    double lambda_m = 0; // shortest significant wavelength (for fading out when aliased)
    double off_e = 0, off_n = 0;
};

inline double gaussianBand(double f, double f0, double rel_width) {
    const double q = (f - f0) / (rel_width * f0);
    return std::exp(-q * q);
}

}  // namespace

double trueSlopeDeg(const Terrain& terrain, const Eigen::Vector3d& p, const Eigen::Vector3d& d) {
    Eigen::Vector2d h(d.x(), d.y());
    if (h.norm() < 1e-9) h = {1.0, 0.0};  // looking straight down: any horizontal direction
    h.normalize();
    // Image-right of a ray with horizontal direction h is h rotated clockwise by 90 degrees.
    const Eigen::Vector2d right(h.y(), -h.x());
    const double hr = terrain.height(p.x() + kSlopeHalfBaseM * right.x(),
                                     p.y() + kSlopeHalfBaseM * right.y());
    const double hl = terrain.height(p.x() - kSlopeHalfBaseM * right.x(),
                                     p.y() - kSlopeHalfBaseM * right.y());
    return std::atan2(hl - hr, 2.0 * kSlopeHalfBaseM) / kDeg;
}

struct Renderer::Impl {
    ReliefLayer layers[kReliefLayers];
    cv::Mat albedo;  // CV_32F, wrapping, texel albedo_texel_m
    double albedo_texel_m = 0.8;
    cv::Mat patch;   // CV_32F, wrapping, texel albedo_texel_m: relief amplitude factor, or empty
    cv::Mat ice;     // CV_32F on the terrain grid, 0..1
    cv::Mat pano;    // CV_32F sky + clouds + mountains radiance, kPanoAz x el rows
    std::vector<double> ring_deg;  // mountain top elevation per azimuth bin
    Eigen::Vector3d sun, sky;     // unit vectors towards the sun and the brightest sky
    double direct = 0, diffuse = 0, haze = 0, fog_m = 0, micro_scale = 0;

    // Per frame.
    CameraPose cam;
    uint64_t frame = 0;
    cv::Mat* gray = nullptr;
    GroundTruth* truth = nullptr;
    bool coherent_sky = false;
    std::vector<Eigen::Vector3d> col_dir, row_dir;
    std::vector<double> col_t;

    // Worker pool (one extra thread at most: the caller renders the other half).
    std::thread worker;
    std::mutex mu;
    std::condition_variable cv_start, cv_done;
    uint64_t generation = 0, done_generation = 0;
    bool quit = false;
    int split = 0;

    double ringAt(double az_rad) const {
        double x = az_rad / (2.0 * kPi) * kPanoAz;
        x -= std::floor(x / kPanoAz) * kPanoAz;
        const int i0 = static_cast<int>(x) % kPanoAz, i1 = (i0 + 1) % kPanoAz;
        const double a = x - std::floor(x);
        return (1.0 - a) * ring_deg[static_cast<size_t>(i0)] + a * ring_deg[static_cast<size_t>(i1)];
    }
    double panoAt(double az_rad, double el_deg) const {
        double x = az_rad / (2.0 * kPi) * kPanoAz;
        x -= std::floor(x / kPanoAz) * kPanoAz;
        const double y = std::clamp((el_deg - kPanoElMin) / kPanoElStep, 0.0,
                                    static_cast<double>(pano.rows - 2));
        const int x0 = static_cast<int>(x) % kPanoAz, x1 = (x0 + 1) % kPanoAz;
        const int y0 = static_cast<int>(y);
        const double ax = x - std::floor(x), ay = y - y0;
        const float* r0 = pano.ptr<float>(y0);
        const float* r1 = pano.ptr<float>(y0 + 1);
        const double a = r0[x0], b = r0[x1], c = r1[x0], d = r1[x1];
        return (1.0 - ay) * ((1.0 - ax) * a + ax * b) + ay * ((1.0 - ax) * c + ax * d);
    }
};

Renderer::Renderer(const Terrain& terrain, const CameraIntrinsics& intrinsics,
                   const AppearanceParams& appearance, int threads)
    : terrain_(terrain), k_(intrinsics), a_(appearance), impl_(std::make_unique<Impl>()) {
    Impl& m = *impl_;
    Rng rng(subSeed(a_.seed, 2));
    const double w = std::clamp(a_.whiteout, 0.0, 1.0);
    const double wind = rng.uniform(0.0, kPi);  // prevailing wind direction
    const Eigen::Vector2d wd(std::cos(wind), std::sin(wind));
    // The relief has its own stream; the main one skips the draws of the earlier four-layer
    // relief so the albedo, ice, mountains and clouds of a seed stay what they were.
    Rng relief_rng(subSeed(a_.seed, 7));
    rng.skip(4ull * (4ull * kTexN * kTexN + 2ull));

    // Snow relief at six scales, world-anchored wrapping gradient textures:
    //   grain      isotropic 2-8 cm roughness (3.2 m tile);
    //   ripples    wind ripples ~12 cm, crests across two winds (the prevailing one and a
    //              secondary one 35-85 degrees off it, as after a wind shift) (6.4 m tile);
    //   roughness  isotropic wind-packed surface 0.12-0.5 m (12.8 m tile);
    //   sastrugi   ridges along the prevailing wind, 0.5-3 m, sharpened (51.2 m tile);
    //   hummocks   isotropic 0.6-2.5 m (51.2 m tile);
    //   drifts     isotropic 4-40 m undulations (409.6 m tile).
    // The isotropic layers carry most of the slope (gradient) energy at every scale and the
    // directional ones (scaled by AppearanceParams::directional_relief) a smaller share: seen
    // from 0.45 m, the image orientation of a strongly directional texture follows the heading
    // relative to the wind, not the terrain's cross-slope (src/slope/README.md, measured).
    const double wind2 = wind + (relief_rng.uniform(0.0, 1.0) < 0.5 ? -1.0 : 1.0) * relief_rng.uniform(35.0, 85.0) * kDeg;
    const Eigen::Vector2d wd2(std::cos(wind2), std::sin(wind2));
    const double dirw = std::max(0.0, a_.directional_relief);
    struct Spec { double tile_m, lambda_m, center_m, width_ln, rms; int kind; };
    // kind: 0 ripples, 1 sastrugi, 2 isotropic log-normal band around center_m.
    const Spec specs[kReliefLayers] = {{3.2, 0.02, 0.04, 0.6, 0.10, 2},
                                       {6.4, 0.08, 0.12, 0.3, 0.05 * dirw, 0},
                                       {12.8, 0.12, 0.25, 0.5, 0.09, 2},
                                       {51.2, 0.5, 1.2, 0.55, 0.03 * dirw, 1},
                                       {51.2, 0.6, 1.3, 0.5, 0.06, 2},
                                       {409.6, 3.0, 12.0, 0.7, 0.035, 2}};
    for (int l = 0; l < kReliefLayers; ++l) {
        const Spec s = specs[l];
        ReliefLayer& L = m.layers[l];
        L.texel_m = s.tile_m / kTexN;
        L.lambda_m = s.lambda_m;
        if (s.rms <= 0.0) {
            L.grad.release();
            continue;
        }
        cv::Mat h = spectralField(relief_rng, [&](double fx, double fy) {
            const double f = std::hypot(fx, fy) / s.tile_m;  // cycles per metre
            const double fr = std::max(std::hypot(fx, fy), 1e-9);
            const double c = std::abs(fx * wd.x() + fy * wd.y()) / fr;
            if (s.kind == 0) {
                const double c2 = std::abs(fx * wd2.x() + fy * wd2.y()) / fr;
                return gaussianBand(f, 1.0 / s.center_m, s.width_ln) *
                       (std::exp(-(1.0 - c * c) / 0.2) + 0.7 * std::exp(-(1.0 - c2 * c2) / 0.2));
            }
            const double q = std::log(std::max(f, 1e-9) * s.center_m) / s.width_ln;
            if (s.kind == 1) return std::exp(-q * q) * std::exp(-(c * c) / 0.08);
            return std::exp(-q * q);
        });
        if (s.kind == 1) {
            // Sastrugi are sharp-crested: emphasise the ridges.
            cv::Mat pos = cv::max(h, 0.0);
            cv::pow(pos, 1.6, pos);
            h = pos - 0.25 * cv::max(-h, 0.0);
        }
        L.grad = reliefTexture(h, s.rms);  // dimensionless
        L.off_e = relief_rng.uniform(0.0, s.tile_m);
        L.off_n = relief_rng.uniform(0.0, s.tile_m);
    }
    m.albedo = spectralField(rng, [](double fx, double fy) {
        const double f = std::hypot(fx, fy);
        return 1.0 / (1.0 + f * f / 16.0);
    });

    // Relief amplitude in patches (AppearanceParams::relief_patchiness): the wind scours some
    // stretches into hard sastrugi and leaves soft snow on others, so the relief's contrast
    // is not the same everywhere; a log-normal factor (mean 1) over ~10-40 m patches. Its own
    // stream, drawn only when on, so the other fields of a seed stay what they were.
    if (a_.relief_patchiness > 0.0) {
        Rng patch_rng(subSeed(a_.seed, 11));
        const double tile_m = kTexN * m.albedo_texel_m;
        cv::Mat f = spectralField(patch_rng, [&](double fx, double fy) {
            const double lambda_m = tile_m / std::max(std::hypot(fx, fy), 1e-9);
            const double q = std::log(lambda_m / 5.0) / 0.5;
            return std::exp(-q * q);
        });
        cv::exp(f * a_.relief_patchiness, m.patch);
    }

    // Bare blue-ice patches: a smooth random field on the terrain grid above its quantile.
    const cv::Mat& hs = terrain_.samples();
    m.ice = cv::Mat::zeros(hs.size(), CV_32F);
    if (a_.ice_fraction > 0.0) {
        cv::Mat noise(hs.size(), CV_32F);
        for (int j = 0; j < noise.rows; ++j)
            for (int i = 0; i < noise.cols; ++i) noise.at<float>(j, i) = static_cast<float>(rng.normal());
        const double sigma = std::max(1.0, 10.0 / terrain_.resolution());
        cv::GaussianBlur(noise, noise, cv::Size(0, 0), sigma, sigma, cv::BORDER_REFLECT);
        std::vector<float> v(noise.begin<float>(), noise.end<float>());
        const size_t q = static_cast<size_t>(std::clamp(1.0 - a_.ice_fraction, 0.0, 1.0) * (v.size() - 1));
        std::nth_element(v.begin(), v.begin() + static_cast<long>(q), v.end());
        const double thr = v[q];
        cv::Scalar mean, sd;
        cv::meanStdDev(noise, mean, sd);
        for (int j = 0; j < noise.rows; ++j)
            for (int i = 0; i < noise.cols; ++i)
                m.ice.at<float>(j, i) = static_cast<float>(
                    smoothstep((static_cast<double>(noise.at<float>(j, i)) - thr) / (0.12 * sd[0]) + 0.5));
    }

    // Light. The overcast sky lights from everywhere (brightest up-sun); the sun adds a
    // directional share that whiteout removes.
    const double se = a_.sun_elevation_deg * kDeg, sa = a_.sun_azimuth_deg * kDeg;
    m.sun = {std::cos(se) * std::sin(sa), std::cos(se) * std::cos(sa), std::sin(se)};
    m.sky = Eigen::Vector3d(0.5 * std::sin(sa), 0.5 * std::cos(sa), 1.0).normalized();
    m.direct = a_.direct_light * (1.0 - w);
    m.diffuse = 1.0 - m.direct;
    // 0.7: calibrated so the scenes meet thesis table 4 (snomote-sim render --sift-frames 5:
    // rolling-hills raw SIFT 333, CLAHE 5.3x; crevasse-field 157, 8.3x).
    m.micro_scale = 0.7 * a_.texture_contrast * (1.0 - 0.85 * w);
    // Normalise the light so flat snow has the same radiance (0.78) in any light: the fixed
    // exposure then shows snow near gray 235 and whiteout is not overexposed.
    const double light = 0.95 * (m.diffuse * (0.75 + 0.25 * m.sky.z()) + m.direct * std::max(0.0, m.sun.z()));
    m.diffuse *= 0.78 / light;
    m.direct *= 0.78 / light;
    const double flat_snow = 0.78;
    // In a whiteout the sky at the horizon is as bright as the snow: no visible horizon.
    m.haze = (1.0 - w) * 0.80 + w * flat_snow;
    m.fog_m = 2500.0 * (1.0 - w) * (1.0 - w) + 35.0;

    // Mountains: peak elevation angle per azimuth from a few random ridges.
    m.ring_deg.assign(kPanoAz, 0.0);
    if (a_.mountain_ring_deg > 0.0) {
        std::vector<double> amp(24), ph(24);
        for (int i = 0; i < 24; ++i) {
            amp[static_cast<size_t>(i)] = rng.uniform(0.3, 1.0) / (1.0 + 0.3 * i);
            ph[static_cast<size_t>(i)] = rng.uniform(0.0, 2.0 * kPi);
        }
        for (int b = 0; b < kPanoAz; ++b) {
            const double az = 2.0 * kPi * b / kPanoAz;
            double s = 0.0;
            for (int i = 0; i < 24; ++i)
                s += amp[static_cast<size_t>(i)] * std::sin((i + 1) * az + ph[static_cast<size_t>(i)]);
            m.ring_deg[static_cast<size_t>(b)] =
                (a_.mountain_ring_deg * std::clamp(0.45 + 0.35 * s, 0.08, 1.3));
        }
    }
    // Sky panorama: overcast gradient, clouds on a plane at kCloudBaseM, mountains.
    cv::Mat clouds = spectralField(rng, [](double fx, double fy) {
        const double f = std::hypot(fx, fy);
        return std::pow(1.0 + f, -1.6);
    });
    cv::Mat rock = spectralField(rng, [](double fx, double fy) {
        const double f = std::hypot(fx, fy);
        return std::pow(1.0 + f, -1.3);
    });
    const int rows = static_cast<int>(std::lround((kPanoElMax - kPanoElMin) / kPanoElStep)) + 1;
    m.pano.create(rows, kPanoAz, CV_32F);
    const double cloud_tile_m = 6000.0;
    for (int r = 0; r < rows; ++r) {
        const double el = kPanoElMin + r * kPanoElStep;
        for (int b = 0; b < kPanoAz; ++b) {
            const double az = 2.0 * kPi * b / kPanoAz;
            double L;
            if (el < m.ring_deg[static_cast<size_t>(b)]) {
                // Snow and rock on distant peaks, hazed towards the sky.
                const double rk = sampleWrap1(rock, b * 0.25, (el + 30.0) * 2.0);
                const double snow = smoothstep(0.5 + 0.6 * rk + 0.02 * (el - m.ring_deg[static_cast<size_t>(b)]));
                const double mountain = 0.38 + 0.5 * snow;
                const double hz = 0.45 + 0.55 * w;
                L = (1.0 - hz) * mountain + hz * m.haze;
            } else {
                const double e = std::max(el, 0.0);
                L = m.haze + (0.70 - 0.80) * (1.0 - w) * std::sqrt(e / 90.0);
                if (el > 0.3) {
                    const double dist = kCloudBaseM / std::tan(el * kDeg);
                    const double x = dist * std::sin(az) / cloud_tile_m * kTexN;
                    const double y = dist * std::cos(az) / cloud_tile_m * kTexN;
                    const double c = smoothstep(0.5 + 0.35 * static_cast<double>(sampleWrap1(clouds, x, y)));
                    L -= 0.11 * (1.0 - w) * c * std::min(1.0, el / 4.0);
                }
            }
            m.pano.at<float>(r, b) = static_cast<float>(L);
        }
    }

    m.col_dir.resize(static_cast<size_t>(k_.width));
    m.row_dir.resize(static_cast<size_t>(k_.height));
    m.col_t.resize(static_cast<size_t>(k_.width));
    if (threads >= 2) {
        m.split = k_.width / 2;
        m.worker = std::thread([this] {
            Impl& im = *impl_;
            uint64_t seen = 0;
            for (;;) {
                {
                    std::unique_lock<std::mutex> lock(im.mu);
                    im.cv_start.wait(lock, [&] { return im.quit || im.generation != seen; });
                    if (im.quit) return;
                    seen = im.generation;
                }
                renderColumns(im.split, k_.width);
                {
                    std::lock_guard<std::mutex> lock(im.mu);
                    im.done_generation = seen;
                }
                im.cv_done.notify_one();
            }
        });
    }
}

Renderer::~Renderer() {
    if (impl_->worker.joinable()) {
        {
            std::lock_guard<std::mutex> lock(impl_->mu);
            impl_->quit = true;
        }
        impl_->cv_start.notify_one();
        impl_->worker.join();
    }
}

namespace {
// Entry and exit distances of a ray through the grid's bounding box (false: it misses).
bool gridSpan(const Terrain& T, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double& t0,
              double& t1) {
    t0 = 0.0;
    t1 = 1e7;
    const double lo[2] = {T.minEast(), T.minNorth()}, hi[2] = {T.maxEast(), T.maxNorth()};
    for (int a = 0; a < 2; ++a) {
        if (std::abs(d[a]) < 1e-12) {
            if (o[a] < lo[a] || o[a] > hi[a]) return false;
            continue;
        }
        double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
    }
    return t0 <= t1;
}
}  // namespace

bool Renderer::castTerrain(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_start,
                           double& t_hit) const {
    const Terrain& T = terrain_;
    double tmin = 0.0, tmax = 0.0;
    if (!gridSpan(T, o, d, tmin, tmax)) return false;
    const double e0 = T.minEast(), n0 = T.minNorth();
    const double tile_m = T.resolution() * Terrain::kTile;
    const double hmax = T.maxHeight();
    const double dh = std::max(std::hypot(d.x(), d.y()), 0.25);
    const double fine = 0.4 * T.resolution() / dh;
    auto above = [&](double t) {
        const Eigen::Vector3d p = o + t * d;
        return p.z() - T.height(p.x(), p.y());
    };
    double t = std::max(t_start, tmin);
    if (t > tmax) return false;
    if (above(t) <= 0.0) {
        // A coherent start guess that landed under the surface: start from the beginning.
        if (t > tmin) {
            t = tmin;
            if (above(t) <= 0.0) {
                t_hit = t;
                return true;
            }
        } else {
            t_hit = t;
            return true;
        }
    }
    const int te = T.tilesEast(), tn = T.tilesNorth();
    while (t < tmax) {
        const Eigen::Vector3d p = o + t * d;
        if (d.z() >= 0.0 && p.z() > hmax) return false;
        const int ti = std::clamp(static_cast<int>((p.x() - e0) / tile_m), 0, te - 1);
        const int tj = std::clamp(static_cast<int>((p.y() - n0) / tile_m), 0, tn - 1);
        const double top = T.tileMax(ti, tj);
        if (p.z() > top + 1e-3) {
            // Above everything in this tile: jump to where the ray leaves it or sinks to its top.
            double tx = kInf, ty = kInf;
            if (d.x() > 0) tx = (e0 + (ti + 1) * tile_m - o.x()) / d.x();
            else if (d.x() < 0) tx = (e0 + ti * tile_m - o.x()) / d.x();
            if (d.y() > 0) ty = (n0 + (tj + 1) * tile_m - o.y()) / d.y();
            else if (d.y() < 0) ty = (n0 + tj * tile_m - o.y()) / d.y();
            double next = std::min(tx, ty);
            if (d.z() < 0.0) next = std::min(next, t + (p.z() - top) / (-d.z()));
            t = std::max(next, t + 1e-4);
            continue;
        }
        const double step = std::max(fine, 0.004 * t / dh);
        const double t2 = std::min(t + step, tmax);
        if (above(t2) <= 0.0) {
            double a = t, b = t2;
            for (int i = 0; i < 7; ++i) {
                const double mid = 0.5 * (a + b);
                if (above(mid) > 0.0) a = mid;
                else b = mid;
            }
            t_hit = 0.5 * (a + b);
            return true;
        }
        if (t2 >= tmax) break;
        t = t2;
    }
    return false;
}

double Renderer::mountainRingDeg(double az_rad) const {
    return a_.mountain_ring_deg > 0.0 ? impl_->ringAt(az_rad) : 0.0;
}

double Renderer::mountainRingDistanceM() { return kRingDistanceM; }

PixelClass Renderer::classify(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                              double t_start, double& t) const {
    if (castTerrain(o, d, t_start, t)) return kTerrain;
    double t0 = 0.0, t1 = 0.0;
    const double t_exit = gridSpan(terrain_, o, d, t0, t1) ? t1 : 0.0;
    if (d.z() < 0.0) {
        // The plain beyond the grid, continuing at the height of the border where the ray
        // leaves it (so there is no wall at the edge), up to the mountains.
        const Eigen::Vector3d exit = o + t_exit * d;
        const double edge_h = std::min(terrain_.height(exit.x(), exit.y()), exit.z() - 1e-6);
        const double tf = std::max((o.z() - edge_h) / (-d.z()), t_exit);
        if (a_.mountain_ring_deg <= 0.0 || tf * std::hypot(d.x(), d.y()) < kRingDistanceM) {
            t = tf;
            return kTerrain;
        }
    }
    const double el = std::asin(std::clamp(d.z(), -1.0, 1.0)) / kDeg;
    const double az = std::atan2(d.x(), d.y());
    if (a_.mountain_ring_deg > 0.0 && el < impl_->ringAt(az)) return kMountain;
    return kSky;
}

void Renderer::renderColumns(int u0, int u1) {
    Impl& m = *impl_;
    const Terrain& T = terrain_;
    const Eigen::Vector3d o = m.cam.center_enu;
    const int H = k_.height;
    GroundTruth* gt = m.truth;
    const double fov_px = std::max(k_.fx, k_.fy);
    const float noise_sd = static_cast<float>(a_.noise_gray);
    const double scale = 255.0 * a_.exposure * kGain;
    const double knee = a_.highlight_knee_gray, head = 255.0 - knee;
    const uint64_t frame_key = mix64(a_.seed ^ (m.frame * 0x9E3779B97F4A7C15ull));
    const int samples = std::max(1, a_.pixel_samples);
    const Eigen::Vector3d cam_x = m.cam.r_world_cam.col(0), cam_y = m.cam.r_world_cam.col(1);
    // Radiance of the terrain at p seen along d from range t, its texture faded for a footprint
    // of fp metres per pixel (laterally); `inside`: on the DEM grid (gradient and ice known).
    auto shade = [&](const Eigen::Vector3d& p, const Eigen::Vector3d& d, double t, bool inside, double fp) {
        Eigen::Vector2d g = inside ? T.gradient(p.x(), p.y()) : Eigen::Vector2d::Zero();
        double ice = 0.0;
        if (inside) {
            const double x = std::clamp((p.x() - T.minEast()) / T.resolution(), 0.0, T.cols() - 1.001);
            const double y = std::clamp((p.y() - T.minNorth()) / T.resolution(), 0.0, T.rows() - 1.001);
            const int i = static_cast<int>(x), j = static_cast<int>(y);
            const double ax = x - i, ay = y - j;
            const double c00 = m.ice.at<float>(j, i), c01 = m.ice.at<float>(j, i + 1);
            const double c10 = m.ice.at<float>(j + 1, i), c11 = m.ice.at<float>(j + 1, i + 1);
            ice = (1 - ay) * ((1 - ax) * c00 + ax * c01) + ay * ((1 - ax) * c10 + ax * c11);
        }
        // Footprint along the image's vertical: the lateral one over the grazing
        // angle. A layer fades out before its shortest wavelength spans less than
        // two footprints in either direction (it would alias into a pattern whose
        // orientation has nothing to do with the terrain).
        const double graze = std::abs(d.dot(Eigen::Vector3d(-g.x(), -g.y(), 1.0).normalized()));
        const double fpv = fp / std::max(graze, 0.01);
        Eigen::Vector2d gm(0.0, 0.0);
        double cav = 0.0;
        for (const ReliefLayer& L2 : m.layers) {
            if (L2.grad.empty()) continue;
            const double wgt = std::min(std::clamp((L2.lambda_m / fp - 3.0) / 3.0, 0.0, 1.0),
                                        std::clamp((L2.lambda_m / fpv - 2.0) / 2.0, 0.0, 1.0));
            if (wgt <= 0.0) continue;
            const cv::Vec3f s = sampleWrap3(L2.grad, (p.x() + L2.off_e) / L2.texel_m,
                                            (p.y() + L2.off_n) / L2.texel_m);
            gm += wgt * Eigen::Vector2d(s[0], s[1]);
            cav += wgt * static_cast<double>(s[2]);
        }
        double relief = m.micro_scale * (1.0 - 0.75 * ice);
        if (!m.patch.empty())
            relief *= static_cast<double>(
                sampleWrap1(m.patch, p.x() / m.albedo_texel_m, p.y() / m.albedo_texel_m));
        // The overcast sky lights the terrain's own slope; the relief under it shows
        // by its hollows (occluded, darker) and crests, an isotropic cue, while the sun
        // shades the relief's facets (a directional one).
        const Eigen::Vector3d nt = Eigen::Vector3d(-g.x(), -g.y(), 1.0).normalized();
        g += gm * relief;
        const Eigen::Vector3d n = Eigen::Vector3d(-g.x(), -g.y(), 1.0).normalized();
        const double occlusion = std::clamp(1.0 - kCavityGain * relief * cav, 0.5, 1.2);
        const double alb_var = sampleWrap1(m.albedo, p.x() / m.albedo_texel_m, p.y() / m.albedo_texel_m);
        const double albedo = (1.0 - ice) * (0.95 + 0.012 * alb_var) + ice * 0.64;
        const double L = albedo * (m.diffuse * (0.75 + 0.25 * nt.dot(m.sky)) * occlusion +
                                   m.direct * std::max(0.0, n.dot(m.sun)));
        const double f = 1.0 - std::exp(-t / m.fog_m);
        return (1.0 - f) * L + f * m.haze;
    };
    for (int u = u0; u < u1; ++u) {
        double t_prev = 0.0;
        bool terrain_missed = false;
        for (int v = H - 1; v >= 0; --v) {
            const Eigen::Vector3d d = (m.col_dir[static_cast<size_t>(u)] + m.row_dir[static_cast<size_t>(v)]).normalized();
            double t = 0.0;
            PixelClass cls;
            bool inside = false;
            if (terrain_missed && m.coherent_sky) {
                // Above a miss in a column that stands vertical in the world: cannot hit the grid.
                cls = classify(o, d, 1e9, t);
            } else {
                inside = castTerrain(o, d, (m.coherent_sky ? 0.999 : 0.9) * t_prev, t);
                if (inside) {
                    cls = kTerrain;
                    t_prev = t;
                } else {
                    terrain_missed = true;
                    cls = classify(o, d, 1e9, t);
                }
            }
            double L;
            Eigen::Vector3d p = o;
            if (cls == kTerrain) {
                p = o + t * d;
                if (samples == 1) {
                    L = shade(p, d, t, inside, t / fov_px);
                } else {
                    // K x K sub-pixel rays on the tangent plane of the centre hit (the relief's
                    // DEM is smooth at the pixel's scale), each shaded at its own footprint.
                    const Eigen::Vector2d gc = inside ? T.gradient(p.x(), p.y()) : Eigen::Vector2d::Zero();
                    const Eigen::Vector3d nc(-gc.x(), -gc.y(), 1.0);
                    const double pn = (p - o).dot(nc);
                    const double fps = t / fov_px / samples;
                    L = 0.0;
                    for (int j = 0; j < samples; ++j)
                        for (int i = 0; i < samples; ++i) {
                            const double du = (i + 0.5) / samples - 0.5, dv = (j + 0.5) / samples - 0.5;
                            const Eigen::Vector3d ds = (d + cam_x * (du / k_.fx) + cam_y * (dv / k_.fy)).normalized();
                            const double dn = ds.dot(nc);
                            double ts = dn < 0.0 ? pn / dn : t;
                            if (!(ts > 0.5 * t && ts < 2.0 * t)) ts = t;  // grazing: the centre's depth
                            L += shade(o + ts * ds, ds, ts, inside, fps * ts / t);
                        }
                    L /= samples * samples;
                }
            } else {
                L = m.panoAt(std::atan2(d.x(), d.y()), std::asin(std::clamp(d.z(), -1.0, 1.0)) / kDeg);
            }
            // Sensor noise: Irwin-Hall of four 16-bit uniforms from a hash of (frame, pixel).
            const uint64_t hsh = mix64(frame_key + static_cast<uint64_t>(v) * 0x10000ull + static_cast<uint64_t>(u));
            const float nz = (static_cast<float>((hsh & 0xFFFF) + ((hsh >> 16) & 0xFFFF) + ((hsh >> 32) & 0xFFFF) +
                                                 (hsh >> 48)) / 65535.0f - 2.0f) * 1.7320508f;
            double g8 = scale * L + static_cast<double>(noise_sd * nz);
            // The tone curve acts on the sensor's signal, noise included.
            if (knee > 0.0 && g8 > knee) g8 = knee + head * (1.0 - std::exp(-(g8 - knee) / head));
            m.gray->at<uint8_t>(v, u) = static_cast<uint8_t>(std::clamp(std::lround(g8), 0L, 255L));
            if (gt) {
                gt->label.at<uint8_t>(v, u) = cls;
                gt->land_mask.at<uint8_t>(v, u) = cls == kSky ? 0 : 255;
                gt->terrain_mask.at<uint8_t>(v, u) = cls == kTerrain ? 255 : 0;
                if (cls == kTerrain) {
                    gt->world_enu.at<cv::Vec3f>(v, u) = {static_cast<float>(p.x()), static_cast<float>(p.y()),
                                                         static_cast<float>(p.z())};
                    gt->range_m.at<float>(v, u) = static_cast<float>(t);
                    gt->slope_deg.at<float>(v, u) =
                        inside ? static_cast<float>(trueSlopeDeg(T, p, d)) : 0.0f;
                } else {
                    gt->world_enu.at<cv::Vec3f>(v, u) = {kNaN, kNaN, kNaN};
                    gt->range_m.at<float>(v, u) = std::numeric_limits<float>::infinity();
                    gt->slope_deg.at<float>(v, u) = kNaN;
                }
            }
        }
    }
}

void Renderer::render(const CameraPose& cam, uint64_t frame_index, cv::Mat& gray, GroundTruth* truth) {
    Impl& m = *impl_;
    const int W = k_.width, H = k_.height;
    gray.create(H, W, CV_8U);
    if (truth) {
        truth->camera = cam;
        truth->horizon_row.resize(static_cast<size_t>(W));
        truth->label.create(H, W, CV_8U);
        truth->land_mask.create(H, W, CV_8U);
        truth->terrain_mask.create(H, W, CV_8U);
        truth->slope_deg.create(H, W, CV_32F);
        truth->world_enu.create(H, W, CV_32FC3);
        truth->range_m.create(H, W, CV_32F);
    }
    m.cam = cam;
    m.frame = frame_index;
    m.gray = &gray;
    m.truth = truth;
    const Eigen::Matrix3d& R = cam.r_world_cam;
    for (int u = 0; u < W; ++u) m.col_dir[static_cast<size_t>(u)] = R.col(0) * ((u - k_.cx) / k_.fx);
    for (int v = 0; v < H; ++v)
        m.row_dir[static_cast<size_t>(v)] = R.col(1) * ((v - k_.cy) / k_.fy) + R.col(2);
    // Image columns lie in vertical planes when the camera x axis is horizontal (no roll);
    // then nothing above a ray that misses the terrain can hit it.
    m.coherent_sky = std::abs(R(2, 0)) < 1e-9;
    if (m.worker.joinable()) {
        uint64_t gen;
        {
            std::lock_guard<std::mutex> lock(m.mu);
            gen = ++m.generation;
        }
        m.cv_start.notify_one();
        renderColumns(0, m.split);
        std::unique_lock<std::mutex> lock(m.mu);
        m.cv_done.wait(lock, [&] { return m.done_generation == gen; });
    } else {
        renderColumns(0, W);
    }
    if (!truth) return;
    // Sub-pixel sky/land boundary per column by bisection on the continuous row coordinate.
    for (int u = 0; u < W; ++u) {
        int first = H;
        for (int v = 0; v < H; ++v)
            if (truth->label.at<uint8_t>(v, u) != kSky) {
                first = v;
                break;
            }
        if (first == 0 || first == H) {
            truth->horizon_row[static_cast<size_t>(u)] = static_cast<float>(first);
            continue;
        }
        double a = first - 1, b = first;  // a: sky, b: land
        for (int i = 0; i < 12; ++i) {
            const double mid = 0.5 * (a + b);
            double t = 0.0;
            if (classify(cam.center_enu, pixelRay(k_, cam, u, mid), 0.0, t) == kSky) a = mid;
            else b = mid;
        }
        truth->horizon_row[static_cast<size_t>(u)] = static_cast<float>(0.5 * (a + b));
    }
}

}  // namespace snomote::sim
