#include "libmesh/surface_trim.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <unordered_map>

#include "libmesh/error.h"

namespace meshloc::mesh {
namespace {

// A cut closer than this fraction of its edge to an end is moved onto that
// end (the boundary moves by at most 0.1 % of an edge).
constexpr float kSnapFraction = 1e-3f;

// Vertex attributes interpolated together: the new vertex on edge (a, b) at
// parameter t takes (1 - t) of a and t of b.
class VertexBuilder {
 public:
  explicit VertexBuilder(const Mesh& in) : in_(in) {
    out_.vertex_scalars.resize(in.vertex_scalars.size());
    for (size_t i = 0; i < in.vertex_scalars.size(); ++i) out_.vertex_scalars[i].name = in.vertex_scalars[i].name;
  }
  uint32_t Copy(uint32_t v) {
    out_.positions.push_back(in_.positions[v]);
    if (in_.HasNormals()) out_.normals.push_back(in_.normals[v]);
    if (in_.HasColors()) out_.colors.push_back(in_.colors[v]);
    for (size_t i = 0; i < in_.vertex_scalars.size(); ++i)
      out_.vertex_scalars[i].values.push_back(in_.vertex_scalars[i].values[v]);
    return static_cast<uint32_t>(out_.positions.size() - 1);
  }
  uint32_t Lerp(uint32_t a, uint32_t b, float t) {
    out_.positions.push_back((1.0f - t) * in_.positions[a] + t * in_.positions[b]);
    if (in_.HasNormals()) out_.normals.push_back(((1.0f - t) * in_.normals[a] + t * in_.normals[b]).normalized());
    if (in_.HasColors()) {
      Rgb8 c;
      for (int k = 0; k < 3; ++k)
        c[k] = static_cast<uint8_t>(std::lround((1.0f - t) * in_.colors[a][k] + t * in_.colors[b][k]));
      out_.colors.push_back(c);
    }
    for (size_t i = 0; i < in_.vertex_scalars.size(); ++i) {
      const auto& v = in_.vertex_scalars[i].values;
      out_.vertex_scalars[i].values.push_back((1.0f - t) * v[a] + t * v[b]);
    }
    return static_cast<uint32_t>(out_.positions.size() - 1);
  }
  Mesh& out() { return out_; }

 private:
  const Mesh& in_;
  Mesh out_;
};

uint32_t Find(std::vector<uint32_t>& parent, uint32_t v) {
  while (parent[v] != v) {
    parent[v] = parent[parent[v]];
    v = parent[v];
  }
  return v;
}

}  // namespace

void SurfaceTrimOptions::Check() const {
  ThrowUnless(std::isfinite(threshold), {"", -1, "threshold"}, "must be finite");
  ThrowUnless(
      island_area_fraction >= 0.0 && island_area_fraction < 1.0, {"", -1, "island_area_fraction"}, "must be in [0, 1)");
  ThrowUnless(!scalar.empty(), {"", -1, "scalar"}, "must name a vertex scalar");
}

Json SurfaceTrimReport::ToJson() const {
  return Json{{"vertices_before", vertices_before},
              {"faces_before", faces_before},
              {"vertices_after", vertices_after},
              {"faces_after", faces_after},
              {"faces_split", faces_split},
              {"islands_removed", islands_removed}};
}

Mesh TrimSurface(const Mesh& mesh,
                 const SurfaceTrimOptions& options,
                 SurfaceTrimReport* report,
                 const std::string& source) {
  options.Check();
  const std::vector<float>* scalar = mesh.FindVertexScalar(options.scalar);
  ThrowUnless(scalar != nullptr, {source, -1, "vertex scalar '" + options.scalar + "'"}, "is absent; cannot trim");
  SurfaceTrimReport local;
  local.vertices_before = mesh.NumVertices();
  local.faces_before = mesh.NumFaces();
  const float threshold = static_cast<float>(options.threshold);
  const auto& s = *scalar;
  auto kept = [&](uint32_t v) { return s[v] >= threshold; };

  VertexBuilder builder(mesh);
  std::vector<uint32_t> copied(mesh.NumVertices(), UINT32_MAX);
  auto copy = [&](uint32_t v) {
    if (copied[v] == UINT32_MAX) copied[v] = builder.Copy(v);
    return copied[v];
  };
  std::unordered_map<uint64_t, uint32_t> cut;
  auto cut_vertex = [&](uint32_t in_vertex, uint32_t out_vertex) {
    const uint32_t a = std::min(in_vertex, out_vertex), b = std::max(in_vertex, out_vertex);
    const uint64_t key = (uint64_t{a} << 32) | b;
    auto it = cut.find(key);
    if (it != cut.end()) return it->second;
    const float t = std::clamp((threshold - s[a]) / (s[b] - s[a]), 0.0f, 1.0f);
    // A crossing at (or within kSnapFraction of) an end is that end: the
    // density is a depth with few distinct values, so many kept vertices sit
    // exactly at the threshold, and a new vertex there would be a coincident
    // copy with zero-length edges and zero-area faces (4,094 such edges in
    // the demo's p9), which later stages (the simplifier) must not see.
    const uint32_t v = t <= kSnapFraction ? copy(a) : t >= 1.0f - kSnapFraction ? copy(b) : builder.Lerp(a, b, t);
    cut.emplace(key, v);
    return v;
  };
  std::vector<Face> faces;
  faces.reserve(mesh.NumFaces());
  // A split face whose cut vertices snapped onto a corner collapses to a
  // segment or a point: it has no area and is left out.
  auto push = [&](const Face& f) {
    if (f[0] != f[1] && f[1] != f[2] && f[2] != f[0]) faces.push_back(f);
  };
  for (const Face& f : mesh.faces) {
    const int n = kept(f[0]) + kept(f[1]) + kept(f[2]);
    if (n == 0) continue;
    if (n == 3) {
      faces.push_back({copy(f[0]), copy(f[1]), copy(f[2])});
      continue;
    }
    ++local.faces_split;
    // Rotate (keeping the orientation) so that corner 0 is the lone kept
    // corner (n == 1) or the lone dropped one (n == 2).
    int r = 0;
    for (int k = 0; k < 3; ++k) {
      if ((n == 1) == kept(f[k])) r = k;
    }
    const uint32_t a = f[r], b = f[(r + 1) % 3], c = f[(r + 2) % 3];
    if (n == 1) {
      push({copy(a), cut_vertex(a, b), cut_vertex(a, c)});
    } else {
      const uint32_t ab = cut_vertex(b, a), ac = cut_vertex(c, a);
      push({ab, copy(b), copy(c)});
      push({ab, copy(c), ac});
    }
  }
  Mesh& out = builder.out();

  // Islands: connected pieces (through shared vertices) of small area.
  const size_t nv = out.positions.size();
  std::vector<uint32_t> parent(nv);
  std::iota(parent.begin(), parent.end(), 0u);
  for (const Face& f : faces) {
    const uint32_t r0 = Find(parent, f[0]);
    parent[Find(parent, f[1])] = r0;
    parent[Find(parent, f[2])] = r0;
  }
  std::vector<double> area(nv, 0.0);
  double total_area = 0.0;
  std::vector<double> face_area(faces.size());
  for (size_t i = 0; i < faces.size(); ++i) {
    const Face& f = faces[i];
    face_area[i] =
        0.5 * static_cast<double>(
                  (out.positions[f[1]] - out.positions[f[0]]).cross(out.positions[f[2]] - out.positions[f[0]]).norm());
    area[Find(parent, f[0])] += face_area[i];
    total_area += face_area[i];
  }
  std::vector<char> drop_root(nv, 0);
  if (options.island_area_fraction > 0.0) {
    for (uint32_t v = 0; v < nv; ++v) {
      if (parent[v] == v && area[v] > 0.0 && area[v] < options.island_area_fraction * total_area) {
        drop_root[v] = 1;
        ++local.islands_removed;
      }
    }
  }
  // Keep the faces of large pieces and compact the vertices.
  std::vector<uint32_t> remap(nv, UINT32_MAX);
  Mesh result;
  result.vertex_scalars.resize(out.vertex_scalars.size());
  for (size_t i = 0; i < out.vertex_scalars.size(); ++i) result.vertex_scalars[i].name = out.vertex_scalars[i].name;
  auto take = [&](uint32_t v) {
    if (remap[v] == UINT32_MAX) {
      remap[v] = static_cast<uint32_t>(result.positions.size());
      result.positions.push_back(out.positions[v]);
      if (out.HasNormals()) result.normals.push_back(out.normals[v]);
      if (out.HasColors()) result.colors.push_back(out.colors[v]);
      for (size_t k = 0; k < out.vertex_scalars.size(); ++k)
        result.vertex_scalars[k].values.push_back(out.vertex_scalars[k].values[v]);
    }
    return remap[v];
  };
  for (const Face& f : faces) {
    if (drop_root[Find(parent, f[0])]) continue;
    result.faces.push_back({take(f[0]), take(f[1]), take(f[2])});
  }
  local.vertices_after = result.NumVertices();
  local.faces_after = result.NumFaces();
  if (report != nullptr) *report = local;
  return result;
}

}  // namespace meshloc::mesh
