// Images drawn in code for the feature, matching and retrieval tests: blobs
// at known sub-pixel positions and deterministic textures with plenty of
// SIFT keypoints.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "libmesh/image_io.h"

namespace meshloc::loc::testing {

// A bright Gaussian blob of std. dev. `sigma_px` centred at `center`
// (COLMAP pixel coordinates: pixel (i, j) is sampled at (i + 0.5, j + 0.5))
// on a dark background.
inline mesh::ImageU8 BlobImage(int width, int height, const Eigen::Vector2d& center, double sigma_px) {
  mesh::ImageU8 image(width, height, 1);
  for (int j = 0; j < height; ++j) {
    for (int i = 0; i < width; ++i) {
      const double dx = i + 0.5 - center.x(), dy = j + 0.5 - center.y();
      const double v = 40.0 + 180.0 * std::exp(-(dx * dx + dy * dy) / (2.0 * sigma_px * sigma_px));
      image.at(i, j, 0) = static_cast<uint8_t>(std::lround(v));
    }
  }
  return image;
}

// Deterministic "photo": random discs of several sizes and grey levels over a
// smooth gradient, RGB. Differently seeded textures share no structure.
struct DiscTexture {
  struct Disc {
    Eigen::Vector2d center;
    double radius;
    double value;
  };
  std::vector<Disc> discs;
  double width;
  double height;

  DiscTexture(double w, double h, int num_discs, uint32_t seed) : width(w), height(h) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> ux(0, w), uy(0, h), ur(2.0, 14.0), uv(0.0, 255.0);
    for (int i = 0; i < num_discs; ++i) discs.push_back({{ux(rng), uy(rng)}, ur(rng), uv(rng)});
  }

  // Intensity at a continuous texture point (later discs paint over earlier
  // ones; edges anti-aliased over one pixel).
  double At(const Eigen::Vector2d& p) const {
    double v = 60.0 + 60.0 * p.x() / width;
    for (const Disc& d : discs) {
      const double edge = std::clamp(d.radius - (p - d.center).norm() + 0.5, 0.0, 1.0);
      v = v * (1.0 - edge) + d.value * edge;
    }
    return v;
  }

  // Renders the texture seen through `image_from_texture` (a similarity
  // x_image = s R x_texture + t in COLMAP pixel coordinates).
  mesh::ImageU8 Render(int w, int h, double angle_rad, double scale, const Eigen::Vector2d& t) const {
    mesh::ImageU8 image(w, h, 3);
    Eigen::Matrix2d r;
    r << std::cos(angle_rad), -std::sin(angle_rad), std::sin(angle_rad), std::cos(angle_rad);
    const Eigen::Matrix2d texture_from_image = r.transpose() / scale;  // (s R)^-1
    for (int j = 0; j < h; ++j) {
      for (int i = 0; i < w; ++i) {
        const Eigen::Vector2d p = texture_from_image * (Eigen::Vector2d(i + 0.5, j + 0.5) - t);
        const auto v = static_cast<uint8_t>(std::clamp(std::lround(At(p)), 0L, 255L));
        for (int c = 0; c < 3; ++c) image.at(i, j, c) = v;
      }
    }
    return image;
  }
};

}  // namespace meshloc::loc::testing
