// Sparse ray-cast queries: lift given pixels of one camera to 3D points, one
// ray each, without rendering a depth map (the localizer's on-the-fly
// alternative to reading depth maps; MeshLoc Sec. 3).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "libmesh/camera.h"
#include "libmesh/rigid3.h"
#include "librender/scene.h"

namespace meshloc::render {

struct LiftOptions {
  int num_threads = 0;  // 0 = all cores
  void Check() const;
};

struct LiftedPoint {
  bool hit = false;  // false: the ray missed, or the pixel is outside the camera's valid domain
  Eigen::Vector3d point_in_world = Eigen::Vector3d::Zero();  // valid when hit
  float depth = 0.0f;                                        // z-depth in the camera frame, world units; 0 when !hit
  uint32_t face = kNoHit;                                    // face index hit, kNoHit when !hit
};

// One result per pixel, in order. Pixels use the COLMAP convention (the
// centre of pixel (i, j) is (i + 0.5, j + 0.5)) and the given camera as is
// (no max-side rescaling). Pixels outside the image are still cast (they are
// valid directions); non-finite pixels are misses. Throws meshloc::Error for
// a camera that fails Camera::Check or a non-finite pose.
std::vector<LiftedPoint> LiftPixels(const Scene& scene,
                                    const Camera& camera,
                                    const Rigid3& cam_from_world,
                                    const std::vector<Eigen::Vector2d>& pixels,
                                    const LiftOptions& options = {});

}  // namespace meshloc::render
