#include "libloc/position_averaging.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_arena.h>

#include <cmath>
#include <cstdio>

#include "libloc/correspondences.h"
#include "libmesh/error.h"

namespace meshloc::loc {

void PositionAveragingOptions::Check() const {
  auto where = [](const char* f) { return ErrorLocation{"", -1, std::string("PositionAveragingOptions.") + f}; };
  ThrowUnless(std::isfinite(half_extent) && half_extent > 0, where("half_extent"), "must be > 0");
  ThrowUnless(std::isfinite(step) && step > 0 && step <= half_extent, where("step"), "must be in (0, half_extent]");
  ThrowUnless(half_extent / step <= 100.0 + 1e-9, where("step"), "more than 100 steps per half axis");
  ThrowUnless(std::isfinite(max_error_px) && max_error_px > 0, where("max_error_px"), "must be > 0");
  ThrowUnless(num_threads >= 1, where("num_threads"), "must be >= 1");
}

std::string PositionAveragingReport::ToString() const {
  char buf[256];
  std::snprintf(buf,
                sizeof(buf),
                "position averaging: %d positions, %lld inliers in total (best %d, input %d), shift %.6g",
                num_positions,
                total_inliers,
                max_inliers,
                input_inliers,
                shift);
  return buf;
}

Json PositionAveragingReport::ToJson() const {
  return Json{{"num_positions", num_positions},
              {"total_inliers", total_inliers},
              {"max_inliers", max_inliers},
              {"input_inliers", input_inliers},
              {"shift", shift},
              {"num_dropped_keypoints", num_dropped_keypoints}};
}

Rigid3 AveragePosition(const std::vector<Eigen::Vector2d>& points2D_px,
                       const std::vector<Eigen::Vector3d>& points3D,
                       const Camera& camera,
                       const Rigid3& cam_from_world,
                       const PositionAveragingOptions& options,
                       PositionAveragingReport* report) {
  options.Check();
  PositionAveragingReport local;
  PositionAveragingReport& rep = report ? *report : local;
  rep = PositionAveragingReport{};
  const UndistortedCorrespondences corr = UndistortCorrespondences(points2D_px, points3D, camera);
  rep.num_dropped_keypoints = corr.num_dropped;
  const Eigen::Matrix3d R = cam_from_world.rotation.normalized().toRotationMatrix();
  const Eigen::Vector3d center = CameraCenter(cam_from_world);
  const double tau2 = options.max_error_px * options.max_error_px;
  // Points relative to the centre: x_cam = R (x - c_i) = R (x - c) - R (c_i - c).
  std::vector<Eigen::Vector3d> rotated(corr.points3D.size());
  for (size_t i = 0; i < rotated.size(); ++i) rotated[i] = R * (corr.points3D[i] - center);
  auto count = [&](const Eigen::Vector3d& offset) {
    const Eigen::Vector3d t = -(R * offset);
    int k = 0;
    for (size_t i = 0; i < rotated.size(); ++i) {
      const double e2 =
          SquaredReprojectionErrorPx(Eigen::Matrix3d::Identity(), t, corr.normalized[i], rotated[i], corr.fx, corr.fy);
      k += (e2 >= 0 && e2 < tau2);
    }
    return k;
  };
  // Grid by index (-k..k per axis), never by accumulating floats.
  const int k = int(std::floor(options.half_extent / options.step + 1e-9));
  const int side = 2 * k + 1;
  rep.num_positions = side * side * side;
  rep.input_inliers = count(Eigen::Vector3d::Zero());

  // Integer sums of I_i * index per axis keep the reduction order-independent.
  struct IntSum {
    long long total = 0;
    int max = 0;
    long long ix = 0, iy = 0, iz = 0;
  };
  auto body = [&](const tbb::blocked_range<int>& range, IntSum acc) {
    for (int cell = range.begin(); cell != range.end(); ++cell) {
      const int ix = cell % side - k, iy = (cell / side) % side - k, iz = cell / (side * side) - k;
      const int c = count(Eigen::Vector3d(ix, iy, iz) * options.step);
      acc.total += c;
      acc.max = std::max(acc.max, c);
      acc.ix += (long long)c * ix;
      acc.iy += (long long)c * iy;
      acc.iz += (long long)c * iz;
    }
    return acc;
  };
  auto join = [](IntSum a, const IntSum& b) {
    a.total += b.total;
    a.max = std::max(a.max, b.max);
    a.ix += b.ix;
    a.iy += b.iy;
    a.iz += b.iz;
    return a;
  };
  IntSum sum;
  if (options.num_threads > 1) {
    tbb::task_arena arena(options.num_threads);
    arena.execute(
        [&] { sum = tbb::parallel_reduce(tbb::blocked_range<int>(0, rep.num_positions), IntSum{}, body, join); });
  } else {
    sum = body(tbb::blocked_range<int>(0, rep.num_positions), IntSum{});
  }
  rep.total_inliers = sum.total;
  rep.max_inliers = sum.max;
  if (sum.total == 0) return cam_from_world;
  const Eigen::Vector3d offset =
      Eigen::Vector3d(double(sum.ix), double(sum.iy), double(sum.iz)) * (options.step / double(sum.total));
  rep.shift = offset.norm();
  return PoseFromCenter(cam_from_world.rotation, center + offset);
}

}  // namespace meshloc::loc
