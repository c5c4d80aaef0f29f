// PLY (Stanford polygon format): ASCII and binary in both byte orders, with
// arbitrary vertex and face properties.
//
// Reading. Vertex properties x y z (any scalar type; required), nx ny nz,
// red green blue map to the Mesh / PointCloud fields. Colors of an integer
// type are clamped to [0, 255]; float/double colors are in [0, 1] and scaled
// by 255 and rounded. A group (normals, colors) is used only when all three
// of its properties are present; otherwise its members are scalars. Every
// other scalar vertex or face property becomes a NamedScalar converted to
// float (so PoissonRecon's `density`, MeshLab's `quality`, our `ao`, an
// `alpha` channel survive); list properties other than the ones below are
// skipped. Face lists `vertex_indices` / `vertex_index` of any integer type
// (with any integer count type) are read; polygons with more than 3 corners
// are fan-triangulated (corner 0, k, k+1), each triangle keeping the
// polygon's wedge UVs, texture index and face scalars. `texcoord` lists
// (2 floats per corner) become wedge UVs, `texnumber` the face texture
// index, and "comment TextureFile <path>" lines the texture references
// (MeshLab's convention). Other elements (edges, materials) are skipped in
// all three encodings. Header lines may end in "\r\n"; `obj_info` lines
// are ignored. ASCII records are one line each; blank lines are skipped.
// Binary data is read through one bounded buffer (a few MB beyond the
// result) with strided column copies for fixed-size vertex records and a
// direct path for `list uchar int|uint` triangles.
//
// Writing. x y z float, nx ny nz float (if present), red green blue uchar
// (if present), each vertex scalar as a float property; faces as
// `list uchar int vertex_indices` (what PoissonRecon, MeshLab and COLMAP
// write; `uint` for meshes with more than 2^31-1 vertices), `texcoord` as
// `list uchar float` (6 values) when wedge UVs exist, `texnumber` int when
// face_texture exists, face scalars as float, and one "comment TextureFile
// <path>" line per texture. ASCII output uses the shortest representation
// that reads back to the same float, so ASCII round trips are exact too.
#pragma once

#include <string>
#include <vector>

#include "libmesh/mesh.h"
#include "libmesh/point_cloud.h"

namespace meshloc::mesh {

enum class PlyFormat { kAscii, kBinaryLittleEndian, kBinaryBigEndian };
std::string PlyFormatToString(PlyFormat format);  // "ascii", "binary_little_endian", ...
PlyFormat PlyFormatFromString(const std::string& name);

struct PlyWriteOptions {
  PlyFormat format = PlyFormat::kBinaryLittleEndian;
  // Extra "comment" lines for the header (e.g. the producing tool); each
  // must be a single line.
  std::vector<std::string> comments;

  // Throws meshloc::Error naming the bad field.
  void Check() const;
};

// One property of a PLY element as declared in the header.
struct PlyProperty {
  std::string name;
  std::string type;  // "float", "uchar", ... (normalized: int8 -> char etc.)
  bool is_list = false;
  std::string count_type;  // list count type, if is_list
};

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

struct PlyHeader {
  PlyFormat format = PlyFormat::kAscii;
  std::vector<PlyElement> elements;
  std::vector<std::string> comments;
  size_t header_bytes = 0;  // offset of the first data byte
};

// Reads just the header; throws meshloc::Error naming the file and line.
PlyHeader ReadPlyHeader(const std::string& path);

// Every reader validates the result (Mesh::Validate) and throws
// meshloc::Error naming the file and the line (ASCII and header: the 1-based
// text line) and the element ("face 17") on malformed, truncated or
// non-finite input, out-of-range or negative face indices, faces with fewer
// than 3 corners, and element counts that the file's size cannot hold
// (checked before anything is allocated). ReadPlyPointCloud reads the
// vertex element and skips every other element, faces included.
Mesh ReadPlyMesh(const std::string& path);
PointCloud ReadPlyPointCloud(const std::string& path);

// Written atomically (temporary file + rename). Throw meshloc::Error naming
// the path when the data fails Validate(), a scalar name is empty, contains
// whitespace, repeats or collides with a property written above (x, red,
// texcoord, ...), a texture path cannot be stored in a comment line, or the
// file cannot be written; no file is left behind then.
void WritePlyMesh(const Mesh& mesh, const std::string& path, const PlyWriteOptions& options = {});
void WritePlyPointCloud(const PointCloud& cloud, const std::string& path, const PlyWriteOptions& options = {});

}  // namespace meshloc::mesh
