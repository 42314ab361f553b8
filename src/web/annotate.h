#pragma once
// Annotated frames for the page and the stream (server threads only).

#include <opencv2/core/mat.hpp>

#include "snomote/web/snapshot.h"

namespace snomote::web {

// Draws the frame of `s.vision` in colour with what the stages made of it: the slope map as
// translucent cells (green level to red steep, opacity from the confidence), the horizon line
// (yellow), the chosen arc (green), and a strip of the DAMN votes per candidate yaw rate at
// the bottom (left turns on the left) with the chosen one marked. Returns false, leaving
// `bgr` untouched, when the snapshot has no frame.
bool annotateFrame(const Snapshot& s, cv::Mat& bgr);

// A card saying there is no camera frame (yet), with the mission state: what the stream
// shows until frames arrive.
void drawNoCamera(const Snapshot& s, int width, int height, cv::Mat& bgr);

}  // namespace snomote::web
