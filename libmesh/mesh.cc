#include "libmesh/mesh.h"

#include <cmath>
#include <limits>
#include <sstream>

#include "libmesh/error.h"

namespace meshloc::mesh {
namespace {

template <typename Scalars>
auto FindByName(Scalars& scalars, const std::string& name) -> decltype(&scalars.front().values) {
  for (auto& s : scalars) {
    if (s.name == name) return &s.values;
  }
  return nullptr;
}

void CheckScalars(const std::vector<NamedScalar>& scalars,
                  size_t expected,
                  const char* kind,
                  const std::string& source) {
  for (const auto& s : scalars) {
    if (s.values.size() != expected) {
      throw Error({source, -1, std::string(kind) + " scalar '" + s.name + "'"},
                  "has " + std::to_string(s.values.size()) + " values, expected " + std::to_string(expected));
    }
  }
}

}  // namespace

const std::vector<float>* Mesh::FindVertexScalar(const std::string& name) const {
  return FindByName(vertex_scalars, name);
}
std::vector<float>* Mesh::FindVertexScalar(const std::string& name) {
  return FindByName(vertex_scalars, name);
}
const std::vector<float>* Mesh::FindFaceScalar(const std::string& name) const {
  return FindByName(face_scalars, name);
}

std::vector<float>& Mesh::AddVertexScalar(const std::string& name, float fill) {
  if (auto* existing = FindVertexScalar(name)) return *existing;
  vertex_scalars.push_back({name, std::vector<float>(positions.size(), fill)});
  return vertex_scalars.back().values;
}

std::vector<float>& Mesh::AddFaceScalar(const std::string& name, float fill) {
  if (auto* existing = FindByName(face_scalars, name)) return *existing;
  face_scalars.push_back({name, std::vector<float>(faces.size(), fill)});
  return face_scalars.back().values;
}

void Mesh::Validate(const std::string& source) const {
  const size_t nv = positions.size();
  const size_t nf = faces.size();
  if (nv > std::numeric_limits<uint32_t>::max()) {
    throw Error({source}, "more than 2^32-1 vertices cannot be indexed by uint32 faces");
  }
  for (size_t i = 0; i < nv; ++i) {
    if (!positions[i].allFinite()) throw Error({source, -1, "vertex " + std::to_string(i)}, "position is not finite");
  }
  if (!normals.empty()) {
    if (normals.size() != nv) {
      throw Error({source, -1, "normals"},
                  "has " + std::to_string(normals.size()) + " entries, expected " + std::to_string(nv));
    }
    for (size_t i = 0; i < nv; ++i) {
      if (!normals[i].allFinite()) throw Error({source, -1, "vertex " + std::to_string(i)}, "normal is not finite");
    }
  }
  if (!colors.empty() && colors.size() != nv) {
    throw Error({source, -1, "colors"},
                "has " + std::to_string(colors.size()) + " entries, expected " + std::to_string(nv));
  }
  for (size_t f = 0; f < nf; ++f) {
    for (uint32_t v : faces[f]) {
      if (v >= nv) {
        throw Error({source, -1, "face " + std::to_string(f)},
                    "vertex index " + std::to_string(v) + " out of range (" + std::to_string(nv) + " vertices)");
      }
    }
  }
  CheckScalars(vertex_scalars, nv, "vertex", source);
  CheckScalars(face_scalars, nf, "face", source);
  if (!wedge_uvs.empty() && wedge_uvs.size() != 3 * nf) {
    throw Error(
        {source, -1, "texture coordinates"},
        "has " + std::to_string(wedge_uvs.size()) + " wedges, expected 3 per face (" + std::to_string(3 * nf) + ")");
  }
  if (!face_texture.empty()) {
    if (face_texture.size() != nf) {
      throw Error({source, -1, "face texture indices"},
                  "has " + std::to_string(face_texture.size()) + " entries, expected " + std::to_string(nf));
    }
    for (size_t f = 0; f < nf; ++f) {
      const int32_t t = face_texture[f];
      if (t < -1 || t >= static_cast<int32_t>(textures.size())) {
        throw Error(
            {source, -1, "face " + std::to_string(f)},
            "texture index " + std::to_string(t) + " out of range (" + std::to_string(textures.size()) + " textures)");
      }
    }
  }
}

std::pair<Vec3f, Vec3f> Mesh::Bounds() const {
  Vec3f lo = Vec3f::Constant(std::numeric_limits<float>::infinity());
  Vec3f hi = -lo;
  for (const auto& p : positions) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  return {lo, hi};
}

size_t Mesh::MemoryBytes() const {
  size_t bytes = positions.capacity() * sizeof(Vec3f) + faces.capacity() * sizeof(Face) +
                 normals.capacity() * sizeof(Vec3f) + colors.capacity() * sizeof(Rgb8) +
                 wedge_uvs.capacity() * sizeof(Vec2f) + face_texture.capacity() * sizeof(int32_t);
  for (const auto& s : vertex_scalars) bytes += s.values.capacity() * sizeof(float);
  for (const auto& s : face_scalars) bytes += s.values.capacity() * sizeof(float);
  return bytes;
}

std::string Mesh::ToString() const {
  std::ostringstream out;
  out << "Mesh(vertices=" << NumVertices() << ", faces=" << NumFaces() << ", normals=" << (HasNormals() ? "yes" : "no")
      << ", colors=" << (HasColors() ? "yes" : "no");
  for (const auto& s : vertex_scalars) out << ", vertex." << s.name;
  for (const auto& s : face_scalars) out << ", face." << s.name;
  if (HasWedgeUvs()) out << ", uvs, textures=" << textures.size();
  out << ")";
  return out.str();
}

}  // namespace meshloc::mesh
