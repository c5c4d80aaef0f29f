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
#include <limits>
#include <map>
#include <random>
#include <set>

#include "libmesh/mesh_io.h"
#include "libmesh/ply_io.h"
#include "libmesh/poisson_extract.h"
#include "libmesh/poisson_octree.h"
#include "libmesh/poisson_solver.h"
#include "tests/libmesh/poisson_test_shapes.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using meshloc::testing::ErrorOf;
using meshloc::testing::ScratchDir;
using shapes::BoxDistance;
using shapes::ErrorStats;
using shapes::ExpectWatertightManifold;
using shapes::kPi;
using shapes::SampleBox;
using shapes::SampleSphere;
using shapes::SampleTorus;
using shapes::SphereDistance;
using shapes::TorusDistance;
using shapes::VertexErrors;
using ::testing::AllOf;
using ::testing::HasSubstr;

double SignedVolume(const Mesh& mesh) {
  double v = 0;
  for (const Face& f : mesh.faces) {
    v += mesh.positions[f[0]].cast<double>().dot(
             mesh.positions[f[1]].cast<double>().cross(mesh.positions[f[2]].cast<double>())) /
         6.0;
  }
  return v;
}

// The tests that hold for either basis run for both B-spline degrees
// (PoissonOptions::degree 1 and 2); the bounds are the degree-1 ones, and
// the measured values quoted are degree 1's unless stated.
class PoissonDegreeTest : public ::testing::TestWithParam<int> {};

INSTANTIATE_TEST_SUITE_P(Degrees, PoissonDegreeTest, ::testing::Values(1, 2), [](const auto& info) {
  return "Degree" + std::to_string(info.param);
});

TEST_P(PoissonDegreeTest, SphereIsAccurateWatertightAndManifold) {
  const PointCloud cloud = SampleSphere(20000, 0.002, 1);
  PoissonOptions options;
  options.degree = GetParam();
  options.depth = 7;
  PoissonReport report;
  const Mesh mesh = ReconstructPoisson(cloud, options, &report);
  ASSERT_GT(mesh.NumFaces(), 1000u);
  // Depth 7 over the bounding cube of side 2.2 (scale 1.1): cells of
  // h = 0.0172. With noise sigma = 0.002 (0.12 h) the surface is expected
  // within a fraction of a cell: mean < 0.2 h, 95th percentile < 0.5 h
  // (measured 0.043 h and 0.11 h; degree 2 0.035 h and 0.089 h).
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

TEST_P(PoissonDegreeTest, TorusIsAccurateWatertightAndManifold) {
  const PointCloud cloud = SampleTorus(30000, 1.0, 0.35, 0.002, 2);
  PoissonOptions options;
  options.degree = GetParam();
  options.depth = 7;
  PoissonReport report;
  const Mesh mesh = ReconstructPoisson(cloud, options, &report);
  // Bounding cube side 1.1 * 2.7: cells of h = 0.0232 at depth 7; bounds
  // as for the sphere (measured 0.024 h and 0.059 h; degree 2 0.019 h and
  // 0.046 h).
  const double h = 1.1 * 2.7 / 128;
  const ErrorStats e = VertexErrors(mesh, [](const Vec3f& p) { return TorusDistance(p, 1.0, 0.35); });
  EXPECT_LT(e.mean, 0.2 * h);
  EXPECT_LT(e.p95, 0.5 * h);
  ExpectWatertightManifold(mesh);
}

TEST_P(PoissonDegreeTest, BoxIsAccurateWatertightAndManifold) {
  const PointCloud cloud = SampleBox(30000, 0.002, 3);
  PoissonOptions options;
  options.degree = GetParam();
  options.depth = 7;
  PoissonReport report;
  const Mesh mesh = ReconstructPoisson(cloud, options, &report);
  // Cells of h = 2.2 / 128 = 0.0172. Poisson rounds the 12 sharp edges
  // over about a cell, so the bounds are looser than for smooth shapes:
  // mean < 0.3 h, 95th percentile < 0.8 h (measured 0.059 h and 0.17 h;
  // degree 2 0.061 h and 0.16 h).
  const double h = 2.2 / 128;
  const ErrorStats e = VertexErrors(mesh, BoxDistance);
  EXPECT_LT(e.mean, 0.3 * h);
  EXPECT_LT(e.p95, 0.8 * h);
  ExpectWatertightManifold(mesh);
}

// Distance from p to the triangle (a, b, c): to its plane where p projects
// inside it, else to the nearest of its three edges.
double PointTriangleDistance(const Eigen::Vector3d& p,
                             const Eigen::Vector3d& a,
                             const Eigen::Vector3d& b,
                             const Eigen::Vector3d& c) {
  auto segment = [&](const Eigen::Vector3d& u, const Eigen::Vector3d& v) {
    const Eigen::Vector3d e = v - u;
    const double t = std::clamp((p - u).dot(e) / std::max(e.squaredNorm(), 1e-300), 0.0, 1.0);
    return (p - (u + t * e)).norm();
  };
  const Eigen::Vector3d n = (b - a).cross(c - a);
  const double n2 = n.squaredNorm();
  if (n2 > 0.0) {
    const Eigen::Vector3d q = p - (p - a).dot(n) / n2 * n;
    const bool inside =
        (b - a).cross(q - a).dot(n) >= 0.0 && (c - b).cross(q - b).dot(n) >= 0.0 && (a - c).cross(q - c).dot(n) >= 0.0;
    if (inside) return (p - q).norm();
  }
  return std::min({segment(a, b), segment(b, c), segment(c, a)});
}

// Mean distance from every `stride`-th sample to the mesh, through the
// faces around the sample's nearest vertex (an upper bound of the exact
// distance, and equal to it where the nearest face touches the nearest
// vertex, which holds on a smooth closed surface sampled this densely).
double MeanSampleToMeshDistance(const PointCloud& cloud, const Mesh& mesh, size_t stride) {
  std::vector<std::vector<uint32_t>> faces_of(mesh.NumVertices());
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    for (int k = 0; k < 3; ++k) faces_of[mesh.faces[f][k]].push_back(static_cast<uint32_t>(f));
  }
  double sum = 0.0;
  size_t n = 0;
  for (size_t s = 0; s < cloud.NumPoints(); s += stride) {
    const Eigen::Vector3d p = cloud.positions[s].cast<double>();
    size_t nearest = 0;
    double best = std::numeric_limits<double>::infinity();
    for (size_t v = 0; v < mesh.NumVertices(); ++v) {
      const double d2 = (mesh.positions[v].cast<double>() - p).squaredNorm();
      if (d2 < best) {
        best = d2;
        nearest = v;
      }
    }
    double d = std::sqrt(best);
    for (uint32_t f : faces_of[nearest]) {
      const Face& face = mesh.faces[f];
      d = std::min(d,
                   PointTriangleDistance(p,
                                         mesh.positions[face[0]].cast<double>(),
                                         mesh.positions[face[1]].cast<double>(),
                                         mesh.positions[face[2]].cast<double>()));
    }
    sum += d;
    ++n;
  }
  return sum / static_cast<double>(n);
}

// The screening term pulls the surface onto the samples: on a noise-free
// sphere a stronger point_weight brings the mesh closer to them, and at
// point_weight 4 (PoissonRecon's default) the iso-surface passes within a
// small fraction of a cell of the samples. A regression in the screening's
// normalization (its area or depth scaling) moves these distances.
TEST_P(PoissonDegreeTest, ScreeningPullsTheSurfaceOntoTheSamples) {
  const PointCloud cloud = SampleSphere(20000, 0.0, 13);
  PoissonOptions options;
  options.degree = GetParam();
  options.depth = 6;
  // Cells of h = 2.2 / 64 = 0.034 at depth 6.
  const double h = 2.2 / 64;
  options.point_weight = 0.0;
  const double unscreened = MeanSampleToMeshDistance(cloud, ReconstructPoisson(cloud, options, nullptr), 10);
  options.point_weight = 1.0;
  const double weak = MeanSampleToMeshDistance(cloud, ReconstructPoisson(cloud, options, nullptr), 10);
  options.point_weight = 4.0;
  const Mesh mesh = ReconstructPoisson(cloud, options, nullptr);
  const double strong = MeanSampleToMeshDistance(cloud, mesh, 10);
  ExpectWatertightManifold(mesh);
  // Measured mean sample-to-mesh distances: unscreened 0.0208 h, point_weight
  // 1 0.0157 h (0.75 x unscreened), point_weight 4 0.0144 h (0.92 x
  // point_weight 1); degree 2 0.0211 h, 0.0156 h and 0.0145 h. The bounds
  // leave a margin for rounding but fail if the
  // screening is much weaker than now (e.g. without its 2^d depth scaling,
  // point_weight 4 at depth 6 acts like 4 / 64 and lands near the
  // unscreened distance) or does not grow with point_weight. (With the
  // screening's level fixed from the coarser solution, degree 2 reached
  // only 0.87 x and 0.81 x unscreened, and had bounds of its own.)
  EXPECT_LT(weak, 0.9 * unscreened);
  EXPECT_LT(strong, 0.97 * weak);
  EXPECT_LT(strong, 0.8 * unscreened);
  EXPECT_LT(strong, 0.025 * h);
}

// The surface of a noisy sphere is not pushed inwards or outwards, whatever
// the screening: the iso-value and the screening's free level (both the
// mean of f over the samples) put the surface at the samples' level, so the
// radial error is spread around zero. A wrong level or iso-value moves the
// whole surface: a screening target of 0 instead put kitten's iso-value at
// -0.06 (see docs/POISSON.md). SphereIsAccurateWatertightAndManifold bounds only the
// mean |error| (0.2 h) and the volume (±0.05, a bias of ~0.23 h).
TEST_P(PoissonDegreeTest, NoisySphereHasNoRadialBiasAtAnyScreening) {
  const PointCloud cloud = SampleSphere(20000, 0.002, 5);
  // Cells of h = 2.2 / 128 = 0.0172 at depth 7; noise sigma = 0.12 h.
  const double h = 2.2 / 128;
  PoissonOptions options;
  options.degree = GetParam();
  options.depth = 7;
  for (const double point_weight : {0.0, 1.0, 4.0}) {
    SCOPED_TRACE("point_weight " + std::to_string(point_weight));
    options.point_weight = point_weight;
    const Mesh mesh = ReconstructPoisson(cloud, options, nullptr);
    double signed_sum = 0.0, abs_sum = 0.0;
    for (const Vec3f& p : mesh.positions) {
      const double e = p.cast<double>().norm() - 1.0;
      signed_sum += e;
      abs_sum += std::abs(e);
    }
    const double n = static_cast<double>(mesh.NumVertices());
    ASSERT_GT(n, 1000.0);
    // Measured signed mean / mean |error| over ~62 k vertices: 0.0012 h /
    // 0.033 h (point_weight 0), 0.0015 h / 0.043 h (1), 0.0018 h / 0.058 h
    // (4); degree 2 -0.0004 h / 0.026 h, 0.0000 h / 0.035 h, 0.0002 h /
    // 0.046 h (0.0113 h / 0.050 h at 4 with the screening's level fixed
    // from the coarser solution). An iso-value off by 2 % (0.01 of the unit jump) gives
    // -0.022 h to -0.033 h here and fails both bounds, while the sphere test
    // above still passes.
    EXPECT_LT(std::abs(signed_sum / n), 0.015 * h);
    EXPECT_LT(std::abs(signed_sum), 0.25 * abs_sum);
  }
}

// Dense samples on a cap of the sphere and sparse ones elsewhere: the tree
// refines only under the cap, and the surface is extracted at each leaf's
// depth, so the sparse part is not tessellated at the cap's resolution.
TEST_P(PoissonDegreeTest, UnevenSamplingRefinesOnlyWhereTheSamplesAre) {
  PointCloud dense = SampleSphere(400000, 0.0005, 12), cloud;
  for (size_t i = 0; i < dense.NumPoints(); ++i) {
    // All of the cap x > 0.6 (about 40 000 points), 1 in 100 elsewhere.
    if (dense.positions[i].x() > 0.6f || i % 100 == 0) {
      cloud.positions.push_back(dense.positions[i]);
      cloud.normals.push_back(dense.normals[i]);
    }
  }
  PoissonOptions options;
  options.degree = GetParam();
  options.depth = 8;
  PoissonReport report;
  const Mesh mesh = ReconstructPoisson(cloud, options, &report);
  ExpectWatertightManifold(mesh);
  // Cap: ~16 000 samples per unit area (77 000 in the unit cube's units,
  // side 2.2), where a cell holds 1.5 samples at depth log4(77 000 / 1.5)
  // = 7.8, so depth 8 (the requested depth); elsewhere ~400 (1 900), depth
  // 5.2, splatted at 6.
  EXPECT_EQ(report.reached_depth, 8);
  EXPECT_EQ(report.tree_depth, 8);
  double cap_length = 0, rest_length = 0;
  size_t cap_edges = 0, rest_edges = 0;
  for (const Face& f : mesh.faces) {
    for (int k = 0; k < 3; ++k) {
      const Vec3f& a = mesh.positions[f[k]];
      const Vec3f& b = mesh.positions[f[(k + 1) % 3]];
      const double length = (a - b).norm();
      if (a.x() > 0.75f && b.x() > 0.75f) {
        cap_length += length;
        ++cap_edges;
      } else if (a.x() < 0.0f && b.x() < 0.0f) {
        rest_length += length;
        ++rest_edges;
      }
    }
  }
  ASSERT_GT(cap_edges, 0u);
  ASSERT_GT(rest_edges, 0u);
  // Extracted at each leaf's depth, the sparse part's edges are several
  // times longer (measured 4.6x; depths 5-6 against 8); on one uniform
  // grid they would be as long as the cap's.
  EXPECT_GT((rest_length / rest_edges) / (cap_length / cap_edges), 2.5);
  // Accuracy at the cap's resolution there (h8 = 2.2 / 256) and at the
  // sparse resolution elsewhere (h5 = 2.2 / 32): means within 0.2 h.
  double cap_error = 0, rest_error = 0;
  size_t cap_vertices = 0, rest_vertices = 0;
  for (const Vec3f& p : mesh.positions) {
    if (p.x() > 0.75f) {
      cap_error += SphereDistance(p);
      ++cap_vertices;
    } else if (p.x() < 0.0f) {
      rest_error += SphereDistance(p);
      ++rest_vertices;
    }
  }
  // Measured: degree 1 0.016 h8 and 0.016 h5, degree 2 0.011 h8 and
  // 0.010 h5. (Degree 2's sparse part was at 0.23 h5 while the screening
  // weighed every sample the same and the iso-value followed the dense
  // cap; weighted by the samples' areas it screens both parts alike.)
  EXPECT_LT(cap_error / cap_vertices, 0.2 * 2.2 / 256);
  EXPECT_LT(rest_error / rest_vertices, 0.2 * 2.2 / 32);
}

// The extractor alone on a tree whose depth jumps from 3 to 7 across a
// sphere, with a noisy function built as the solver builds its solution
// (each depth's interior corners free, the others the prolonged coarser
// values): closed and manifold wherever leaves of different depths meet,
// whatever the values (noise of half a finest cell makes many small pieces
// and ambiguous faces).
TEST(PoissonTest, AdaptiveExtractionIsClosedAcrossDepthsForAnyValues) {
  namespace pr = poisson;
  std::mt19937 rng(13);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const pr::Vec3d centre(0.5, 0.5, 0.5);
  const double radius = 0.3;
  std::vector<pr::Vec3d> points;
  std::vector<int> depths;
  for (int i = 0; i < 4000; ++i) {
    pr::Vec3d d(gauss(rng), gauss(rng), gauss(rng));
    d.normalize();
    points.push_back(centre + radius * d);
    depths.push_back(d.x() > 0.5 ? 7 : (d.x() > 0.0 ? 5 : 3));
  }
  const int max_depth = 7;
  const pr::Octree tree = pr::BuildOctree(points, depths, max_depth, 2);
  pr::Solution solution;
  solution.values.resize(max_depth + 1);
  std::uniform_real_distribution<double> noise(-0.004, 0.004);  // h7 = 0.0078
  for (int d = 0; d <= max_depth; ++d) {
    const auto& level = tree.levels[d];
    std::vector<int> incident(level.corner_keys.size(), 0);
    for (size_t n = 0; n < level.keys.size(); ++n) {
      for (int i = 0; i < 8; ++i) ++incident[level.NodeCorner(n, i)];
    }
    auto& values = solution.values[d];
    values.resize(level.corner_keys.size());
    for (size_t k = 0; k < values.size(); ++k) {
      uint32_t c[3];
      pr::MortonDecode(level.corner_keys[k], &c[0], &c[1], &c[2]);
      if (d == 0 || incident[k] == 8) {
        const pr::Vec3d p = pr::Vec3d(c[0], c[1], c[2]) / std::ldexp(1.0, d);
        values[k] = (p - centre).norm() - radius + noise(rng);
        continue;
      }
      // Linear interpolation of the coarser corners around (as the
      // solver's prolongation).
      double sum = 0;
      int count = 0;
      for (int m = 0; m < 8; ++m) {
        uint32_t q[3];
        bool duplicate = false;
        for (int a = 0; a < 3; ++a) {
          const bool high = (m >> a) & 1;
          duplicate = duplicate || (high && c[a] % 2 == 0);
          q[a] = high ? (c[a] + 1) / 2 : c[a] / 2;
        }
        if (duplicate) continue;
        const int32_t j = tree.levels[d - 1].FindCorner(pr::MortonEncode(q[0], q[1], q[2]));
        ASSERT_GE(j, 0);
        sum += solution.values[d - 1][j];
        ++count;
      }
      values[k] = sum / count;
    }
  }
  std::vector<pr::Vec3d> positions;
  Mesh mesh;
  pr::ExtractReport report;
  pr::ExtractIsoSurface(tree, solution, points, 0.0, &positions, &mesh.faces, &report);
  for (const pr::Vec3d& p : positions) mesh.positions.push_back(p.cast<float>());
  ASSERT_GT(mesh.NumFaces(), 10000u);
  ExpectWatertightManifold(mesh);
  // Leaves of all three depths carry surface: short edges (depth 7) on the
  // x > 0.5 side and long ones (depth 3, h = 0.125) on the x < 0.5 side.
  size_t fine = 0, coarse = 0;
  for (const Face& f : mesh.faces) {
    const double length = (mesh.positions[f[0]] - mesh.positions[f[1]]).norm();
    const float x = mesh.positions[f[0]].x();
    fine += x > 0.7f && length < 0.008;
    coarse += x < 0.3f && length > 0.03;
  }
  EXPECT_GT(fine, 1000u);
  EXPECT_GT(coarse, 50u);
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

TEST_P(PoissonDegreeTest, TrimmingRemovesTheSurfaceAwayFromTheSamples) {
  const PointCloud cloud = SampleHemisphere(20000, 4);
  PoissonOptions options;
  options.degree = GetParam();
  options.depth = 7;
  PoissonReport untrimmed_report;
  const Mesh untrimmed = ReconstructPoisson(cloud, options, &untrimmed_report);
  ExpectWatertightManifold(untrimmed);
  // Untrimmed, Poisson closes the hemisphere: there is surface across its
  // base (within 0.7 of the axis, below z = 0.3: at least 0.24, 14 cells,
  // from every sample). The screened function closes the dome just below
  // its rim (at z > -0.1, measured), not far below it.
  auto across_base = [](const Mesh& m) {
    size_t n = 0;
    for (const Vec3f& p : m.positions) n += p.head<2>().norm() < 0.7f && p.z() < 0.3f;
    return n;
  };
  EXPECT_GT(across_base(untrimmed), 100u);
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
  EXPECT_EQ(across_base(trimmed), 0u);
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

TEST_P(PoissonDegreeTest, ColorsComeThrough) {
  PointCloud cloud = SampleSphere(20000, 0.0, 5);
  for (const Vec3f& p : cloud.positions) cloud.colors.push_back(p.x() > 0 ? Rgb8{230, 20, 10} : Rgb8{10, 20, 230});
  PoissonOptions options;
  options.degree = GetParam();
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

TEST_P(PoissonDegreeTest, SameResultForAnyThreadCount) {
  const PointCloud cloud = SampleTorus(20000, 1.0, 0.35, 0.003, 6);
  PoissonOptions options;
  options.degree = GetParam();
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

TEST_P(PoissonDegreeTest, ZeroAndNonFiniteNormalsAreSkippedAndCounted) {
  PointCloud cloud = SampleSphere(5000, 0.0, 7);
  cloud.normals[3] = Vec3f::Zero();
  cloud.normals[10] = Vec3f(NAN, 0, 0);
  cloud.normals[11] = Vec3f(0, INFINITY, 0);
  PoissonOptions options;
  options.degree = GetParam();
  options.depth = 6;
  PoissonReport report;
  const Mesh mesh = ReconstructPoisson(cloud, options, &report);
  EXPECT_EQ(report.skipped_normals, 3u);
  EXPECT_EQ(report.used_points, 4997u);
  ExpectWatertightManifold(mesh);
}

TEST_P(PoissonDegreeTest, DuplicatePointsAreKept) {
  PointCloud cloud = SampleSphere(5000, 0.0, 8);
  const size_t n = cloud.NumPoints();
  for (size_t i = 0; i < n; ++i) {
    cloud.positions.push_back(cloud.positions[i]);
    cloud.normals.push_back(cloud.normals[i]);
  }
  PoissonOptions options;
  options.degree = GetParam();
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

// CornerWeights (all 8 corners at once, used by the density splat) gives
// CornerWeight's values bit for bit, so the density and colours do not
// change with it: points inside, on the faces of and outside their cell
// (clamped), at depths 0 to 16.
TEST(PoissonTest, CornerWeightsMatchCornerWeightExactly) {
  namespace pr = poisson;
  std::mt19937 rng(41);
  std::uniform_real_distribution<double> unit(-0.01, 1.01);
  std::uniform_int_distribution<int> depth_of(0, pr::kMaxDepth);
  size_t compared = 0;
  for (int k = 0; k < 2000; ++k) {
    const pr::Vec3d p(unit(rng), unit(rng), unit(rng));
    const int d = depth_of(rng);
    const auto cell = pr::CellOf(p, d);
    double weights[8];
    pr::CornerWeights(p, cell, d, weights);
    double sum = 0.0;
    for (int i = 0; i < 8; ++i) {
      ASSERT_EQ(weights[i], pr::CornerWeight(p, cell, d, i)) << "depth " << d << " corner " << i;
      sum += weights[i];
      ++compared;
    }
    EXPECT_NEAR(sum, 1.0, 1e-12);
  }
  EXPECT_EQ(compared, 16000u);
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
  options = PoissonOptions{};
  options.degree = 3;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("degree"));
  EXPECT_THAT(ErrorOf([] { PoissonEngineFromString("magic"); }), HasSubstr("magic"));
}

// Degree 2 lowers the discretization floor: on a noise-free sphere the
// degree-1 (trilinear) surface deviates by where it crosses each cell, the
// quadratic one far less (the 300 k sphere at depth 8: 9.8e-5 vs 5.0e-5,
// colmap's degree-2 PoissonRecon 5.1e-5, docs/POISSON.md).
TEST(PoissonTest, QuadraticBasisLowersTheNoiseFreeError) {
  const PointCloud cloud = SampleSphere(100000, 0.0, 21);
  PoissonOptions options;
  options.depth = 7;
  // Cells of h = 2.2 / 128 = 0.0172 at depth 7.
  const double h = 2.2 / 128;
  options.degree = 1;
  const ErrorStats linear = VertexErrors(ReconstructPoisson(cloud, options, nullptr), SphereDistance);
  options.degree = 2;
  const Mesh mesh = ReconstructPoisson(cloud, options, nullptr);
  const ErrorStats quadratic = VertexErrors(mesh, SphereDistance);
  ExpectWatertightManifold(mesh);
  // Measured mean errors: degree 1 0.0105 h, degree 2 0.0055 h; the
  // bound between them fails if degree 2 loses its edge (a first version
  // whose functions stopped one cell inside the refined band rang around
  // the surface: 0.036 h on a similar sphere).
  EXPECT_LT(quadratic.mean, 0.0085 * h);
  EXPECT_GT(linear.mean, 0.0085 * h);
  EXPECT_LT(quadratic.mean, 0.75 * linear.mean);
}

// The screening's level is free (poisson_solver.h): with a level fixed from
// the coarser solution (-0.43 at depth 7 here, where the finer solution
// crosses at -0.53) the screening pulled f towards a value it does not have
// at the surface, and the surface moved off the samples by an amount that
// depends on how the normal lies to the grid: outwards where it is along
// an axis, inwards where it is diagonal.
TEST(PoissonTest, ScreenedSurfaceOffsetDoesNotDependOnTheNormalsDirection) {
  const PointCloud cloud = SampleSphere(100000, 0.0, 21);
  PoissonOptions options;
  options.depth = 7;
  // Cells of h = 2.2 / 128 = 0.0172 at depth 7.
  const double h = 2.2 / 128;
  const Mesh mesh = ReconstructPoisson(cloud, options, nullptr);
  ExpectWatertightManifold(mesh);
  // Signed radial error of the vertices whose normal is within ~18 degrees
  // of an axis (largest component of the unit position >= 0.95) and of those
  // near a diagonal (<= 0.65; 1 / sqrt(3) = 0.577 is the body diagonal).
  double axis_sum = 0.0, diagonal_sum = 0.0;
  int axis_count = 0, diagonal_count = 0;
  for (const Vec3f& v : mesh.positions) {
    const Eigen::Vector3d p = v.cast<double>();
    const double r = p.norm();
    const double largest = p.cwiseAbs().maxCoeff() / r;
    if (largest >= 0.95) {
      axis_sum += r - 1.0;
      ++axis_count;
    } else if (largest <= 0.65) {
      diagonal_sum += r - 1.0;
      ++diagonal_count;
    }
  }
  ASSERT_GT(axis_count, 1000);
  ASSERT_GT(diagonal_count, 1000);
  const double axis = axis_sum / axis_count / h, diagonal = diagonal_sum / diagonal_count / h;
  // Measured: along an axis -0.0011 h, diagonal +0.0013 h; with the level
  // fixed from the coarser solution +0.0089 h and -0.0030 h.
  EXPECT_LT(std::abs(axis - diagonal), 0.005) << "axis " << axis << " h, diagonal " << diagonal << " h";
  EXPECT_LT(std::abs(axis), 0.004);
  EXPECT_LT(std::abs(diagonal), 0.004);
}

// n samples on a sphere of radius 0.3 in the unit cube, splatted at depth 7
// on the cap x > 0.5, 5 on the rest of x > 0 and 3 elsewhere, and the
// degree-2 solve on their tree (leaves of depths 3 to 7).
struct UnevenQuadraticSolve {
  poisson::Samples samples;
  poisson::Octree tree;
  poisson::Solution solution;
};
UnevenQuadraticSolve SolveUnevenSphere(int n, uint32_t seed) {
  namespace pr = poisson;
  UnevenQuadraticSolve out;
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const pr::Vec3d centre(0.5, 0.5, 0.5);
  pr::Samples& samples = out.samples;
  for (int i = 0; i < n; ++i) {
    pr::Vec3d d(gauss(rng), gauss(rng), gauss(rng));
    d.normalize();
    samples.positions.push_back(centre + 0.3 * d);
    samples.normals.push_back(d);
    samples.depths.push_back(d.x() > 0.5 ? 7 : (d.x() > 0.0 ? 5 : 3));
    samples.areas.push_back(1.0 / n);
  }
  out.tree = pr::BuildOctree(samples.positions, samples.depths, 7, 2);
  pr::SolverOptions options;
  options.degree = 2;
  options.full_depth = 2;
  std::vector<pr::LevelReport> reports;
  out.solution = pr::SolveScreenedPoisson(out.tree, samples, options, &reports);
  return out;
}

// The degree-2 solve evaluates f at every sample at its leaf (the 27
// coefficients there, ghosts included, plus the finer neighbours'
// functions reaching into the leaf); EvaluateImplicit computes the same sum
// independently (lookups instead of the solver's tables, the finer own
// coefficients as stored minus prolonged). On a tree whose leaves range
// over depths 3 to 7 both agree, and the extractor's corner values (1/8 of
// the 8 incident cells at the finest depth having the corner) agree with
// the evaluator at the corners.
TEST(PoissonTest, QuadraticEvaluationsAgree) {
  namespace pr = poisson;
  const UnevenQuadraticSolve solve = SolveUnevenSphere(6000, 17);
  const pr::Samples& samples = solve.samples;
  const pr::Octree& tree = solve.tree;
  const pr::Solution& solution = solve.solution;
  ASSERT_EQ(solution.at_samples.size(), samples.positions.size());
  double max_diff = 0.0, max_value = 0.0;
  for (size_t s = 0; s < samples.positions.size(); ++s) {
    max_diff = std::max(max_diff,
                        std::abs(solution.at_samples[s] - pr::EvaluateImplicit(tree, solution, samples.positions[s])));
    max_value = std::max(max_value, std::abs(solution.at_samples[s]));
  }
  EXPECT_GT(max_value, 0.1);  // f is the indicator, about -1 inside
  EXPECT_LT(max_diff, 1e-12);
  // Corners of the depth-5 leaves: the point at the finest depth having it
  // as a corner.
  size_t corners = 0;
  double corner_diff = 0.0;
  for (int d = 3; d <= 7; ++d) {
    const auto& level = tree.levels[d];
    for (size_t n = 0; n < level.keys.size(); n += 7) {
      uint32_t c[3];
      pr::MortonDecode(level.keys[n], &c[0], &c[1], &c[2]);
      int e = d;
      while (e < 7 && tree.levels[e + 1].FindCorner(pr::MortonEncode(2 * c[0], 2 * c[1], 2 * c[2])) >= 0) {
        ++e;
        for (auto& v : c) v *= 2;
      }
      const pr::Vec3d p = pr::Vec3d(c[0], c[1], c[2]) / std::ldexp(1.0, e);
      const double f = pr::Degree2CornerValue(tree, solution, e, c[0], c[1], c[2]);
      // The evaluator descends to the leaf at p's floor, which may be any
      // cell having p as a corner; f is continuous, so they agree.
      corner_diff = std::max(corner_diff, std::abs(f - pr::EvaluateImplicit(tree, solution, p)));
      ++corners;
    }
  }
  EXPECT_GT(corners, 1000u);
  EXPECT_LT(corner_diff, 1e-12);
}

// The extractor on degree-2 values: the solve on a tree whose leaves range
// over depths 3 to 7, then noise of about half a finest cell on every
// stored coefficient (nodes and ghosts): the corner values are read per
// corner (1/8 of the incident cells at the finest depth having it), so the
// mesh is closed and manifold whatever the values, across every depth
// change.
TEST(PoissonTest, QuadraticExtractionIsClosedAcrossDepthsForAnyValues) {
  namespace pr = poisson;
  UnevenQuadraticSolve solve = SolveUnevenSphere(4000, 23);
  const pr::Samples& samples = solve.samples;
  const pr::Octree& tree = solve.tree;
  pr::Solution& solution = solve.solution;
  double iso = 0.0;
  for (double f : solution.at_samples) iso += f;
  iso /= static_cast<double>(solution.at_samples.size());
  // f changes by about 1 over a cell or two: noise of 0.3 flips signs.
  std::mt19937 rng(29);
  std::uniform_real_distribution<double> noise(-0.3, 0.3);
  for (auto& values : solution.values) {
    for (double& v : values) v += noise(rng);
  }
  std::vector<pr::Vec3d> positions;
  Mesh mesh;
  pr::ExtractReport report;
  pr::ExtractIsoSurface(tree, solution, samples.positions, iso, &positions, &mesh.faces, &report);
  for (const pr::Vec3d& p : positions) mesh.positions.push_back(p.cast<float>());
  ASSERT_GT(mesh.NumFaces(), 5000u);
  ExpectWatertightManifold(mesh);
}

}  // namespace
}  // namespace meshloc::mesh
