#include "libmesh/mesh.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "libmesh/error.h"

namespace meshloc::mesh {
namespace {

using ::testing::HasSubstr;

Mesh Tetrahedron() {
  Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  m.faces = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  return m;
}

std::string ValidationError(const Mesh& m) {
  try {
    m.Validate("tetra.ply");
  } catch (const meshloc::Error& e) {
    return e.what();
  }
  return "";
}

TEST(Mesh, ValidMeshPasses) {
  Mesh m = Tetrahedron();
  m.colors.assign(4, {255, 0, 0});
  m.normals.assign(4, {0, 0, 1});
  m.AddVertexScalar("ao", 1.0f);
  m.AddFaceScalar("quality");
  m.wedge_uvs.assign(12, {0.5f, 0.5f});
  m.textures = {{"atlas_0.png"}};
  m.face_texture = {0, 0, -1, 0};
  EXPECT_NO_THROW(m.Validate("tetra.ply"));
  EXPECT_EQ(m.NumVertices(), 4u);
  EXPECT_EQ(m.NumFaces(), 4u);
}

TEST(Mesh, NamedScalars) {
  Mesh m = Tetrahedron();
  EXPECT_EQ(m.FindVertexScalar("ao"), nullptr);
  auto& ao = m.AddVertexScalar("ao", 0.5f);
  ASSERT_EQ(ao.size(), 4u);
  ao[2] = 0.25f;
  // Adding an existing name returns the existing values, unchanged.
  EXPECT_EQ(m.AddVertexScalar("ao", 9.0f)[2], 0.25f);
  EXPECT_EQ(m.vertex_scalars.size(), 1u);
  ASSERT_NE(m.FindVertexScalar("ao"), nullptr);
  EXPECT_EQ((*m.FindVertexScalar("ao"))[0], 0.5f);
  EXPECT_EQ(m.AddFaceScalar("quality", 2.0f).size(), 4u);
  ASSERT_NE(m.FindFaceScalar("quality"), nullptr);
}

TEST(Mesh, FaceIndexOutOfRangeNamesTheFace) {
  Mesh m = Tetrahedron();
  m.faces[2] = {0, 4, 1};
  EXPECT_THAT(ValidationError(m), HasSubstr("tetra.ply: face 2: vertex index 4 out of range (4 vertices)"));
}

TEST(Mesh, NonFinitePositionNamesTheVertex) {
  Mesh m = Tetrahedron();
  m.positions[3].y() = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THAT(ValidationError(m), HasSubstr("vertex 3: position is not finite"));
  m = Tetrahedron();
  m.positions[1].x() = std::numeric_limits<float>::infinity();
  EXPECT_THAT(ValidationError(m), HasSubstr("vertex 1"));
}

TEST(Mesh, AttributeSizeMismatches) {
  Mesh m = Tetrahedron();
  m.colors.assign(3, {0, 0, 0});
  EXPECT_THAT(ValidationError(m), HasSubstr("colors"));
  m = Tetrahedron();
  m.normals.assign(5, {0, 0, 1});
  EXPECT_THAT(ValidationError(m), HasSubstr("normals"));
  m = Tetrahedron();
  m.vertex_scalars.push_back({"density", {1, 2}});
  EXPECT_THAT(ValidationError(m), HasSubstr("vertex scalar 'density'"));
  m = Tetrahedron();
  m.face_scalars.push_back({"quality", {1}});
  EXPECT_THAT(ValidationError(m), HasSubstr("face scalar 'quality'"));
  m = Tetrahedron();
  m.wedge_uvs.assign(11, {0, 0});
  EXPECT_THAT(ValidationError(m), HasSubstr("3 per face"));
  m = Tetrahedron();
  m.normals.assign(4, {0, 0, 1});
  m.normals[0].z() = std::nanf("");
  EXPECT_THAT(ValidationError(m), HasSubstr("vertex 0: normal is not finite"));
}

TEST(Mesh, FaceTextureIndexChecked) {
  Mesh m = Tetrahedron();
  m.textures = {{"a.png"}};
  m.face_texture = {0, 1, 0, 0};
  EXPECT_THAT(ValidationError(m), HasSubstr("face 1: texture index 1 out of range"));
  m.face_texture = {0, 0, -2, 0};
  EXPECT_THAT(ValidationError(m), HasSubstr("face 2"));
}

TEST(Mesh, BoundsAndMemory) {
  Mesh m = Tetrahedron();
  const auto [lo, hi] = m.Bounds();
  EXPECT_EQ(lo, Vec3f(0, 0, 0));
  EXPECT_EQ(hi, Vec3f(1, 1, 1));
  // Contiguous arrays: 12 bytes a position, 12 bytes a face, nothing else.
  Mesh big;
  big.positions.resize(1000);
  big.faces.resize(2000);
  big.positions.shrink_to_fit();
  big.faces.shrink_to_fit();
  EXPECT_EQ(big.MemoryBytes(), 1000u * 12u + 2000u * 12u);
  EXPECT_THAT(m.ToString(), HasSubstr("vertices=4, faces=4"));
}

}  // namespace
}  // namespace meshloc::mesh
