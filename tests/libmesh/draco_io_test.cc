#include "libmesh/draco_io.h"

#include <draco/compression/encode.h>
#include <draco/mesh/mesh.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <tuple>
#include <vector>

#include "libmesh/error.h"
#include "libmesh/off_io.h"
#include "libmesh/xyz_io.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using ::testing::HasSubstr;
using testing::ScratchDir;

using testing::ErrorOf;

DracoOptions Lossless() {
  DracoOptions o;
  o.position_quantization_bits = 0;
  o.normal_quantization_bits = 0;
  o.texcoord_quantization_bits = 0;
  o.scalar_quantization_bits = 0;
  return o;
}

// CGAL's elephant with a normal, a color and two scalars on every vertex.
Mesh Elephant() {
  Mesh mesh = ReadOffMesh(testing::TestDataFile("cgal/meshes/elephant.off"));
  mesh.AddVertexScalar("ao");
  mesh.AddVertexScalar("density");  // may reallocate: take references after both
  auto& ao = *mesh.FindVertexScalar("ao");
  auto& density = *mesh.FindVertexScalar("density");
  for (size_t i = 0; i < mesh.NumVertices(); ++i) {
    const Vec3f& p = mesh.positions[i];
    mesh.normals.push_back(p.normalized());
    mesh.colors.push_back({static_cast<uint8_t>(i % 256), static_cast<uint8_t>((7 * i) % 256), 42});
    ao[i] = static_cast<float>(i) / 3.0f;
    density[i] = std::sin(static_cast<float>(i));
  }
  return mesh;
}

// A 6x6-vertex grid whose left column of quads uses UVs shifted by 1 (a
// seam along x = 1), with two textures and one untextured row of faces.
Mesh SeamGrid() {
  Mesh mesh;
  constexpr int kN = 6;
  for (int y = 0; y < kN; ++y) {
    for (int x = 0; x < kN; ++x) {
      mesh.positions.emplace_back(0.1f * static_cast<float>(x), 0.2f * static_cast<float>(y), 0.01f * x * y);
    }
  }
  for (int y = 0; y + 1 < kN; ++y) {
    for (int x = 0; x + 1 < kN; ++x) {
      const uint32_t v = static_cast<uint32_t>(y * kN + x);
      for (const Face& f : {Face{v, v + 1, v + kN + 1}, Face{v, v + kN + 1, v + kN}}) {
        mesh.faces.push_back(f);
        for (uint32_t corner : f) {
          const Vec3f& p = mesh.positions[corner];
          mesh.wedge_uvs.emplace_back(p.x() + (x == 0 ? 1.0f : 0.0f), p.y());
        }
        mesh.face_texture.push_back(y == 2 ? -1 : (x < 3 ? 0 : 1));
      }
    }
  }
  mesh.textures = {{"atlas_0.png"}, {"sub/atlas 1.png"}};
  mesh.AddVertexScalar("quality", 0.5f);
  mesh.colors.assign(mesh.NumVertices(), Rgb8{9, 8, 7});
  return mesh;
}

// A face with its UVs and texture, rotated so its smallest vertex comes
// first (Edgebreaker may rotate corners, never flip them).
using CanonicalFace = std::tuple<Face, std::array<float, 6>, int32_t>;
std::vector<CanonicalFace> CanonicalFaces(const Mesh& mesh, const std::vector<uint32_t>& vertex_map) {
  std::vector<CanonicalFace> out;
  for (size_t f = 0; f < mesh.NumFaces(); ++f) {
    Face face;
    for (int k = 0; k < 3; ++k) face[k] = vertex_map.empty() ? mesh.faces[f][k] : vertex_map[mesh.faces[f][k]];
    const int r = static_cast<int>(std::min_element(face.begin(), face.end()) - face.begin());
    Face rotated;
    std::array<float, 6> uvs{};
    for (int k = 0; k < 3; ++k) {
      rotated[k] = face[(r + k) % 3];
      if (mesh.HasWedgeUvs()) {
        uvs[2 * k] = mesh.wedge_uvs[3 * f + (r + k) % 3].x();
        uvs[2 * k + 1] = mesh.wedge_uvs[3 * f + (r + k) % 3].y();
      }
    }
    out.emplace_back(rotated, uvs, mesh.face_texture.empty() ? 0 : mesh.face_texture[f]);
  }
  std::sort(out.begin(), out.end());
  return out;
}

// For each decoded vertex, the original vertex nearest to it (brute force,
// meshes of a few thousand vertices), checking it is within `tolerance`
// per coordinate.
std::vector<uint32_t> MatchVertices(const Mesh& decoded, const Mesh& original, float tolerance) {
  std::vector<uint32_t> map(decoded.NumVertices());
  for (size_t i = 0; i < decoded.NumVertices(); ++i) {
    float best = INFINITY;
    for (size_t j = 0; j < original.NumVertices(); ++j) {
      const float d = (decoded.positions[i] - original.positions[j]).cwiseAbs().maxCoeff();
      if (d < best) {
        best = d;
        map[i] = static_cast<uint32_t>(j);
      }
    }
    EXPECT_LE(best, tolerance) << "decoded vertex " << i;
  }
  return map;
}

float MaxExtent(const Mesh& mesh) {
  const auto [lo, hi] = mesh.Bounds();
  return (hi - lo).maxCoeff();
}

TEST(DracoIo, LosslessMeshWithoutUvsReadsBackIdentically) {
  ScratchDir dir;
  const Mesh mesh = Elephant();
  WriteDracoMesh(mesh, dir.File("e.drc"), Lossless());
  const Mesh back = ReadDracoMesh(dir.File("e.drc"));
  EXPECT_EQ(back.positions, mesh.positions);
  EXPECT_EQ(back.faces, mesh.faces);
  EXPECT_EQ(back.normals, mesh.normals);
  EXPECT_EQ(back.colors, mesh.colors);
  ASSERT_EQ(back.vertex_scalars.size(), 2u);
  EXPECT_EQ(back.vertex_scalars[0].name, "ao");
  EXPECT_EQ(back.vertex_scalars[0].values, mesh.vertex_scalars[0].values);
  EXPECT_EQ(back.vertex_scalars[1].name, "density");
  EXPECT_EQ(back.vertex_scalars[1].values, mesh.vertex_scalars[1].values);
}

TEST(DracoIo, QuantizedPositionsStayWithinTheQuantizationStep) {
  ScratchDir dir;
  const Mesh mesh = Elephant();
  DracoOptions options;
  options.position_quantization_bits = 14;
  options.normal_quantization_bits = 10;
  WriteDracoMesh(mesh, dir.File("q.drc"), options);
  EXPECT_LT(std::filesystem::file_size(dir.File("q.drc")),
            std::filesystem::file_size(testing::TestDataFile("cgal/meshes/elephant.off")));
  const Mesh back = ReadDracoMesh(dir.File("q.drc"));
  ASSERT_EQ(back.NumVertices(), mesh.NumVertices());
  ASSERT_EQ(back.NumFaces(), mesh.NumFaces());
  // Draco's grid has 2^14 - 1 steps over the largest extent: the error is at
  // most half a step, below extent / 2^14.
  const float tolerance = MaxExtent(mesh) / 16384.0f;
  const std::vector<uint32_t> map = MatchVertices(back, mesh, tolerance);
  EXPECT_EQ(CanonicalFaces(back, map), CanonicalFaces(mesh, {}));
  for (size_t i = 0; i < back.NumVertices(); ++i) {
    // 10-bit octahedral normals: within 0.5 degree (cos = 0.99996).
    EXPECT_GT(back.normals[i].dot(mesh.normals[map[i]]), 0.99996f) << i;
    // Colors and scalars are not quantized here (scalar bits 0).
    EXPECT_EQ(back.colors[i], mesh.colors[map[i]]);
    EXPECT_EQ(back.vertex_scalars[0].values[i], mesh.vertex_scalars[0].values[map[i]]);
  }
}

TEST(DracoIo, LosslessMeshWithSeamsKeepsVertexOrderAndWedges) {
  ScratchDir dir;
  const Mesh mesh = SeamGrid();
  WriteDracoMesh(mesh, dir.File("s.drc"), Lossless());
  const Mesh back = ReadDracoMesh(dir.File("s.drc"));
  // No position is duplicated at the seam, and vertex order is restored.
  EXPECT_EQ(back.positions, mesh.positions);
  EXPECT_EQ(back.colors, mesh.colors);
  ASSERT_EQ(back.vertex_scalars.size(), 1u);
  EXPECT_EQ(back.vertex_scalars[0].values, mesh.vertex_scalars[0].values);
  ASSERT_EQ(back.textures.size(), 2u);
  EXPECT_EQ(back.textures[1].path, "sub/atlas 1.png");
  EXPECT_EQ(CanonicalFaces(back, {}), CanonicalFaces(mesh, {}));
}

TEST(DracoIo, QuantizedMeshWithSeamsStaysWithinSteps) {
  ScratchDir dir;
  const Mesh mesh = SeamGrid();
  DracoOptions options;
  options.position_quantization_bits = 12;
  options.texcoord_quantization_bits = 10;
  WriteDracoMesh(mesh, dir.File("s.drc"), options);
  const Mesh back = ReadDracoMesh(dir.File("s.drc"));
  ASSERT_EQ(back.NumVertices(), mesh.NumVertices());
  ASSERT_EQ(back.NumFaces(), mesh.NumFaces());
  const float tolerance = MaxExtent(mesh) / 4096.0f;
  for (size_t i = 0; i < mesh.NumVertices(); ++i) {
    EXPECT_LE((back.positions[i] - mesh.positions[i]).cwiseAbs().maxCoeff(), tolerance) << i;
  }
  // UVs span [0, 2]: error below 2 / 2^10. Compare face by face after
  // rounding away the quantization.
  const float uv_tolerance = 2.0f / 1024.0f;
  auto expected = CanonicalFaces(mesh, {});
  auto actual = CanonicalFaces(back, {});
  ASSERT_EQ(actual.size(), expected.size());
  for (size_t f = 0; f < expected.size(); ++f) {
    EXPECT_EQ(std::get<0>(actual[f]), std::get<0>(expected[f]));
    EXPECT_EQ(std::get<2>(actual[f]), std::get<2>(expected[f]));
    for (int k = 0; k < 6; ++k) EXPECT_NEAR(std::get<1>(actual[f])[k], std::get<1>(expected[f])[k], uv_tolerance);
  }
}

TEST(DracoIo, ReadsSeamsOfOtherProducersWithoutDuplicatingPositions) {
  // A quad whose two triangles disagree on the UVs of their shared edge,
  // encoded with libdraco directly (no meshloc bookkeeping attributes): 6
  // points over 4 positions.
  draco::Mesh dm;
  dm.set_num_points(6);
  draco::GeometryAttribute position;
  position.Init(draco::GeometryAttribute::POSITION, nullptr, 3, draco::DT_FLOAT32, false, 12, 0);
  const int pa = dm.AddAttribute(position, false, 4);
  const float xyz[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
  for (int i = 0; i < 4; ++i) dm.attribute(pa)->SetAttributeValue(draco::AttributeValueIndex(i), xyz[i]);
  const int point_vertex[6] = {0, 1, 2, 1, 3, 2};
  dm.attribute(pa)->SetExplicitMapping(6);
  for (int p = 0; p < 6; ++p) {
    dm.attribute(pa)->SetPointMapEntry(draco::PointIndex(p), draco::AttributeValueIndex(point_vertex[p]));
  }
  draco::GeometryAttribute texcoord;
  texcoord.Init(draco::GeometryAttribute::TEX_COORD, nullptr, 2, draco::DT_FLOAT32, false, 8, 0);
  const int ta = dm.AddAttribute(texcoord, true, 6);
  const float uv[6][2] = {{0, 0}, {1, 0}, {0, 1}, {0.5f, 0.5f}, {0.75f, 0.75f}, {0.5f, 0.75f}};
  for (int p = 0; p < 6; ++p) dm.attribute(ta)->SetAttributeValue(draco::AttributeValueIndex(p), uv[p]);
  dm.AddFace({draco::PointIndex(0), draco::PointIndex(1), draco::PointIndex(2)});
  dm.AddFace({draco::PointIndex(3), draco::PointIndex(4), draco::PointIndex(5)});
  draco::Encoder encoder;
  encoder.SetEncodingMethod(draco::MESH_EDGEBREAKER_ENCODING);
  draco::EncoderBuffer buffer;
  ASSERT_TRUE(encoder.EncodeMeshToBuffer(dm, &buffer).ok());
  ScratchDir dir;
  testing::WriteTextFile(dir.File("foreign.drc"), std::string(buffer.data(), buffer.size()));

  const Mesh mesh = ReadDracoMesh(dir.File("foreign.drc"));
  ASSERT_EQ(mesh.NumVertices(), 4u);
  ASSERT_EQ(mesh.NumFaces(), 2u);
  // Each corner's UV belongs with its position, whatever order Edgebreaker chose.
  std::vector<std::pair<std::array<float, 3>, std::array<float, 2>>> corners, expected;
  for (size_t c = 0; c < 6; ++c) {
    const Vec3f& p = mesh.positions[mesh.faces[c / 3][c % 3]];
    corners.push_back({{p.x(), p.y(), p.z()}, {mesh.wedge_uvs[c].x(), mesh.wedge_uvs[c].y()}});
    const float* q = xyz[point_vertex[c]];
    expected.push_back({{q[0], q[1], q[2]}, {uv[c][0], uv[c][1]}});
  }
  std::sort(corners.begin(), corners.end());
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(corners, expected);
}

TEST(DracoIo, PointCloudLosslessIsExactAndQuantizedWithinStep) {
  ScratchDir dir;
  PointCloud cloud = ReadXyzPointCloud(testing::TestDataFile("cgal/points_3/kitten.xyz"));
  auto& confidence = cloud.AddScalar("confidence");
  for (size_t i = 0; i < cloud.NumPoints(); ++i) {
    confidence[i] = 1.0f / static_cast<float>(i + 1);
    cloud.colors.push_back({static_cast<uint8_t>(i), 0, static_cast<uint8_t>(255 - i % 256)});
  }
  WriteDracoPointCloud(cloud, dir.File("k.drc"), Lossless());
  const PointCloud back = ReadDracoPointCloud(dir.File("k.drc"));
  EXPECT_EQ(back.positions, cloud.positions);
  EXPECT_EQ(back.normals, cloud.normals);
  EXPECT_EQ(back.colors, cloud.colors);
  ASSERT_NE(back.FindScalar("confidence"), nullptr);
  EXPECT_EQ(*back.FindScalar("confidence"), confidence);

  DracoOptions options;
  options.position_quantization_bits = 11;
  WriteDracoPointCloud(cloud, dir.File("q.drc"), options);
  const PointCloud quantized = ReadDracoPointCloud(dir.File("q.drc"));
  ASSERT_EQ(quantized.NumPoints(), cloud.NumPoints());
  Mesh as_mesh;
  as_mesh.positions = cloud.positions;
  Mesh decoded;
  decoded.positions = quantized.positions;
  // The k-d tree method reorders points: match each to its nearest original.
  const std::vector<uint32_t> map = MatchVertices(decoded, as_mesh, MaxExtent(as_mesh) / 2048.0f);
  for (size_t i = 0; i < map.size(); ++i) {
    EXPECT_EQ(quantized.colors[i], cloud.colors[map[i]]) << i;
    EXPECT_EQ(quantized.FindScalar("confidence")->at(i), confidence[map[i]]) << i;
  }
}

TEST(DracoIo, BadFilesThrowNamingTheFile) {
  ScratchDir dir;
  WriteDracoMesh(Elephant(), dir.File("good.drc"));
  const std::string good = testing::ReadTextFile(dir.File("good.drc"));
  ASSERT_GT(good.size(), 100u);
  const std::string missing = dir.File("missing.drc");
  EXPECT_THAT(ErrorOf([&] { ReadDracoMesh(missing); }), HasSubstr(missing + ": cannot open file"));
  const std::string empty = dir.File("empty.drc");
  testing::WriteTextFile(empty, "");
  EXPECT_THAT(ErrorOf([&] { ReadDracoMesh(empty); }), HasSubstr(empty + ": file is empty"));
  const std::string text = dir.File("text.drc");
  testing::WriteTextFile(text, "ply\nformat ascii 1.0\nend_header\n");
  EXPECT_THAT(ErrorOf([&] { ReadDracoMesh(text); }), HasSubstr(text + ": not a Draco file"));
  for (size_t length : {size_t{12}, size_t{40}, good.size() / 2, good.size() - 1}) {
    SCOPED_TRACE(length);
    const std::string truncated = dir.File("truncated.drc");
    testing::WriteTextFile(truncated, good.substr(0, length));
    EXPECT_THAT(ErrorOf([&] { ReadDracoMesh(truncated); }), HasSubstr(truncated + ": "));
    EXPECT_THAT(ErrorOf([&] { ReadDracoPointCloud(truncated); }), HasSubstr(truncated + ": "));
  }
  PointCloud cloud;
  cloud.positions = {{0, 0, 0}, {1, 2, 3}};
  WriteDracoPointCloud(cloud, dir.File("cloud.drc"));
  EXPECT_THAT(ErrorOf([&] { ReadDracoMesh(dir.File("cloud.drc")); }), HasSubstr("holds a point cloud, not a mesh"));
}

TEST(DracoIo, MeshFileReadsAsPointCloud) {
  ScratchDir dir;
  const Mesh mesh = Elephant();
  WriteDracoMesh(mesh, dir.File("e.drc"), Lossless());
  const PointCloud cloud = ReadDracoPointCloud(dir.File("e.drc"));
  EXPECT_EQ(cloud.positions, mesh.positions);
  EXPECT_EQ(cloud.colors, mesh.colors);
}

TEST(DracoIo, OptionsCheckNamesTheField) {
  DracoOptions options;
  options.normal_quantization_bits = 31;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("DracoOptions.normal_quantization_bits: is 31"));
  options = {};
  options.compression_level = 11;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("DracoOptions.compression_level"));
  EXPECT_NO_THROW(DracoOptions().Check());
}

TEST(DracoIo, FailedWriteLeavesNoFile) {
  ScratchDir dir;
  Mesh bad;
  bad.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  bad.faces = {{0, 1, 3}};
  EXPECT_THAT(ErrorOf([&] { WriteDracoMesh(bad, dir.File("bad.drc")); }), HasSubstr("face 0"));
  DracoOptions options;
  options.position_quantization_bits = -1;
  EXPECT_THAT(ErrorOf([&] { WriteDracoMesh(Mesh(), dir.File("bad.drc"), options); }),
              HasSubstr("position_quantization_bits"));
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

}  // namespace
}  // namespace meshloc::mesh
