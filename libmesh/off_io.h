// OFF (Object File Format, as CGAL's example meshes): OFF, COFF (vertex
// colors), NOFF (normals) and CNOFF, with '#' comments anywhere and free
// whitespace; polygons are fan-triangulated.
//
// A vertex or face may spread over several lines; its optional trailing part
// (vertex color, face color) is the rest of the line its last coordinate or
// index is on. COFF colors are 0-255 integers or 0-1 floats, decided for the
// whole file (any component written with '.' or an exponent means floats);
// alpha and face colors are read and dropped. Binary OFF, texture
// coordinates (STOFF), homogeneous (4OFF) and n-D (nOFF) files are rejected.
#pragma once

#include <string>

#include "libmesh/mesh.h"

namespace meshloc::mesh {

// Throws meshloc::Error naming the file, the 1-based line and the vertex or
// face on malformed numbers, wrong token counts, out-of-range indices,
// non-finite coordinates and files shorter than the header's counts. Content
// after the header's number of faces is ignored with a warning, as CGAL does.
Mesh ReadOffMesh(const std::string& path);

// Writes OFF, COFF when the mesh has colors (integers 0-255), NOFF / CNOFF
// when it has normals; floats in shortest round-trip form. Atomic.
void WriteOffMesh(const Mesh& mesh, const std::string& path);

}  // namespace meshloc::mesh
