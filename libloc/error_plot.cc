#include "libloc/error_plot.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "libmesh/error.h"

namespace meshloc::loc {
namespace {

using Rgb = std::array<uint8_t, 3>;
constexpr std::array<Rgb, 6> kPalette = {
    Rgb{0, 0, 0}, Rgb{220, 40, 40}, Rgb{40, 80, 220}, Rgb{30, 160, 60}, Rgb{240, 140, 0}, Rgb{140, 50, 170}};

void Put(mesh::ImageU8* img, int x, int y, const Rgb& c) {
  if (x < 0 || y < 0 || x >= img->width || y >= img->height) return;
  for (int k = 0; k < 3; ++k) img->at(x, y, k) = c[k];
}

// Bresenham line, `thickness` pixels wide vertically.
void Line(mesh::ImageU8* img, int x0, int y0, int x1, int y1, const Rgb& c, int thickness = 1) {
  const int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0);
  const int sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
  int err = dx + dy;
  while (true) {
    for (int t = 0; t < thickness; ++t) Put(img, x0, y0 + t - thickness / 2, c);
    if (x0 == x1 && y0 == y1) break;
    const int e2 = 2 * err;
    if (e2 >= dy) {
      err += dy;
      x0 += sx;
    }
    if (e2 <= dx) {
      err += dx;
      y0 += sy;
    }
  }
}

struct Panel {
  int left, top, width, height;
  double x_max;
};

void DrawPanel(mesh::ImageU8* img,
               const Panel& p,
               const std::vector<double>& threshold_values,
               const std::vector<std::vector<double>>& errors_per_group) {
  const Rgb grid{225, 225, 225}, marker{150, 150, 150}, axis{0, 0, 0};
  const int bottom = p.top + p.height, right = p.left + p.width;
  for (int pct = 10; pct <= 100; pct += 10) {
    const int y = bottom - int(std::lround(p.height * pct / 100.0));
    Line(img, p.left, y, right, y, grid);
  }
  for (double t : threshold_values) {
    const int x = p.left + int(std::lround(p.width * t / p.x_max));
    Line(img, x, p.top, x, bottom, marker);
  }
  for (size_t g = 0; g < errors_per_group.size(); ++g) {
    std::vector<double> e = errors_per_group[g];
    std::sort(e.begin(), e.end());
    const Rgb& color = kPalette[g % kPalette.size()];
    int prev_y = bottom;
    for (int col = 0; col <= p.width; ++col) {
      const double x = p.x_max * col / p.width;
      const double frac =
          e.empty() ? 0.0 : double(std::upper_bound(e.begin(), e.end(), x) - e.begin()) / double(e.size());
      const int y = bottom - int(std::lround(p.height * frac));
      Line(img, p.left + col - (col > 0 ? 1 : 0), prev_y, p.left + col, y, color, 2);
      prev_y = y;
    }
  }
  // Axes last so they stay on top; ticks every 10 % on y and 10 % of x_max on x.
  Line(img, p.left, p.top, p.left, bottom, axis);
  Line(img, p.left, bottom, right, bottom, axis);
  for (int i = 0; i <= 10; ++i) {
    const int y = bottom - int(std::lround(p.height * i / 10.0));
    Line(img, p.left - (i % 5 == 0 ? 8 : 4), y, p.left, y, axis);
    const int x = p.left + int(std::lround(p.width * i / 10.0));
    Line(img, x, bottom, x, bottom + (i % 5 == 0 ? 8 : 4), axis);
  }
}

}  // namespace

mesh::ImageU8 RenderCumulativeErrorPlot(const PoseEvaluation& evaluation, int width, int height) {
  ThrowUnless(width >= 200 && height >= 100,
              ErrorLocation{"", -1, "plot size"},
              "must be at least 200 x 100 pixels, got " + std::to_string(width) + " x " + std::to_string(height));
  ThrowUnless(!evaluation.thresholds.empty(), ErrorLocation{"", -1, "thresholds"}, "no thresholds to plot");
  mesh::ImageU8 img(width, height, 3, 255);
  std::vector<double> pos_t, rot_t;
  for (const auto& t : evaluation.thresholds) {
    pos_t.push_back(t.position);
    rot_t.push_back(t.rotation_deg);
  }
  std::vector<std::vector<double>> pos_e, rot_e;
  for (const auto& s : evaluation.summaries) {
    std::vector<double> p, r;
    for (const auto& q : evaluation.queries) {
      if (s.condition != "all" && q.condition != s.condition) continue;
      p.push_back(q.position_error);
      r.push_back(q.rotation_error_deg);
    }
    pos_e.push_back(std::move(p));
    rot_e.push_back(std::move(r));
  }
  const int margin = 20, panel_w = (width - 4 * margin) / 2, panel_h = height - 2 * margin;
  DrawPanel(&img,
            {margin + 10, margin, panel_w - 10, panel_h - 10, *std::max_element(pos_t.begin(), pos_t.end())},
            pos_t,
            pos_e);
  DrawPanel(
      &img,
      {3 * margin + panel_w + 10, margin, panel_w - 10, panel_h - 10, *std::max_element(rot_t.begin(), rot_t.end())},
      rot_t,
      rot_e);
  return img;
}

void WriteCumulativeErrorPlot(const PoseEvaluation& evaluation, const std::string& path) {
  mesh::WriteImage(RenderCumulativeErrorPlot(evaluation), path);
}

}  // namespace meshloc::loc
