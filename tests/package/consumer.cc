// Links meshloc's installed libraries and uses one call of each kind of
// dependency (format I/O, hashing, cameras): proof that find_package(meshloc)
// gives a working build outside the tree.
#include <cstdio>

#include "libmesh/camera.h"
#include "libmesh/hash.h"
#include "libmesh/mesh.h"
#include "libmesh/ply_io.h"

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  meshloc::mesh::Mesh mesh;
  mesh.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  mesh.faces = {{0, 1, 2}};
  meshloc::mesh::WritePlyMesh(mesh, argv[1]);
  const auto back = meshloc::mesh::ReadPlyMesh(argv[1]);
  const auto camera = meshloc::Camera::Create(meshloc::CameraModelId::kPinhole, 640, 480, {500, 500, 320, 240});
  std::printf(
      "%zu faces, hash %s, %s\n", back.NumFaces(), meshloc::HashFile(argv[1]).c_str(), camera.ToString().c_str());
  return back.NumFaces() == 1 ? 0 : 1;
}
