#include "snomote/capture/image_folder_camera.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "snomote/core/clock.h"
#include "snomote/core/log.h"

namespace snomote::capture {

namespace fs = std::filesystem;

std::unique_ptr<ImageFolderCamera> ImageFolderCamera::open(const ImageFolderOptions& options,
                                                           core::Clock& clock, std::string& error) {
    if (!(options.rate_hz > 0.0 && options.rate_hz <= 1000.0)) {
        error = "replay rate must be in (0, 1000] Hz";
        return nullptr;
    }
    if (options.size.width < 1 || options.size.height < 1) {
        error = "replay frame size must be positive";
        return nullptr;
    }
    std::error_code ec;
    if (!fs::is_directory(options.dir, ec)) {
        error = options.dir + ": not a directory";
        return nullptr;
    }
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(options.dir, ec)) {
        std::string ext = e.path().extension().string();
        std::transform(ext.begin(), ext.end(), ext.begin(),
                       [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
        if (e.is_regular_file(ec) && (ext == ".jpg" || ext == ".jpeg" || ext == ".png"))
            files.push_back(e.path().string());
    }
    if (files.empty()) {
        error = options.dir + ": no .jpg, .jpeg or .png image";
        return nullptr;
    }
    std::sort(files.begin(), files.end());
    return std::unique_ptr<ImageFolderCamera>(
        new ImageFolderCamera(options, clock, std::move(files)));
}

ImageFolderCamera::ImageFolderCamera(const ImageFolderOptions& options, core::Clock& clock,
                                     std::vector<std::string> files)
    : options_(options),
      clock_(clock),
      files_(std::move(files)),
      period_ns_(std::max<int64_t>(1, std::llround(1e9 / options.rate_hz))) {}

bool ImageFolderCamera::grab(cv::Mat& gray, int64_t& capture_time_ns) {
    if (finished_ || gray.type() != CV_8UC1 || gray.size() != options_.size) return false;
    const int64_t now = clock_.nowNs();
    if (!started_) {
        started_ = true;
        start_ns_ = now;
    }
    const int64_t index = (now - start_ns_) / period_ns_;
    if (index == last_index_) return false;
    const auto n = static_cast<int64_t>(files_.size());
    if (!options_.loop && index >= n) {
        // Frames that fell due after the last delivered one and before the end were missed.
        if (last_index_ + 1 < n) dropped_ += static_cast<uint64_t>(n - last_index_ - 1);
        finished_ = true;
        return false;
    }
    if (last_index_ >= 0 && index > last_index_ + 1)
        dropped_ += static_cast<uint64_t>(index - last_index_ - 1);
    last_index_ = index;
    const std::string& file = files_[static_cast<size_t>(index % n)];
    decoded_ = cv::imread(file, cv::IMREAD_GRAYSCALE);
    if (decoded_.empty()) {
        ++corrupt_;
        ++dropped_;
        SNOMOTE_LOG_EVERY(10.0, Warning, "capture", "replay: cannot decode %s, skipped",
                          file.c_str());
        return false;
    }
    if (decoded_.size() == options_.size)
        decoded_.copyTo(gray);
    else
        cv::resize(decoded_, gray, options_.size, 0.0, 0.0, cv::INTER_AREA);
    capture_time_ns = start_ns_ + index * period_ns_;
    ++delivered_;
    return true;
}

}  // namespace snomote::capture
