// Wavefront OBJ + MTL: positions, optional vertex colors (the "v x y z r g b"
// extension), normals, texture coordinates as wedge UVs, and materials whose
// `map_Kd` image becomes a texture reference. Polygons are fan-triangulated.
#pragma once

#include <string>

#include "libmesh/mesh.h"

namespace meshloc::mesh {

// Reads `path` and the MTL libraries it names (relative to its folder).
// Texture paths are kept as written in the MTL, relative to the OBJ folder.
Mesh ReadObjMesh(const std::string& path);

// Writes `path` and, when the mesh has textures, `<stem>.mtl` beside it with
// one material per texture (`map_Kd` = TextureRef::path). Texture images are
// not copied. Both files are written atomically.
void WriteObjMesh(const Mesh& mesh, const std::string& path);

}  // namespace meshloc::mesh
