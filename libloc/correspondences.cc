#include "libloc/correspondences.h"

#include <string>

#include "libmesh/error.h"

namespace meshloc::loc {

UndistortedCorrespondences UndistortCorrespondences(const std::vector<Eigen::Vector2d>& points2D_px,
                                                    const std::vector<Eigen::Vector3d>& points3D,
                                                    const Camera& camera) {
  UndistortedCorrespondences out;
  UndistortCorrespondences(points2D_px, points3D, camera, &out);
  return out;
}

void UndistortCorrespondences(const std::vector<Eigen::Vector2d>& points2D_px,
                              const std::vector<Eigen::Vector3d>& points3D,
                              const Camera& camera,
                              UndistortedCorrespondences* result) {
  ThrowUnless(points2D_px.size() == points3D.size(),
              ErrorLocation{},
              "UndistortCorrespondences: " + std::to_string(points2D_px.size()) + " keypoints but " +
                  std::to_string(points3D.size()) + " 3D points");
  camera.Check();
  UndistortedCorrespondences& out = *result;
  out.normalized.clear();
  out.points3D.clear();
  out.source_index.clear();
  out.num_dropped = 0;
  out.fx = camera.FocalLengthX();
  out.fy = camera.FocalLengthY();
  out.normalized.reserve(points2D_px.size());
  out.points3D.reserve(points2D_px.size());
  out.source_index.reserve(points2D_px.size());
  // Pinhole models need no Newton iterations: unproject in closed form.
  const bool pinhole = !camera.HasDistortion();
  const double cx = camera.PrincipalPointX(), cy = camera.PrincipalPointY();
  for (size_t i = 0; i < points2D_px.size(); ++i) {
    if (!points2D_px[i].allFinite() || !points3D[i].allFinite()) {
      ++out.num_dropped;
      continue;
    }
    Eigen::Vector2d normalized;
    if (pinhole) {
      normalized = Eigen::Vector2d((points2D_px[i].x() - cx) / out.fx, (points2D_px[i].y() - cy) / out.fy);
    } else {
      const std::optional<Eigen::Vector2d> undistorted = camera.CamFromImg(points2D_px[i]);
      if (!undistorted || !undistorted->allFinite()) {
        ++out.num_dropped;
        continue;
      }
      normalized = *undistorted;
    }
    out.normalized.push_back(normalized);
    out.points3D.push_back(points3D[i]);
    out.source_index.push_back(i);
  }
}

}  // namespace meshloc::loc
