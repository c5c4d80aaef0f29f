// OpenMesh's property storage appends default-constructed (uninitialized)
// color vectors, which GCC 12 reports as maybe-uninitialized once inlined
// here; the values are set before use.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

#include "libmesh/off_io.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/IO/OFF.h>
#include <CGAL/Surface_mesh.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "libmesh/error.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using ::testing::HasSubstr;
using testing::ScratchDir;
using testing::TestDataFile;
using testing::WriteTextFile;

std::string Cgal(const std::string& name) {
  return TestDataFile("cgal/meshes/" + name);
}

using testing::ErrorOf;

bool FolderIsEmpty(const std::filesystem::path& folder) {
  return std::filesystem::directory_iterator(folder) == std::filesystem::directory_iterator();
}

Mesh TwoTriangles() {
  Mesh mesh;
  mesh.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0.5f}, {0, 1, -0.25f}};
  mesh.faces = {{0, 1, 2}, {0, 2, 3}};
  return mesh;
}

TEST(OffIo, ReadsCgalCubeWithHeaderCounts) {
  const Mesh mesh = ReadOffMesh(Cgal("cube.off"));
  EXPECT_EQ(mesh.NumVertices(), 8u);
  EXPECT_EQ(mesh.NumFaces(), 12u);
  EXPECT_EQ(mesh.positions[0], Vec3f(-1, -1, -1));
  EXPECT_FALSE(mesh.HasColors());
  EXPECT_FALSE(mesh.HasNormals());
}

TEST(OffIo, ReadsLargerCgalMeshes) {
  const Mesh elephant = ReadOffMesh(Cgal("elephant.off"));
  EXPECT_EQ(elephant.NumVertices(), 2775u);
  EXPECT_EQ(elephant.NumFaces(), 5558u);
  EXPECT_EQ(elephant.positions[0], Vec3f(0.262933f, 0.102269f, 0.138247f));
  const Mesh dragon = ReadOffMesh(Cgal("ChineseDragon-10kv.off"));
  EXPECT_EQ(dragon.NumVertices(), 10000u);
  EXPECT_EQ(dragon.NumFaces(), 19994u);
  EXPECT_EQ(dragon.positions[0], Vec3f(0.1096656099f, 35.3522682190f, -981.0717163086f));
}

TEST(OffIo, FanTriangulatesQuadsAndPolygons) {
  // cube_quad.off: 6 quads; corner_poly.off: 8 polygons of 4, 6, 4, 6, 4, 4,
  // 4, 4 corners, i.e. 2+4+2+4+2+2+2+2 = 20 triangles.
  EXPECT_EQ(ReadOffMesh(Cgal("cube_quad.off")).NumFaces(), 12u);
  const Mesh poly = ReadOffMesh(Cgal("corner_poly.off"));
  EXPECT_EQ(poly.NumVertices(), 12u);
  ASSERT_EQ(poly.NumFaces(), 20u);
  // The second polygon "6  8 6 10 2 1 0" fans from vertex 8.
  EXPECT_EQ(poly.faces[2], (Face{8, 6, 10}));
  EXPECT_EQ(poly.faces[5], (Face{8, 1, 0}));
}

TEST(OffIo, ReadsCoffWithFloatColorsCommentsAndFaceColors) {
  // Comments before the keyword and after values, blank lines, 0-1 float
  // colors, and face colors after the indices.
  const Mesh mesh = ReadOffMesh(Cgal("mesh_with_colors.off"));
  EXPECT_EQ(mesh.NumVertices(), 8u);
  EXPECT_EQ(mesh.NumFaces(), 3u + 3u);  // three triangles and a pentagon
  ASSERT_TRUE(mesh.HasColors());
  EXPECT_EQ(mesh.colors[0], (Rgb8{230, 0, 0}));  // "0.9 0.0 0.0": round(0.9 * 255) = 230
  EXPECT_EQ(mesh.colors[1], (Rgb8{0, 0, 230}));
}

TEST(OffIo, ReadsCoffWithIntegerRgbaColors) {
  const Mesh mesh = ReadOffMesh(Cgal("cactus.off"));
  EXPECT_EQ(mesh.NumVertices(), 620u);
  EXPECT_EQ(mesh.NumFaces(), 1236u);
  ASSERT_TRUE(mesh.HasColors());
  EXPECT_EQ(mesh.colors[0], (Rgb8{192, 192, 192}));
}

TEST(OffIo, ReadsCommentBlocksTabsAndCommentsBetweenSections) {
  EXPECT_EQ(ReadOffMesh(Cgal("blobby-shuffled.off")).NumVertices(), 2027u);
  EXPECT_EQ(ReadOffMesh(Cgal("octahedron.off")).NumFaces(), 8u);
  EXPECT_EQ(ReadOffMesh(Cgal("cube_poly.off")).NumFaces(), 12u);
}

// Every OFF file of CGAL's example data, against CGAL's own reader: same
// points, same number of polygons, and one triangle per polygon corner
// beyond the second. Exact float equality: both parse the same decimal
// strings (CGAL to double, rounded to float here).
TEST(OffIo, AgreesWithCgalOnEveryExampleFile) {
  using Point = CGAL::Exact_predicates_inexact_constructions_kernel::Point_3;
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(testing::TestDataDir() / "cgal/meshes")) {
    if (entry.path().extension() != ".off") continue;
    SCOPED_TRACE(entry.path().string());
    std::vector<Point> points;
    std::vector<std::vector<size_t>> polygons;
    ASSERT_TRUE(CGAL::IO::read_OFF(entry.path().string(), points, polygons));
    const Mesh mesh = ReadOffMesh(entry.path().string());
    ASSERT_EQ(mesh.NumVertices(), points.size());
    size_t triangles = 0;
    for (const auto& p : polygons) triangles += p.size() - 2;
    EXPECT_EQ(mesh.NumFaces(), triangles);
    for (size_t i = 0; i < points.size(); ++i) {
      const Vec3f expected(
          static_cast<float>(points[i].x()), static_cast<float>(points[i].y()), static_cast<float>(points[i].z()));
      ASSERT_EQ(mesh.positions[i], expected) << "vertex " << i;
    }
    ++files;
  }
  EXPECT_GE(files, 100);
}

TEST(OffIo, WritesAndReadsBackExactly) {
  ScratchDir dir;
  Mesh mesh = TwoTriangles();
  mesh.positions[1] = {0.1f, 1e-7f, 123456.789f};
  WriteOffMesh(mesh, dir.File("plain.off"));
  EXPECT_THAT(testing::ReadTextFile(dir.File("plain.off")), ::testing::StartsWith("OFF\n4 2 0\n"));
  const Mesh plain = ReadOffMesh(dir.File("plain.off"));
  EXPECT_EQ(plain.positions, mesh.positions);
  EXPECT_EQ(plain.faces, mesh.faces);

  mesh.colors = {{255, 0, 0}, {0, 255, 0}, {0, 0, 255}, {1, 2, 3}};
  mesh.normals = {{0, 0, 1}, {0, 0.6f, 0.8f}, {1, 0, 0}, {0, -1, 0}};
  WriteOffMesh(mesh, dir.File("full.off"));
  EXPECT_THAT(testing::ReadTextFile(dir.File("full.off")), ::testing::StartsWith("CNOFF\n"));
  const Mesh full = ReadOffMesh(dir.File("full.off"));
  EXPECT_EQ(full.positions, mesh.positions);
  EXPECT_EQ(full.normals, mesh.normals);
  EXPECT_EQ(full.colors, mesh.colors);
  EXPECT_EQ(full.faces, mesh.faces);
}

TEST(OffIo, ReadsFilesWrittenByOpenMesh) {
  ScratchDir dir;
  OpenMesh::TriMesh_ArrayKernelT<> om;
  om.request_vertex_colors();
  om.request_vertex_normals();
  std::vector<OpenMesh::VertexHandle> v;
  const float xyz[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0.5f}, {0, 1, -0.25f}};
  for (int i = 0; i < 4; ++i) {
    v.push_back(om.add_vertex(OpenMesh::Vec3f(xyz[i][0], xyz[i][1], xyz[i][2])));
    const OpenMesh::Vec3uc color(static_cast<unsigned char>(10 * i), 128, 255);
    om.set_color(v.back(), color);
    om.set_normal(v.back(), OpenMesh::Vec3f(0, 0, 1));
  }
  om.add_face(v[0], v[1], v[2]);
  om.add_face(v[0], v[2], v[3]);
  OpenMesh::IO::Options options;
  options += OpenMesh::IO::Options::VertexColor;
  options += OpenMesh::IO::Options::VertexNormal;
  ASSERT_TRUE(OpenMesh::IO::write_mesh(om, dir.File("om.off"), options, 9));
  const Mesh mesh = ReadOffMesh(dir.File("om.off"));
  ASSERT_EQ(mesh.NumVertices(), 4u);
  ASSERT_EQ(mesh.NumFaces(), 2u);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(mesh.positions[i], Vec3f(xyz[i][0], xyz[i][1], xyz[i][2]));
    ASSERT_TRUE(mesh.HasColors());
    EXPECT_EQ(mesh.colors[i], (Rgb8{static_cast<uint8_t>(10 * i), 128, 255}));
    ASSERT_TRUE(mesh.HasNormals());
    EXPECT_EQ(mesh.normals[i], Vec3f(0, 0, 1));
  }
  EXPECT_EQ(mesh.faces[0], (Face{0, 1, 2}));
  EXPECT_EQ(mesh.faces[1], (Face{0, 2, 3}));
}

TEST(OffIo, ReadsFilesWrittenByCgal) {
  using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
  CGAL::Surface_mesh<Kernel::Point_3> sm;
  const auto a = sm.add_vertex({0, 0, 0});
  const auto b = sm.add_vertex({2, 0, 0.125});
  const auto c = sm.add_vertex({0, 3, -1});
  const auto d = sm.add_vertex({1, 1, 1});
  sm.add_face(a, b, c);
  sm.add_face(a, d, b);
  ScratchDir dir;
  ASSERT_TRUE(CGAL::IO::write_OFF(dir.File("cgal.off"), sm));
  const Mesh mesh = ReadOffMesh(dir.File("cgal.off"));
  ASSERT_EQ(mesh.NumVertices(), 4u);
  EXPECT_EQ(mesh.positions[1], Vec3f(2, 0, 0.125f));
  EXPECT_EQ(mesh.positions[2], Vec3f(0, 3, -1));
  ASSERT_EQ(mesh.NumFaces(), 2u);
  EXPECT_EQ(mesh.faces[0], (Face{0, 1, 2}));
  EXPECT_EQ(mesh.faces[1], (Face{0, 3, 1}));
}

struct BadOff {
  const char* name;
  const char* contents;
  const char* location;  // ":line: element"
  const char* message;
};

class OffIoBadInput : public ::testing::TestWithParam<BadOff> {};

TEST_P(OffIoBadInput, ThrowsNamingFileLineAndElement) {
  ScratchDir dir;
  const std::string path = dir.File(std::string(GetParam().name) + ".off");
  WriteTextFile(path, GetParam().contents);
  const std::string what = ErrorOf([&] { ReadOffMesh(path); });
  EXPECT_THAT(what, HasSubstr(path + GetParam().location));
  EXPECT_THAT(what, HasSubstr(GetParam().message));
}

INSTANTIATE_TEST_SUITE_P(
    Cases,
    OffIoBadInput,
    ::testing::Values(
        BadOff{"keyword", "PLY\n3 1 0\n", ":1: header", "expected the OFF header keyword"},
        BadOff{"variant", "4OFF\n3 1 0\n", ":1: header", "unsupported OFF variant"},
        BadOff{"binary", "OFF BINARY\n", ":1: header", "binary OFF"},
        BadOff{"counts", "OFF\n3\n", ":2: header", "counts on one line"},
        BadOff{"negative_count", "OFF\n-3 1 0\n", ":2: header", "non-negative integer"},
        BadOff{"number", "OFF\n3 1 0\n0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n", ":4: vertex 1", "malformed number 'x'"},
        BadOff{"nan", "OFF\n3 1 0\n0 0 0\n1 0 nan\n0 1 0\n3 0 1 2\n", ":4: vertex 1", "not finite"},
        BadOff{"inf", "OFF\n3 1 0\n0 0 0\n1 0 1e99\n0 1 0\n3 0 1 2\n", ":4: vertex 1", "not finite"},
        BadOff{"extra_token", "OFF\n3 1 0\n0 0 0 7\n1 0 0\n0 1 0\n3 0 1 2\n", ":3: vertex 0", "unexpected token '7'"},
        BadOff{"color_count",
               "COFF\n3 1 0\n0 0 0 1 2\n1 0 0 1 2 3\n0 1 0 1 2 3\n3 0 1 2\n",
               ":3: vertex 0",
               "3 or 4 color components"},
        BadOff{"float_color_range",
               "COFF\n3 1 0\n0 0 0 0.5 0 0\n1 0 0 2 0 0\n0 1 0 0 0 0\n3 0 1 2\n",
               ":4: vertex 1",
               "outside [0, 1]"},
        BadOff{"int_color_range",
               "COFF\n3 1 0\n0 0 0 0 0 0\n1 0 0 0 0 0\n0 1 0 256 0 0\n3 0 1 2\n",
               ":5: vertex 2",
               "not an integer in [0, 255]"},
        BadOff{"truncated_vertices", "OFF\n4 1 0\n0 0 0\n1 0 0\n0 1 0\n", ":5: vertex 3", "truncated"},
        BadOff{"truncated_faces", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", ":6: face 1", "truncated"},
        BadOff{"index_range", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", ":6: face 0", "out of range (3 vertices)"},
        BadOff{"index_negative", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n", ":6: face 0", "out of range"},
        BadOff{"corners", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n", ":6: face 0", "need 3 or more"},
        BadOff{"face_extra", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2 9 9\n", ":6: face 0", "unexpected 2 tokens"},
        BadOff{"empty", "# nothing\n", ":1: header", "file is empty"}),
    [](const auto& info) { return std::string(info.param.name); });

TEST(OffIo, IgnoresFacesBeyondTheHeaderCountLikeCgal) {
  // prim.off's header announces 7 faces and the file lists 8.
  const Mesh mesh = ReadOffMesh(Cgal("prim.off"));
  EXPECT_EQ(mesh.NumVertices(), 11u);
  EXPECT_EQ(mesh.NumFaces(), 2u + 5u * 2u);
}

TEST(OffIo, MissingFileNamesIt) {
  ScratchDir dir;
  const std::string path = dir.File("absent.off");
  EXPECT_THAT(ErrorOf([&] { ReadOffMesh(path); }), HasSubstr(path + ": cannot open file"));
}

TEST(OffIo, FailedWriteLeavesNoFile) {
  ScratchDir dir;
  Mesh bad = TwoTriangles();
  bad.faces[1][2] = 9;
  EXPECT_THAT(ErrorOf([&] { WriteOffMesh(bad, dir.File("bad.off")); }), HasSubstr("face 1"));
  EXPECT_TRUE(FolderIsEmpty(dir.path()));
  EXPECT_THAT(ErrorOf([&] { WriteOffMesh(TwoTriangles(), dir.File("no_such_folder/x.off")); }),
              HasSubstr("output folder does not exist"));
  EXPECT_TRUE(FolderIsEmpty(dir.path()));
}

}  // namespace
}  // namespace meshloc::mesh
