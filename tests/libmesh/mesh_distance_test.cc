#include "libmesh/mesh_distance.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "tests/libmesh/simplify_test_shapes.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using ::testing::HasSubstr;
using testing::MakeGrid;
using testing::MakeIcosphere;

TEST(MeshDistance, ShiftedPlaneIsAtTheShift) {
  const Mesh a = MakeGrid(10, 0.0f);
  const Mesh b = MakeGrid(7, 0.25f);
  MeshDistanceOptions options;
  options.num_samples = 20000;
  const MeshDistance d = MeasureMeshDistance(a, b, options);
  // Every sample's nearest point is straight above or below it; float
  // coordinates make it exact to ~1e-7.
  EXPECT_NEAR(d.rms, 0.25, 1e-6);
  EXPECT_NEAR(d.max, 0.25, 1e-6);
  EXPECT_NEAR(d.reference_to_other_rms, 0.25, 1e-6);
  EXPECT_NEAR(d.other_to_reference_max, 0.25, 1e-6);
  EXPECT_NEAR(d.bbox_diagonal, std::sqrt(2.0), 1e-6);
  EXPECT_NEAR(d.rms_relative, 0.25 / std::sqrt(2.0), 1e-6);
  EXPECT_EQ(d.num_samples, 20000);
}

TEST(MeshDistance, IdenticalMeshesAreAtZero) {
  const Mesh a = MakeIcosphere(3);
  const MeshDistance d = MeasureMeshDistance(a, a, {1000, 0, 0});
  EXPECT_LT(d.max, 1e-6);
}

TEST(MeshDistance, ConcentricSpheresAreAtTheRadiusDifference) {
  const Mesh a = MakeIcosphere(5, 1.0f);
  const Mesh b = MakeIcosphere(5, 1.1f);
  const MeshDistance d = MeasureMeshDistance(a, b, {50000, 3, 0});
  // Flat facets sit up to edge^2/8 ~ 2e-4 (edge ~0.04) inside their sphere.
  EXPECT_NEAR(d.rms, 0.1, 5e-4);
  EXPECT_NEAR(d.max, 0.1, 5e-4);
}

TEST(MeshDistance, OneSidedDistancesDifferForAPartialSurface) {
  // Half the square against the whole square: samples on the half all lie on
  // the whole (0); samples on the other half are up to 0.5 away.
  const Mesh whole = MakeGrid(8);
  Mesh half = MakeGrid(8);
  for (Vec3f& p : half.positions) p.x() *= 0.5f;
  const MeshDistance d = MeasureMeshDistance(whole, half, {40000, 1, 0});
  EXPECT_LT(d.other_to_reference_max, 1e-6);
  EXPECT_NEAR(d.reference_to_other_max, 0.5, 0.01);
  // Uniform x in [0.5, 1]: mean of (x - 0.5)^2 over the whole square is 1/24.
  EXPECT_NEAR(d.reference_to_other_rms, std::sqrt(1.0 / 24.0), 0.005);
  EXPECT_NEAR(d.max, d.reference_to_other_max, 1e-12);
}

TEST(MeshDistance, DoesNotDependOnThreads) {
  const Mesh a = MakeIcosphere(4);
  Mesh b = MakeIcosphere(3);
  const MeshDistance one = MeasureMeshDistance(a, b, {30000, 5, 1});
  const MeshDistance two = MeasureMeshDistance(a, b, {30000, 5, 2});
  EXPECT_EQ(one.rms, two.rms);
  EXPECT_EQ(one.max, two.max);
}

TEST(MeshDistance, RejectsMeshWithoutArea) {
  Mesh empty;
  empty.positions = {Vec3f(0, 0, 0), Vec3f(1, 0, 0), Vec3f(2, 0, 0)};
  empty.faces = {{0, 1, 2}};
  EXPECT_THAT(testing::ErrorOf([&] { MeasureMeshDistance(MakeGrid(2), empty); }),
              HasSubstr("no face of non-zero area"));
  EXPECT_THAT(testing::ErrorOf([&] {
                MeasureMeshDistance(MakeGrid(2), MakeGrid(2), {0, 0, 0});
              }),
              HasSubstr("num_samples"));
}

}  // namespace
}  // namespace meshloc::mesh
