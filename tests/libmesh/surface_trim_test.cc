// TrimSurface: cutting by a vertex scalar with split triangles, islands.
#include "libmesh/surface_trim.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using meshloc::testing::ErrorOf;
using ::testing::HasSubstr;

// A strip of 2 x n unit squares along x, split into triangles, with the
// scalar "density" = x.
Mesh Strip(int n) {
  Mesh m;
  for (int i = 0; i <= n; ++i) {
    m.positions.push_back(Vec3f(i, 0, 0));
    m.positions.push_back(Vec3f(i, 1, 0));
  }
  for (int i = 0; i < n; ++i) {
    const uint32_t a = 2 * i, b = 2 * i + 1, c = 2 * i + 2, d = 2 * i + 3;
    m.faces.push_back({a, c, d});
    m.faces.push_back({a, d, b});
  }
  auto& s = m.AddVertexScalar("density");
  for (size_t v = 0; v < m.NumVertices(); ++v) s[v] = m.positions[v].x();
  return m;
}

double Area(const Mesh& m) {
  double a = 0;
  for (const Face& f : m.faces)
    a += 0.5 * (m.positions[f[1]] - m.positions[f[0]]).cross(m.positions[f[2]] - m.positions[f[0]]).norm();
  return a;
}

TEST(SurfaceTrimTest, CutsAtTheThresholdByLinearInterpolation) {
  const Mesh strip = Strip(4);
  SurfaceTrimOptions options;
  options.threshold = 1.5;
  options.island_area_fraction = 0.0;
  SurfaceTrimReport report;
  const Mesh out = TrimSurface(strip, options, &report);
  // The kept part is x in [1.5, 4]: area 2.5 (exact up to float rounding).
  EXPECT_NEAR(Area(out), 2.5, 1e-5);
  for (const Vec3f& p : out.positions) EXPECT_GE(p.x(), 1.5f - 1e-6f);
  const auto* density = out.FindVertexScalar("density");
  ASSERT_NE(density, nullptr);
  for (size_t v = 0; v < out.NumVertices(); ++v) EXPECT_NEAR((*density)[v], out.positions[v].x(), 1e-5);
  EXPECT_EQ(report.faces_before, 8u);
  EXPECT_EQ(report.faces_split, 2u);
  EXPECT_EQ(report.faces_after, out.NumFaces());
  // Orientation is kept: every face still faces +z.
  for (const Face& f : out.faces) {
    const Vec3f n = (out.positions[f[1]] - out.positions[f[0]]).cross(out.positions[f[2]] - out.positions[f[0]]);
    EXPECT_GE(n.z(), 0.0f);
  }
}

// Density is a depth with few distinct values, so vertices often sit exactly
// at the threshold (or within rounding of it): the cut there is the vertex
// itself, not a coincident copy with zero-length edges and zero-area faces
// (which threw the Lindstrom-Turk simplifier's vertices kilometres off the
// demo's p9c). Thresholds exactly at and 0.05 % of an edge beyond x = 2.
TEST(SurfaceTrimTest, CutsAtAVertexReuseIt) {
  for (const double threshold : {2.0, 2.0005}) {
    SCOPED_TRACE("threshold " + std::to_string(threshold));
    SurfaceTrimOptions options;
    options.threshold = threshold;
    options.island_area_fraction = 0.0;
    const Mesh out = TrimSurface(Strip(4), options, nullptr);
    // The columns x = 2, 3, 4 and their 4 faces, nothing else.
    EXPECT_EQ(out.NumVertices(), 6u);
    EXPECT_EQ(out.NumFaces(), 4u);
    EXPECT_NEAR(Area(out), 2.0, 1e-5);
    for (const Face& f : out.faces) {
      const float a2 =
          (out.positions[f[1]] - out.positions[f[0]]).cross(out.positions[f[2]] - out.positions[f[0]]).squaredNorm();
      EXPECT_GT(a2, 0.25f);  // every face is half a unit square (|n|^2 = 1)
    }
    for (size_t i = 0; i < out.NumVertices(); ++i) {
      for (size_t j = i + 1; j < out.NumVertices(); ++j) EXPECT_NE(out.positions[i], out.positions[j]);
    }
  }
}

TEST(SurfaceTrimTest, RemovesSmallIslands) {
  Mesh m = Strip(10);
  // A separate small triangle with high density.
  const uint32_t base = static_cast<uint32_t>(m.NumVertices());
  m.positions.push_back(Vec3f(0, 5, 0));
  m.positions.push_back(Vec3f(0.1f, 5, 0));
  m.positions.push_back(Vec3f(0, 5.1f, 0));
  m.faces.push_back({base, base + 1, base + 2});
  auto& s = *m.FindVertexScalar("density");
  s.resize(m.NumVertices(), 20.0f);
  SurfaceTrimOptions options;
  options.threshold = 0.0;
  options.island_area_fraction = 0.01;
  SurfaceTrimReport report;
  const Mesh out = TrimSurface(m, options, &report);
  EXPECT_EQ(report.islands_removed, 1u);
  EXPECT_EQ(out.NumFaces(), 20u);
  EXPECT_EQ(out.NumVertices(), 22u);
}

TEST(SurfaceTrimTest, MissingScalarNamesTheSource) {
  Mesh m = Strip(1);
  m.vertex_scalars.clear();
  const std::string what = ErrorOf([&] { TrimSurface(m, SurfaceTrimOptions{}, nullptr, "mesh.ply"); });
  EXPECT_THAT(what, HasSubstr("mesh.ply"));
  EXPECT_THAT(what, HasSubstr("density"));
}

TEST(SurfaceTrimTest, BadOptionsNameTheField) {
  SurfaceTrimOptions options;
  options.island_area_fraction = 1.5;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("island_area_fraction"));
}

}  // namespace
}  // namespace meshloc::mesh
