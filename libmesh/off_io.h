// OFF (Object File Format, as CGAL's example meshes): OFF, COFF (vertex
// colors), NOFF (normals), with comments; polygons are fan-triangulated.
#pragma once

#include <string>

#include "libmesh/mesh.h"

namespace meshloc::mesh {

Mesh ReadOffMesh(const std::string& path);
void WriteOffMesh(const Mesh& mesh, const std::string& path);

}  // namespace meshloc::mesh
