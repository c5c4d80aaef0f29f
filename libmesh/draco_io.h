// Draco (.drc) compressed meshes and point clouds through libdraco, keeping
// normals, colors, texture coordinates and named per-vertex scalars (stored
// as generic attributes with their names in Draco's attribute metadata).
#pragma once

#include <string>

#include "libmesh/mesh.h"
#include "libmesh/point_cloud.h"

namespace meshloc::mesh {

struct DracoOptions {
  int position_quantization_bits = 16;  // 0 = lossless (no quantization), else 1..30
  int normal_quantization_bits = 10;
  int texcoord_quantization_bits = 12;
  int scalar_quantization_bits = 0;  // generic attributes; 0 = lossless
  int compression_level = 7;         // 0 (fastest) .. 10 (smallest)
  void Check() const;
};

Mesh ReadDracoMesh(const std::string& path);
PointCloud ReadDracoPointCloud(const std::string& path);
void WriteDracoMesh(const Mesh& mesh, const std::string& path, const DracoOptions& options = {});
void WriteDracoPointCloud(const PointCloud& cloud, const std::string& path, const DracoOptions& options = {});

}  // namespace meshloc::mesh
