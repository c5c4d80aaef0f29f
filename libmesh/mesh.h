// The triangle mesh of the scene data model.
//
// Structure of arrays, every attribute one contiguous std::vector, so a
// 133 M-triangle mesh (Aachen AC15) costs 12 bytes a vertex position and
// 12 bytes a face plus whatever optional attributes it carries, with no
// per-vertex heap objects. Optional attributes are either empty or exactly
// sized (Validate() checks it).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace meshloc::mesh {

using Vec3f = Eigen::Vector3f;
using Vec2f = Eigen::Vector2f;
using Face = std::array<uint32_t, 3>;
using Rgb8 = std::array<uint8_t, 3>;

// A named float attribute with one value per vertex (or per face).
struct NamedScalar {
  std::string name;
  std::vector<float> values;
};

// A texture image referenced by faces; `path` is as written in the file that
// named it (relative paths are relative to that file's folder).
struct TextureRef {
  std::string path;
};

struct Mesh {
  std::vector<Vec3f> positions;  // world units (metres for metric datasets)
  std::vector<Face> faces;       // counter-clockwise seen from outside

  std::vector<Vec3f> normals;  // empty or one unit normal per vertex
  std::vector<Rgb8> colors;    // empty or one sRGB color per vertex

  std::vector<NamedScalar> vertex_scalars;  // e.g. "ao", "density", "quality"
  std::vector<NamedScalar> face_scalars;    // e.g. "quality" on faces

  // Wedge texture coordinates: empty or 3 per face (corner k of face f is
  // wedge_uvs[3f+k]); u right, v up (OBJ / PLY `texcoord` convention).
  std::vector<Vec2f> wedge_uvs;
  // Empty (every face uses textures[0], if any) or one index per face into
  // `textures`, -1 for an untextured face.
  std::vector<int32_t> face_texture;
  std::vector<TextureRef> textures;

  size_t NumVertices() const { return positions.size(); }
  size_t NumFaces() const { return faces.size(); }
  bool HasNormals() const { return !normals.empty(); }
  bool HasColors() const { return !colors.empty(); }
  bool HasWedgeUvs() const { return !wedge_uvs.empty(); }

  // Named scalars; nullptr if absent.
  const std::vector<float>* FindVertexScalar(const std::string& name) const;
  std::vector<float>* FindVertexScalar(const std::string& name);
  const std::vector<float>* FindFaceScalar(const std::string& name) const;
  // Returns the scalar `name`, creating it (sized to the vertices, filled with
  // `fill`) if absent.
  std::vector<float>& AddVertexScalar(const std::string& name, float fill = 0.0f);
  std::vector<float>& AddFaceScalar(const std::string& name, float fill = 0.0f);

  // Throws meshloc::Error (naming `source` and the offending element) when
  // an attribute has the wrong size, a face index is out of range, a
  // position or normal is not finite, or a face texture index is invalid.
  void Validate(const std::string& source) const;

  // Axis-aligned bounds of the positions; {+inf, -inf} for an empty mesh.
  std::pair<Vec3f, Vec3f> Bounds() const;

  // Bytes held by the arrays (capacity), for reports and memory budgets.
  size_t MemoryBytes() const;

  std::string ToString() const;
};

}  // namespace meshloc::mesh
