// Sampled analytic shapes (sphere, torus, box) with their exact distance
// functions, and mesh checks (vertex error statistics, watertight and
// manifold), shared by the screened Poisson and normal estimation tests.
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <vector>

#include "libmesh/mesh.h"
#include "libmesh/point_cloud.h"

namespace meshloc::mesh::shapes {

constexpr double kPi = 3.14159265358979323846;

// Area-uniform samples on the unit-radius sphere (centre 0), with Gaussian
// noise of `sigma` along the normal.
inline PointCloud SampleSphere(size_t n, double sigma, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  PointCloud cloud;
  for (size_t i = 0; i < n; ++i) {
    Eigen::Vector3d d(gauss(rng), gauss(rng), gauss(rng));
    d.normalize();
    cloud.positions.push_back(((1.0 + sigma * gauss(rng)) * d).cast<float>());
    cloud.normals.push_back(d.cast<float>());
  }
  return cloud;
}

// Torus around z: major radius R, minor radius r (area-uniform by rejection).
inline PointCloud SampleTorus(size_t n, double R, double r, double sigma, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  PointCloud cloud;
  while (cloud.NumPoints() < n) {
    const double u = 2 * kPi * uni(rng), v = 2 * kPi * uni(rng);
    if (uni(rng) > (R + r * std::cos(v)) / (R + r)) continue;
    const Eigen::Vector3d normal(std::cos(v) * std::cos(u), std::cos(v) * std::sin(u), std::sin(v));
    const Eigen::Vector3d centre(R * std::cos(u), R * std::sin(u), 0.0);
    const Eigen::Vector3d p = centre + (r + sigma * gauss(rng)) * normal;
    cloud.positions.push_back(p.cast<float>());
    cloud.normals.push_back(normal.cast<float>());
  }
  return cloud;
}

// The surface of the cube [-1, 1]^3, area-uniform.
inline PointCloud SampleBox(size_t n, double sigma, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  PointCloud cloud;
  for (size_t i = 0; i < n; ++i) {
    const int face = static_cast<int>(i % 6);
    const int axis = face / 2;
    const double side = (face & 1) ? 1.0 : -1.0;
    Eigen::Vector3d p(uni(rng), uni(rng), uni(rng));
    p[axis] = side + sigma * gauss(rng);
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    normal[axis] = side;
    cloud.positions.push_back(p.cast<float>());
    cloud.normals.push_back(normal.cast<float>());
  }
  return cloud;
}

inline double SphereDistance(const Vec3f& p) {
  return std::abs(p.cast<double>().norm() - 1.0);
}
inline double TorusDistance(const Vec3f& p, double R, double r) {
  const Eigen::Vector3d q = p.cast<double>();
  return std::abs(std::hypot(std::hypot(q.x(), q.y()) - R, q.z()) - r);
}
inline double BoxDistance(const Vec3f& p) {
  const Eigen::Vector3d q = p.cast<double>().cwiseAbs() - Eigen::Vector3d::Ones();
  const double outside = q.cwiseMax(0.0).norm();
  return outside > 0.0 ? outside : -q.maxCoeff();
}

struct ErrorStats {
  double mean = 0, p95 = 0;
};
template <typename F>
ErrorStats VertexErrors(const Mesh& mesh, F distance) {
  std::vector<double> d;
  for (const Vec3f& p : mesh.positions) d.push_back(distance(p));
  std::sort(d.begin(), d.end());
  ErrorStats s;
  for (double v : d) s.mean += v;
  s.mean /= std::max<size_t>(d.size(), 1);
  s.p95 = d.empty() ? 0 : d[static_cast<size_t>(0.95 * (d.size() - 1))];
  return s;
}

// Every undirected edge in exactly two faces, used once in each direction
// (closed and consistently oriented), and the faces around every vertex
// forming a single fan (vertex-manifold).
inline void ExpectWatertightManifold(const Mesh& mesh) {
  std::map<std::pair<uint32_t, uint32_t>, int> directed;
  for (const Face& f : mesh.faces) {
    for (int k = 0; k < 3; ++k) ++directed[{f[k], f[(k + 1) % 3]}];
  }
  size_t bad_edges = 0;
  for (const auto& [e, count] : directed) {
    if (count != 1 || directed.count({e.second, e.first}) == 0 || directed.at({e.second, e.first}) != 1) ++bad_edges;
  }
  EXPECT_EQ(bad_edges, 0u) << "edges not shared by exactly two consistently oriented faces";
  // Vertex links: the opposite edges of the faces around v must form one cycle.
  std::vector<std::vector<std::pair<uint32_t, uint32_t>>> link(mesh.NumVertices());
  for (const Face& f : mesh.faces) {
    for (int k = 0; k < 3; ++k) link[f[k]].push_back({f[(k + 1) % 3], f[(k + 2) % 3]});
  }
  size_t bad_vertices = 0, unused = 0;
  for (size_t v = 0; v < link.size(); ++v) {
    if (link[v].empty()) {
      ++unused;
      continue;
    }
    std::map<uint32_t, uint32_t> next;
    for (const auto& [a, b] : link[v]) next[a] = b;
    uint32_t start = link[v][0].first, cur = start;
    size_t steps = 0;
    do {
      auto it = next.find(cur);
      if (it == next.end()) break;
      cur = it->second;
      ++steps;
    } while (cur != start && steps <= link[v].size());
    if (cur != start || steps != link[v].size()) ++bad_vertices;
  }
  EXPECT_EQ(bad_vertices, 0u) << "non-manifold vertices";
  EXPECT_EQ(unused, 0u) << "vertices in no face";
}

}  // namespace meshloc::mesh::shapes
