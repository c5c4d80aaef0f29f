// Draco (.drc) compressed meshes and point clouds through libdraco, keeping
// normals, colors, texture coordinates, texture references and named
// per-vertex scalars.
//
// Layout written:
// - POSITION, NORMAL (float32), COLOR (uint8 x3) per vertex; every per-vertex
//   scalar a GENERIC float32 attribute whose attribute metadata entry "name"
//   holds its name.
// - Meshes with wedge UVs: Draco attributes live on points, so each distinct
//   (vertex, uv, face texture) combination becomes a point; TEX_COORD holds
//   the UVs, a GENERIC uint32 attribute "meshloc_vertex_index" the mesh
//   vertex of each point, a GENERIC int32 "meshloc_face_texture" the face
//   texture, and geometry metadata "meshloc_num_textures" and
//   "meshloc_texture_<i>" the texture paths. Face scalars are not stored
//   (warning).
//
// Encoding method and what survives:
// - All quantization bits 0 (lossless) and no wedge UVs: sequential encoding;
//   the mesh reads back identical (same vertex and face order, values bit
//   for bit).
// - Wedge UVs: Edgebreaker (sequential would store each vertex's values once
//   per seam copy). Values are exact when lossless; vertex order is
//   restored through meshloc_vertex_index, face order and the corner
//   rotation of faces are Edgebreaker's. Degenerate faces (repeated vertex)
//   and isolated vertices are dropped by Edgebreaker.
// - Quantized: Draco's choice by compression level (Edgebreaker for meshes,
//   k-d tree for point clouds); order changes and Edgebreaker drops
//   degenerate faces and isolated vertices and may split non-manifold
//   vertices. Draco quantizes an attribute on a grid spanning its largest
//   extent `range` with 2^bits - 1 steps, so a position moves by at most
//   range / (2 * (2^bits - 1)) per coordinate, less than range / 2^bits.
//
// Reading groups Draco points into mesh vertices by meshloc_vertex_index
// when present, otherwise by the tuple of value indices of the per-vertex
// attributes (position, normal, color, scalars), so files from other
// producers keep one vertex per shared position and their seams become
// wedge UVs. GENERIC attributes with more than one component are skipped
// (warning); unnamed scalars are called "generic_<attribute id>".
#pragma once

#include <string>

#include "libmesh/mesh.h"
#include "libmesh/point_cloud.h"

namespace meshloc::mesh {

struct DracoOptions {
  int position_quantization_bits = 16;  // 0 = lossless (no quantization), else 1..30
  int normal_quantization_bits = 10;    // 0 = lossless, else 1..30 (octahedral)
  int texcoord_quantization_bits = 12;  // 0 = lossless, else 1..30
  int scalar_quantization_bits = 0;     // float generic attributes; 0 = lossless, else 1..30
  int compression_level = 7;            // 0 (fastest) .. 10 (smallest); Draco speed = 10 - level
  // Throws meshloc::Error naming the bad field.
  void Check() const;
};

// Throw meshloc::Error naming the file for a missing, empty, truncated or
// corrupt file (libdraco's message included), and for a point-cloud file
// given to ReadDracoMesh. ReadDracoPointCloud also reads a mesh file's points.
Mesh ReadDracoMesh(const std::string& path);
PointCloud ReadDracoPointCloud(const std::string& path);

// Encode to memory, then write atomically. Point clouds: visibility lists
// are not stored (warning); lossless uses sequential encoding (order kept).
void WriteDracoMesh(const Mesh& mesh, const std::string& path, const DracoOptions& options = {});
void WriteDracoPointCloud(const PointCloud& cloud, const std::string& path, const DracoOptions& options = {});

}  // namespace meshloc::mesh
