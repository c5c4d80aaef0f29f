// Which views see a world point: the visibility test behind the point
// cloud's visibility lists and the ground-truth retrieval pairs.
//
// A view keeps its rendered depth map reduced to blocks of block x block
// pixels, each holding the smallest and largest z-depth of the surface hits
// in it. A point is seen by the view when it projects inside the image, in
// front of the camera, into a block with hits, and its z-depth lies within
// [min - tol, max + tol] of that block (tol = rel_tolerance * z +
// abs_tolerance_m): a point behind the block's nearest surface by more than
// the tolerance is occluded. Keeping the range instead of one depth makes the
// test robust on surfaces seen at grazing angles (the far paving changes
// depth by decimetres a pixel), at the price of accepting points hidden
// exactly at an occlusion edge inside one block.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "libmesh/camera.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/rigid3.h"

namespace meshloc::synth {

struct VisibilityOptions {
  int block_px = 4;               // depth block side, pixels; 1..64
  float rel_tolerance = 0.01f;    // of the point's z-depth
  float abs_tolerance_m = 0.05f;  // metres
  void Check() const;
};

class ViewDepth {
 public:
  ViewDepth() = default;
  // `depth` holds camera.width * camera.height z-depths, 0 = no hit.
  // Throws meshloc::Error for a size mismatch or a camera that fails Check.
  ViewDepth(const Camera& camera,
            const Rigid3& cam_from_world,
            const std::vector<float>& depth,
            const VisibilityOptions& options);

  const Camera& camera() const { return camera_; }
  const Rigid3& cam_from_world() const { return cam_from_world_; }
  const Eigen::Vector3f& center() const { return center_; }

  // Pixel and z-depth of a world point; false behind the camera or outside
  // the image (or outside a distorted camera's valid domain).
  bool Project(const Eigen::Vector3f& point_in_world, Eigen::Vector2f* pixel, float* z) const;
  // The visibility test of the file comment.
  bool Sees(const Eigen::Vector3f& point_in_world) const;
  // True when the point projects into a block with hits and lies in front
  // of its nearest surface (a floating point between camera and surface).
  bool SeesInFront(const Eigen::Vector3f& point_in_world) const;

  size_t MemoryBytes() const { return (min_depth_.size() + max_depth_.size()) * sizeof(float); }

 private:
  bool Block(const Eigen::Vector3f& point_in_world, size_t* block, float* z) const;

  Camera camera_;
  Rigid3 cam_from_world_;
  VisibilityOptions options_;
  Eigen::Matrix3f rotation_ = Eigen::Matrix3f::Identity();
  Eigen::Vector3f translation_ = Eigen::Vector3f::Zero();
  Eigen::Vector3f center_ = Eigen::Vector3f::Zero();
  bool pinhole_ = true;
  float fx_ = 1, fy_ = 1, cx_ = 0, cy_ = 0;
  int grid_width_ = 0, grid_height_ = 0;
  std::vector<float> min_depth_, max_depth_;  // per block; 0 = no hit in the block
};

// World points of a depth map sampled on a `stride_px` grid of pixel centres
// (hits only): the surface a view sees, for overlap scores.
std::vector<Eigen::Vector3f> SampleSurfacePoints(const Camera& camera,
                                                 const Rigid3& cam_from_world,
                                                 const std::vector<float>& depth,
                                                 int stride_px);

// Fraction of `points` that `view` sees; 0 for no points.
float OverlapFraction(const std::vector<Eigen::Vector3f>& points, const ViewDepth& view);

// overlap[i][j] = OverlapFraction(points[i], views[j]), in parallel over i
// with TBB (num_threads 0 = all cores); each entry is computed independently.
std::vector<std::vector<float>> OverlapMatrix(const std::vector<std::vector<Eigen::Vector3f>>& points,
                                              const std::vector<ViewDepth>& views,
                                              int num_threads);

// For each row i: the `top_k` columns with the largest overlap, best first
// (ties broken by the smaller column index), skipping column i when
// `skip_diagonal` and columns whose overlap is below `min_overlap`, as
// (row_names[i], column_names[j]) pairs.
std::vector<mesh::ImagePair> RankPairs(const std::vector<std::vector<float>>& overlap,
                                       const std::vector<std::string>& row_names,
                                       const std::vector<std::string>& column_names,
                                       int top_k,
                                       float min_overlap,
                                       bool skip_diagonal);

}  // namespace meshloc::synth
