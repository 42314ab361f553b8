#include "camera_source.h"

#include "snomote/capture/image_folder_camera.h"
#include "snomote/capture/mjpeg_stream.h"
#include "snomote/v4l2/v4l2_camera.h"

namespace snomote::daemon {

bool openCamera(const core::Config& cfg, core::Clock& clock, std::unique_ptr<hal::Camera>& camera,
                std::string& error) {
    camera.reset();
    const cv::Size size(static_cast<int>(cfg.slam.camera_width_px),
                        static_cast<int>(cfg.slam.camera_height_px));
    const std::string& source = cfg.camera.source;
    const std::string where = cfg.source_path + ": camera.source = \"" + source + "\": ";
    if (source == "none") return true;
    if (source == "sim") {
        error = where + "needs [sim] enabled = true";
        return false;
    }
    std::string why;
    if (source == "v4l2") {
        v4l2::V4l2Options o;
        o.device = cfg.camera.device;
        o.size = size;
        o.rate_hz = cfg.camera.rate_hz;
        o.mjpeg = cfg.camera.v4l2_mjpeg;
        o.exposure_100us = static_cast<int>(cfg.camera.exposure_100us);
        camera = v4l2::V4l2Camera::open(o, clock, why);
    } else if (source == "mjpeg") {
        capture::MjpegHttpOptions o;
        o.url = cfg.camera.url;
        o.size = size;
        camera = capture::MjpegHttpCamera::open(o, clock, why);
    } else if (source == "folder") {
        capture::ImageFolderOptions o;
        o.dir = cfg.camera.folder;
        o.size = size;
        o.rate_hz = cfg.camera.rate_hz;
        camera = capture::ImageFolderCamera::open(o, clock, why);
    } else {
        why = "unknown source";
    }
    if (!camera) {
        error = where + why;
        return false;
    }
    return true;
}

}  // namespace snomote::daemon
