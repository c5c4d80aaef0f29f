// Oriented point clouds (MVS output such as COLMAP's fused.ply) with the
// optional per-point visibility lists of fused.ply.vis.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "libmesh/mesh.h"

namespace meshloc::mesh {

struct PointCloud {
  std::vector<Vec3f> positions;
  std::vector<Vec3f> normals;        // empty or one per point
  std::vector<Rgb8> colors;          // empty or one per point
  std::vector<NamedScalar> scalars;  // per-point floats, e.g. "confidence"

  // Visibility in compressed rows: the images that see point i are
  // visible_images[visibility_offsets[i] .. visibility_offsets[i+1]).
  // Both empty when unknown; otherwise visibility_offsets has N+1 entries.
  // Image indices are those of the MVS workspace (COLMAP's image order).
  std::vector<uint64_t> visibility_offsets;
  std::vector<uint32_t> visible_images;

  size_t NumPoints() const { return positions.size(); }
  bool HasNormals() const { return !normals.empty(); }
  bool HasColors() const { return !colors.empty(); }
  bool HasVisibility() const { return !visibility_offsets.empty(); }

  const std::vector<float>* FindScalar(const std::string& name) const;
  std::vector<float>& AddScalar(const std::string& name, float fill = 0.0f);

  // Throws meshloc::Error naming `source` and the element on size
  // mismatches, non-finite positions/normals or malformed visibility rows.
  void Validate(const std::string& source) const;

  std::string ToString() const;
};

// COLMAP's fused.ply.vis: uint64 point count, then for each point a uint32
// count followed by that many uint32 image indices, all little-endian.
// `num_points_expected` (if >= 0) must match the file's count.
void ReadVisibility(const std::string& path, int64_t num_points_expected, PointCloud* cloud);
void WriteVisibility(const PointCloud& cloud, const std::string& path);

}  // namespace meshloc::mesh
