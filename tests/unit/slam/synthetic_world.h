#pragma once
// A synthetic glacier for the localizer's tests: point landmarks on the ground plane z = 0
// (plus distant mountain points), each with its own binary descriptor, seen by a pinhole
// camera from a known rover pose.

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "snomote/slam/camera_model.h"
#include "snomote/slam/types.h"

namespace snomote::slam::test {

struct SyntheticWorld {
    std::vector<Eigen::Vector3d> points;
    std::vector<Descriptor> descriptors;
    std::mt19937_64 rng;

    SyntheticWorld(uint64_t seed, double x0, double x1, double y0, double y1, double per_m2,
                   int mountains)
        : rng(seed) {
        std::uniform_real_distribution<double> ux(x0, x1), uy(y0, y1), ub(0.0, 255.0);
        const int n = static_cast<int>((x1 - x0) * (y1 - y0) * per_m2);
        for (int i = 0; i < n; ++i) add(Eigen::Vector3d(ux(rng), uy(rng), 0.0));
        std::uniform_real_distribution<double> az(-M_PI, M_PI), el(0.02, 0.12);
        for (int i = 0; i < mountains; ++i) {
            const double a = az(rng), e = el(rng);
            add(3000.0 * Eigen::Vector3d(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a),
                                         std::sin(e)));
        }
    }

    void add(const Eigen::Vector3d& p) {
        points.push_back(p);
        Descriptor d;
        std::uniform_int_distribution<int> byte(0, 255);
        for (auto& b : d) b = static_cast<uint8_t>(byte(rng));
        descriptors.push_back(d);
    }

    // Features of the frame seen from `pose`: the first `cap` visible landmarks (by index, so
    // tracks persist) within max_range_m, with Gaussian pixel noise and a few flipped
    // descriptor bits. Returns how many were written to out.
    size_t observe(const CameraModel& cam, const Pose& pose, double noise_px, double max_range_m,
                   size_t cap, std::vector<Observation>& out) {
        out.clear();
        std::normal_distribution<double> noise(0.0, noise_px);
        std::uniform_int_distribution<int> bit(0, 255), flips(0, 3);
        const Eigen::Matrix3d r_wb = pose.orientation.toRotationMatrix();
        const Eigen::Matrix3d r_cw = (r_wb * cam.r_body_cam).transpose();
        const Eigen::Vector3d x_c = pose.position_m + r_wb * cam.t_body_m;
        for (size_t i = 0; i < points.size() && out.size() < cap; ++i) {
            const bool far = points[i].norm() > 1000.0;
            const Eigen::Vector3d p_cam = r_cw * (points[i] - x_c);
            if (!far && p_cam.norm() > max_range_m) continue;
            Eigen::Vector2d uv;
            if (!cam.project(p_cam, uv)) continue;
            uv += Eigen::Vector2d(noise(rng), noise(rng));
            if (!cam.inImage(uv)) continue;
            Observation o;
            o.u_px = static_cast<float>(uv.x());
            o.v_px = static_cast<float>(uv.y());
            o.descriptor = descriptors[i];
            o.track_id = static_cast<uint32_t>(i + 1);  // a perfect tracker (associate_by_track)
            for (int f = flips(rng); f > 0; --f) {
                const int b = bit(rng);
                o.descriptor[static_cast<size_t>(b / 8)] ^= static_cast<uint8_t>(1u << (b % 8));
            }
            out.push_back(o);
        }
        return out.size();
    }
};

}  // namespace snomote::slam::test
