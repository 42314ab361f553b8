#pragma once
// The bucketing rule shared by FeatureExtractor and CornerExtractor: keep the strongest few
// points of every grid cell first, so texture-poor parts of the image still give the filter
// measurements, then the strongest of the rest.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <opencv2/core/types.hpp>

namespace snomote::features::detail {

// `order` lists point indices strongest first; point_at(i) is point i's pixel. Appends the kept
// indices to `kept` (cleared first) in the order they were chosen. `per_cell` has cols * rows
// entries and `taken` at least as many as the largest index + 1; both are overwritten. No
// allocation when `kept` has capacity for `cap`.
template <class Order, class PointAt>
void bucketStrongest(const Order& order, PointAt point_at, cv::Size size, int cols, int rows,
                     size_t cap, std::vector<int>& per_cell, std::vector<uint8_t>& taken,
                     std::vector<int>& kept) {
    kept.clear();
    std::fill(per_cell.begin(), per_cell.end(), 0);
    std::fill(taken.begin(), taken.end(), 0);
    const int cells = cols * rows;
    const int per_cell_cap = std::max(1, static_cast<int>(cap) / cells);
    for (int pass = 0; pass < 2 && kept.size() < cap; ++pass) {
        for (int i : order) {
            if (kept.size() >= cap) break;
            const size_t ui = static_cast<size_t>(i);
            if (taken[ui]) continue;
            const cv::Point2f p = point_at(i);
            const int cx = std::clamp(
                static_cast<int>(p.x * static_cast<float>(cols) / static_cast<float>(size.width)),
                0, cols - 1);
            const int cy = std::clamp(
                static_cast<int>(p.y * static_cast<float>(rows) / static_cast<float>(size.height)),
                0, rows - 1);
            int& n = per_cell[static_cast<size_t>(cy * cols + cx)];
            if (pass == 0 && n >= per_cell_cap) continue;
            ++n;
            kept.push_back(i);
            taken[ui] = 1;
        }
    }
}

}  // namespace snomote::features::detail
