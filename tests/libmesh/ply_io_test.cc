// GCC 12 reports a false -Wmaybe-uninitialized inside OpenMesh's
// PropertyT<Vec3uc>::push_back (a value-initialized temporary, inlined from
// libstdc++); the diagnostic is located in library headers, so it can only be
// silenced before they are included.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

#include "libmesh/ply_io.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/IO/PLY.h>
#include <CGAL/IO/write_ply_points.h>
#include <CGAL/Point_set_3.h>
#include <CGAL/Point_set_3/IO.h>
#include <CGAL/Surface_mesh.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <bit>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "libmesh/error.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using meshloc::testing::ReadTextFile;
using meshloc::testing::ScratchDir;
using meshloc::testing::TestDataFile;
using meshloc::testing::WriteTextFile;
using ::testing::AllOf;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr PlyFormat kAllFormats[] = {PlyFormat::kAscii, PlyFormat::kBinaryLittleEndian, PlyFormat::kBinaryBigEndian};

// ------------------------------------------------------------ test helpers --

// An element of a hand-described PLY file: every record holds one vector of
// values per property (one value for a scalar, the items for a list).
struct TestProperty {
  std::string type;  // as written in the header ("uchar", "float32", ...)
  std::string name;
  std::string count_type;  // non-empty: a list with this count type
};
struct TestElement {
  std::string name;
  std::vector<TestProperty> properties;
  std::vector<std::vector<std::vector<double>>> records;
};

template <typename T>
void AppendBinary(double value, bool big_endian, std::string* out) {
  const T v = static_cast<T>(value);
  char bytes[sizeof(T)];
  std::memcpy(bytes, &v, sizeof(T));
  if (big_endian) std::reverse(bytes, bytes + sizeof(T));
  out->append(bytes, sizeof(T));
}

// Appends `value` encoded as PLY type `type`; an encoder independent of the
// library's writer, so the reader is tested on bytes the writer did not make.
void AppendValue(const std::string& type, double value, PlyFormat format, std::string* out) {
  if (format == PlyFormat::kAscii) {
    char text[64];
    if (type == "float" || type == "float32") {
      std::snprintf(text, sizeof(text), "%.9g ", value);
    } else if (type == "double" || type == "float64") {
      std::snprintf(text, sizeof(text), "%.17g ", value);
    } else {
      std::snprintf(text, sizeof(text), "%lld ", static_cast<long long>(value));
    }
    *out += text;
    return;
  }
  const bool be = format == PlyFormat::kBinaryBigEndian;
  if (type == "char" || type == "int8") return AppendBinary<int8_t>(value, be, out);
  if (type == "uchar" || type == "uint8") return AppendBinary<uint8_t>(value, be, out);
  if (type == "short" || type == "int16") return AppendBinary<int16_t>(value, be, out);
  if (type == "ushort" || type == "uint16") return AppendBinary<uint16_t>(value, be, out);
  if (type == "int" || type == "int32") return AppendBinary<int32_t>(value, be, out);
  if (type == "uint" || type == "uint32") return AppendBinary<uint32_t>(value, be, out);
  if (type == "float" || type == "float32") return AppendBinary<float>(value, be, out);
  ASSERT_TRUE(type == "double" || type == "float64") << type;
  AppendBinary<double>(value, be, out);
}

std::string EncodePly(PlyFormat format,
                      const std::vector<TestElement>& elements,
                      const std::string& extra_header = "") {
  std::string out = "ply\nformat " + PlyFormatToString(format) + " 1.0\n" + extra_header;
  for (const auto& e : elements) {
    out += "element " + e.name + " " + std::to_string(e.records.size()) + "\n";
    for (const auto& p : e.properties) {
      out += p.count_type.empty() ? "property " + p.type + " " + p.name + "\n"
                                  : "property list " + p.count_type + " " + p.type + " " + p.name + "\n";
    }
  }
  out += "end_header\n";
  for (const auto& e : elements) {
    for (const auto& record : e.records) {
      for (size_t k = 0; k < e.properties.size(); ++k) {
        const auto& p = e.properties[k];
        if (!p.count_type.empty()) AppendValue(p.count_type, static_cast<double>(record[k].size()), format, &out);
        for (double v : record[k]) AppendValue(p.type, v, format, &out);
      }
      if (format == PlyFormat::kAscii) out.back() = '\n';
    }
  }
  return out;
}

TestElement TriangleVertices() {
  return {"vertex",
          {{"float", "x"}, {"float", "y"}, {"float", "z"}},
          {{{0}, {0}, {0}}, {{1}, {0}, {0}}, {{0}, {1}, {0}}, {{1}, {1}, {0}}}};
}

// Every attribute the data model has, with floats that are hard to print
// (subnormals, extremes, negative zero, values with no short decimal form).
Mesh MakeFullMesh() {
  Mesh m;
  m.positions = {{0.1f, -0.0f, 3.14159274f},
                 {FLT_MAX, -FLT_MIN, 1e-40f},
                 {123456.789f, -7.25e-12f, 1.0f / 3.0f},
                 {-2.5f, 1e30f, 0.0f},
                 {5.0f, 6.0f, 7.0f}};
  m.normals = {{0, 0, 1}, {0.6f, 0.8f, 0}, {-0.57735026f, 0.57735026f, 0.57735026f}, {1, 0, 0}, {0, -1, 0}};
  m.colors = {{0, 0, 0}, {255, 128, 1}, {17, 34, 51}, {255, 255, 255}, {9, 8, 7}};
  m.vertex_scalars = {{"density", {0.5f, 1e-7f, 42.0f, -3.0f, 9.75f}},
                      {"ao", {0.0f, 0.25f, 1.0f, 0.999999f, 0.1f}},
                      {"alpha", {255, 0, 128, 1, 2}}};
  m.faces = {{0, 1, 2}, {0, 2, 3}, {3, 2, 4}, {4, 1, 0}};
  m.face_scalars = {{"quality", {1.5f, -2.0f, 1e20f, 0.3f}}};
  for (size_t k = 0; k < 12; ++k)
    m.wedge_uvs.emplace_back(0.1f * static_cast<float>(k), 1.0f - 0.07f * static_cast<float>(k));
  m.face_texture = {0, 1, -1, 0};
  m.textures = {{"texture_0.png"}, {"sub dir/texture 1.jpg"}};
  return m;
}

void ExpectScalarsEqual(const std::vector<NamedScalar>& a, const std::vector<NamedScalar>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].name, b[i].name);
    EXPECT_EQ(a[i].values, b[i].values) << a[i].name;
  }
}

// Exact (bitwise for finite floats) equality of every attribute.
void ExpectMeshesEqual(const Mesh& a, const Mesh& b) {
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(a.normals, b.normals);
  EXPECT_EQ(a.colors, b.colors);
  EXPECT_EQ(a.faces, b.faces);
  ExpectScalarsEqual(a.vertex_scalars, b.vertex_scalars);
  ExpectScalarsEqual(a.face_scalars, b.face_scalars);
  EXPECT_EQ(a.wedge_uvs, b.wedge_uvs);
  EXPECT_EQ(a.face_texture, b.face_texture);
  ASSERT_EQ(a.textures.size(), b.textures.size());
  for (size_t i = 0; i < a.textures.size(); ++i) EXPECT_EQ(a.textures[i].path, b.textures[i].path);
}

// The full message of the meshloc::Error that reading `path` throws.
std::string ReadMeshError(const std::string& path) {
  try {
    ReadPlyMesh(path);
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "reading " << path << " did not throw";
  return "";
}

// A triangle-mesh header with float x y z and `list uchar int` faces.
std::string AsciiHeader(int num_vertices, int num_faces) {
  return "ply\nformat ascii 1.0\nelement vertex " + std::to_string(num_vertices) +
         "\nproperty float x\nproperty float y\nproperty float z\nelement face " + std::to_string(num_faces) +
         "\nproperty list uchar int vertex_indices\nend_header\n";
}

std::vector<std::string> FilesIn(const std::filesystem::path& folder) {
  std::vector<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) names.push_back(entry.path().filename());
  return names;
}

// ------------------------------------------------------------- round trips --

TEST(PlyIo, RoundTripsMeshWithEveryAttributeExactlyInAllFormats) {
  ScratchDir dir;
  const Mesh mesh = MakeFullMesh();
  for (PlyFormat format : kAllFormats) {
    SCOPED_TRACE(PlyFormatToString(format));
    const std::string path = dir.File("full_" + PlyFormatToString(format) + ".ply");
    WritePlyMesh(mesh, path, {format, {"written by ply_io_test"}});
    ExpectMeshesEqual(ReadPlyMesh(path), mesh);
    EXPECT_EQ(ReadPlyHeader(path).format, format);
  }
}

TEST(PlyIo, RoundTripsPointCloudExactlyInAllFormats) {
  ScratchDir dir;
  PointCloud cloud;
  cloud.positions = {{1.5f, -2.25f, 1e-38f}, {0.1f, 0.2f, 0.3f}, {-1e9f, 7.0f, 3.0e-5f}};
  cloud.normals = {{0, 0, 1}, {0, 1, 0}, {0.70710677f, 0, -0.70710677f}};
  cloud.colors = {{1, 2, 3}, {200, 100, 50}, {255, 0, 255}};
  cloud.scalars = {{"confidence", {0.9f, 0.5f, 1e-3f}}, {"intensity", {10, 20, 30}}};
  for (PlyFormat format : kAllFormats) {
    SCOPED_TRACE(PlyFormatToString(format));
    const std::string path = dir.File("cloud.ply");
    WritePlyPointCloud(cloud, path, {format});
    const PointCloud read = ReadPlyPointCloud(path);
    EXPECT_EQ(read.positions, cloud.positions);
    EXPECT_EQ(read.normals, cloud.normals);
    EXPECT_EQ(read.colors, cloud.colors);
    ExpectScalarsEqual(read.scalars, cloud.scalars);
    const PlyHeader header = ReadPlyHeader(path);
    ASSERT_EQ(header.elements.size(), 1u);  // no face element for a point cloud
    EXPECT_EQ(header.elements[0].name, "vertex");
  }
}

TEST(PlyIo, RoundTripsPositionsOnlyAndEmptyMesh) {
  ScratchDir dir;
  Mesh mesh;
  mesh.positions = {{1, 2, 3}, {4, 5, 6}, {7, 8, 9}};
  mesh.faces = {{2, 1, 0}};
  for (PlyFormat format : kAllFormats) {
    WritePlyMesh(mesh, dir.File("a.ply"), {format});
    ExpectMeshesEqual(ReadPlyMesh(dir.File("a.ply")), mesh);
    WritePlyMesh(Mesh{}, dir.File("empty.ply"), {format});
    EXPECT_EQ(ReadPlyMesh(dir.File("empty.ply")).NumVertices(), 0u);
  }
}

TEST(PlyIo, WritesTheDocumentedHeader) {
  ScratchDir dir;
  const std::string path = dir.File("mesh.ply");
  WritePlyMesh(MakeFullMesh(), path, {PlyFormat::kBinaryLittleEndian, {"made by a test"}});
  const std::string text = ReadTextFile(path);
  const std::string header = text.substr(0, text.find("end_header\n") + 11);
  EXPECT_EQ(header,
            "ply\nformat binary_little_endian 1.0\ncomment made by a test\ncomment TextureFile texture_0.png\n"
            "comment TextureFile sub dir/texture 1.jpg\nelement vertex 5\nproperty float x\nproperty float y\n"
            "property float z\nproperty float nx\nproperty float ny\nproperty float nz\nproperty uchar red\n"
            "property uchar green\nproperty uchar blue\nproperty float density\nproperty float ao\n"
            "property float alpha\nelement face 4\nproperty list uchar int vertex_indices\n"
            "property list uchar float texcoord\nproperty int texnumber\nproperty float quality\nend_header\n");
  // Vertex records: 9 floats + 3 uchar; faces: 1+12 index bytes, 1+24 texcoord bytes, texnumber, quality.
  EXPECT_EQ(text.size(), header.size() + 5 * (9 * 4 + 3) + 4 * (13 + 25 + 4 + 4));
  const PlyHeader parsed = ReadPlyHeader(path);
  EXPECT_EQ(parsed.header_bytes, header.size());
  EXPECT_THAT(parsed.comments,
              ElementsAre("made by a test", "TextureFile texture_0.png", "TextureFile sub dir/texture 1.jpg"));
  ASSERT_EQ(parsed.elements.size(), 2u);
  EXPECT_EQ(parsed.elements[1].properties[0].type, "int");
  EXPECT_EQ(parsed.elements[1].properties[0].count_type, "uchar");
  EXPECT_TRUE(parsed.elements[1].properties[0].is_list);
}

TEST(PlyIo, WritesBigEndianBytes) {
  ScratchDir dir;
  Mesh mesh;
  mesh.positions = {{1.0f, 2.0f, -1.5f}, {0.5f, 0, 0}, {0, 0, 1.0f}};
  mesh.colors = {{1, 2, 3}, {4, 5, 6}, {7, 8, 9}};
  mesh.faces = {{0, 1, 2}};
  const std::string path = dir.File("be.ply");
  WritePlyMesh(mesh, path, {PlyFormat::kBinaryBigEndian});
  const std::string text = ReadTextFile(path);
  const std::string data = text.substr(text.find("end_header\n") + 11);
  const std::string expected(
      "\x3f\x80\x00\x00\x40\x00\x00\x00\xbf\xc0\x00\x00\x01\x02\x03"
      "\x3f\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x04\x05\x06"
      "\x00\x00\x00\x00\x00\x00\x00\x00\x3f\x80\x00\x00\x07\x08\x09"
      "\x03\x00\x00\x00\x00\x00\x00\x00\x01\x00\x00\x00\x02",
      3 * 15 + 13);
  EXPECT_EQ(data, expected);
  ExpectMeshesEqual(ReadPlyMesh(path), mesh);
}

TEST(PlyIo, ReadsHandCraftedBigEndianFile) {
  ScratchDir dir;
  const std::string path = dir.File("be.ply");
  // Float x y z, a ushort scalar and a double nx ny nz, faces `list uchar uint`.
  std::string bytes =
      "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nproperty ushort quality\nproperty double nx\nproperty double ny\nproperty double nz\n"
      "element face 1\nproperty list uchar uint vertex_indices\nend_header\n";
  const std::string v0("\x3f\x80\x00\x00\x40\x00\x00\x00\xbf\xc0\x00\x00\x01\x02", 14);  // 1, 2, -1.5, 258
  const std::string v1("\x3f\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\xff\xff", 14);  // 0.5, 0, 0, 65535
  const std::string v2("\x00\x00\x00\x00\x00\x00\x00\x00\x3f\x80\x00\x00\x00\x00", 14);  // 0, 0, 1, 0
  const std::string n_up(
      "\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x3f\xf0\x00\x00\x00\x00\x00\x00",
      24);  // (0, 0, 1.0)
  const std::string n_x(
      "\xbf\xe0\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00",
      24);  // (-0.5, 0, 0)
  bytes += v0 + n_up + v1 + n_x + v2 + n_up;
  bytes += std::string("\x03\x00\x00\x00\x02\x00\x00\x00\x00\x00\x00\x00\x01", 13);
  WriteTextFile(path, bytes);
  const Mesh mesh = ReadPlyMesh(path);
  EXPECT_THAT(mesh.positions, ElementsAre(Vec3f(1, 2, -1.5f), Vec3f(0.5f, 0, 0), Vec3f(0, 0, 1)));
  EXPECT_THAT(mesh.normals, ElementsAre(Vec3f(0, 0, 1), Vec3f(-0.5f, 0, 0), Vec3f(0, 0, 1)));
  ASSERT_NE(mesh.FindVertexScalar("quality"), nullptr);
  EXPECT_THAT(*mesh.FindVertexScalar("quality"), ElementsAre(258.0f, 65535.0f, 0.0f));
  EXPECT_THAT(mesh.faces, ElementsAre(Face{2, 0, 1}));
}

// ------------------------------------------------- layouts and conventions --

TEST(PlyIo, ReadsEveryScalarTypeInAllEncodings) {
  ScratchDir dir;
  const std::vector<std::pair<std::string, std::vector<double>>> columns = {
      {"char", {-128, 127, 0}},
      {"uchar", {0, 255, 7}},
      {"short", {-32768, 32767, -1}},
      {"ushort", {0, 65535, 300}},
      {"int", {-2147483648.0, 2147483647.0, 5}},
      {"uint", {0, 4294967295.0, 77}},
      {"float", {-1.5, 3.4028234663852886e38, 1e-30}},
      {"double", {-0.1, 1e300, 2.5}},
      {"int8", {-5, 5, 1}},
      {"uint8", {200, 1, 2}},
      {"int16", {-300, 300, 3}},
      {"uint16", {60000, 4, 5}},
      {"int32", {-100000, 100000, 6}},
      {"uint32", {3000000000.0, 8, 9}},
      {"float32", {0.25, -8, 10}},
      {"float64", {1e-300, 11, 12}},
  };
  TestElement vertex = TriangleVertices();
  vertex.records.resize(3);
  for (const auto& [type, values] : columns) {
    vertex.properties.push_back({type, "s_" + type});
    for (size_t r = 0; r < 3; ++r) vertex.records[r].push_back({values[r]});
  }
  for (PlyFormat format : kAllFormats) {
    SCOPED_TRACE(PlyFormatToString(format));
    const std::string path = dir.File("types.ply");
    WriteTextFile(path, EncodePly(format, {vertex}));
    const PointCloud cloud = ReadPlyPointCloud(path);
    ASSERT_EQ(cloud.scalars.size(), columns.size());
    for (size_t c = 0; c < columns.size(); ++c) {
      EXPECT_EQ(cloud.scalars[c].name, "s_" + columns[c].first);
      for (size_t r = 0; r < 3; ++r) {
        EXPECT_EQ(cloud.scalars[c].values[r], static_cast<float>(columns[c].second[r])) << columns[c].first;
      }
    }
    const PlyHeader header = ReadPlyHeader(path);
    EXPECT_EQ(header.elements[0].properties[3 + 8].type, "char");     // int8 normalized
    EXPECT_EQ(header.elements[0].properties[3 + 15].type, "double");  // float64 normalized
  }
}

TEST(PlyIo, ReadsAnyListCountAndIndexType) {
  ScratchDir dir;
  const std::vector<std::pair<std::string, std::string>> layouts = {{"uchar", "int"},
                                                                    {"uchar", "uint"},
                                                                    {"ushort", "int"},
                                                                    {"int", "int"},
                                                                    {"uint", "uint"},
                                                                    {"uint8", "int32"},
                                                                    {"char", "short"},
                                                                    {"short", "ushort"},
                                                                    {"uchar", "uchar"},
                                                                    {"int", "char"}};
  for (const auto& [count_type, index_type] : layouts) {
    for (PlyFormat format : kAllFormats) {
      SCOPED_TRACE(count_type + " " + index_type + " " + PlyFormatToString(format));
      const TestElement face{
          "face", {{index_type, "vertex_indices", count_type}}, {{{0, 1, 2}}, {{1, 3, 2}}, {{2, 1, 0}}}};
      const std::string path = dir.File("lists.ply");
      WriteTextFile(path, EncodePly(format, {TriangleVertices(), face}));
      EXPECT_THAT(ReadPlyMesh(path).faces, ElementsAre(Face{0, 1, 2}, Face{1, 3, 2}, Face{2, 1, 0}));
    }
  }
}

TEST(PlyIo, FanTriangulatesPolygonsWithWedgesTexturesAndScalars) {
  ScratchDir dir;
  TestElement vertex = TriangleVertices();
  vertex.records.push_back({{2}, {2}, {0}});
  const TestElement face{
      "face",
      {{"int", "vertex_indices", "uchar"}, {"float", "texcoord", "uchar"}, {"int", "texnumber"}, {"float", "quality"}},
      {{{0, 1, 3, 4, 2}, {0, 0, 0.25, 0, 0.5, 0.5, 0.75, 1, 1, 1}, {1}, {7.5}},
       {{4, 3, 1}, {0.125, 0.5, 0.375, 0.25, 0.625, 0.75}, {0}, {-1}}}};
  for (PlyFormat format : kAllFormats) {
    SCOPED_TRACE(PlyFormatToString(format));
    const std::string path = dir.File("poly.ply");
    WriteTextFile(path, EncodePly(format, {vertex, face}, "comment TextureFile a.png\ncomment TextureFile b.png\n"));
    const Mesh mesh = ReadPlyMesh(path);
    EXPECT_THAT(mesh.faces, ElementsAre(Face{0, 1, 3}, Face{0, 3, 4}, Face{0, 4, 2}, Face{4, 3, 1}));
    EXPECT_THAT(mesh.wedge_uvs,
                ElementsAre(Vec2f(0, 0),
                            Vec2f(0.25f, 0),
                            Vec2f(0.5f, 0.5f),  // corners 0 1 2
                            Vec2f(0, 0),
                            Vec2f(0.5f, 0.5f),
                            Vec2f(0.75f, 1),  // corners 0 2 3
                            Vec2f(0, 0),
                            Vec2f(0.75f, 1),
                            Vec2f(1, 1),  // corners 0 3 4
                            Vec2f(0.125f, 0.5f),
                            Vec2f(0.375f, 0.25f),
                            Vec2f(0.625f, 0.75f)));
    EXPECT_THAT(mesh.face_texture, ElementsAre(1, 1, 1, 0));
    ASSERT_NE(mesh.FindFaceScalar("quality"), nullptr);
    EXPECT_THAT(*mesh.FindFaceScalar("quality"), ElementsAre(7.5f, 7.5f, 7.5f, -1.0f));
    ASSERT_EQ(mesh.textures.size(), 2u);
    EXPECT_EQ(mesh.textures[1].path, "b.png");
  }
}

TEST(PlyIo, MixesTrianglesAndPolygonsInTheBinaryFastPath) {
  ScratchDir dir;
  TestElement vertex = TriangleVertices();
  vertex.records.push_back({{2}, {2}, {0}});
  TestElement face{"face", {{"int", "vertex_indices", "uchar"}}, {}};
  std::vector<Face> expected;
  for (int i = 0; i < 1000; ++i) {
    if (i % 7 == 3) {
      face.records.push_back({{4, 0, 1, 3}});
      expected.push_back({4, 0, 1});
      expected.push_back({4, 1, 3});
    } else {
      face.records.push_back({{static_cast<double>(i % 5), 2, 3}});
      expected.push_back({static_cast<uint32_t>(i % 5), 2, 3});
    }
  }
  for (PlyFormat format : kAllFormats) {
    const std::string path = dir.File("mixed.ply");
    WriteTextFile(path, EncodePly(format, {vertex, face}));
    EXPECT_EQ(ReadPlyMesh(path).faces, expected) << PlyFormatToString(format);
  }
}

TEST(PlyIo, SkipsOtherElementsInAllEncodings) {
  ScratchDir dir;
  const TestElement before{"material",
                           {{"uchar", "ambient_red"}, {"float", "weights", "uint"}, {"double", "shininess"}},
                           {{{1}, {0.5, 0.25, 1}, {3}}, {{2}, {}, {4}}}};
  const TestElement face{"face", {{"int", "vertex_indices", "uchar"}}, {{{0, 1, 2}}, {{1, 3, 2}}}};
  const TestElement edge{"edge", {{"int", "vertex1"}, {"int", "vertex2"}, {"float", "crease"}}, {{{0}, {1}, {0.5}}}};
  const TestElement empty{"camera", {{"float", "view_px"}}, {}};
  for (PlyFormat format : kAllFormats) {
    SCOPED_TRACE(PlyFormatToString(format));
    const std::string path = dir.File("skip.ply");
    WriteTextFile(path, EncodePly(format, {before, TriangleVertices(), empty, edge, face, edge}));
    const Mesh mesh = ReadPlyMesh(path);
    EXPECT_EQ(mesh.NumVertices(), 4u);
    EXPECT_THAT(mesh.faces, ElementsAre(Face{0, 1, 2}, Face{1, 3, 2}));
    EXPECT_TRUE(mesh.vertex_scalars.empty());
    EXPECT_TRUE(mesh.face_scalars.empty());
    // The point-cloud reader skips the faces too.
    EXPECT_EQ(ReadPlyPointCloud(path).NumPoints(), 4u);
  }
}

TEST(PlyIo, AcceptsCrLfCommentsObjInfoAndZeroCounts) {
  ScratchDir dir;
  const std::string path = dir.File("crlf.ply");
  WriteTextFile(path,
                "ply\r\nformat ascii 1.0\r\ncomment made on Windows\r\nobj_info num_cols 2\r\n"
                "element vertex 3\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\n"
                "element edge 0\r\nproperty int vertex1\r\nelement face 1\r\n"
                "property list uchar int vertex_indices\r\nend_header\r\n"
                "0 0 0\r\n1 0 0\r\n\r\n0 1 0\r\n3 0 1 2\r\n");
  const Mesh mesh = ReadPlyMesh(path);
  EXPECT_THAT(mesh.positions, ElementsAre(Vec3f(0, 0, 0), Vec3f(1, 0, 0), Vec3f(0, 1, 0)));
  EXPECT_THAT(mesh.faces, ElementsAre(Face{0, 1, 2}));
  EXPECT_THAT(ReadPlyHeader(path).comments, ElementsAre("made on Windows"));

  // The same layout in binary, header lines ending in "\r\n" as well.
  std::string binary =
      "ply\r\nformat binary_little_endian 1.0\r\nelement vertex 3\r\nproperty float x\r\nproperty float y\r\n"
      "property float z\r\nelement face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n";
  const float xyz[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  binary.append(reinterpret_cast<const char*>(xyz), sizeof(xyz));
  binary += std::string("\x03\x00\x00\x00\x00\x01\x00\x00\x00\x02\x00\x00\x00", 13);
  WriteTextFile(path, binary);
  ExpectMeshesEqual(ReadPlyMesh(path), mesh);
}

TEST(PlyIo, ReadsPropertiesInUnusualOrderWithVertexIndexAndSizedTypes) {
  ScratchDir dir;
  const TestElement vertex{"vertex",
                           {{"float32", "nx"},
                            {"uint8", "blue"},
                            {"float64", "z"},
                            {"float32", "ny"},
                            {"int16", "quality"},
                            {"uint8", "green"},
                            {"float32", "x"},
                            {"uint8", "red"},
                            {"float32", "nz"},
                            {"float32", "y"},
                            {"uint8", "alpha"}},
                           {{{0}, {30}, {3}, {0}, {-7}, {20}, {1}, {10}, {1}, {2}, {255}},
                            {{1}, {60}, {6}, {0}, {8}, {50}, {4}, {40}, {0}, {5}, {128}},
                            {{0}, {90}, {9}, {1}, {9}, {80}, {7}, {70}, {0}, {8}, {0}}}};
  const TestElement face{"face", {{"uint32", "vertex_index", "uint8"}}, {{{0, 1, 2}}}};
  for (PlyFormat format : kAllFormats) {
    SCOPED_TRACE(PlyFormatToString(format));
    const std::string path = dir.File("order.ply");
    WriteTextFile(path, EncodePly(format, {vertex, face}));
    const Mesh mesh = ReadPlyMesh(path);
    EXPECT_THAT(mesh.positions, ElementsAre(Vec3f(1, 2, 3), Vec3f(4, 5, 6), Vec3f(7, 8, 9)));
    EXPECT_THAT(mesh.normals, ElementsAre(Vec3f(0, 0, 1), Vec3f(1, 0, 0), Vec3f(0, 1, 0)));
    EXPECT_THAT(mesh.colors, ElementsAre(Rgb8{10, 20, 30}, Rgb8{40, 50, 60}, Rgb8{70, 80, 90}));
    ASSERT_EQ(mesh.vertex_scalars.size(), 2u);
    EXPECT_EQ(mesh.vertex_scalars[0].name, "quality");
    EXPECT_THAT(mesh.vertex_scalars[0].values, ElementsAre(-7.0f, 8.0f, 9.0f));
    EXPECT_EQ(mesh.vertex_scalars[1].name, "alpha");  // rgb kept as color, alpha as a scalar
    EXPECT_THAT(mesh.vertex_scalars[1].values, ElementsAre(255.0f, 128.0f, 0.0f));
    EXPECT_THAT(mesh.faces, ElementsAre(Face{0, 1, 2}));
  }
}

TEST(PlyIo, ScalesFloatColorsAndKeepsPartialGroupsAsScalars) {
  ScratchDir dir;
  TestElement vertex = TriangleVertices();
  vertex.properties.push_back({"float", "red"});
  vertex.properties.push_back({"double", "green"});
  vertex.properties.push_back({"float", "blue"});
  vertex.properties.push_back({"float", "nx"});  // no ny/nz: not a normal
  const std::vector<std::vector<double>> extra = {
      {0, 1, 0.5, 0.25}, {1.5, -0.2, 0.2, 2}, {0.1, 0.9, 1, 3}, {0, 0, 0, 4}};
  for (size_t r = 0; r < 4; ++r) {
    for (double v : extra[r]) vertex.records[r].push_back({v});
  }
  for (PlyFormat format : kAllFormats) {
    SCOPED_TRACE(PlyFormatToString(format));
    const std::string path = dir.File("float_colors.ply");
    WriteTextFile(path, EncodePly(format, {vertex}));
    const Mesh mesh = ReadPlyMesh(path);
    // round(v * 255), clamped to [0, 255].
    EXPECT_THAT(mesh.colors, ElementsAre(Rgb8{0, 255, 128}, Rgb8{255, 0, 51}, Rgb8{26, 230, 255}, Rgb8{0, 0, 0}));
    EXPECT_TRUE(mesh.normals.empty());
    ASSERT_EQ(mesh.vertex_scalars.size(), 1u);
    EXPECT_EQ(mesh.vertex_scalars[0].name, "nx");
    EXPECT_THAT(mesh.vertex_scalars[0].values, ElementsAre(0.25f, 2.0f, 3.0f, 4.0f));
  }
}

TEST(PlyIo, FormatNamesRoundTrip) {
  for (PlyFormat format : kAllFormats) EXPECT_EQ(PlyFormatFromString(PlyFormatToString(format)), format);
  EXPECT_THROW(PlyFormatFromString("binary"), Error);
}

// ----------------------------------------------- files from other producers --

using OpenMeshTriMesh = OpenMesh::TriMesh_ArrayKernelT<>;
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using CgalPoint = Kernel::Point_3;
using CgalVector = Kernel::Vector_3;
using CgalSurfaceMesh = CGAL::Surface_mesh<CgalPoint>;
using CgalPointSet = CGAL::Point_set_3<CgalPoint, CgalVector>;

Vec3f ToVec3f(const CgalPoint& p) {
  return {static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())};
}
Vec3f ToVec3f(const CgalVector& v) {
  return {static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z())};
}

// A small closed mesh (octahedron) with float-representable coordinates.
Mesh Octahedron() {
  Mesh m;
  m.positions = {{1, 0, 0}, {-1, 0, 0}, {0, 1.5f, 0}, {0, -1.5f, 0}, {0, 0, 0.25f}, {0, 0, -0.125f}};
  m.faces = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  for (const auto& p : m.positions) m.normals.push_back(p.normalized());
  m.colors = {{255, 0, 0}, {0, 255, 0}, {0, 0, 255}, {10, 20, 30}, {200, 100, 50}, {1, 2, 3}};
  return m;
}

TEST(PlyIo, ReadsOpenMeshOutputWithNormalsAndColors) {
  ScratchDir dir;
  const Mesh expected = Octahedron();
  OpenMeshTriMesh om;
  om.request_vertex_normals();
  om.request_vertex_colors();
  std::vector<OpenMeshTriMesh::VertexHandle> handles;
  for (size_t i = 0; i < expected.NumVertices(); ++i) {
    const auto& p = expected.positions[i];
    handles.push_back(om.add_vertex({p.x(), p.y(), p.z()}));
    const auto& n = expected.normals[i];
    om.set_normal(handles.back(), {n.x(), n.y(), n.z()});
    const auto& c = expected.colors[i];
    om.set_color(handles.back(), {c[0], c[1], c[2]});
  }
  for (const Face& f : expected.faces) om.add_face(handles[f[0]], handles[f[1]], handles[f[2]]);
  using Options = OpenMesh::IO::Options;
  const std::vector<std::pair<std::string, Options::Flag>> variants = {
      {"ascii", Options::Default}, {"binary_le", Options::Binary}, {"binary_be", Options::Binary}};
  for (const auto& [name, mode] : variants) {
    SCOPED_TRACE(name);
    const std::string path = dir.File("openmesh_" + name + ".ply");
    Options options(mode);
    options += Options::VertexNormal;
    options += Options::VertexColor;
    if (name == "binary_be") options += Options::MSB;
    // 9 significant digits round-trip every float.
    ASSERT_TRUE(OpenMesh::IO::write_mesh(om, path, options, 9));
    const Mesh mesh = ReadPlyMesh(path);
    EXPECT_EQ(mesh.positions, expected.positions);
    EXPECT_EQ(mesh.normals, expected.normals);
    EXPECT_EQ(mesh.colors, expected.colors);
    EXPECT_EQ(mesh.faces, expected.faces);
    const PlyHeader header = ReadPlyHeader(path);
    const PlyFormat expected_format = name == "ascii"       ? PlyFormat::kAscii
                                      : name == "binary_be" ? PlyFormat::kBinaryBigEndian
                                                            : PlyFormat::kBinaryLittleEndian;
    EXPECT_EQ(header.format, expected_format);
  }
}

TEST(PlyIo, WritesFilesOpenMeshReads) {
  ScratchDir dir;
  const Mesh mesh = Octahedron();
  for (PlyFormat format : kAllFormats) {
    SCOPED_TRACE(PlyFormatToString(format));
    const std::string path = dir.File("for_openmesh.ply");
    WritePlyMesh(mesh, path, {format});
    OpenMeshTriMesh om;
    om.request_vertex_normals();
    om.request_vertex_colors();
    OpenMesh::IO::Options options;
    options += OpenMesh::IO::Options::VertexNormal;
    options += OpenMesh::IO::Options::VertexColor;
    ASSERT_TRUE(OpenMesh::IO::read_mesh(om, path, options));
    ASSERT_EQ(om.n_vertices(), mesh.NumVertices());
    ASSERT_EQ(om.n_faces(), mesh.NumFaces());
    for (size_t i = 0; i < mesh.NumVertices(); ++i) {
      const auto vh = om.vertex_handle(static_cast<unsigned>(i));
      const auto p = om.point(vh);
      EXPECT_EQ(Vec3f(p[0], p[1], p[2]), mesh.positions[i]);
      const auto c = om.color(vh);
      EXPECT_EQ((Rgb8{c[0], c[1], c[2]}), mesh.colors[i]);
    }
  }
}

TEST(PlyIo, ReadsCgalSurfaceMeshOutput) {
  ScratchDir dir;
  const Mesh expected = Octahedron();
  CgalSurfaceMesh sm;
  std::vector<CgalSurfaceMesh::Vertex_index> vs;
  for (const auto& p : expected.positions) vs.push_back(sm.add_vertex(CgalPoint(p.x(), p.y(), p.z())));
  for (const Face& f : expected.faces) sm.add_face(vs[f[0]], vs[f[1]], vs[f[2]]);
  for (bool binary : {false, true}) {
    SCOPED_TRACE(binary ? "binary" : "ascii");
    const std::string path = dir.File("cgal_mesh.ply");
    {
      std::ofstream out(path, std::ios::binary);
      CGAL::IO::set_mode(out, binary ? CGAL::IO::BINARY : CGAL::IO::ASCII);
      out << std::setprecision(17);
      ASSERT_TRUE(CGAL::IO::write_PLY(out, sm));
    }
    const Mesh mesh = ReadPlyMesh(path);
    EXPECT_EQ(mesh.positions, expected.positions);
    EXPECT_EQ(mesh.faces, expected.faces);
    EXPECT_EQ(ReadPlyHeader(path).format, binary ? PlyFormat::kBinaryLittleEndian : PlyFormat::kAscii);
  }
}

TEST(PlyIo, ReadsCgalPointSetOutputWithNormals) {
  ScratchDir dir;
  CgalPointSet points;
  points.add_normal_map();
  std::vector<std::pair<CgalPoint, CgalVector>> pairs;
  for (int i = 0; i < 50; ++i) {
    const double t = 0.1 * i;
    const CgalPoint p(std::cos(t), std::sin(t), 0.01 * i);
    const CgalVector n(std::cos(t), std::sin(t), 0);
    points.insert(p, n);
    pairs.emplace_back(p, n);
  }
  for (bool binary : {false, true}) {
    SCOPED_TRACE(binary ? "binary" : "ascii");
    const std::string set_path = dir.File("cgal_point_set.ply");
    const std::string range_path = dir.File("cgal_points.ply");
    {
      std::ofstream out(set_path, std::ios::binary);
      CGAL::IO::set_mode(out, binary ? CGAL::IO::BINARY : CGAL::IO::ASCII);
      out << std::setprecision(17);
      ASSERT_TRUE(CGAL::IO::write_PLY(out, points));
    }
    ASSERT_TRUE(CGAL::IO::write_PLY(
        range_path,
        pairs,
        CGAL::parameters::point_map(CGAL::First_of_pair_property_map<std::pair<CgalPoint, CgalVector>>())
            .normal_map(CGAL::Second_of_pair_property_map<std::pair<CgalPoint, CgalVector>>())
            .use_binary_mode(binary)
            .stream_precision(17)));
    for (const std::string& path : {set_path, range_path}) {
      const PointCloud cloud = ReadPlyPointCloud(path);
      ASSERT_EQ(cloud.NumPoints(), pairs.size());
      ASSERT_TRUE(cloud.HasNormals());
      for (size_t i = 0; i < pairs.size(); ++i) {
        EXPECT_EQ(cloud.positions[i], ToVec3f(pairs[i].first)) << i;
        EXPECT_EQ(cloud.normals[i], ToVec3f(pairs[i].second)) << i;
      }
    }
  }
}

// CGAL's polygon-soup reader on the same file, as an independent reference.
void ReadWithCgal(const std::string& path, std::vector<CgalPoint>* points, std::vector<std::vector<size_t>>* polygons) {
  ASSERT_TRUE(CGAL::IO::read_PLY(path, *points, *polygons)) << path;
}

TEST(PlyIo, ReadsCgalShippedMeshesLikeCgal) {
  // Counts checked against the headers (see the data files).
  const std::vector<std::tuple<std::string, size_t, size_t>> files = {
      {"cgal/meshes/b9.ply", 22300, 0}, {"cgal/meshes/sphere.ply", 162, 320}, {"cgal/meshes/colored_tetra.ply", 4, 4}};
  for (const auto& [name, num_vertices, num_faces] : files) {
    SCOPED_TRACE(name);
    const std::string path = TestDataFile(name);
    const Mesh mesh = ReadPlyMesh(path);
    EXPECT_EQ(mesh.NumVertices(), num_vertices);
    EXPECT_EQ(mesh.NumFaces(), num_faces);
    std::vector<CgalPoint> points;
    std::vector<std::vector<size_t>> polygons;
    ReadWithCgal(path, &points, &polygons);
    ASSERT_EQ(points.size(), mesh.NumVertices());
    // CGAL parses text to double; our float is that double rounded, except
    // in the rare double-rounding case, hence one float ulp of tolerance.
    for (size_t i = 0; i < points.size(); ++i) {
      const Vec3f p = ToVec3f(points[i]);
      for (int c = 0; c < 3; ++c) {
        EXPECT_LE(std::abs(mesh.positions[i][c] - p[c]), std::abs(p[c]) * FLT_EPSILON) << i;
      }
    }
    ASSERT_EQ(polygons.size(), mesh.NumFaces());  // all are triangles
    for (size_t f = 0; f < polygons.size(); ++f) {
      EXPECT_THAT(polygons[f], ElementsAre(mesh.faces[f][0], mesh.faces[f][1], mesh.faces[f][2]));
    }
  }
}

TEST(PlyIo, ReadsCgalColoredTetraAttributes) {
  // Values as in the file's text: vertex normals, colors and an int `id`;
  // face colors and `label` become face scalars; the edge element is skipped.
  const Mesh mesh = ReadPlyMesh(TestDataFile("cgal/meshes/colored_tetra.ply"));
  EXPECT_THAT(mesh.positions, ElementsAre(Vec3f(0, 0, 0), Vec3f(0, 0, 1), Vec3f(0, 1, 0), Vec3f(1, 0, 0)));
  EXPECT_THAT(
      mesh.normals,
      ElementsAre(Vec3f(-0.5f, -0.5f, -0.5f), Vec3f(-0.5f, -0.5f, 0), Vec3f(-0.5f, 0, -0.5f), Vec3f(0, -0.5f, -0.5f)));
  EXPECT_THAT(mesh.colors, ElementsAre(Rgb8{255, 255, 0}, Rgb8{0, 255, 255}, Rgb8{128, 0, 255}, Rgb8{255, 128, 0}));
  ASSERT_NE(mesh.FindVertexScalar("id"), nullptr);
  EXPECT_THAT(*mesh.FindVertexScalar("id"), ElementsAre(0, 1, 2, 3));
  EXPECT_THAT(mesh.faces, ElementsAre(Face{0, 1, 2}, Face{0, 3, 1}, Face{1, 3, 2}, Face{0, 2, 3}));
  ASSERT_EQ(mesh.face_scalars.size(), 4u);
  EXPECT_THAT(*mesh.FindFaceScalar("red"), ElementsAre(255, 0, 0, 255));
  EXPECT_THAT(*mesh.FindFaceScalar("label"), ElementsAre(-1, 1, -1, 0));
}

TEST(PlyIo, ReadsCgalShippedPointSetsLikeCgal) {
  const std::vector<std::pair<std::string, size_t>> files = {{"cgal/points_3/building.ply", 100000},
                                                             {"cgal/points_3/oni.ply", 1435},
                                                             {"cgal/points_3/colors.ply", 3},
                                                             {"cgal/points_3/ball.ply", 31374},
                                                             {"cgal/points_3/circles.ply", 1101},
                                                             {"cgal/points_3/hippo1.ply", 6104},
                                                             {"cgal/points_3/b9_training.ply", 22300}};
  for (const auto& [name, count] : files) {
    SCOPED_TRACE(name);
    const std::string path = TestDataFile(name);
    const PointCloud cloud = ReadPlyPointCloud(path);
    ASSERT_EQ(cloud.NumPoints(), count);
    CgalPointSet reference;
    std::ifstream in(path, std::ios::binary);
    ASSERT_TRUE(CGAL::IO::read_PLY(in, reference));
    ASSERT_EQ(reference.size(), count);
    ASSERT_EQ(cloud.HasNormals(), reference.has_normal_map());
    size_t i = 0;
    for (auto it = reference.begin(); it != reference.end(); ++it, ++i) {
      const Vec3f p = ToVec3f(reference.point(*it));
      for (int c = 0; c < 3; ++c) ASSERT_LE(std::abs(cloud.positions[i][c] - p[c]), std::abs(p[c]) * FLT_EPSILON) << i;
      if (cloud.HasNormals()) {
        const Vec3f n = ToVec3f(reference.normal(*it));
        for (int c = 0; c < 3; ++c) ASSERT_LE(std::abs(cloud.normals[i][c] - n[c]), std::abs(n[c]) * FLT_EPSILON) << i;
      }
    }
  }
  // Attributes verified from the files' text.
  const PointCloud building = ReadPlyPointCloud(TestDataFile("cgal/points_3/building.ply"));
  ASSERT_EQ(building.scalars.size(), 1u);
  EXPECT_EQ(building.scalars[0].name, "segment_index");
  const PointCloud colors = ReadPlyPointCloud(TestDataFile("cgal/points_3/colors.ply"));
  EXPECT_THAT(colors.colors, ElementsAre(Rgb8{255, 0, 0}, Rgb8{0, 255, 0}, Rgb8{0, 0, 255}));
  ASSERT_NE(colors.FindScalar("intensity"), nullptr);
  EXPECT_THAT(*colors.FindScalar("intensity"), ElementsAre(10, 20, 30));
  EXPECT_THAT(colors.positions, ElementsAre(Vec3f(0, 0, 0), Vec3f(0, 0, 1), Vec3f(0, 1, 0)));
  const PointCloud b9 = ReadPlyPointCloud(TestDataFile("cgal/points_3/b9_training.ply"));
  ASSERT_NE(b9.FindScalar("label"), nullptr);
  EXPECT_TRUE(b9.HasColors());
}

TEST(PlyIo, ReadsStanfordDragonLikeOpenMeshAndCgal) {
  const std::string path = TestDataFile("dragon/dragon_vrip.ply");
  const Mesh mesh = ReadPlyMesh(path);
  ASSERT_EQ(mesh.NumVertices(), 437645u);
  ASSERT_EQ(mesh.NumFaces(), 871414u);
  // This copy of the scan declares only x y z (no confidence / intensity).
  EXPECT_TRUE(mesh.vertex_scalars.empty());
  const PlyHeader header = ReadPlyHeader(path);
  ASSERT_EQ(header.elements.size(), 2u);
  EXPECT_EQ(header.elements[0].properties.size(), 3u);

  // OpenMesh parses the text as float, like us: positions must be identical.
  OpenMeshTriMesh om;
  ASSERT_TRUE(OpenMesh::IO::read_mesh(om, path));
  ASSERT_EQ(om.n_vertices(), mesh.NumVertices());
  size_t mismatches = 0;
  for (size_t i = 0; i < mesh.NumVertices(); ++i) {
    const auto p = om.point(om.vertex_handle(static_cast<unsigned>(i)));
    if (Vec3f(p[0], p[1], p[2]) != mesh.positions[i]) ++mismatches;
  }
  EXPECT_EQ(mismatches, 0u);

  // CGAL keeps every face as written (OpenMesh drops non-manifold ones).
  std::vector<CgalPoint> points;
  std::vector<std::vector<size_t>> polygons;
  ReadWithCgal(path, &points, &polygons);
  ASSERT_EQ(polygons.size(), mesh.NumFaces());
  size_t face_mismatches = 0;
  for (size_t f = 0; f < polygons.size(); ++f) {
    const auto& p = polygons[f];
    if (p.size() != 3 || p[0] != mesh.faces[f][0] || p[1] != mesh.faces[f][1] || p[2] != mesh.faces[f][2]) {
      ++face_mismatches;
    }
  }
  EXPECT_EQ(face_mismatches, 0u);
  EXPECT_EQ(mesh.faces.back(), (Face{435598, 435560, 435559}));  // the file's last line
}

// --------------------------------------------------------------- bad input --

TEST(PlyIo, MissingFileThrows) {
  ScratchDir dir;
  const std::string path = dir.File("absent.ply");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path), HasSubstr("cannot open file")));
  EXPECT_THROW(ReadPlyPointCloud(path), Error);
  EXPECT_THROW(ReadPlyHeader(path), Error);
  // A folder opens like a file on Linux but is not one.
  EXPECT_THAT(ReadMeshError(dir.path().string()), HasSubstr("not a regular file"));
}

TEST(PlyIo, NotAPlyFileThrows) {
  ScratchDir dir;
  const std::string path = dir.File("off.ply");
  WriteTextFile(path, "OFF\n3 1 0\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":1:"), HasSubstr("not a PLY file")));
}

TEST(PlyIo, TruncatedBinaryVertexBlockThrowsNamingTheVertex) {
  ScratchDir dir;
  const std::string path = dir.File("cut.ply");
  std::string bytes = EncodePly(PlyFormat::kBinaryLittleEndian, {TriangleVertices()});
  bytes.resize(bytes.size() - 14);  // vertex 3 (12 bytes) and 2 bytes of vertex 2 are missing
  WriteTextFile(path, bytes);
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ": vertex 2: "), HasSubstr("truncated")));
}

TEST(PlyIo, TruncatedBinaryFaceBlockThrowsNamingTheFace) {
  ScratchDir dir;
  const TestElement face{"face", {{"int", "vertex_indices", "uchar"}}, {{{0, 1, 2}}, {{1, 3, 2}}, {{2, 1, 0}}}};
  for (PlyFormat format : {PlyFormat::kBinaryLittleEndian, PlyFormat::kBinaryBigEndian}) {
    const std::string path = dir.File("cut.ply");
    std::string bytes = EncodePly(format, {TriangleVertices(), face});
    bytes.resize(bytes.size() - 15);  // face 2 and 2 bytes of face 1 are missing
    WriteTextFile(path, bytes);
    EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ": face 1: "), HasSubstr("truncated")));
  }
}

TEST(PlyIo, TruncatedAsciiThrowsNamingTheLine) {
  ScratchDir dir;
  const std::string path = dir.File("cut.ply");
  WriteTextFile(path, AsciiHeader(3, 2) + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":14:"), HasSubstr("face 1"), HasSubstr("file ends")));
}

TEST(PlyIo, MissingFormatLineThrows) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  WriteTextFile(path, "ply\nelement vertex 0\nproperty float x\nend_header\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":4:"), HasSubstr("missing 'format'")));
}

TEST(PlyIo, UnknownFormatThrows) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  WriteTextFile(path, "ply\nformat binary_middle_endian 1.0\nend_header\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":2:"), HasSubstr("unknown format")));
}

TEST(PlyIo, UnknownPropertyTypeThrows) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  WriteTextFile(path, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float128 y\nend_header\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":5:"), HasSubstr("unknown property type 'float128'")));
}

TEST(PlyIo, MissingEndHeaderThrows) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  // Data lines directly after the declarations.
  WriteTextFile(
      path, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n0 0 0\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":7:"), HasSubstr("end_header")));
  // A header cut off before end_header.
  WriteTextFile(path, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":5:"), HasSubstr("before 'end_header'")));
  // A binary file without end_header: a long line of bytes fails fast.
  std::string binary = "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\n";
  binary += std::string(3 << 20, '\x01');
  WriteTextFile(path, binary);
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":5:"), HasSubstr("line longer than")));
}

TEST(PlyIo, NonNumericElementCountThrows) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  for (const std::string count : {"many", "-3", "1.5", "99999999999999999999999"}) {
    WriteTextFile(path, "ply\nformat ascii 1.0\nelement vertex " + count + "\nproperty float x\nend_header\n");
    EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":3:"), HasSubstr("is not a non-negative integer")))
        << count;
  }
}

TEST(PlyIo, PropertyBeforeElementAndDuplicatesThrow) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  WriteTextFile(path, "ply\nformat ascii 1.0\nproperty float x\nend_header\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":3:"), HasSubstr("property before any element")));
  WriteTextFile(path, "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty double x\nend_header\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":5:"), HasSubstr("declared twice")));
  WriteTextFile(path, "ply\nformat ascii 1.0\nelement vertex 0\nelement vertex 0\nend_header\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":4:"), HasSubstr("declared twice")));
}

TEST(PlyIo, VertexIndicesThatAreNotAListThrow) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  WriteTextFile(path,
                "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n"
                "element face 0\nproperty int vertex_indices\nend_header\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":8:"), HasSubstr("'vertex_indices' must be a list")));
}

TEST(PlyIo, FloatVertexIndicesThrow) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  WriteTextFile(path,
                "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n"
                "element face 0\nproperty list uchar float vertex_indices\nend_header\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":8:"), HasSubstr("must list integers")));
  WriteTextFile(path,
                "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n"
                "element face 0\nproperty list float int vertex_indices\nend_header\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":8:"), HasSubstr("list count type 'float'")));
}

TEST(PlyIo, CoordinateDeclaredAsListThrows) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  WriteTextFile(path,
                "ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty list uchar float x\n"
                "property float y\nproperty float z\nend_header\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":4:"), HasSubstr("'x' must be a scalar, not a list")));
}

TEST(PlyIo, MissingCoordinateOrFaceIndicesThrow) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  WriteTextFile(path, "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nend_header\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":3:"), HasSubstr("has no property 'z'")));
  WriteTextFile(path,
                "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n"
                "element face 0\nproperty int material\nend_header\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":7:"), HasSubstr("no 'vertex_indices'")));
  WriteTextFile(path, "ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":5:"), HasSubstr("no 'vertex' element")));
}

TEST(PlyIo, AsciiLineWithTooFewValuesThrows) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  WriteTextFile(path, AsciiHeader(3, 1) + "0 0 0\n1 0\n0 1 0\n3 0 1 2\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":11: vertex 1: "), HasSubstr("too few values")));
  WriteTextFile(path, AsciiHeader(3, 1) + "0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":13: face 0: "), HasSubstr("exceeds the values")));
}

TEST(PlyIo, AsciiLineWithTooManyValuesThrows) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  WriteTextFile(path, AsciiHeader(3, 1) + "0 0 0\n1 0 0 5\n0 1 0\n3 0 1 2\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":11: vertex 1: "), HasSubstr("more values")));
  WriteTextFile(path, AsciiHeader(3, 1) + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2 1\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":13: face 0: "), HasSubstr("more values")));
}

TEST(PlyIo, AsciiNonNumericTokenThrows) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  WriteTextFile(path, AsciiHeader(3, 1) + "0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n");
  EXPECT_THAT(ReadMeshError(path),
              AllOf(HasSubstr(path + ":11: vertex 1: "), HasSubstr("'zero' is not a valid float")));
  WriteTextFile(path, AsciiHeader(3, 1) + "0 0 0\n1 0 0\n0 1 0\n3 0 1.5 2\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":13: face 0: "), HasSubstr("'1.5' is not a valid int")));
  WriteTextFile(path, AsciiHeader(3, 1) + "0 0 0\n1 0 0\n0 1 0\n300 0 1 2\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":13: face 0: "), HasSubstr("out of range for uchar")));
}

TEST(PlyIo, NonFiniteCoordinatesThrowNamingTheVertex) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  WriteTextFile(path, AsciiHeader(3, 0) + "0 0 0\n1 0 0\n0 nan 0\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":12: vertex 2: "), HasSubstr("not finite")));
  WriteTextFile(path, AsciiHeader(3, 0) + "0 0 0\n-inf 0 0\n0 1 0\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":11: vertex 1: "), HasSubstr("not finite")));
  TestElement vertex = TriangleVertices();
  vertex.records[1][2] = {std::numeric_limits<double>::infinity()};
  for (PlyFormat format : {PlyFormat::kBinaryLittleEndian, PlyFormat::kBinaryBigEndian}) {
    WriteTextFile(path, EncodePly(format, {vertex}));
    EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ": vertex 1: "), HasSubstr("not finite")));
  }
  // A double too large for float becomes infinite too.
  vertex = TriangleVertices();
  vertex.properties[0].type = "double";
  vertex.records[3][0] = {1e300};
  WriteTextFile(path, EncodePly(PlyFormat::kBinaryLittleEndian, {vertex}));
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ": vertex 3: "), HasSubstr("not finite")));
}

TEST(PlyIo, FaceIndexOutOfRangeThrows) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  WriteTextFile(path, AsciiHeader(3, 2) + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 3 2\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":14: face 1: "), HasSubstr("vertex index 3 out of range")));
  for (const std::string index_type : {"int", "uint"}) {
    const TestElement face{"face", {{index_type, "vertex_indices", "uchar"}}, {{{0, 1, 2}}, {{0, 1, 2}}, {{0, 4, 1}}}};
    for (PlyFormat format : {PlyFormat::kBinaryLittleEndian, PlyFormat::kBinaryBigEndian}) {
      WriteTextFile(path, EncodePly(format, {TriangleVertices(), face}));
      EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ": face 2: "), HasSubstr("vertex index 4 out of range")));
    }
  }
}

TEST(PlyIo, NegativeFaceIndexThrows) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  WriteTextFile(path, AsciiHeader(3, 1) + "0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":13: face 0: "), HasSubstr("vertex index -1 is negative")));
  const TestElement face{"face", {{"int", "vertex_indices", "uchar"}}, {{{0, 1, 2}}, {{0, -7, 1}}}};
  for (PlyFormat format : {PlyFormat::kBinaryLittleEndian, PlyFormat::kBinaryBigEndian}) {
    WriteTextFile(path, EncodePly(format, {TriangleVertices(), face}));
    EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ": face 1: "), HasSubstr("vertex index -7 is negative")));
  }
}

TEST(PlyIo, FaceWithFewerThanThreeCornersThrows) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  WriteTextFile(path, AsciiHeader(3, 1) + "0 0 0\n1 0 0\n0 1 0\n2 0 1\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":13: face 0: "), HasSubstr("at least 3")));
  const TestElement face{"face", {{"int", "vertex_indices", "uchar"}}, {{{0, 1, 2}}, {{}}}};
  WriteTextFile(path, EncodePly(PlyFormat::kBinaryLittleEndian, {TriangleVertices(), face}));
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ": face 1: "), HasSubstr("has 0 vertex indices")));
}

TEST(PlyIo, TexcoordCountMismatchThrows) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  const TestElement face{"face",
                         {{"int", "vertex_indices", "uchar"}, {"float", "texcoord", "uchar"}},
                         {{{0, 1, 2}, {0, 0, 1, 0, 0, 1}}, {{1, 3, 2}, {0, 0, 1, 0}}}};
  for (PlyFormat format : kAllFormats) {
    WriteTextFile(path, EncodePly(format, {TriangleVertices(), face}));
    EXPECT_THAT(ReadMeshError(path),
                AllOf(HasSubstr("face 1: "), HasSubstr("texcoord has 4 values, expected 2 per corner (6)")));
  }
}

TEST(PlyIo, AbsurdElementCountThrowsBeforeAllocating) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  // 4*10^9 vertices (48 GB of positions) in a file of a few hundred bytes:
  // the reader must refuse from the header alone rather than try to allocate.
  for (PlyFormat format : kAllFormats) {
    std::string bytes = EncodePly(format, {TriangleVertices()});
    bytes.replace(bytes.find("element vertex 4"), 16, "element vertex 4000000000");
    WriteTextFile(path, bytes);
    if (format == PlyFormat::kAscii) {
      EXPECT_THAT(ReadMeshError(path),
                  AllOf(HasSubstr(path + ":3: element 'vertex': "), HasSubstr("declares 4000000000")));
    } else {
      // Fixed-size records: the reader knows where the data ends.
      EXPECT_THAT(ReadMeshError(path),
                  AllOf(HasSubstr(path + ": vertex 4: "), HasSubstr("truncated"), HasSubstr("declares 4000000000")));
    }
  }
  // More faces than bytes: each face needs at least its count byte.
  const TestElement face{"face", {{"int", "vertex_indices", "uchar"}}, {{{0, 1, 2}}}};
  std::string bytes = EncodePly(PlyFormat::kBinaryLittleEndian, {TriangleVertices(), face});
  bytes.replace(bytes.find("element face 1"), 14, "element face 4000000000");
  WriteTextFile(path, bytes);
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":7: element 'face': "), HasSubstr("declares 4000000000")));
  // A list count far beyond the file's end.
  bytes = EncodePly(PlyFormat::kBinaryLittleEndian,
                    {TriangleVertices(), TestElement{"face", {{"int", "vertex_indices", "uint"}}, {{{0, 1, 2}}}}});
  const size_t data = bytes.find("end_header\n") + 11 + 4 * 12;
  bytes.replace(data, 4, std::string("\xff\xff\xff\x7f", 4));
  WriteTextFile(path, bytes);
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ": face 0: "), HasSubstr("runs past the end of the file")));
}

TEST(PlyIo, TooManyVerticesForUint32IndicesThrows) {
  ScratchDir dir;
  const std::string path = dir.File("bad.ply");
  // Zero-byte vertex records cannot exist (x y z are required), so the
  // uint32 index limit is what rejects this header.
  WriteTextFile(path,
                "ply\nformat ascii 1.0\nelement vertex 4294967296\nproperty float x\nproperty float y\n"
                "property float z\nend_header\n");
  EXPECT_THAT(ReadMeshError(path), AllOf(HasSubstr(path + ":3:"), HasSubstr("more than 2^32-1 vertices")));
}

// Reads `path` as a mesh and as a point cloud; anything but success or a
// meshloc::Error (a crash, std::bad_alloc, another exception) fails.
void ExpectReadSucceedsOrThrowsError(const std::string& path, const std::string& what) {
  for (int as_cloud = 0; as_cloud < 2; ++as_cloud) {
    try {
      if (as_cloud) {
        ReadPlyPointCloud(path);
      } else {
        ReadPlyMesh(path);
      }
    } catch (const Error&) {
    } catch (const std::exception& e) {
      ADD_FAILURE() << what << ": " << e.what();
    }
  }
}

TEST(PlyIo, TruncatedOrCorruptedFilesOnlyEverThrowError) {
  ScratchDir dir;
  const std::string source = dir.File("source.ply");
  const std::string path = dir.File("mutated.ply");
  std::mt19937 random(7);  // fixed seed: the same mutations every run
  for (PlyFormat format : kAllFormats) {
    WritePlyMesh(MakeFullMesh(), source, {format});
    const std::string bytes = ReadTextFile(source);
    for (size_t size = 0; size < bytes.size(); ++size) {
      WriteTextFile(path, bytes.substr(0, size));
      ExpectReadSucceedsOrThrowsError(path, PlyFormatToString(format) + " cut at " + std::to_string(size));
    }
    for (int trial = 0; trial < 300; ++trial) {
      std::string mutated = bytes;
      const int flips = 1 + trial % 4;
      for (int k = 0; k < flips; ++k) {
        mutated[random() % mutated.size()] = static_cast<char>(random() % 256);
      }
      WriteTextFile(path, mutated);
      ExpectReadSucceedsOrThrowsError(path, PlyFormatToString(format) + " trial " + std::to_string(trial));
    }
  }
}

// ------------------------------------------------------------- bad output --

TEST(PlyIo, WritingToMissingFolderThrowsAndLeavesNoFile) {
  ScratchDir dir;
  const std::string path = dir.File("no_such_folder/mesh.ply");
  EXPECT_THROW(WritePlyMesh(MakeFullMesh(), path), Error);
  EXPECT_THROW(WritePlyPointCloud(PointCloud{}, path), Error);
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "no_such_folder"));
  EXPECT_TRUE(FilesIn(dir.path()).empty());
}

TEST(PlyIo, WritingInvalidMeshThrowsAndLeavesNoFile) {
  ScratchDir dir;
  const std::string path = dir.File("mesh.ply");
  Mesh mesh = MakeFullMesh();
  mesh.faces[2][1] = 99;
  try {
    WritePlyMesh(mesh, path);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), AllOf(HasSubstr(path), HasSubstr("face 2"), HasSubstr("out of range")));
  }
  EXPECT_TRUE(FilesIn(dir.path()).empty());
}

TEST(PlyIo, WritingUnstorableNamesThrowsAndLeavesNoFile) {
  ScratchDir dir;
  const std::string path = dir.File("mesh.ply");
  const std::vector<std::pair<std::string, std::string>> bad_vertex_names = {
      {"red", "reserved"}, {"x", "reserved"}, {"two words", "whitespace"}, {"", "empty"}, {"ao", "duplicate"}};
  for (const auto& [name, why] : bad_vertex_names) {
    Mesh mesh = MakeFullMesh();
    mesh.vertex_scalars.push_back({name, std::vector<float>(mesh.NumVertices())});
    try {
      WritePlyMesh(mesh, path);
      ADD_FAILURE() << name;
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), AllOf(HasSubstr(path), HasSubstr("vertex scalar '" + name + "'"), HasSubstr(why)));
    }
  }
  Mesh mesh = MakeFullMesh();
  mesh.face_scalars.push_back({"texcoord", std::vector<float>(mesh.NumFaces())});
  EXPECT_THROW(WritePlyMesh(mesh, path), Error);
  mesh = MakeFullMesh();
  mesh.textures[0].path = "two\nlines.png";
  EXPECT_THROW(WritePlyMesh(mesh, path), Error);
  EXPECT_THROW(WritePlyMesh(MakeFullMesh(), path, {PlyFormat::kAscii, {"multi\nline"}}), Error);
  PointCloud cloud;
  cloud.positions = {{0, 0, 0}};
  cloud.scalars = {{"nx", {1}}};
  EXPECT_THROW(WritePlyPointCloud(cloud, path), Error);
  EXPECT_TRUE(FilesIn(dir.path()).empty());
}

TEST(PlyIo, OverwritesAnExistingFileOnlyWhenComplete) {
  ScratchDir dir;
  const std::string path = dir.File("mesh.ply");
  WriteTextFile(path, "previous contents");
  Mesh bad = MakeFullMesh();
  bad.positions[0].x() = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(WritePlyMesh(bad, path), Error);
  EXPECT_EQ(ReadTextFile(path), "previous contents");
  EXPECT_THAT(FilesIn(dir.path()), ElementsAre("mesh.ply"));
  WritePlyMesh(MakeFullMesh(), path);
  ExpectMeshesEqual(ReadPlyMesh(path), MakeFullMesh());
}

}  // namespace
}  // namespace meshloc::mesh
