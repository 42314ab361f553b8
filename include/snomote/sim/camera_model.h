#pragma once
// Poses and the pinhole camera of the simulated rover.
//
// Frames: the world is ENU (x east, y north, z up, metres, origin at the base camp). The body
// frame is x forward, y left, z up. The camera frame is OpenCV's: x right, y down, z along the
// optical axis. Pixel (u, v) is centred on integer coordinates (OpenCV convention).

#include <cstdint>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace snomote::core {
struct Config;
}

namespace snomote::sim {

struct CameraIntrinsics {
    int width = 640;
    int height = 480;
    double fx = 560.0, fy = 560.0;
    double cx = 319.5, cy = 239.5;
    static CameraIntrinsics fromConfig(const core::Config& cfg);
};

// Where the camera sits on the chassis.
struct CameraMount {
    double height_m = 0.45;   // above the ground contact point under the chassis centre
    double forward_m = 0.2;   // ahead of the chassis centre
    double tilt_deg = 8.0;    // optical axis below the chassis' forward axis
    static CameraMount fromConfig(const core::Config& cfg);
};

// Pose of the chassis: position of the ground contact under its centre, orientation body->ENU.
struct Pose {
    int64_t time_ns = 0;
    Eigen::Vector3d position_enu = Eigen::Vector3d::Zero();
    Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
    // ZYX Euler angles of `orientation`: yaw counter-clockwise from east, pitch positive nose
    // down (rotation about body y, which points left), roll positive right side down.
    double roll_rad = 0.0, pitch_rad = 0.0, yaw_rad = 0.0;
    // Heading clockwise from north, degrees, [0, 360).
    double headingDeg() const;
};

// The camera in the world: rotation camera->ENU and optical centre.
struct CameraPose {
    Eigen::Matrix3d r_world_cam = Eigen::Matrix3d::Identity();
    Eigen::Vector3d center_enu = Eigen::Vector3d::Zero();
};

// Builds the orientation from ZYX Euler angles (and fills the angle fields).
Pose makePose(int64_t time_ns, const Eigen::Vector3d& position_enu, double roll_rad,
              double pitch_rad, double yaw_rad);
CameraPose cameraPose(const Pose& body, const CameraMount& mount);
// Projects an ENU point; returns false when it is behind the camera.
bool project(const CameraIntrinsics& k, const CameraPose& cam, const Eigen::Vector3d& p_enu,
             Eigen::Vector2d& pixel);
// Unit ray direction (ENU) through pixel (u, v).
Eigen::Vector3d pixelRay(const CameraIntrinsics& k, const CameraPose& cam, double u, double v);

}  // namespace snomote::sim
