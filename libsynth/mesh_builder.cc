#include "libsynth/mesh_builder.h"

#include <cmath>
#include <limits>
#include <numbers>

#include "libmesh/error.h"

namespace meshloc::synth {

using Eigen::Vector2f;
using Eigen::Vector3f;

MeshBuilder::MeshBuilder(TextureAtlas* atlas, float tessellation_m) : atlas_(atlas), tessellation_m_(tessellation_m) {
  ThrowUnless(atlas != nullptr && tessellation_m > 0.0f,
              {"", -1, "tessellation_m"},
              "mesh builder needs an atlas and a positive tessellation");
}

int MeshBuilder::Segments(float length) const {
  return std::max(1, static_cast<int>(std::ceil(length / tessellation_m_ - 1e-3f)));
}

uint32_t MeshBuilder::AddVertex(const Vector3f& p, const Vector3f& n, const Vector2f& m, int chart) {
  positions_.push_back(p);
  normals_.push_back(n);
  material_.push_back(m);
  chart_.push_back(chart);
  return static_cast<uint32_t>(positions_.size() - 1);
}

void MeshBuilder::AddGrid(const Vector3f& origin,
                          const Vector3f& axis_s,
                          const Vector3f& axis_t,
                          const std::vector<float>& s_breaks,
                          const std::vector<float>& t_breaks,
                          const std::function<bool(int, int)>& keep,
                          int chart,
                          const Vector2f& material_origin) {
  // Fine grid lines and the break interval each fine cell belongs to.
  auto subdivide = [&](const std::vector<float>& breaks, std::vector<float>* lines, std::vector<int>* interval) {
    for (size_t i = 0; i + 1 < breaks.size(); ++i) {
      const float a = breaks[i];
      const float b = breaks[i + 1];
      if (!(b > a)) continue;
      const int n = Segments(b - a);
      for (int q = 0; q < n; ++q) {
        lines->push_back(a + (b - a) * static_cast<float>(q) / static_cast<float>(n));
        interval->push_back(static_cast<int>(i));
      }
    }
    if (!lines->empty()) lines->push_back(breaks.back());
  };
  std::vector<float> s_lines, t_lines;
  std::vector<int> s_interval, t_interval;
  subdivide(s_breaks, &s_lines, &s_interval);
  subdivide(t_breaks, &t_lines, &t_interval);
  if (s_lines.empty() || t_lines.empty()) return;
  const Vector3f normal = axis_s.cross(axis_t).normalized();
  const size_t ns = s_lines.size();
  constexpr uint32_t kUnset = std::numeric_limits<uint32_t>::max();
  std::vector<uint32_t> index(ns * t_lines.size(), kUnset);
  auto vertex = [&](size_t a, size_t b) {
    uint32_t& id = index[b * ns + a];
    if (id == kUnset) {
      const float s = s_lines[a];
      const float t = t_lines[b];
      id = AddVertex(origin + s * axis_s + t * axis_t, normal, material_origin + Vector2f(s, t), chart);
    }
    return id;
  };
  for (size_t b = 0; b + 1 < t_lines.size(); ++b) {
    for (size_t a = 0; a + 1 < ns; ++a) {
      if (!keep(s_interval[a], t_interval[b])) continue;
      const uint32_t v00 = vertex(a, b), v10 = vertex(a + 1, b), v11 = vertex(a + 1, b + 1), v01 = vertex(a, b + 1);
      AddFace(v00, v10, v11);
      AddFace(v00, v11, v01);
    }
  }
}

void MeshBuilder::AddQuad(const std::array<Vector3f, 4>& p,
                          const std::array<Vector2f, 4>& m,
                          int chart,
                          bool subdivide) {
  const Vector3f cross = (p[2] - p[0]).cross(p[3] - p[1]);
  if (!(cross.norm() > 1e-12f)) return;
  const Vector3f normal = cross.normalized();
  const int ns = subdivide ? Segments(std::max((p[1] - p[0]).norm(), (p[2] - p[3]).norm())) : 1;
  const int nt = subdivide ? Segments(std::max((p[3] - p[0]).norm(), (p[2] - p[1]).norm())) : 1;
  const uint32_t first = static_cast<uint32_t>(positions_.size());
  for (int j = 0; j <= nt; ++j) {
    const float t = static_cast<float>(j) / static_cast<float>(nt);
    for (int i = 0; i <= ns; ++i) {
      const float s = static_cast<float>(i) / static_cast<float>(ns);
      const float w00 = (1 - s) * (1 - t), w10 = s * (1 - t), w11 = s * t, w01 = (1 - s) * t;
      AddVertex(w00 * p[0] + w10 * p[1] + w11 * p[2] + w01 * p[3],
                normal,
                w00 * m[0] + w10 * m[1] + w11 * m[2] + w01 * m[3],
                chart);
    }
  }
  const uint32_t row = static_cast<uint32_t>(ns + 1);
  for (int j = 0; j < nt; ++j) {
    for (int i = 0; i < ns; ++i) {
      const uint32_t v00 = first + static_cast<uint32_t>(j) * row + static_cast<uint32_t>(i);
      AddFace(v00, v00 + 1, v00 + row + 1);
      AddFace(v00, v00 + row + 1, v00 + row);
    }
  }
}

void MeshBuilder::AddTriangle(const std::array<Vector3f, 3>& p, const std::array<Vector2f, 3>& m, int chart) {
  const Vector3f cross = (p[1] - p[0]).cross(p[2] - p[0]);
  if (!(cross.norm() > 1e-12f)) return;
  const Vector3f normal = cross.normalized();
  const float longest = std::max({(p[1] - p[0]).norm(), (p[2] - p[1]).norm(), (p[0] - p[2]).norm()});
  const int n = Segments(longest);
  const uint32_t first = static_cast<uint32_t>(positions_.size());
  // Row j (along p0->p2) holds n - j + 1 vertices.
  std::vector<uint32_t> row_start(n + 1);
  for (int j = 0; j <= n; ++j) {
    row_start[j] = static_cast<uint32_t>(positions_.size()) - first;
    for (int i = 0; i + j <= n; ++i) {
      const float a = static_cast<float>(i) / static_cast<float>(n);
      const float b = static_cast<float>(j) / static_cast<float>(n);
      AddVertex(
          p[0] + a * (p[1] - p[0]) + b * (p[2] - p[0]), normal, m[0] + a * (m[1] - m[0]) + b * (m[2] - m[0]), chart);
    }
  }
  auto id = [&](int i, int j) { return first + row_start[j] + static_cast<uint32_t>(i); };
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i + j < n; ++i) {
      AddFace(id(i, j), id(i + 1, j), id(i, j + 1));
      if (i + j < n - 1) AddFace(id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
    }
  }
}

void MeshBuilder::AddChartedRect(const std::array<Vector3f, 4>& p,
                                 int texture,
                                 float texel_m,
                                 std::shared_ptr<const SurfacePainter> painter,
                                 const Vector2f& material_origin,
                                 bool subdivide) {
  const float w = (p[1] - p[0]).norm();
  const float h = (p[3] - p[0]).norm();
  if (!(w > 1e-6f && h > 1e-6f)) return;
  const int chart = atlas_->AddChart(texture, material_origin, Vector2f(w, h), texel_m, std::move(painter));
  const Vector2f& o = material_origin;
  AddQuad(p, {o, o + Vector2f(w, 0), o + Vector2f(w, h), o + Vector2f(0, h)}, chart, subdivide);
}

namespace {

// The faces of box [lo, hi] of frame f, counter-clockwise from outside, in
// the order -x, +x, -y, +y, -z, +z.
std::array<std::array<Vector3f, 4>, 6> BoxQuads(const Frame& f, const Vector3f& lo, const Vector3f& hi) {
  auto P = [&](float a, float b, float c) { return f(a, b, c); };
  const float x0 = lo.x(), y0 = lo.y(), z0 = lo.z(), x1 = hi.x(), y1 = hi.y(), z1 = hi.z();
  return {{
      {P(x0, y1, z0), P(x0, y0, z0), P(x0, y0, z1), P(x0, y1, z1)},
      {P(x1, y0, z0), P(x1, y1, z0), P(x1, y1, z1), P(x1, y0, z1)},
      {P(x0, y0, z0), P(x1, y0, z0), P(x1, y0, z1), P(x0, y0, z1)},
      {P(x1, y1, z0), P(x0, y1, z0), P(x0, y1, z1), P(x1, y1, z1)},
      {P(x0, y1, z0), P(x1, y1, z0), P(x1, y0, z0), P(x0, y0, z0)},
      {P(x0, y0, z1), P(x1, y0, z1), P(x1, y1, z1), P(x0, y1, z1)},
  }};
}

}  // namespace

void MeshBuilder::AddBox(const Frame& f,
                         const Vector3f& lo,
                         const Vector3f& hi,
                         unsigned face_mask,
                         int texture,
                         float texel_m,
                         std::shared_ptr<const SurfacePainter> painter,
                         const Vector2f& material_origin) {
  const auto quads = BoxQuads(f, lo, hi);
  const float extent = (hi - lo).maxCoeff() + 1.0f;
  for (unsigned k = 0; k < 6; ++k) {
    if ((face_mask & (1u << k)) == 0) continue;
    AddChartedRect(
        quads[k], texture, texel_m, painter, material_origin + Vector2f(0.0f, extent * static_cast<float>(k)));
  }
}

void MeshBuilder::AddBoxOnChart(const Frame& f, const Vector3f& lo, const Vector3f& hi, unsigned face_mask, int chart) {
  const auto quads = BoxQuads(f, lo, hi);
  const Vector2f o = atlas_->chart(chart).origin_m;
  for (unsigned k = 0; k < 6; ++k) {
    if ((face_mask & (1u << k)) == 0) continue;
    const auto& p = quads[k];
    const float w = (p[1] - p[0]).norm();
    const float h = (p[3] - p[0]).norm();
    AddQuad(p, {o, o + Vector2f(w, 0), o + Vector2f(w, h), o + Vector2f(0, h)}, chart);
  }
}

void MeshBuilder::AddCylinder(const Vector3f& base,
                              float radius,
                              float top_radius,
                              float height,
                              int segments,
                              bool top_cap,
                              int texture,
                              float texel_m,
                              std::shared_ptr<const SurfacePainter> painter,
                              const Vector2f& material_origin,
                              bool inward) {
  const float circumference = 2.0f * std::numbers::pi_v<float> * radius;
  const int chart = atlas_->AddChart(texture, material_origin, Vector2f(circumference, height), texel_m, painter);
  const int rows = Segments(height);
  const uint32_t first = static_cast<uint32_t>(positions_.size());
  const float slope = (radius - top_radius) / height;
  for (int j = 0; j <= rows; ++j) {
    const float t = static_cast<float>(j) / static_cast<float>(rows);
    const float r = radius + (top_radius - radius) * t;
    for (int q = 0; q <= segments; ++q) {
      const float angle =
          2.0f * std::numbers::pi_v<float> * static_cast<float>(q % segments) / static_cast<float>(segments);
      const float c = std::cos(angle), s = std::sin(angle);
      const Vector3f normal = Vector3f(c, s, slope).normalized();
      AddVertex(
          base + Vector3f(r * c, r * s, t * height),
          inward ? Vector3f(-normal) : normal,
          material_origin + Vector2f(circumference * static_cast<float>(q) / static_cast<float>(segments), t * height),
          chart);
    }
  }
  const uint32_t row = static_cast<uint32_t>(segments + 1);
  for (int j = 0; j < rows; ++j) {
    for (int q = 0; q < segments; ++q) {
      const uint32_t v00 = first + static_cast<uint32_t>(j) * row + static_cast<uint32_t>(q);
      if (inward) {
        AddFace(v00, v00 + row + 1, v00 + 1);
        AddFace(v00, v00 + row, v00 + row + 1);
      } else {
        AddFace(v00, v00 + 1, v00 + row + 1);
        AddFace(v00, v00 + row + 1, v00 + row);
      }
    }
  }
  if (!top_cap || !(top_radius > 0.0f)) return;
  const Vector2f cap_origin = material_origin + Vector2f(0.0f, height + 1.0f);
  const int cap_chart =
      atlas_->AddChart(texture, cap_origin, Vector2f(2 * top_radius, 2 * top_radius), texel_m, std::move(painter));
  const Vector3f top = base + Vector3f(0, 0, height);
  const uint32_t center = AddVertex(top, Vector3f::UnitZ(), cap_origin + Vector2f(top_radius, top_radius), cap_chart);
  const uint32_t ring = static_cast<uint32_t>(positions_.size());
  for (int q = 0; q < segments; ++q) {
    const float angle = 2.0f * std::numbers::pi_v<float> * static_cast<float>(q) / static_cast<float>(segments);
    const Vector2f d(std::cos(angle) * top_radius, std::sin(angle) * top_radius);
    AddVertex(top + Vector3f(d.x(), d.y(), 0),
              Vector3f::UnitZ(),
              cap_origin + Vector2f(top_radius, top_radius) + d,
              cap_chart);
  }
  for (int q = 0; q < segments; ++q) {
    AddFace(center, ring + static_cast<uint32_t>(q), ring + static_cast<uint32_t>((q + 1) % segments));
  }
}

void MeshBuilder::AddAnnulus(const Vector3f& center,
                             float r_in,
                             float r_out,
                             int segments,
                             int texture,
                             float texel_m,
                             std::shared_ptr<const SurfacePainter> painter,
                             const Vector2f& material_origin) {
  const int chart =
      atlas_->AddChart(texture, material_origin, Vector2f(2 * r_out, 2 * r_out), texel_m, std::move(painter));
  const int rings = Segments(r_out - r_in);
  const uint32_t first = static_cast<uint32_t>(positions_.size());
  for (int j = 0; j <= rings; ++j) {
    const float r = r_in + (r_out - r_in) * static_cast<float>(j) / static_cast<float>(rings);
    for (int q = 0; q <= segments; ++q) {
      const float angle =
          2.0f * std::numbers::pi_v<float> * static_cast<float>(q % segments) / static_cast<float>(segments);
      const Vector2f d(r * std::cos(angle), r * std::sin(angle));
      AddVertex(
          center + Vector3f(d.x(), d.y(), 0), Vector3f::UnitZ(), material_origin + Vector2f(r_out, r_out) + d, chart);
    }
  }
  const uint32_t row = static_cast<uint32_t>(segments + 1);
  for (int j = 0; j < rings; ++j) {
    for (int q = 0; q < segments; ++q) {
      // Ring j inside, j + 1 outside; counter-clockwise seen from above.
      const uint32_t v00 = first + static_cast<uint32_t>(j) * row + static_cast<uint32_t>(q);
      AddFace(v00, v00 + row, v00 + row + 1);
      AddFace(v00, v00 + row + 1, v00 + 1);
    }
  }
}

void MeshBuilder::AddEllipsoid(const Vector3f& center,
                               const Vector3f& radii,
                               float lumpiness,
                               uint64_t seed,
                               int texture,
                               float texel_m,
                               std::shared_ptr<const SurfacePainter> painter,
                               const Vector2f& material_origin) {
  const float r = radii.maxCoeff();
  const float pi = std::numbers::pi_v<float>;
  const int nlon = std::max(12, Segments(2 * pi * r));
  const int nlat = std::max(6, Segments(pi * r));
  const int chart =
      atlas_->AddChart(texture, material_origin, Vector2f(2 * pi * r, pi * r), texel_m, std::move(painter));
  const size_t first_vertex = positions_.size();
  const size_t first_face = faces_.size();
  const uint32_t first = static_cast<uint32_t>(first_vertex);
  for (int j = 0; j <= nlat; ++j) {
    const float lat = -0.5f * pi + pi * static_cast<float>(j) / static_cast<float>(nlat);
    for (int i = 0; i <= nlon; ++i) {
      const float lon = 2 * pi * static_cast<float>(i % nlon) / static_cast<float>(nlon);
      const Vector3f d(std::cos(lat) * std::cos(lon), std::cos(lat) * std::sin(lon), std::sin(lat));
      // Noise of the direction (no seam at the longitude wrap).
      const float lump =
          1.0f + lumpiness * Fbm(seed, 1.8f * d.x() + 0.7f * d.z() + 5.0f, 1.8f * d.y() - 0.6f * d.z() + 3.0f, 3);
      AddVertex(center + lump * radii.cwiseProduct(d),
                d,
                material_origin + Vector2f(2 * pi * r * static_cast<float>(i) / static_cast<float>(nlon),
                                           pi * r * static_cast<float>(j) / static_cast<float>(nlat)),
                chart);
    }
  }
  const uint32_t row = static_cast<uint32_t>(nlon + 1);
  for (int j = 0; j < nlat; ++j) {
    for (int i = 0; i < nlon; ++i) {
      const uint32_t v00 = first + static_cast<uint32_t>(j) * row + static_cast<uint32_t>(i);
      if (j > 0) AddFace(v00, v00 + 1, v00 + row + 1);
      if (j + 1 < nlat) AddFace(v00, v00 + row + 1, v00 + row);
    }
  }
  SmoothNormals(first_vertex, first_face);
}

void MeshBuilder::SmoothNormals(size_t first_vertex, size_t first_face) {
  std::vector<Vector3f> sum(positions_.size() - first_vertex, Vector3f::Zero());
  for (size_t f = first_face; f < faces_.size(); ++f) {
    const mesh::Face& face = faces_[f];
    const Vector3f n = (positions_[face[1]] - positions_[face[0]]).cross(positions_[face[2]] - positions_[face[0]]);
    for (uint32_t v : face) sum[v - first_vertex] += n;
  }
  for (size_t i = 0; i < sum.size(); ++i) {
    if (sum[i].norm() > 1e-12f) normals_[first_vertex + i] = sum[i].normalized();
  }
}

mesh::Mesh MeshBuilder::Finish() const {
  mesh::Mesh out;
  out.positions = positions_;
  out.normals = normals_;
  out.faces = faces_;
  out.wedge_uvs.resize(faces_.size() * 3);
  out.face_texture.resize(faces_.size());
  for (size_t f = 0; f < faces_.size(); ++f) {
    const int chart = chart_[faces_[f][0]];
    out.face_texture[f] = atlas_->chart(chart).texture;
    for (int k = 0; k < 3; ++k) {
      const uint32_t v = faces_[f][k];
      out.wedge_uvs[3 * f + k] = atlas_->Uv(chart_[v], material_[v]);
    }
  }
  return out;
}

}  // namespace meshloc::synth
