// Synthetic 2D-3D matches with a known pose, for the libloc tests.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "libmesh/camera.h"
#include "libmesh/rigid3.h"

namespace meshloc::loc::testing {

struct SyntheticMatches {
  Camera camera;
  Rigid3 cam_from_world;
  std::vector<Eigen::Vector2d> points2D_px;
  std::vector<Eigen::Vector3d> points3D;
  std::vector<bool> is_inlier;
};

inline Eigen::Quaterniond RandomRotation(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  return Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized();
}

// `num_points` matches seen by `camera` from a random pose: keypoints uniform
// over the image, depths uniform in [2, 20] world units, keypoints perturbed
// by Gaussian noise of `noise_px` per axis; a fraction `outlier_ratio` of them
// get a random 3D point from the inliers' bounding box instead.
inline SyntheticMatches MakeMatches(
    const Camera& camera, int num_points, double outlier_ratio, double noise_px, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ux(0.0, double(camera.width)), uy(0.0, double(camera.height));
  std::uniform_real_distribution<double> depth(2.0, 20.0), unit(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, noise_px);
  SyntheticMatches m;
  m.camera = camera;
  std::uniform_real_distribution<double> pos(-50.0, 50.0);
  m.cam_from_world = PoseFromCenter(RandomRotation(rng), Eigen::Vector3d(pos(rng), pos(rng), pos(rng)));
  const Rigid3 world_from_cam = m.cam_from_world.Inverse();
  Eigen::AlignedBox3d box;
  const int num_outliers = int(std::lround(outlier_ratio * num_points));
  for (int i = 0; i < num_points; ++i) {
    Eigen::Vector2d px;
    std::optional<Eigen::Vector2d> normalized;
    do {
      px = Eigen::Vector2d(ux(rng), uy(rng));
      normalized = camera.CamFromImg(px);
    } while (!normalized);
    const Eigen::Vector3d point =
        world_from_cam * (Eigen::Vector3d(normalized->x(), normalized->y(), 1.0) * depth(rng));
    box.extend(point);
    m.points2D_px.push_back(px + Eigen::Vector2d(noise(rng), noise(rng)));
    m.points3D.push_back(point);
    m.is_inlier.push_back(true);
  }
  // Outliers at evenly spread positions so any ratio is exact.
  for (int k = 0; k < num_outliers; ++k) {
    const int i = int((int64_t(k) * num_points) / std::max(num_outliers, 1));
    m.points3D[i] = box.min() + (box.max() - box.min()).cwiseProduct(Eigen::Vector3d(unit(rng), unit(rng), unit(rng)));
    m.is_inlier[i] = false;
  }
  return m;
}

inline Camera TestPinholeCamera() {
  return Camera::Create(CameraModelId::kPinhole, 1000, 800, {800, 790, 500, 400});
}

}  // namespace meshloc::loc::testing
