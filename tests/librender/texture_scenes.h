// Scenes for the texturing tests: a ground plane with a box on it, colored
// by a procedural pattern, photographed (rendered with the colored style)
// from a ring of cameras and written as a COLMAP dataset.
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <string>
#include <vector>

#include "libmesh/colmap_model.h"
#include "libmesh/image_io.h"
#include "libmesh/mesh.h"
#include "librender/render.h"
#include "librender/scene.h"
#include "tests/librender/test_scenes.h"

namespace meshloc::render::texture_scenes {

// The pose of a camera at `center` looking at `target`, image x right and
// y down with `up` (world) pointing up in the image.
inline Rigid3 LookAt(const Eigen::Vector3d& center, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - center).normalized();
  const Eigen::Vector3d x = z.cross(up).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r;
  r.row(0) = x;
  r.row(1) = y;
  r.row(2) = z;
  return PoseFromCenter(Eigen::Quaterniond(r), center);
}

// A smooth but detailed color field (periods of 0.1-0.3 world units), so a
// coarse mesh's vertex colors cannot hold it but photos can.
inline mesh::Rgb8 PatternColor(const mesh::Vec3f& p) {
  const double r = 128 + 90 * std::sin(21.0 * p.x() + 5.0 * p.z()) * std::cos(17.0 * p.y());
  const double g = 128 + 90 * std::sin(13.0 * p.y() + 19.0 * p.z() + 1.0);
  const double b = 128 + 90 * std::cos(9.0 * p.x() - 23.0 * p.y() + 11.0 * p.z());
  auto q = [](double v) { return static_cast<uint8_t>(std::lround(std::clamp(v, 0.0, 255.0))); };
  return {q(r), q(g), q(b)};
}

// Ground [-2, 2]^2 at z = 0 (n x n quads) and a box [-0.5, 0.5]^2 x [0, 1]
// (four walls and a lid, m x m quads each), outward normals, vertex colors
// from PatternColor.
inline mesh::Mesh GroundAndBox(int n, int m) {
  mesh::Mesh scene = test_scenes::MakeGrid(-2, 2, -2, 2, 0.0f, n);
  // A unit square grid mapped to a box side by origin + s a + t b
  // (counter-clockwise seen from the a x b side).
  auto side = [&](const mesh::Vec3f& origin, const mesh::Vec3f& a, const mesh::Vec3f& b) {
    mesh::Mesh grid = test_scenes::MakeGrid(0, 1, 0, 1, 0.0f, m);
    for (auto& p : grid.positions) p = origin + p.x() * a + p.y() * b;
    test_scenes::Append(grid, &scene);
  };
  const float h = 0.5f;
  side({-h, -h, 1}, {1, 0, 0}, {0, 1, 0});  // lid, +z
  side({-h, -h, 0}, {1, 0, 0}, {0, 0, 1});  // wall y = -h: (1,0,0) x (0,0,1) = (0,-1,0)
  side({h, h, 0}, {-1, 0, 0}, {0, 0, 1});   // wall y = +h
  side({h, -h, 0}, {0, 1, 0}, {0, 0, 1});   // wall x = +h
  side({-h, h, 0}, {0, -1, 0}, {0, 0, 1});  // wall x = -h
  scene.colors.clear();
  for (const auto& p : scene.positions) scene.colors.push_back(PatternColor(p));
  return scene;
}

// Camera k of `count` on a ring of radius `radius` at `height`, looking at
// the box, with its azimuth offset by `phase` (radians).
inline Rigid3 RingPose(int k, int count, double radius, double height, double phase = 0.0) {
  const double a = 2.0 * std::numbers::pi * k / count + phase;
  return LookAt({radius * std::cos(a), radius * std::sin(a), height}, {0, 0, 0.3}, {0, 0, 1});
}

// Renders `truth` (colored style, 2x2 supersampled) from each pose, scales
// photo i by exposure[i] (1 if absent), and writes images/<i>.png and a
// text COLMAP model in sparse/ under `folder`.
inline mesh::ColmapModel WriteDataset(const mesh::Mesh& truth,
                                      const Camera& camera,
                                      const std::vector<Rigid3>& poses,
                                      const std::vector<double>& exposure,
                                      const std::filesystem::path& folder) {
  std::filesystem::create_directories(folder / "images");
  std::filesystem::create_directories(folder / "sparse");
  Scene scene(truth);
  Renderer renderer(scene);
  RenderOptions options;
  options.spp = 4;
  mesh::ColmapModel model;
  model.cameras[1] = camera;
  model.cameras[1].camera_id = 1;
  for (size_t i = 0; i < poses.size(); ++i) {
    RenderOutput out = renderer.Render(camera, poses[i], {RenderStyle::kColored}, options);
    mesh::ImageU8& image = out.images.at(RenderStyle::kColored);
    const double e = i < exposure.size() ? exposure[i] : 1.0;
    for (auto& v : image.pixels) v = static_cast<uint8_t>(std::clamp(std::lround(v * e), 0L, 255L));
    mesh::ColmapImage record;
    record.image_id = static_cast<uint32_t>(i + 1);
    record.camera_id = 1;
    record.name = std::to_string(i) + ".png";
    record.cam_from_world = poses[i];
    model.images[record.image_id] = record;
    mesh::WriteImage(image, (folder / "images" / record.name).string());
  }
  mesh::WriteColmapModel(model, (folder / "sparse").string(), mesh::ColmapModelFormat::kText);
  return model;
}

// PSNR (dB) of `a` against `b` over the pixels where `mask` is set.
inline double Psnr(const mesh::ImageU8& a, const mesh::ImageU8& b, const mesh::ImageU8& mask) {
  double sum = 0.0;
  size_t n = 0;
  for (int y = 0; y < a.height; ++y) {
    for (int x = 0; x < a.width; ++x) {
      if (mask.at(x, y, 0) == 0) continue;
      for (int c = 0; c < 3; ++c) {
        const double d = double(a.at(x, y, c)) - b.at(x, y, c);
        sum += d * d;
      }
      n += 3;
    }
  }
  const double mse = sum / static_cast<double>(std::max<size_t>(n, 1));
  return 10.0 * std::log10(255.0 * 255.0 / std::max(mse, 1e-12));
}

}  // namespace meshloc::render::texture_scenes
