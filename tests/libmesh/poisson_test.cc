// Screened Poisson reconstruction: analytic shapes from noisy samples,
// watertightness and manifoldness of the untrimmed output, trimming, colours,
// determinism across thread counts, the colmap engine, and bad input.
#include "libmesh/poisson.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <random>
#include <set>

#include "libmesh/mesh_io.h"
#include "libmesh/ply_io.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using meshloc::testing::ErrorOf;
using meshloc::testing::ScratchDir;
using ::testing::AllOf;
using ::testing::HasSubstr;

constexpr double kPi = 3.14159265358979323846;

// Area-uniform samples on the unit-radius sphere (centre 0), with Gaussian
// noise of `sigma` along the normal.
PointCloud SampleSphere(size_t n, double sigma, uint32_t seed) {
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
PointCloud SampleTorus(size_t n, double R, double r, double sigma, uint32_t seed) {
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
PointCloud SampleBox(size_t n, double sigma, uint32_t seed) {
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

double SphereDistance(const Vec3f& p) {
  return std::abs(p.cast<double>().norm() - 1.0);
}
double TorusDistance(const Vec3f& p, double R, double r) {
  const Eigen::Vector3d q = p.cast<double>();
  return std::abs(std::hypot(std::hypot(q.x(), q.y()) - R, q.z()) - r);
}
double BoxDistance(const Vec3f& p) {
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
void ExpectWatertightManifold(const Mesh& mesh) {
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

double SignedVolume(const Mesh& mesh) {
  double v = 0;
  for (const Face& f : mesh.faces) {
    v += mesh.positions[f[0]].cast<double>().dot(
             mesh.positions[f[1]].cast<double>().cross(mesh.positions[f[2]].cast<double>())) /
         6.0;
  }
  return v;
}

TEST(PoissonTest, SphereIsAccurateWatertightAndManifold) {
  const PointCloud cloud = SampleSphere(20000, 0.002, 1);
  PoissonOptions options;
  options.depth = 7;
  PoissonReport report;
  const Mesh mesh = ReconstructPoisson(cloud, options, &report);
  ASSERT_GT(mesh.NumFaces(), 1000u);
  // Depth 7 over the bounding cube of side 2.2 (scale 1.1): cells of
  // h = 0.0172. With noise sigma = 0.002 (0.12 h) the surface is expected
  // within a fraction of a cell: mean < 0.2 h, 95th percentile < 0.5 h
  // (measured 0.13 h and 0.39 h).
  const double h = 2.2 / 128;
  const ErrorStats e = VertexErrors(mesh, SphereDistance);
  EXPECT_LT(e.mean, 0.2 * h);
  EXPECT_LT(e.p95, 0.5 * h);
  EXPECT_EQ(report.tree_depth, 7);
  EXPECT_EQ(report.nodes_per_depth.size(), 8u);
  EXPECT_EQ(report.faces, mesh.NumFaces());
  ExpectWatertightManifold(mesh);
  EXPECT_NEAR(SignedVolume(mesh), 4.0 / 3.0 * kPi, 0.05);
}

TEST(PoissonTest, TorusIsAccurateWatertightAndManifold) {
  const PointCloud cloud = SampleTorus(30000, 1.0, 0.35, 0.002, 2);
  PoissonOptions options;
  options.depth = 7;
  PoissonReport report;
  const Mesh mesh = ReconstructPoisson(cloud, options, &report);
  // Bounding cube side 1.1 * 2.7: cells of h = 0.0232 at depth 7; bounds
  // as for the sphere (measured 0.07 h and 0.19 h).
  const double h = 1.1 * 2.7 / 128;
  const ErrorStats e = VertexErrors(mesh, [](const Vec3f& p) { return TorusDistance(p, 1.0, 0.35); });
  EXPECT_LT(e.mean, 0.2 * h);
  EXPECT_LT(e.p95, 0.5 * h);
  ExpectWatertightManifold(mesh);
}

TEST(PoissonTest, BoxIsAccurateWatertightAndManifold) {
  const PointCloud cloud = SampleBox(30000, 0.002, 3);
  PoissonOptions options;
  options.depth = 7;
  PoissonReport report;
  const Mesh mesh = ReconstructPoisson(cloud, options, &report);
  // Cells of h = 2.2 / 128 = 0.0172. Poisson rounds the 12 sharp edges
  // over about a cell, so the bounds are looser than for smooth shapes:
  // mean < 0.3 h, 95th percentile < 0.8 h (measured 0.23 h and 0.64 h).
  const double h = 2.2 / 128;
  const ErrorStats e = VertexErrors(mesh, BoxDistance);
  EXPECT_LT(e.mean, 0.3 * h);
  EXPECT_LT(e.p95, 0.8 * h);
  ExpectWatertightManifold(mesh);
}

// Samples of the upper half (z > 0) of the unit sphere.
PointCloud SampleHemisphere(size_t n, uint32_t seed) {
  PointCloud all = SampleSphere(2 * n, 0.0, seed), out;
  for (size_t i = 0; i < all.NumPoints(); ++i) {
    if (all.positions[i].z() <= 0.0f) continue;
    out.positions.push_back(all.positions[i]);
    out.normals.push_back(all.normals[i]);
  }
  return out;
}

TEST(PoissonTest, TrimmingRemovesTheSurfaceAwayFromTheSamples) {
  const PointCloud cloud = SampleHemisphere(20000, 4);
  PoissonOptions options;
  options.depth = 7;
  PoissonReport untrimmed_report;
  const Mesh untrimmed = ReconstructPoisson(cloud, options, &untrimmed_report);
  ExpectWatertightManifold(untrimmed);
  // Untrimmed, Poisson closes the hemisphere: there is surface below z = -0.2.
  size_t below = 0;
  for (const Vec3f& p : untrimmed.positions) below += p.z() < -0.2f;
  EXPECT_GT(below, 100u);
  const auto* density = untrimmed.FindVertexScalar("density");
  ASSERT_NE(density, nullptr);

  // 20000 samples on a hemisphere of area 2 pi in a bounding cube of side
  // 2.2: at depth 6 a cell (side 0.034) holds ~3.7 samples, at depth 7 ~0.9,
  // so the density near the samples is in [6, 7]; trim at 5 keeps it.
  options.trim = 5.0;
  PoissonReport report;
  const Mesh trimmed = ReconstructPoisson(cloud, options, &report);
  EXPECT_LT(trimmed.NumFaces(), untrimmed.NumFaces());
  EXPECT_EQ(report.faces_before_trim, untrimmed.NumFaces());
  EXPECT_EQ(report.faces, trimmed.NumFaces());
  size_t trimmed_below = 0;
  for (const Vec3f& p : trimmed.positions) trimmed_below += p.z() < -0.2f;
  EXPECT_EQ(trimmed_below, 0u);
  // The sampled part stays: the upper cap (z > 0.2) is as accurate as before.
  size_t upper = 0;
  double upper_error = 0;
  for (const Vec3f& p : trimmed.positions) {
    if (p.z() > 0.2f) {
      ++upper;
      upper_error += SphereDistance(p);
    }
  }
  ASSERT_GT(upper, 1000u);
  EXPECT_LT(upper_error / upper, 0.01);
}

TEST(PoissonTest, ColorsComeThrough) {
  PointCloud cloud = SampleSphere(20000, 0.0, 5);
  for (const Vec3f& p : cloud.positions) cloud.colors.push_back(p.x() > 0 ? Rgb8{230, 20, 10} : Rgb8{10, 20, 230});
  PoissonOptions options;
  options.depth = 6;
  const Mesh mesh = ReconstructPoisson(cloud, options, nullptr);
  ASSERT_TRUE(mesh.HasColors());
  size_t red = 0, blue = 0, wrong = 0;
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    const float x = mesh.positions[v].x();
    const Rgb8 c = mesh.colors[v];
    // Away from the boundary x = 0 (more than two depth-6 cells, 0.07), the
    // colour is the side's colour within a few units.
    if (x > 0.1f) (c[0] > 220 && c[2] < 20) ? ++red : ++wrong;
    if (x < -0.1f) (c[2] > 220 && c[0] < 20) ? ++blue : ++wrong;
  }
  EXPECT_GT(red, 500u);
  EXPECT_GT(blue, 500u);
  EXPECT_EQ(wrong, 0u);
  options.color = 0.0;
  EXPECT_FALSE(ReconstructPoisson(cloud, options, nullptr).HasColors());
}

TEST(PoissonTest, SameResultForAnyThreadCount) {
  const PointCloud cloud = SampleTorus(20000, 1.0, 0.35, 0.003, 6);
  PoissonOptions options;
  options.depth = 7;
  options.num_threads = 1;
  const Mesh one = ReconstructPoisson(cloud, options, nullptr);
  options.num_threads = 2;
  const Mesh two = ReconstructPoisson(cloud, options, nullptr);
  ASSERT_EQ(one.NumVertices(), two.NumVertices());
  ASSERT_EQ(one.NumFaces(), two.NumFaces());
  EXPECT_TRUE(one.positions == two.positions);
  EXPECT_TRUE(one.faces == two.faces);
  EXPECT_TRUE(*one.FindVertexScalar("density") == *two.FindVertexScalar("density"));
}

TEST(PoissonTest, ZeroAndNonFiniteNormalsAreSkippedAndCounted) {
  PointCloud cloud = SampleSphere(5000, 0.0, 7);
  cloud.normals[3] = Vec3f::Zero();
  cloud.normals[10] = Vec3f(NAN, 0, 0);
  cloud.normals[11] = Vec3f(0, INFINITY, 0);
  PoissonOptions options;
  options.depth = 6;
  PoissonReport report;
  const Mesh mesh = ReconstructPoisson(cloud, options, &report);
  EXPECT_EQ(report.skipped_normals, 3u);
  EXPECT_EQ(report.used_points, 4997u);
  ExpectWatertightManifold(mesh);
}

TEST(PoissonTest, DuplicatePointsAreKept) {
  PointCloud cloud = SampleSphere(5000, 0.0, 8);
  const size_t n = cloud.NumPoints();
  for (size_t i = 0; i < n; ++i) {
    cloud.positions.push_back(cloud.positions[i]);
    cloud.normals.push_back(cloud.normals[i]);
  }
  PoissonOptions options;
  options.depth = 6;
  PoissonReport report;
  const Mesh mesh = ReconstructPoisson(cloud, options, &report);
  EXPECT_EQ(report.used_points, 2 * n);
  ExpectWatertightManifold(mesh);
  EXPECT_LT(VertexErrors(mesh, SphereDistance).mean, 0.01);
}

TEST(PoissonTest, BadInputNamesTheSource) {
  PoissonOptions options;
  options.depth = 6;
  EXPECT_THAT(ErrorOf([&] { ReconstructPoisson(PointCloud{}, options, nullptr, "empty.ply"); }),
              AllOf(HasSubstr("empty.ply"), HasSubstr("empty")));
  PointCloud no_normals = SampleSphere(100, 0.0, 9);
  no_normals.normals.clear();
  EXPECT_THAT(ErrorOf([&] { ReconstructPoisson(no_normals, options, nullptr, "points.ply"); }),
              AllOf(HasSubstr("points.ply"), HasSubstr("no normals"), HasSubstr("--estimate_normals")));
  PointCloud all_bad = SampleSphere(100, 0.0, 10);
  for (auto& n : all_bad.normals) n = Vec3f::Zero();
  EXPECT_THAT(ErrorOf([&] { ReconstructPoisson(all_bad, options, nullptr, "zero.ply"); }),
              AllOf(HasSubstr("zero.ply"), HasSubstr("usable")));
  PointCloud one_point;
  one_point.positions = {Vec3f(1, 2, 3), Vec3f(1, 2, 3)};
  one_point.normals = {Vec3f(0, 0, 1), Vec3f(0, 0, 1)};
  EXPECT_THAT(ErrorOf([&] { ReconstructPoisson(one_point, options, nullptr, "dup.ply"); }),
              AllOf(HasSubstr("dup.ply"), HasSubstr("span no volume")));
}

TEST(PoissonTest, OptionsCheckNamesTheField) {
  PoissonOptions options;
  options.depth = 17;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("depth"));
  options.depth = 0;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("depth"));
  options = PoissonOptions{};
  options.point_weight = -1;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("point_weight"));
  options = PoissonOptions{};
  options.samples_per_node = 0.5;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("samples_per_node"));
  options = PoissonOptions{};
  options.trim = -1;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("trim"));
  EXPECT_THAT(ErrorOf([] { PoissonEngineFromString("magic"); }), HasSubstr("magic"));
}

}  // namespace
}  // namespace meshloc::mesh
