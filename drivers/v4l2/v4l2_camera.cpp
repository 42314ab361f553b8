#include "snomote/v4l2/v4l2_camera.h"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "snomote/core/clock.h"
#include "snomote/core/log.h"

namespace snomote::v4l2 {

namespace {

int xioctl(int fd, unsigned long request, void* arg) {
    int r = 0;
    do {
        r = ::ioctl(fd, request, arg);
    } while (r == -1 && errno == EINTR);
    return r;
}

std::string errnoText(const char* what) {
    return std::string(what) + ": " + std::strerror(errno);
}

}  // namespace

std::unique_ptr<V4l2Camera> V4l2Camera::open(const V4l2Options& options, core::Clock& clock,
                                             std::string& error) {
    if (options.device.empty() || options.size.width < 1 || options.size.height < 1 ||
        !(options.rate_hz > 0.0) || options.buffers < 2 || options.buffers > 32 ||
        options.exposure_100us < 0 || !(options.reopen_min_s > 0.0) ||
        options.reopen_max_s < options.reopen_min_s) {
        error = "bad V4L2 camera options";
        return nullptr;
    }
    return std::unique_ptr<V4l2Camera>(new V4l2Camera(options, clock));
}

V4l2Camera::V4l2Camera(const V4l2Options& options, core::Clock& clock)
    : options_(options), clock_(clock), backoff_s_(options.reopen_min_s) {
    buffers_.reserve(static_cast<size_t>(options.buffers));
}

V4l2Camera::~V4l2Camera() {
    closeDevice(0, "");
}

void V4l2Camera::closeDevice(int64_t now_ns, const std::string& why) {
    if (fd_ >= 0) {
        v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        xioctl(fd_, VIDIOC_STREAMOFF, &type);
    }
    for (Buffer& b : buffers_)
        if (b.start != nullptr && b.start != MAP_FAILED) ::munmap(b.start, b.length);
    buffers_.clear();
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
    if (why.empty()) return;
    last_error_ = why;
    next_attempt_ns_ = now_ns + static_cast<int64_t>(backoff_s_ * 1e9);
    SNOMOTE_LOG_EVERY(10.0, Warning, "capture", "%s: %s; retrying in %.1f s",
                      options_.device.c_str(), why.c_str(), backoff_s_);
    backoff_s_ = std::min(2.0 * backoff_s_, options_.reopen_max_s);
}

bool V4l2Camera::tryOpen() {
    ++attempts_;
    const int64_t now = clock_.nowNs();
    fd_ = ::open(options_.device.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd_ < 0) {
        closeDevice(now, errnoText("open"));
        return false;
    }
    v4l2_capability cap{};
    if (xioctl(fd_, VIDIOC_QUERYCAP, &cap) != 0 || !(cap.capabilities & V4L2_CAP_VIDEO_CAPTURE) ||
        !(cap.capabilities & V4L2_CAP_STREAMING)) {
        closeDevice(now, "not a streaming capture device");
        return false;
    }
    v4l2_format fmt{};
    fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    fmt.fmt.pix.width = static_cast<uint32_t>(options_.size.width);
    fmt.fmt.pix.height = static_cast<uint32_t>(options_.size.height);
    fmt.fmt.pix.pixelformat = options_.mjpeg ? V4L2_PIX_FMT_MJPEG : V4L2_PIX_FMT_YUYV;
    fmt.fmt.pix.field = V4L2_FIELD_NONE;
    if (xioctl(fd_, VIDIOC_S_FMT, &fmt) != 0) {
        closeDevice(now, errnoText("VIDIOC_S_FMT"));
        return false;
    }
    pixfmt_ = fmt.fmt.pix.pixelformat;
    if (pixfmt_ != V4L2_PIX_FMT_MJPEG && pixfmt_ != V4L2_PIX_FMT_YUYV) {
        closeDevice(now, "device offers neither YUYV nor MJPEG");
        return false;
    }
    native_ = cv::Size(static_cast<int>(fmt.fmt.pix.width), static_cast<int>(fmt.fmt.pix.height));
    native_gray_.create(native_, CV_8UC1);
    // Frame rate and exposure are requests: devices that lack them keep their defaults.
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    parm.parm.capture.timeperframe.numerator = 1000;
    parm.parm.capture.timeperframe.denominator =
        static_cast<uint32_t>(std::lround(options_.rate_hz * 1000.0));
    if (xioctl(fd_, VIDIOC_S_PARM, &parm) != 0)
        SNOMOTE_WARN("capture", "%s: frame rate not settable", options_.device.c_str());
    if (options_.exposure_100us > 0) {
        v4l2_control ctrl{V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL};
        v4l2_control abs{V4L2_CID_EXPOSURE_ABSOLUTE, options_.exposure_100us};
        if (xioctl(fd_, VIDIOC_S_CTRL, &ctrl) != 0 || xioctl(fd_, VIDIOC_S_CTRL, &abs) != 0)
            SNOMOTE_WARN("capture", "%s: fixed exposure not supported", options_.device.c_str());
    }
    v4l2_requestbuffers req{};
    req.count = static_cast<uint32_t>(options_.buffers);
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    if (xioctl(fd_, VIDIOC_REQBUFS, &req) != 0 || req.count < 2) {
        closeDevice(now, "cannot get mmap buffers");
        return false;
    }
    for (uint32_t i = 0; i < req.count && i < static_cast<uint32_t>(options_.buffers); ++i) {
        v4l2_buffer buf{};
        buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        buf.memory = V4L2_MEMORY_MMAP;
        buf.index = i;
        if (xioctl(fd_, VIDIOC_QUERYBUF, &buf) != 0) {
            closeDevice(now, errnoText("VIDIOC_QUERYBUF"));
            return false;
        }
        Buffer b;
        b.length = buf.length;
        b.start =
            ::mmap(nullptr, buf.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, buf.m.offset);
        buffers_.push_back(b);
        if (b.start == MAP_FAILED || xioctl(fd_, VIDIOC_QBUF, &buf) != 0) {
            closeDevice(now, errnoText("mmap/VIDIOC_QBUF"));
            return false;
        }
    }
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(fd_, VIDIOC_STREAMON, &type) != 0) {
        closeDevice(now, errnoText("VIDIOC_STREAMON"));
        return false;
    }
    last_sequence_ = -1;
    SNOMOTE_INFO("capture", "%s: streaming %dx%d %s, %zu buffers", options_.device.c_str(),
                 native_.width, native_.height, pixfmt_ == V4L2_PIX_FMT_MJPEG ? "MJPEG" : "YUYV",
                 buffers_.size());
    return true;
}

bool V4l2Camera::grab(cv::Mat& gray, int64_t& capture_time_ns) {
    if (gray.type() != CV_8UC1 || gray.size() != options_.size) return false;
    if (fd_ < 0) {
        if (clock_.nowNs() < next_attempt_ns_ || !tryOpen()) return false;
    }
    // Dequeue every filled buffer; keep the newest, give the others back.
    v4l2_buffer newest{};
    bool have = false;
    uint64_t skipped = 0;
    for (;;) {
        v4l2_buffer buf{};
        buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        buf.memory = V4L2_MEMORY_MMAP;
        if (xioctl(fd_, VIDIOC_DQBUF, &buf) != 0) {
            if (errno == EAGAIN) break;
            closeDevice(clock_.nowNs(), errnoText("VIDIOC_DQBUF"));  // unplugged: ENODEV
            return false;
        }
        if (have) {
            ++skipped;
            xioctl(fd_, VIDIOC_QBUF, &newest);
        }
        newest = buf;
        have = true;
    }
    if (!have) return false;
    // Frames lost in the driver show as gaps in its sequence numbers; those include the ones
    // skipped above. Drivers that do not number frames leave only the skipped count.
    uint64_t gap = 0;
    if (last_sequence_ >= 0 && static_cast<int64_t>(newest.sequence) > last_sequence_ + 1)
        gap = static_cast<uint64_t>(static_cast<int64_t>(newest.sequence) - last_sequence_ - 1);
    dropped_ += std::max(gap, skipped);
    last_sequence_ = newest.sequence;
    if (newest.index >= buffers_.size() || newest.bytesused > buffers_[newest.index].length) {
        closeDevice(clock_.nowNs(), "driver returned an invalid buffer");
        return false;
    }
    const Buffer& b = buffers_[newest.index];
    bool ok = true;
    if (pixfmt_ == V4L2_PIX_FMT_YUYV) {
        const cv::Mat yuyv(native_, CV_8UC2, b.start);
        cv::extractChannel(yuyv, native_gray_, 0);  // Y of Y0 U Y1 V
    } else {
        const cv::Mat bytes(1, static_cast<int>(newest.bytesused), CV_8UC1, b.start);
        cv::Mat decoded = cv::imdecode(bytes, cv::IMREAD_GRAYSCALE);
        ok = !decoded.empty() && decoded.size() == native_;
        if (ok) decoded.copyTo(native_gray_);
    }
    if (newest.flags & V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC)
        capture_time_ns = static_cast<int64_t>(newest.timestamp.tv_sec) * 1'000'000'000 +
                          static_cast<int64_t>(newest.timestamp.tv_usec) * 1000;
    else
        capture_time_ns = clock_.nowNs();
    xioctl(fd_, VIDIOC_QBUF, &newest);
    if (!ok) {
        ++corrupt_;
        ++dropped_;
        return false;
    }
    if (native_ == options_.size)
        native_gray_.copyTo(gray);
    else
        cv::resize(native_gray_, gray, options_.size, 0.0, 0.0, cv::INTER_AREA);
    backoff_s_ = options_.reopen_min_s;
    return true;
}

}  // namespace snomote::v4l2
