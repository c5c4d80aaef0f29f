// PLY (Stanford polygon format): ASCII and binary in both byte orders, with
// arbitrary vertex and face properties.
//
// Vertex properties x y z (float or double), nx ny nz, red green blue
// (uchar, or float/double in [0,1]) map to the Mesh / PointCloud fields;
// every other scalar vertex or face property becomes a NamedScalar (so
// PoissonRecon's `density`, MeshLab's `quality`, our `ao` survive). Face
// lists `vertex_indices` / `vertex_index` of any integer type are read; polygons
// with more than 3 corners are fan-triangulated. `texcoord` lists (6 floats)
// become wedge UVs, `texnumber` the face texture index, and "comment
// TextureFile <path>" lines the texture references (MeshLab's convention).
// Other elements (edges, materials) are skipped. Binary reading parses whole
// blocks with a fast path for the common fixed-size layouts.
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
  // Extra "comment" lines for the header (e.g. the producing tool).
  std::vector<std::string> comments;
};

// One property of a PLY element as declared in the header.
struct PlyProperty {
  std::string name;
  std::string type;        // "float", "uchar", ... (normalized: int8 -> char etc.)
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
// meshloc::Error naming the file and the element on malformed, truncated or
// non-finite input.
Mesh ReadPlyMesh(const std::string& path);
PointCloud ReadPlyPointCloud(const std::string& path);

// Written atomically (temporary file + rename).
void WritePlyMesh(const Mesh& mesh, const std::string& path, const PlyWriteOptions& options = {});
void WritePlyPointCloud(const PointCloud& cloud, const std::string& path, const PlyWriteOptions& options = {});

}  // namespace meshloc::mesh
