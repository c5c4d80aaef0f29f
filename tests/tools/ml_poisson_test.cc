// ml-poisson on small inputs: the native and colmap engines, the report, and
// bad input (no normals, empty file, bad depth) with no output left behind.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <random>
#include <string>

#include "libmesh/json_io.h"
#include "libmesh/mesh_distance.h"
#include "libmesh/ply_io.h"
#include "tests/support/test_support.h"

namespace meshloc {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
using testing::RunCommand;
using testing::ScratchDir;

std::string Poisson(const std::string& args) {
  return testing::ToolPath("ml-poisson") + " --quiet " + args;
}

mesh::PointCloud Sphere(size_t n, double sigma) {
  std::mt19937 rng(11);
  std::normal_distribution<double> gauss(0.0, 1.0);
  mesh::PointCloud cloud;
  for (size_t i = 0; i < n; ++i) {
    Eigen::Vector3d d(gauss(rng), gauss(rng), gauss(rng));
    d.normalize();
    cloud.positions.push_back(((1.0 + sigma * gauss(rng)) * d).cast<float>());
    cloud.normals.push_back(d.cast<float>());
    cloud.colors.push_back({200, 100, 50});
  }
  return cloud;
}

double MeanSphereError(const mesh::Mesh& m) {
  double sum = 0;
  for (const auto& p : m.positions) sum += std::abs(p.cast<double>().norm() - 1.0);
  return sum / static_cast<double>(std::max<size_t>(m.NumVertices(), 1));
}

TEST(MlPoissonTest, NativeAndColmapAgreeOnASphere) {
  ScratchDir dir;
  mesh::WritePlyPointCloud(Sphere(30000, 0.001), dir.File("points.ply"));
  const auto native =
      RunCommand(Poisson("--input " + dir.File("points.ply") + " --output " + dir.File("native.ply") + " --depth 7"));
  ASSERT_EQ(native.exit_code, 0) << native.output;
  const auto colmap = RunCommand(Poisson("--engine colmap --input " + dir.File("points.ply") + " --output " +
                                         dir.File("colmap.ply") + " --depth 7 --trim 0 --threads 1"));
  ASSERT_EQ(colmap.exit_code, 0) << colmap.output;
  const mesh::Mesh a = mesh::ReadPlyMesh(dir.File("native.ply"));
  const mesh::Mesh b = mesh::ReadPlyMesh(dir.File("colmap.ply"));
  ASSERT_NE(a.FindVertexScalar("density"), nullptr);
  EXPECT_TRUE(a.HasColors());
  // Depth 7 over a bounding cube of side 2.2: cells of 0.017. Both engines
  // land within a tenth of a cell of the sphere on average, and within a
  // quarter of a cell of each other (symmetric RMS surface distance; the
  // engines place the iso-surface of differently smoothed functions).
  EXPECT_LT(MeanSphereError(a), 0.0017);
  EXPECT_LT(MeanSphereError(b), 0.0017);
  mesh::MeshDistanceOptions options;
  options.num_samples = 50000;
  const mesh::MeshDistance d = mesh::MeasureMeshDistance(b, a, options);
  EXPECT_LT(d.rms, 0.0043) << d.ToString();
  const Json report = ReadJsonFile(dir.File("native.json"));
  EXPECT_EQ(report["engine"], "native");
  EXPECT_EQ(report["input_points"], 30000);
  EXPECT_EQ(report["nodes_per_depth"].size(), 8u);
  EXPECT_EQ(report["faces"], a.NumFaces());
  EXPECT_TRUE(report["seconds"].contains("solve"));
  EXPECT_GT(report["peak_memory_bytes"].get<double>(), 0.0);
  EXPECT_TRUE(std::filesystem::exists(dir.File("native.ply.options.json")));
  const Json colmap_report = ReadJsonFile(dir.File("colmap.json"));
  EXPECT_EQ(colmap_report["engine"], "colmap");
  EXPECT_EQ(colmap_report["faces"], b.NumFaces());
}

TEST(MlPoissonTest, PointsWithoutNormalsFailNamingTheFile) {
  ScratchDir dir;
  mesh::PointCloud cloud = Sphere(100, 0.0);
  cloud.normals.clear();
  mesh::WritePlyPointCloud(cloud, dir.File("bare.ply"));
  for (const std::string engine : {"native", "colmap"}) {
    const auto r = RunCommand(
        Poisson("--engine " + engine + " --input " + dir.File("bare.ply") + " --output " + dir.File("out.ply")));
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_THAT(r.output, AllOf(HasSubstr("bare.ply"), HasSubstr("no normals")));
    EXPECT_FALSE(std::filesystem::exists(dir.File("out.ply")));
    EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path()), {}), 1) << "leftover files";
  }
}

TEST(MlPoissonTest, EmptyFileFailsNamingTheFile) {
  ScratchDir dir;
  testing::WriteTextFile(dir.File("empty.ply"),
                         "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float "
                         "z\nproperty float nx\nproperty float ny\nproperty float nz\nend_header\n");
  const auto r = RunCommand(Poisson("--input " + dir.File("empty.ply") + " --output " + dir.File("out.ply")));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, AllOf(HasSubstr("empty.ply"), HasSubstr("empty")));
  EXPECT_FALSE(std::filesystem::exists(dir.File("out.ply")));
  testing::WriteTextFile(dir.File("zero_bytes.ply"), "");
  const auto z = RunCommand(Poisson("--input " + dir.File("zero_bytes.ply") + " --output " + dir.File("out.ply")));
  EXPECT_EQ(z.exit_code, 1) << z.output;
  EXPECT_THAT(z.output, HasSubstr("zero_bytes.ply"));
}

TEST(MlPoissonTest, DepthOutOfRangeIsAUsageError) {
  ScratchDir dir;
  mesh::WritePlyPointCloud(Sphere(100, 0.0), dir.File("points.ply"));
  for (const std::string depth : {"0", "17"}) {
    const auto r = RunCommand(
        Poisson("--input " + dir.File("points.ply") + " --output " + dir.File("out.ply") + " --depth " + depth));
    EXPECT_NE(r.exit_code, 0);
    EXPECT_THAT(r.output, HasSubstr("--depth"));
    EXPECT_FALSE(std::filesystem::exists(dir.File("out.ply")));
  }
}

}  // namespace
}  // namespace meshloc
