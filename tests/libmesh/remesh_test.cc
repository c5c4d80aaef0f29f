#include "libmesh/remesh.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "libmesh/mesh_distance.h"
#include "tests/libmesh/simplify_test_shapes.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using ::testing::HasSubstr;

TEST(Remesh, SphereEdgesNearTheTargetLength) {
  const Mesh sphere = testing::MakeIcosphere(4);  // edges ~0.08
  RemeshOptions options;
  options.edge_length = 0.2;
  RemeshReport report;
  const Mesh out = IsotropicRemesh(sphere, options, &report, "sphere");
  // Isotropic remeshing splits edges above 4/3 L and collapses below 4/5 L.
  EXPECT_GT(report.mean_edge_length, 0.8 * options.edge_length);
  EXPECT_LT(report.mean_edge_length, 1.2 * options.edge_length);
  EXPECT_EQ(report.output_faces, static_cast<int64_t>(out.NumFaces()));
  EXPECT_LT(out.NumFaces(), sphere.NumFaces());
  // Vertices are reprojected on the input surface.
  const MeshDistance d = MeasureMeshDistance(sphere, out, {20000, 0, 0});
  EXPECT_LT(d.rms, 0.01);
  out.Validate("out");
}

TEST(Remesh, CarriesColorsAndScalarsFromTheNearestPoint) {
  Mesh grid = testing::MakeGrid(30);
  grid.colors.resize(grid.NumVertices());
  std::vector<float>& s = grid.AddVertexScalar("ao");
  for (size_t v = 0; v < grid.NumVertices(); ++v) {
    grid.colors[v] = {static_cast<uint8_t>(std::lround(250 * grid.positions[v].x())), 0, 0};
    s[v] = grid.positions[v].y();
  }
  RemeshOptions options;
  options.edge_length = 0.08;
  const Mesh out = IsotropicRemesh(grid, options);
  ASSERT_EQ(out.colors.size(), out.NumVertices());
  ASSERT_NE(out.FindVertexScalar("ao"), nullptr);
  for (size_t v = 0; v < out.NumVertices(); ++v) {
    EXPECT_NEAR(out.colors[v][0], 250 * out.positions[v].x(), 1.0);  // two roundings of 0.5
    EXPECT_NEAR((*out.FindVertexScalar("ao"))[v], out.positions[v].y(), 1e-4);
  }
}

TEST(Remesh, RejectsBadOptionsAndNonManifoldInput) {
  RemeshOptions options;
  EXPECT_THAT(testing::ErrorOf([&] { IsotropicRemesh(testing::MakeGrid(2), options); }), HasSubstr("edge_length"));
  Mesh fin = testing::MakeGrid(1);
  fin.positions.emplace_back(0.5f, 0.5f, 1.0f);
  fin.faces.push_back({0, 3, 4});  // a third face on the diagonal 0-3
  options.edge_length = 0.1;
  const std::string message = testing::ErrorOf([&] { IsotropicRemesh(fin, options, nullptr, "fin.ply"); });
  EXPECT_THAT(message, HasSubstr("fin.ply"));
  EXPECT_THAT(message, HasSubstr("face 2"));
}

}  // namespace
}  // namespace meshloc::mesh
