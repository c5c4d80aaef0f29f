// Mesh and point-cloud files by extension: .ply, .obj, .off, .drc (meshes);
// .ply, .xyz, .pwn, .drc (point clouds).
#pragma once

#include <string>

#include "libmesh/draco_io.h"
#include "libmesh/mesh.h"
#include "libmesh/ply_io.h"
#include "libmesh/point_cloud.h"

namespace meshloc::mesh {

struct MeshWriteOptions {
  PlyWriteOptions ply;
  DracoOptions draco;
};

// Throw meshloc::Error for an unknown extension, listing the supported ones.
Mesh ReadMesh(const std::string& path);
void WriteMesh(const Mesh& mesh, const std::string& path, const MeshWriteOptions& options = {});
PointCloud ReadPointCloud(const std::string& path);
void WritePointCloud(const PointCloud& cloud, const std::string& path, const MeshWriteOptions& options = {});

}  // namespace meshloc::mesh
