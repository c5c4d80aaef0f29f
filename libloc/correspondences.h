// 2D-3D correspondences prepared for pose estimation and scoring.
//
// Keypoints come in pixels of the query's own camera model (possibly
// distorted). They are undistorted once, with Camera::CamFromImg, to
// normalized coordinates (x/z, y/z); every reprojection error in libloc is
// then measured in the undistorted pinhole image plane of the query camera:
//
//   e = ( fx (X_c / Z_c - x),  fy (Y_c / Z_c - y) )   [pixels]
//
// This approximates the error in the distorted image by the error in the
// undistorted one (exact for pinhole models; for distorted ones it differs by
// the local scale of the distortion map, a few percent at most for the
// photographic lenses of the benchmarks), and it lets a pose hypothesis be
// scored without running the distortion model per point and hypothesis.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "libmesh/camera.h"

namespace meshloc::loc {

struct UndistortedCorrespondences {
  double fx = 1.0;  // pixels per normalized unit, horizontal
  double fy = 1.0;  // pixels per normalized unit, vertical
  // Parallel arrays over the correspondences that undistorted.
  std::vector<Eigen::Vector2d> normalized;  // (x/z, y/z) in the query camera
  std::vector<Eigen::Vector3d> points3D;    // world frame
  std::vector<size_t> source_index;         // index into the caller's arrays
  size_t num_dropped = 0;                   // keypoints CamFromImg rejected or non-finite input
};

// Undistorts `points2D_px` (pixels of `camera`) and pairs them with
// `points3D`; drops (and counts) keypoints that fail to undistort and pairs
// with a non-finite coordinate. Throws meshloc::Error when the two arrays
// differ in size or the camera is invalid.
UndistortedCorrespondences UndistortCorrespondences(const std::vector<Eigen::Vector2d>& points2D_px,
                                                    const std::vector<Eigen::Vector3d>& points3D,
                                                    const Camera& camera);
// The same into `*out`, reusing its arrays' capacity (for callers that keep a
// workspace across calls: fresh 100 kB+ arrays cost page faults per call).
void UndistortCorrespondences(const std::vector<Eigen::Vector2d>& points2D_px,
                              const std::vector<Eigen::Vector3d>& points3D,
                              const Camera& camera,
                              UndistortedCorrespondences* out);

// Squared reprojection error in pixels of the undistorted image plane, or a
// negative value when the point lies behind the camera (z <= 0).
inline double SquaredReprojectionErrorPx(const Eigen::Matrix3d& rotation,
                                         const Eigen::Vector3d& translation,
                                         const Eigen::Vector2d& normalized,
                                         const Eigen::Vector3d& point3D,
                                         double fx,
                                         double fy) {
  const Eigen::Vector3d p = rotation * point3D + translation;
  if (!(p.z() > 0.0)) return -1.0;
  const double dx = fx * (p.x() / p.z() - normalized.x());
  const double dy = fy * (p.y() / p.z() - normalized.y());
  return dx * dx + dy * dy;
}

}  // namespace meshloc::loc
