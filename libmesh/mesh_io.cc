#include "libmesh/mesh_io.h"

#include <filesystem>

#include "libmesh/error.h"
#include "libmesh/io_internal.h"
#include "libmesh/obj_io.h"
#include "libmesh/off_io.h"
#include "libmesh/xyz_io.h"

namespace meshloc::mesh {
namespace {

using io::LowerExtension;

[[noreturn]] void ThrowUnknown(const std::string& path, const char* what, const char* supported) {
  const std::string ext = std::filesystem::path(path).extension().string();
  throw Error({path}, "unknown " + std::string(what) + " file extension '" + ext + "' (supported: " + supported + ")");
}

constexpr const char* kMeshExtensions = ".ply, .obj, .off, .drc";
constexpr const char* kPointCloudExtensions = ".ply, .xyz, .pwn, .drc, .obj, .off";

// The vertices of a mesh file, with their attributes, as a point cloud.
PointCloud VerticesAsPointCloud(Mesh mesh) {
  PointCloud cloud;
  cloud.positions = std::move(mesh.positions);
  cloud.normals = std::move(mesh.normals);
  cloud.colors = std::move(mesh.colors);
  cloud.scalars = std::move(mesh.vertex_scalars);
  return cloud;
}

}  // namespace

bool IsPointCloudOnlyExtension(const std::string& path) {
  const std::string ext = LowerExtension(path);
  return ext == ".xyz" || ext == ".pwn";
}

Mesh ReadMesh(const std::string& path) {
  const std::string ext = LowerExtension(path);
  if (ext == ".ply") return ReadPlyMesh(path);
  if (ext == ".obj") return ReadObjMesh(path);
  if (ext == ".off") return ReadOffMesh(path);
  if (ext == ".drc") return ReadDracoMesh(path);
  ThrowUnknown(path, "mesh", kMeshExtensions);
}

void WriteMesh(const Mesh& mesh, const std::string& path, const MeshWriteOptions& options) {
  const std::string ext = LowerExtension(path);
  if (ext == ".ply") return WritePlyMesh(mesh, path, options.ply);
  if (ext == ".obj") return WriteObjMesh(mesh, path);
  if (ext == ".off") return WriteOffMesh(mesh, path);
  if (ext == ".drc") return WriteDracoMesh(mesh, path, options.draco);
  ThrowUnknown(path, "mesh", kMeshExtensions);
}

PointCloud ReadPointCloud(const std::string& path) {
  const std::string ext = LowerExtension(path);
  if (ext == ".ply") return ReadPlyPointCloud(path);
  if (ext == ".xyz" || ext == ".pwn") return ReadXyzPointCloud(path);
  if (ext == ".drc") return ReadDracoPointCloud(path);
  if (ext == ".obj") return VerticesAsPointCloud(ReadObjMesh(path));
  if (ext == ".off") return VerticesAsPointCloud(ReadOffMesh(path));
  ThrowUnknown(path, "point cloud", kPointCloudExtensions);
}

void WritePointCloud(const PointCloud& cloud, const std::string& path, const MeshWriteOptions& options) {
  const std::string ext = LowerExtension(path);
  if (ext == ".ply") return WritePlyPointCloud(cloud, path, options.ply);
  if (ext == ".xyz" || ext == ".pwn") return WriteXyzPointCloud(cloud, path);
  if (ext == ".drc") return WriteDracoPointCloud(cloud, path, options.draco);
  ThrowUnknown(path, "point cloud", ".ply, .xyz, .pwn, .drc");
}

}  // namespace meshloc::mesh
