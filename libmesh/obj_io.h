// Wavefront OBJ + MTL: positions, optional vertex colors (the "v x y z r g b"
// extension, components in [0, 1]), normals, texture coordinates as wedge UVs,
// and materials whose `map_Kd` image becomes a texture reference. Polygons
// are fan-triangulated.
//
// Reading:
// - Face corners may be v, v/vt, v//vn or v/vt/vn with 1-based or negative
//   (relative to the elements defined so far) indices; an element must be
//   defined before a face uses it.
// - Positions are never duplicated: texture seams live in the wedge UVs.
//   Faces without vt (in a file where others have them) get (0, 0) wedges.
// - OBJ normals are per corner, Mesh normals per vertex: a vertex whose
//   corners all reference the same normal value keeps it as written; one
//   whose corners differ gets the normalized mean of their unit normals; one
//   without any gets its area-weighted face normal (isolated vertices 0).
// - `usemtl` selects the face texture: one TextureRef per MTL material with
//   a map_Kd (in the order the libraries define them), -1 for faces of
//   materials without one, of undefined materials or before any usemtl.
// - A missing MTL file is a warning (spdlog), not an error: such files are
//   common, and their faces read as untextured. Texture images are not
//   opened; their paths are only recorded.
#pragma once

#include <string>

#include "libmesh/mesh.h"

namespace meshloc::mesh {

// Reads `path` and the MTL libraries it names (relative to its folder).
// TextureRef paths are relative to the OBJ's folder (an MTL in a subfolder
// has its texture paths prefixed with that subfolder). Throws meshloc::Error
// naming the file (OBJ or MTL), the 1-based line and the element on
// malformed numbers, wrong token counts, out-of-range or zero indices,
// non-finite values and inconsistent colors.
Mesh ReadObjMesh(const std::string& path);

// Writes `path` and, when the mesh has textures, `<stem>.mtl` beside it with
// one material `texture_<i>` per texture (map_Kd = TextureRef::path, written
// as is, so it stays relative to the folder the mesh came from) and
// `untextured` for faces with texture -1. Vertex colors as "v x y z r g b";
// vt lines are the wedge UVs deduplicated per vertex; vn one per vertex.
// The MTL is committed before the OBJ, both atomically. Texture images are
// not copied.
void WriteObjMesh(const Mesh& mesh, const std::string& path);

}  // namespace meshloc::mesh
