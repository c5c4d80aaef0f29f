// Analytic test shapes for the simplification, distance and remeshing tests:
// an icosphere (closed, every vertex on the unit sphere) and a flat grid (an
// open square with a boundary).
#pragma once

#include <cmath>
#include <cstdint>
#include <map>
#include <utility>

#include "libmesh/mesh.h"

namespace meshloc::testing {

// Icosahedron subdivided `levels` times, projected on the sphere of `radius`:
// 20 * 4^levels faces, counter-clockwise seen from outside.
inline mesh::Mesh MakeIcosphere(int levels, float radius = 1.0f) {
  mesh::Mesh m;
  const float t = (1.0f + std::sqrt(5.0f)) / 2.0f;
  const float base[12][3] = {{-1, t, 0},
                             {1, t, 0},
                             {-1, -t, 0},
                             {1, -t, 0},
                             {0, -1, t},
                             {0, 1, t},
                             {0, -1, -t},
                             {0, 1, -t},
                             {t, 0, -1},
                             {t, 0, 1},
                             {-t, 0, -1},
                             {-t, 0, 1}};
  for (const auto& p : base) m.positions.push_back(mesh::Vec3f(p[0], p[1], p[2]).normalized());
  m.faces = {{0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
             {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
             {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int level = 0; level < levels; ++level) {
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> midpoints;
    auto midpoint = [&](uint32_t a, uint32_t b) {
      const auto key = std::minmax(a, b);
      const auto it = midpoints.find(key);
      if (it != midpoints.end()) return it->second;
      const auto index = static_cast<uint32_t>(m.positions.size());
      m.positions.push_back((m.positions[a] + m.positions[b]).normalized());
      midpoints.emplace(key, index);
      return index;
    };
    std::vector<mesh::Face> next;
    for (const mesh::Face& f : m.faces) {
      const uint32_t ab = midpoint(f[0], f[1]), bc = midpoint(f[1], f[2]), ca = midpoint(f[2], f[0]);
      next.push_back({f[0], ab, ca});
      next.push_back({f[1], bc, ab});
      next.push_back({f[2], ca, bc});
      next.push_back({ab, bc, ca});
    }
    m.faces = std::move(next);
  }
  for (mesh::Vec3f& p : m.positions) p *= radius;
  return m;
}

// The unit square [0,1]^2 at z, n x n cells of two triangles each (normal +z).
inline mesh::Mesh MakeGrid(int n, float z = 0.0f) {
  mesh::Mesh m;
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) {
      m.positions.emplace_back(
          static_cast<float>(i) / static_cast<float>(n), static_cast<float>(j) / static_cast<float>(n), z);
    }
  }
  const auto id = [n](int i, int j) { return static_cast<uint32_t>(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      m.faces.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.faces.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  }
  return m;
}

}  // namespace meshloc::testing
