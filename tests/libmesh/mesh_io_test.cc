#include "libmesh/mesh_io.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "libmesh/error.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using ::testing::HasSubstr;
using testing::ScratchDir;

using testing::ErrorOf;

Mesh ColoredTetrahedron() {
  Mesh mesh;
  mesh.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0.25f, 0.5f, 1}};
  mesh.faces = {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {2, 0, 3}};
  mesh.colors = {{255, 0, 0}, {0, 255, 0}, {0, 0, 255}, {10, 20, 30}};
  return mesh;
}

MeshWriteOptions LosslessDraco() {
  MeshWriteOptions options;
  options.draco.position_quantization_bits = 0;
  options.draco.normal_quantization_bits = 0;
  options.draco.texcoord_quantization_bits = 0;
  return options;
}

class MeshIoByExtension : public ::testing::TestWithParam<const char*> {};

TEST_P(MeshIoByExtension, MeshRoundTrips) {
  ScratchDir dir;
  const Mesh mesh = ColoredTetrahedron();
  const std::string path = dir.File(std::string("tetra") + GetParam());
  WriteMesh(mesh, path, LosslessDraco());
  const Mesh back = ReadMesh(path);
  EXPECT_EQ(back.positions, mesh.positions);
  EXPECT_EQ(back.faces, mesh.faces);
  EXPECT_EQ(back.colors, mesh.colors);
}

INSTANTIATE_TEST_SUITE_P(Formats,
                         MeshIoByExtension,
                         ::testing::Values(".ply", ".obj", ".off", ".drc", ".OFF", ".Obj", ".PLY"),
                         [](const auto& info) {
                           std::string name = info.param + 1;
                           return name + "_" + std::to_string(info.index);
                         });

class PointCloudIoByExtension : public ::testing::TestWithParam<const char*> {};

TEST_P(PointCloudIoByExtension, PointCloudRoundTrips) {
  ScratchDir dir;
  PointCloud cloud;
  cloud.positions = {{0, 0, 0}, {1, 2, 3}, {-0.5f, 1e-3f, 7}};
  cloud.normals = {{0, 0, 1}, {1, 0, 0}, {0, 0.6f, 0.8f}};
  const std::string path = dir.File(std::string("cloud") + GetParam());
  WritePointCloud(cloud, path, LosslessDraco());
  const PointCloud back = ReadPointCloud(path);
  EXPECT_EQ(back.positions, cloud.positions);
  EXPECT_EQ(back.normals, cloud.normals);
}

INSTANTIATE_TEST_SUITE_P(Formats,
                         PointCloudIoByExtension,
                         ::testing::Values(".ply", ".xyz", ".pwn", ".drc", ".XYZ"),
                         [](const auto& info) {
                           std::string name = info.param + 1;
                           return name + "_" + std::to_string(info.index);
                         });

TEST(MeshIo, PlyOptionsReachThePlyWriter) {
  ScratchDir dir;
  MeshWriteOptions options;
  options.ply.format = PlyFormat::kAscii;
  WriteMesh(ColoredTetrahedron(), dir.File("a.ply"), options);
  EXPECT_THAT(testing::ReadTextFile(dir.File("a.ply")), ::testing::StartsWith("ply\nformat ascii 1.0\n"));
}

TEST(MeshIo, DracoOptionsReachTheDracoWriter) {
  ScratchDir dir;
  MeshWriteOptions options;
  options.draco.position_quantization_bits = 31;
  EXPECT_THAT(ErrorOf([&] { WriteMesh(ColoredTetrahedron(), dir.File("a.drc"), options); }),
              HasSubstr("position_quantization_bits"));
}

TEST(MeshIo, UnknownExtensionsListTheSupportedOnes) {
  ScratchDir dir;
  const std::string stl = dir.File("mesh.stl");
  EXPECT_THAT(ErrorOf([&] { ReadMesh(stl); }),
              HasSubstr(stl + ": unknown mesh file extension '.stl' (supported: .ply, .obj, .off, .drc)"));
  EXPECT_THAT(ErrorOf([&] { WriteMesh(ColoredTetrahedron(), stl); }), HasSubstr(stl + ": unknown mesh"));
  EXPECT_THAT(
      ErrorOf([&] { ReadPointCloud(stl); }),
      HasSubstr(stl + ": unknown point cloud file extension '.stl' (supported: .ply, .xyz, .pwn, .drc, .obj, .off)"));
  PointCloud cloud;
  cloud.positions = {{0, 0, 0}};
  EXPECT_THAT(ErrorOf([&] { WritePointCloud(cloud, dir.File("none")); }), HasSubstr("extension ''"));
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

TEST(MeshIo, MeshVerticesReadAsPointCloud) {
  ScratchDir dir;
  const Mesh mesh = ColoredTetrahedron();
  for (const std::string name : {"tetra.obj", "tetra.off"}) {
    WriteMesh(mesh, dir.File(name));
    const PointCloud cloud = ReadPointCloud(dir.File(name));
    ASSERT_EQ(cloud.NumPoints(), mesh.NumVertices()) << name;
    for (size_t i = 0; i < mesh.NumVertices(); ++i) {
      EXPECT_EQ(cloud.positions[i], mesh.positions[i]) << name << " vertex " << i;
    }
    EXPECT_EQ(cloud.colors, mesh.colors) << name;
  }
}

TEST(MeshIo, PointCloudOnlyExtensions) {
  EXPECT_TRUE(IsPointCloudOnlyExtension("a/b.xyz"));
  EXPECT_TRUE(IsPointCloudOnlyExtension("b.PWN"));
  EXPECT_FALSE(IsPointCloudOnlyExtension("b.ply"));
  EXPECT_FALSE(IsPointCloudOnlyExtension("b.drc"));
}

}  // namespace
}  // namespace meshloc::mesh
