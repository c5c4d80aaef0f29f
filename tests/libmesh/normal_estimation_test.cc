// Normal estimation (CGAL jet / PCA + MST orientation) for points without
// normals: estimated normals on analytic shapes, Poisson reconstruction from
// them within the bounds of the true-normal tests, dropped unorientable
// points, carried attributes, determinism and bad input.
#include "libmesh/normal_estimation.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "libmesh/poisson.h"
#include "tests/libmesh/poisson_test_shapes.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using meshloc::testing::ErrorOf;
using shapes::ErrorStats;
using shapes::ExpectWatertightManifold;
using shapes::SampleSphere;
using shapes::SampleTorus;
using shapes::SphereDistance;
using shapes::TorusDistance;
using shapes::VertexErrors;
using ::testing::AllOf;
using ::testing::HasSubstr;

// Fraction of points whose estimated normal is within `max_deg` of the
// true one (sign included).
double FractionAligned(const PointCloud& estimated, const std::vector<Vec3f>& truth, double max_deg) {
  const double min_cos = std::cos(max_deg * shapes::kPi / 180.0);
  size_t aligned = 0;
  for (size_t i = 0; i < estimated.NumPoints(); ++i) aligned += estimated.normals[i].dot(truth[i]) >= min_cos;
  return static_cast<double>(aligned) / estimated.NumPoints();
}

TEST(NormalEstimationTest, SphereWithoutNormalsReconstructsWithinTheSameBounds) {
  PointCloud cloud = SampleSphere(20000, 0.002, 1);
  const std::vector<Vec3f> truth = cloud.normals;
  cloud.normals.clear();
  NormalEstimationOptions options;
  options.num_neighbors = 18;
  NormalEstimationReport report;
  const PointCloud oriented = EstimateNormals(cloud, options, &report, "sphere.xyz");
  // One connected surface: everything is oriented, in the input order.
  EXPECT_EQ(report.dropped_unoriented, 0u);
  ASSERT_EQ(oriented.NumPoints(), cloud.NumPoints());
  EXPECT_TRUE(oriented.positions == cloud.positions);
  // Neighbourhoods of 18 points span ~0.06 of the unit sphere's radius, the
  // noise is 0.002 along the normal: the fitted normals are within 10
  // degrees of the truth nearly everywhere, and all face outwards.
  EXPECT_GT(FractionAligned(oriented, truth, 10.0), 0.99);
  EXPECT_EQ(FractionAligned(oriented, truth, 90.0), 1.0);

  // The same reconstruction and bounds as PoissonTest.Sphere... with the
  // true normals: mean < 0.2 h, 95th percentile < 0.5 h at depth 7.
  PoissonOptions poisson;
  poisson.depth = 7;
  const Mesh mesh = ReconstructPoisson(oriented, poisson, nullptr);
  const double h = 2.2 / 128;
  const ErrorStats e = VertexErrors(mesh, SphereDistance);
  EXPECT_LT(e.mean, 0.2 * h);
  EXPECT_LT(e.p95, 0.5 * h);
  ExpectWatertightManifold(mesh);
}

TEST(NormalEstimationTest, TorusWithoutNormalsReconstructsWithinTheSameBounds) {
  PointCloud cloud = SampleTorus(30000, 1.0, 0.35, 0.002, 2);
  const std::vector<Vec3f> truth = cloud.normals;
  cloud.normals.clear();
  NormalEstimationOptions options;
  options.method = NormalEstimationMethod::kPca;
  options.num_neighbors = 12;
  NormalEstimationReport report;
  const PointCloud oriented = EstimateNormals(cloud, options, &report, "torus.xyz");
  EXPECT_EQ(report.dropped_unoriented, 0u);
  EXPECT_EQ(FractionAligned(oriented, truth, 90.0), 1.0);
  PoissonOptions poisson;
  poisson.depth = 7;
  const Mesh mesh = ReconstructPoisson(oriented, poisson, nullptr);
  const double h = 1.1 * 2.7 / 128;
  const ErrorStats e = VertexErrors(mesh, [](const Vec3f& p) { return TorusDistance(p, 1.0, 0.35); });
  EXPECT_LT(e.mean, 0.2 * h);
  EXPECT_LT(e.p95, 0.5 * h);
  ExpectWatertightManifold(mesh);
}

TEST(NormalEstimationTest, PointsTheOrientationTreeCannotReachAreDroppedAndCounted) {
  // A sphere and, far away, a small separate cluster: the k-nearest-
  // neighbour graph has two components and the tree grows from the
  // highest point (on the sphere), so the cluster cannot be oriented.
  PointCloud cloud = SampleSphere(3000, 0.0, 3);
  PointCloud cluster = SampleSphere(40, 0.0, 4);
  cloud.colors.assign(cloud.NumPoints(), Rgb8{1, 2, 3});
  for (size_t i = 0; i < cluster.NumPoints(); ++i) {
    cloud.positions.push_back(0.05f * cluster.positions[i] + Vec3f(50, 0, -20));
    cloud.colors.push_back(Rgb8{9, 9, 9});
  }
  cloud.normals.clear();
  NormalEstimationOptions options;
  options.num_neighbors = 10;
  NormalEstimationReport report;
  const PointCloud oriented = EstimateNormals(cloud, options, &report);
  EXPECT_EQ(report.input_points, 3040u);
  EXPECT_EQ(report.dropped_unoriented, 40u);
  EXPECT_EQ(report.oriented_points, 3000u);
  ASSERT_EQ(oriented.NumPoints(), 3000u);
  // Colours stay with their points.
  for (const Rgb8& c : oriented.colors) EXPECT_EQ(c, (Rgb8{1, 2, 3}));
}

TEST(NormalEstimationTest, SameNormalsForAnyThreadCount) {
  PointCloud cloud = SampleTorus(5000, 1.0, 0.35, 0.003, 5);
  cloud.normals.clear();
  NormalEstimationOptions options;
  options.num_threads = 1;
  const PointCloud one = EstimateNormals(cloud, options, nullptr);
  options.num_threads = 2;
  const PointCloud two = EstimateNormals(cloud, options, nullptr);
  EXPECT_TRUE(one.normals == two.normals);
}

TEST(NormalEstimationTest, BadInputGivesClearErrors) {
  PointCloud cloud = SampleSphere(10, 0.0, 6);
  cloud.normals.clear();
  NormalEstimationOptions options;
  options.num_neighbors = 2;
  EXPECT_THAT(ErrorOf([&] { EstimateNormals(cloud, options, nullptr, "few.xyz"); }),
              AllOf(HasSubstr("few.xyz"), HasSubstr("num_neighbors"), HasSubstr(">= 3")));
  // 10 points cannot give each point 10 neighbours besides itself.
  options.num_neighbors = 10;
  EXPECT_THAT(ErrorOf([&] { EstimateNormals(cloud, options, nullptr, "few.xyz"); }),
              AllOf(HasSubstr("few.xyz"), HasSubstr("num_neighbors"), HasSubstr("the cloud has 10")));
  options.num_neighbors = 3;
  cloud.positions[4] = Vec3f(NAN, 0, 0);
  EXPECT_THAT(ErrorOf([&] { EstimateNormals(cloud, options, nullptr, "nan.xyz"); }),
              AllOf(HasSubstr("nan.xyz"), HasSubstr("vertex 4"), HasSubstr("not finite")));
  EXPECT_THAT(ErrorOf([] { NormalEstimationMethodFromString("magic"); }), HasSubstr("magic"));
}

}  // namespace
}  // namespace meshloc::mesh
