// Position averaging (PA), MeshLoc Sec. 3 (Panek, Kukelova & Sattler, ECCV
// 2022): keep the estimated rotation R, sample camera centres c_i on a regular
// grid inside the cube c +- d_vol with step d_step in each axis, count the
// inliers I_i of each pose (R, c_i), and return the inlier-weighted mean
// centre c' = sum_i I_i c_i / sum_i I_i. Poses whose position is poorly
// constrained have many near-equal grid cells, so c' moves to their middle
// rather than to the (noise-driven) single best one.
//
// The paper's settings: Aachen d_vol = 1 m, d_step = 0.25 m; 12 Scenes
// d_vol = 0.25 m, d_step = 0.05 m.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "libmesh/camera.h"
#include "libmesh/json_io.h"
#include "libmesh/rigid3.h"

namespace meshloc::loc {

struct PositionAveragingOptions {
  // d_vol: half the side of the sampled cube, world units (> 0).
  double half_extent = 1.0;
  // d_step: grid spacing, world units (> 0, <= half_extent; at most 100 steps
  // per half axis, i.e. 201^3 positions).
  double step = 0.25;
  // Inlier threshold on the reprojection error, pixels (> 0), as in RANSAC.
  double max_error_px = 6.0;
  // Threads counting inliers (>= 1); the result does not depend on it.
  int num_threads = 1;

  void Check() const;
};

struct PositionAveragingReport {
  int num_positions = 0;        // grid positions tried, (2 k + 1)^3
  long long total_inliers = 0;  // sum of I_i
  int max_inliers = 0;          // the best single position's count
  int input_inliers = 0;        // inliers of the input pose
  double shift = 0;             // |c' - c|, world units
  size_t num_dropped_keypoints = 0;

  std::string ToString() const;
  Json ToJson() const;
};

// Returns the averaged pose (rotation of `cam_from_world`, centre c'). When no
// grid position has an inlier the input pose is returned unchanged. Keypoints
// are pixels of `camera`, scored like EstimateAbsolutePose.
Rigid3 AveragePosition(const std::vector<Eigen::Vector2d>& points2D_px,
                       const std::vector<Eigen::Vector3d>& points3D,
                       const Camera& camera,
                       const Rigid3& cam_from_world,
                       const PositionAveragingOptions& options,
                       PositionAveragingReport* report = nullptr);

}  // namespace meshloc::loc
