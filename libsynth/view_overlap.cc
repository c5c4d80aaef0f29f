#include "libsynth/view_overlap.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "libmesh/error.h"

namespace meshloc::synth {

void VisibilityOptions::Check() const {
  ThrowUnless(block_px >= 1 && block_px <= 64, {"", -1, "block_px"}, "must be in [1, 64]");
  ThrowUnless(std::isfinite(rel_tolerance) && rel_tolerance >= 0.0f && rel_tolerance < 1.0f,
              {"", -1, "rel_tolerance"},
              "must be in [0, 1)");
  ThrowUnless(std::isfinite(abs_tolerance_m) && abs_tolerance_m >= 0.0f, {"", -1, "abs_tolerance_m"}, "must be >= 0");
}

ViewDepth::ViewDepth(const Camera& camera,
                     const Rigid3& cam_from_world,
                     const std::vector<float>& depth,
                     const VisibilityOptions& options)
    : camera_(camera), cam_from_world_(cam_from_world), options_(options) {
  options.Check();
  camera.Check();
  const size_t width = camera.width, height = camera.height;
  ThrowUnless(depth.size() == width * height,
              {"", -1, "depth"},
              "holds " + std::to_string(depth.size()) + " values for a " + std::to_string(width) + "x" +
                  std::to_string(height) + " camera");
  cam_from_world_.rotation.normalize();
  rotation_ = cam_from_world_.rotation.toRotationMatrix().cast<float>();
  translation_ = cam_from_world_.translation.cast<float>();
  center_ = CameraCenter(cam_from_world_).cast<float>();
  pinhole_ = !camera.HasDistortion();
  fx_ = static_cast<float>(camera.FocalLengthX());
  fy_ = static_cast<float>(camera.FocalLengthY());
  cx_ = static_cast<float>(camera.PrincipalPointX());
  cy_ = static_cast<float>(camera.PrincipalPointY());
  const int b = options.block_px;
  grid_width_ = static_cast<int>((width + b - 1) / b);
  grid_height_ = static_cast<int>((height + b - 1) / b);
  min_depth_.assign(size_t(grid_width_) * grid_height_, 0.0f);
  max_depth_.assign(size_t(grid_width_) * grid_height_, 0.0f);
  for (size_t y = 0; y < height; ++y) {
    for (size_t x = 0; x < width; ++x) {
      const float z = depth[y * width + x];
      if (!(z > 0.0f)) continue;
      const size_t cell = (y / b) * grid_width_ + x / b;
      float& lo = min_depth_[cell];
      float& hi = max_depth_[cell];
      lo = lo == 0.0f ? z : std::min(lo, z);
      hi = std::max(hi, z);
    }
  }
}

bool ViewDepth::Project(const Eigen::Vector3f& point_in_world, Eigen::Vector2f* pixel, float* z) const {
  const Eigen::Vector3f p = rotation_ * point_in_world + translation_;
  if (!(p.z() > 0.0f)) return false;
  if (pinhole_) {
    *pixel = Eigen::Vector2f(fx_ * p.x() / p.z() + cx_, fy_ * p.y() / p.z() + cy_);
  } else {
    const auto projected = camera_.ProjectPoint(p.cast<double>());
    if (!projected) return false;
    *pixel = projected->cast<float>();
  }
  *z = p.z();
  return pixel->x() >= 0.0f && pixel->y() >= 0.0f && pixel->x() < static_cast<float>(camera_.width) &&
         pixel->y() < static_cast<float>(camera_.height);
}

bool ViewDepth::Block(const Eigen::Vector3f& point_in_world, size_t* block, float* z) const {
  Eigen::Vector2f pixel;
  if (!Project(point_in_world, &pixel, z)) return false;
  const int b = options_.block_px;
  const int bx = std::min(grid_width_ - 1, static_cast<int>(pixel.x()) / b);
  const int by = std::min(grid_height_ - 1, static_cast<int>(pixel.y()) / b);
  *block = size_t(by) * grid_width_ + bx;
  return min_depth_[*block] > 0.0f;
}

bool ViewDepth::Sees(const Eigen::Vector3f& point_in_world) const {
  size_t block;
  float z;
  if (!Block(point_in_world, &block, &z)) return false;
  const float tol = options_.rel_tolerance * z + options_.abs_tolerance_m;
  return z >= min_depth_[block] - tol && z <= max_depth_[block] + tol;
}

bool ViewDepth::SeesInFront(const Eigen::Vector3f& point_in_world) const {
  size_t block;
  float z;
  if (!Block(point_in_world, &block, &z)) return false;
  return z < min_depth_[block];
}

std::vector<Eigen::Vector3f> SampleSurfacePoints(const Camera& camera,
                                                 const Rigid3& cam_from_world,
                                                 const std::vector<float>& depth,
                                                 int stride_px) {
  ThrowUnless(stride_px >= 1, {"", -1, "stride_px"}, "must be >= 1");
  ThrowUnless(depth.size() == camera.width * camera.height, {"", -1, "depth"}, "does not match the camera size");
  Rigid3 pose = cam_from_world;
  pose.rotation.normalize();
  const Eigen::Matrix3d world_from_cam = pose.rotation.toRotationMatrix().transpose();
  const Eigen::Vector3d center = CameraCenter(pose);
  std::vector<Eigen::Vector3f> points;
  const int width = static_cast<int>(camera.width), height = static_cast<int>(camera.height);
  // Start half a stride in, so the samples are centred in the image.
  for (int y = stride_px / 2; y < height; y += stride_px) {
    for (int x = stride_px / 2; x < width; x += stride_px) {
      const float z = depth[size_t(y) * width + x];
      if (!(z > 0.0f)) continue;
      const auto normalized = camera.CamFromImg(Eigen::Vector2d(x + 0.5, y + 0.5));
      if (!normalized) continue;
      const Eigen::Vector3d dir(normalized->x(), normalized->y(), 1.0);
      points.push_back((center + static_cast<double>(z) * (world_from_cam * dir)).cast<float>());
    }
  }
  return points;
}

float OverlapFraction(const std::vector<Eigen::Vector3f>& points, const ViewDepth& view) {
  if (points.empty()) return 0.0f;
  size_t seen = 0;
  for (const auto& p : points) seen += view.Sees(p);
  return static_cast<float>(seen) / static_cast<float>(points.size());
}

std::vector<std::vector<float>> OverlapMatrix(const std::vector<std::vector<Eigen::Vector3f>>& points,
                                              const std::vector<ViewDepth>& views,
                                              int num_threads) {
  std::vector<std::vector<float>> overlap(points.size(), std::vector<float>(views.size(), 0.0f));
  tbb::task_arena arena(num_threads > 0 ? num_threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, points.size(), 1), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t i = r.begin(); i != r.end(); ++i) {
        for (size_t j = 0; j < views.size(); ++j) overlap[i][j] = OverlapFraction(points[i], views[j]);
      }
    });
  });
  return overlap;
}

std::vector<mesh::ImagePair> RankPairs(const std::vector<std::vector<float>>& overlap,
                                       const std::vector<std::string>& row_names,
                                       const std::vector<std::string>& column_names,
                                       int top_k,
                                       float min_overlap,
                                       bool skip_diagonal) {
  ThrowUnless(overlap.size() == row_names.size(), {"", -1, "overlap"}, "rows do not match the row names");
  std::vector<mesh::ImagePair> pairs;
  for (size_t i = 0; i < overlap.size(); ++i) {
    ThrowUnless(overlap[i].size() == column_names.size(), {"", -1, "overlap"}, "columns do not match the column names");
    std::vector<size_t> order(column_names.size());
    std::iota(order.begin(), order.end(), size_t{0});
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return overlap[i][a] > overlap[i][b]; });
    int taken = 0;
    for (size_t j : order) {
      if (taken >= top_k) break;
      if (skip_diagonal && j == i) continue;
      if (overlap[i][j] < min_overlap) break;
      pairs.emplace_back(row_names[i], column_names[j]);
      ++taken;
    }
  }
  return pairs;
}

}  // namespace meshloc::synth
