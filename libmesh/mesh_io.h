// Mesh and point-cloud files by extension (case-insensitive): .ply, .obj,
// .off, .drc (meshes); .ply, .xyz, .pwn, .drc (point clouds).
#pragma once

#include <string>

#include "libmesh/draco_io.h"
#include "libmesh/mesh.h"
#include "libmesh/ply_io.h"
#include "libmesh/point_cloud.h"

namespace meshloc::mesh {

// Format options of the writers that have any; the others ignore them.
struct MeshWriteOptions {
  PlyWriteOptions ply;
  DracoOptions draco;
};

// Each throws meshloc::Error naming the file for an unknown extension,
// listing the supported ones, and whatever the format's reader or writer
// throws. Point clouds from .ply come from its vertex element
// (ReadPlyPointCloud); writers are atomic.
Mesh ReadMesh(const std::string& path);
void WriteMesh(const Mesh& mesh, const std::string& path, const MeshWriteOptions& options = {});
// Also reads the vertices (with normals, colors and scalars) of an .obj or
// .off mesh, the formats that have no point-cloud form of their own.
PointCloud ReadPointCloud(const std::string& path);
void WritePointCloud(const PointCloud& cloud, const std::string& path, const MeshWriteOptions& options = {});

// True for extensions that only hold point clouds (.xyz, .pwn).
bool IsPointCloudOnlyExtension(const std::string& path);

}  // namespace meshloc::mesh
