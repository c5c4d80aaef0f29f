// The cumulative error plot of an evaluation: for each query group ("all",
// then each condition) the percentage of its queries whose error is <= x.
//
// Layout (no text is drawn; docs/POSE.md describes it): two panels side by
// side on white. Left: x = position error from 0 to the largest position
// threshold (world units); right: x = rotation error from 0 to the largest
// rotation threshold (degrees). In both, y = percentage of queries from 0 %
// (bottom) to 100 % (top), light horizontal grid lines every 10 %, and a grey
// vertical line at every threshold value. Curves are drawn in a fixed palette
// in summary order: black (all), red, blue, green, orange, purple, ...
#pragma once

#include <string>

#include "libloc/evaluation.h"
#include "libmesh/image_io.h"

namespace meshloc::loc {

// Renders the plot into an RGB image of `width` x `height` pixels
// (width >= 200, height >= 100).
mesh::ImageU8 RenderCumulativeErrorPlot(const PoseEvaluation& evaluation, int width = 960, int height = 400);

// Renders and writes it (PNG by extension), atomically.
void WriteCumulativeErrorPlot(const PoseEvaluation& evaluation, const std::string& path);

}  // namespace meshloc::loc
