// snomote-bench horizon: ground segmentation accuracy and time per frame of the horizon line
// (HL, thesis 3.1.4) and the baselines AHT, AHT-S and RG (3.1.1-3.1.2) against labelled masks.
//
// A dataset is a folder with images/NAME.{jpg,png} and masks/land/NAME.png (white = ground).
// Default: every such folder under the default roots (the shipped real sets in
// ../shared/data/horizon/); --data-root DIR adds a root, --images/--masks name one dataset.
// The algorithms see only the gray image and the flat-ground horizon of a level camera (these
// sets carry no pose), with the parameters of the built-in config defaults: nothing is derived
// from the labels or tuned per dataset.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "bench.h"
#include "json.h"
#include "snomote/core/config.h"
#include "snomote/vision/baselines.h"
#include "snomote/vision/horizon.h"

namespace snomote::bench {
namespace {

namespace fs = std::filesystem;

struct Dataset {
    std::string name;
    fs::path images;
    fs::path masks;
};

struct Frame {
    fs::path image;
    fs::path mask;
};

const char* const kMethods[] = {"HL", "AHT", "AHT-S", "RG"};

bool isDataset(const fs::path& dir) {
    std::error_code ec;
    return fs::is_directory(dir / "images", ec) && fs::is_directory(dir / "masks" / "land", ec);
}

// Every dataset folder directly under `root` (or `root` itself).
void scanRoot(const fs::path& root, std::vector<Dataset>& out) {
    std::error_code ec;
    if (isDataset(root)) {
        out.push_back({root.filename().string(), root / "images", root / "masks" / "land"});
        return;
    }
    std::vector<fs::path> dirs;
    for (const auto& e : fs::directory_iterator(root, ec))
        if (e.is_directory(ec) && isDataset(e.path())) dirs.push_back(e.path());
    std::sort(dirs.begin(), dirs.end());
    for (const auto& d : dirs) out.push_back({d.filename().string(), d / "images", d / "masks" / "land"});
}

// Images with a mask of the same stem, sorted by name.
std::vector<Frame> listFrames(const Dataset& ds, int& missing) {
    std::vector<Frame> frames;
    std::error_code ec;
    missing = 0;
    for (const auto& e : fs::directory_iterator(ds.images, ec)) {
        const std::string ext = e.path().extension().string();
        if (ext != ".jpg" && ext != ".jpeg" && ext != ".png" && ext != ".JPG" && ext != ".PNG")
            continue;
        const fs::path mask = ds.masks / (e.path().stem().string() + ".png");
        if (!fs::exists(mask, ec)) {
            ++missing;
            continue;
        }
        frames.push_back({e.path(), mask});
    }
    std::sort(frames.begin(), frames.end(),
              [](const Frame& a, const Frame& b) { return a.image < b.image; });
    return frames;
}

double errorPct(const cv::Mat& pred, const cv::Mat& truth) {
    cv::Mat diff;
    cv::compare(pred, truth, diff, cv::CMP_NE);
    return 100.0 * cv::countNonZero(diff) / static_cast<double>(truth.total());
}

struct MethodStats {
    std::vector<double> errors;
    double seconds = 0.0;
    int fallbacks = 0;
};

// The segmenters for one frame size, rebuilt when the size changes.
struct Segmenters {
    cv::Size size;
    std::unique_ptr<vision::HorizonDetector> hl;
    std::unique_ptr<vision::GroundBaselines> base;
};

bool parseMethods(const std::string& list, std::vector<std::string>& out) {
    std::stringstream ss(list);
    std::string m;
    while (std::getline(ss, m, ',')) {
        if (std::find_if(std::begin(kMethods), std::end(kMethods),
                         [&](const char* k) { return m == k; }) == std::end(kMethods)) {
            std::fprintf(stderr, "horizon: unknown method '%s' (HL, AHT, AHT-S, RG)\n", m.c_str());
            return false;
        }
        out.push_back(m);
    }
    return !out.empty();
}

void writeOverlay(const fs::path& dir, const fs::path& name, const cv::Mat& gray,
                  const cv::Mat& pred, const cv::Mat& truth) {
    // Gray image; red tint = predicted ground but sky, blue tint = missed ground.
    cv::Mat bgr;
    cv::cvtColor(gray, bgr, cv::COLOR_GRAY2BGR);
    for (int y = 0; y < gray.rows; ++y) {
        for (int x = 0; x < gray.cols; ++x) {
            const bool p = pred.at<uint8_t>(y, x) != 0;
            const bool t = truth.at<uint8_t>(y, x) != 0;
            if (p == t) continue;
            cv::Vec3b& c = bgr.at<cv::Vec3b>(y, x);
            c = p ? cv::Vec3b(c[0] / 2, c[1] / 2, 255) : cv::Vec3b(255, c[1] / 2, c[2] / 2);
        }
    }
    cv::imwrite((dir / (name.stem().string() + ".png")).string(), bgr);
}

int runDataset(const Dataset& ds, const std::vector<std::string>& methods, int limit,
               cv::Size force_size, const std::string& dump_dir, const core::Config& cfg,
               bool per_frame) {
    int missing = 0;
    std::vector<Frame> frames = listFrames(ds, missing);
    if (frames.empty()) {
        std::fprintf(stderr, "horizon: %s: no image with a mask in %s\n", ds.name.c_str(),
                     ds.images.string().c_str());
        return 1;
    }
    if (limit > 0 && static_cast<int>(frames.size()) > limit) frames.resize(static_cast<size_t>(limit));
    std::fprintf(stderr, "horizon: %s: %zu frames%s\n", ds.name.c_str(), frames.size(),
                 missing ? " (some images without mask skipped)" : "");
    const vision::HorizonParams hp = vision::horizonParamsFromConfig(cfg);
    const vision::BaselineParams bp = vision::baselineParamsFromConfig(cfg);
    std::map<std::string, MethodStats> stats;
    Segmenters seg;
    int unreadable = 0;
    cv::Mat color, gray, truth_raw, truth;
    for (const Frame& f : frames) {
        color = cv::imread(f.image.string(), cv::IMREAD_COLOR);
        truth_raw = cv::imread(f.mask.string(), cv::IMREAD_GRAYSCALE);
        if (color.empty() || truth_raw.empty()) {
            ++unreadable;
            continue;
        }
        cv::cvtColor(color, gray, cv::COLOR_BGR2GRAY);
        if (force_size.area() > 0 && gray.size() != force_size)
            cv::resize(gray, gray, force_size, 0, 0, cv::INTER_AREA);
        if (truth_raw.size() != gray.size())
            cv::resize(truth_raw, truth_raw, gray.size(), 0, 0, cv::INTER_NEAREST);
        cv::threshold(truth_raw, truth, 127, 255, cv::THRESH_BINARY);
        if (seg.size != gray.size()) {
            seg.size = gray.size();
            seg.hl = std::make_unique<vision::HorizonDetector>(hp, seg.size);
            seg.base = std::make_unique<vision::GroundBaselines>(bp, seg.size);
        }
        // No pose in these sets: the prediction is a level camera, horizon through the centre.
        const double f_px = gray.cols;
        const vision::HorizonLine predicted = vision::predictHorizonFlatGround(
            0.0, 0.0, f_px, f_px, 0.5 * (gray.cols - 1), 0.5 * (gray.rows - 1));
        for (const std::string& m : methods) {
            const auto t0 = std::chrono::steady_clock::now();
            const cv::Mat* pred = nullptr;
            if (m == "HL") {
                seg.hl->detect(gray, predicted);
                pred = &seg.hl->result().ground_mask;
            } else if (m == "AHT") {
                seg.base->aht(gray);
                pred = &seg.base->mask();
            } else if (m == "AHT-S") {
                seg.base->ahtSeed(gray);
                pred = &seg.base->mask();
            } else {
                seg.base->regionGrow(gray);
                pred = &seg.base->mask();
            }
            const auto t1 = std::chrono::steady_clock::now();
            MethodStats& s = stats[m];
            s.seconds += std::chrono::duration<double>(t1 - t0).count();
            s.errors.push_back(errorPct(*pred, truth));
            if (m == "HL" && seg.hl->result().fallback) ++s.fallbacks;
            if (per_frame)
                std::fprintf(stderr, "frame %s %s %.2f\n", f.image.filename().string().c_str(),
                             m.c_str(), s.errors.back());
            if (!dump_dir.empty() && m == "HL") writeOverlay(dump_dir, f.image.filename(), gray, *pred, truth);
        }
    }
    for (const std::string& m : methods) {
        const MethodStats& s = stats[m];
        const auto n = static_cast<int64_t>(s.errors.size());
        JsonLine line("horizon");
        line.add("dataset", ds.name)
            .add("method", m)
            .add("frames", n)
            .add("median_error_pct", median(s.errors))
            .add("q1_error_pct", percentile(s.errors, 25))
            .add("q3_error_pct", percentile(s.errors, 75))
            .add("max_error_pct", percentile(s.errors, 100))
            .add("ms_per_frame", n ? 1e3 * s.seconds / static_cast<double>(n) : 0.0)
            .add("width", seg.size.width)
            .add("height", seg.size.height)
            .add("unreadable", unreadable);
        if (m == "HL") line.add("fallbacks", s.fallbacks);
        line.print();
    }
    return 0;
}

}  // namespace

int benchHorizon(const Args& args) {
    std::string images, masks, method_list, dump_dir;
    double limit = 0.0, width = 0.0, height = 0.0, threads = -1.0;
    if (!optionString(args, "--images", "", images) || !optionString(args, "--masks", "", masks) ||
        !optionString(args, "--methods", "HL,AHT,AHT-S,RG", method_list) ||
        !optionString(args, "--dump", "", dump_dir) ||
        !optionDouble(args, "--limit", 0.0, limit) || !optionDouble(args, "--width", 0.0, width) ||
        !optionDouble(args, "--height", 0.0, height) || !optionDouble(args, "--threads", -1.0, threads))
        return 2;
    // OpenCV's worker threads run outside detect()'s call stack, so callgrind's
    // --toggle-collect misses their instructions: count with --threads 1.
    if (threads >= 0.0) cv::setNumThreads(static_cast<int>(threads));
    std::vector<std::string> methods;
    if (!parseMethods(method_list, methods)) return 2;
    if ((width > 0.0) != (height > 0.0) || width < 0.0 || height < 0.0) {
        std::fprintf(stderr, "horizon: give both --width and --height\n");
        return 2;
    }
    std::vector<Dataset> datasets;
    if (!images.empty() || !masks.empty()) {
        if (images.empty() || masks.empty()) {
            std::fprintf(stderr, "horizon: --images and --masks go together\n");
            return 2;
        }
        fs::path dir(images);
        std::string name = dir.parent_path().filename().string();
        if (name.empty()) name = dir.filename().string();
        datasets.push_back({name, images, masks});
    } else {
        std::vector<std::string> roots;
        for (size_t i = 0; i + 1 < args.size(); ++i)
            if (args[i] == "--data-root") roots.push_back(args[i + 1]);
        // The shipped real sets; simulator scenario roots are added here when they land.
        if (roots.empty()) roots.push_back(std::string(SNOMOTE_SHARED_DATA_DIR) + "/horizon");
        for (const std::string& r : roots) scanRoot(r, datasets);
    }
    if (datasets.empty()) {
        std::fprintf(stderr, "horizon: no dataset found (need images/ and masks/land/)\n");
        return 1;
    }
    if (!dump_dir.empty()) fs::create_directories(dump_dir);
    const cv::Size force(static_cast<int>(width), static_cast<int>(height));
    // --set section.key=value overrides a config default, for exploring parameters; the
    // figures of record use the defaults.
    core::Config cfg;
    std::map<std::string, std::string> by_section;
    for (size_t i = 0; i + 1 < args.size(); ++i) {
        if (args[i] != "--set") continue;
        const std::string& kv = args[i + 1];
        const size_t dot = kv.find('.');
        const size_t eq = kv.find('=');
        if (dot == std::string::npos || eq == std::string::npos || dot > eq) {
            std::fprintf(stderr, "horizon: --set wants section.key=value, got '%s'\n", kv.c_str());
            return 2;
        }
        by_section[kv.substr(0, dot)] += kv.substr(dot + 1) + "\n";
    }
    std::string overrides;
    for (const auto& [section, lines] : by_section) overrides += "[" + section + "]\n" + lines;
    if (!overrides.empty()) {
        core::ConfigError err;
        if (!core::parseConfig(overrides, "--set", cfg, err)) {
            std::fprintf(stderr, "horizon: %s\n", err.message.c_str());
            return 2;
        }
        std::fprintf(stderr, "horizon: overrides:\n%s", overrides.c_str());
    }
    const bool per_frame = hasFlag(args, "--per-frame");
    int rc = 0;
    for (const Dataset& ds : datasets)
        rc |= runDataset(ds, methods, static_cast<int>(limit), force, dump_dir, cfg, per_frame);
    return rc;
}

}  // namespace snomote::bench
