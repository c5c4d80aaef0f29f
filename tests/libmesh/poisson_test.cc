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
