// ml-poisson --estimate_normals: points without normals reconstruct (both
// engines), the report carries the estimation's counts, and a bad k is a
// clear error with no output left behind.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <random>
#include <string>

#include "libmesh/json_io.h"
#include "libmesh/ply_io.h"
#include "tests/support/test_support.h"

namespace meshloc {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
using testing::RunCommand;
using testing::ScratchDir;

// The unit sphere without normals.
mesh::PointCloud BareSphere(size_t n) {
  std::mt19937 rng(12);
  std::normal_distribution<double> gauss(0.0, 1.0);
  mesh::PointCloud cloud;
  for (size_t i = 0; i < n; ++i) {
    Eigen::Vector3d d(gauss(rng), gauss(rng), gauss(rng));
    cloud.positions.push_back(d.normalized().cast<float>());
  }
  return cloud;
}

TEST(MlPoissonNormalsTest, EstimatedNormalsReconstructTheSphere) {
  ScratchDir dir;
  mesh::WritePlyPointCloud(BareSphere(5000), dir.File("bare.ply"));
  for (const std::string engine : {"native", "colmap"}) {
    const std::string out = dir.File(engine + ".ply");
    const auto r = RunCommand(testing::ToolPath("ml-poisson") + " --quiet --engine " + engine + " --input " +
                              dir.File("bare.ply") + " --output " + out + " --depth 6 --estimate_normals 12");
    ASSERT_EQ(r.exit_code, 0) << r.output;
    const mesh::Mesh m = mesh::ReadPlyMesh(out);
    ASSERT_GT(m.NumFaces(), 500u) << engine;
    // Outward normals give a surface near the unit sphere: at depth 6 the
    // cells are 2.2 / 64 = 0.034, the mean vertex error stays below that.
    double sum = 0;
    for (const auto& p : m.positions) sum += std::abs(p.cast<double>().norm() - 1.0);
    EXPECT_LT(sum / m.NumVertices(), 0.034) << engine;
    const Json report = ReadJsonFile(dir.File(engine + ".json"));
    EXPECT_EQ(report["normal_estimation"]["input_points"], 5000) << engine;
    EXPECT_EQ(report["normal_estimation"]["dropped_unoriented"], 0) << engine;
  }
  // The temporary oriented cloud for colmap is gone.
  EXPECT_FALSE(std::filesystem::exists(dir.File(".colmap.oriented.ply")));
}

TEST(MlPoissonNormalsTest, TooFewNeighboursIsAnError) {
  ScratchDir dir;
  mesh::WritePlyPointCloud(BareSphere(100), dir.File("bare.ply"));
  const auto r = RunCommand(testing::ToolPath("ml-poisson") + " --quiet --input " + dir.File("bare.ply") +
                            " --output " + dir.File("out.ply") + " --estimate_normals 2");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, AllOf(HasSubstr("bare.ply"), HasSubstr("num_neighbors"), HasSubstr(">= 3")));
  EXPECT_FALSE(std::filesystem::exists(dir.File("out.ply")));
}

}  // namespace
}  // namespace meshloc
