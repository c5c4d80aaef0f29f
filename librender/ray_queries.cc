#include "librender/ray_queries.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <limits>

#include "libmesh/error.h"

namespace meshloc::render {

void LiftOptions::Check() const {
  ThrowUnless(num_threads >= 0, {"", -1, "num_threads"}, "must be >= 0 (0 = all cores)");
}

std::vector<LiftedPoint> LiftPixels(const Scene& scene,
                                    const Camera& camera,
                                    const Rigid3& cam_from_world,
                                    const std::vector<Eigen::Vector2d>& pixels,
                                    const LiftOptions& options) {
  options.Check();
  camera.Check();
  ThrowUnless(cam_from_world.rotation.coeffs().allFinite() && cam_from_world.translation.allFinite(),
              {scene.source(), -1, "cam_from_world"},
              "pose is not finite");
  const Eigen::Quaterniond rotation = cam_from_world.rotation.normalized();
  const Eigen::Matrix3d world_from_cam = rotation.toRotationMatrix().transpose();
  const Eigen::Vector3d center = -(world_from_cam * cam_from_world.translation);
  const mesh::Vec3f origin = center.cast<float>();

  std::vector<LiftedPoint> lifted(pixels.size());
  tbb::task_arena arena(options.num_threads > 0 ? options.num_threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, pixels.size(), 256), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t i = r.begin(); i != r.end(); ++i) {
        if (!pixels[i].allFinite()) continue;
        const auto normalized = camera.CamFromImg(pixels[i]);
        if (!normalized) continue;
        // z = 1 in the camera frame, so the ray parameter is the z-depth.
        const Eigen::Vector3d dir = world_from_cam * Eigen::Vector3d(normalized->x(), normalized->y(), 1.0);
        float t, u, v;
        const uint32_t face =
            IntersectRay(scene, origin, dir.cast<float>(), 0.0f, std::numeric_limits<float>::infinity(), &t, &u, &v);
        if (face == kNoHit) continue;
        LiftedPoint& p = lifted[i];
        p.hit = true;
        p.depth = t;
        p.face = face;
        p.point_in_world = center + static_cast<double>(t) * dir;
      }
    });
  });
  return lifted;
}

}  // namespace meshloc::render
