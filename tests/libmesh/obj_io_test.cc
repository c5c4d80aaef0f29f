// OpenMesh's property storage appends default-constructed (uninitialized)
// vectors, which GCC 12 reports as maybe-uninitialized once inlined here; the
// values are set before use.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

#include "libmesh/obj_io.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/IO/OBJ.h>
#include <CGAL/Surface_mesh.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "libmesh/error.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using ::testing::HasSubstr;
using testing::ScratchDir;
using testing::WriteTextFile;

using testing::ErrorOf;

// Captures what spdlog's default logger prints while alive.
class LogCapture {
 public:
  LogCapture() : previous_(spdlog::default_logger()) {
    auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(stream_);
    spdlog::set_default_logger(std::make_shared<spdlog::logger>("capture", sink));
  }
  ~LogCapture() { spdlog::set_default_logger(previous_); }
  std::string text() const { return stream_.str(); }

 private:
  std::ostringstream stream_;
  std::shared_ptr<spdlog::logger> previous_;
};

// A quad (two triangles) with material "wood", a triangle with "plain" (no
// image) using negative indices and no texture coordinates, and one with
// "stone" using v/vt corners.
constexpr const char* kObj = R"(# test file
mtllib mats.mtl
o thing
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 0.5 0.5 1
vt 0 0
vt 1 0
vt 1 1
vt 0 1 0
vn 0 0 1
vn 1 0 0
g group
s 1
usemtl wood
f 1/1/1 2/2/1 3/3/1 4/4/1
usemtl plain
f -5//2 -3//2 -1//2 # a comment
usemtl stone
f 2/2 5/3 3/3
)";

constexpr const char* kMtl = R"(newmtl wood
Kd 1 1 1
map_Kd -s 1 1 1 -bm 0.5 textures/wood.png

newmtl plain
Kd 0.5 0.5 0.5
newmtl stone
map_Kd stone image.jpg
)";

TEST(ObjIo, ReadsIndexFormsMaterialsAndWedgeUvs) {
  ScratchDir dir;
  WriteTextFile(dir.File("m.obj"), kObj);
  WriteTextFile(dir.File("mats.mtl"), kMtl);
  const Mesh mesh = ReadObjMesh(dir.File("m.obj"));
  ASSERT_EQ(mesh.NumVertices(), 5u);
  ASSERT_EQ(mesh.NumFaces(), 4u);
  EXPECT_EQ(mesh.faces[0], (Face{0, 1, 2}));
  EXPECT_EQ(mesh.faces[1], (Face{0, 2, 3}));
  EXPECT_EQ(mesh.faces[2], (Face{0, 2, 4}));  // -5, -3, -1 of 5 vertices
  EXPECT_EQ(mesh.faces[3], (Face{1, 4, 2}));
  ASSERT_EQ(mesh.textures.size(), 2u);
  EXPECT_EQ(mesh.textures[0].path, "textures/wood.png");
  EXPECT_EQ(mesh.textures[1].path, "stone image.jpg");
  EXPECT_EQ(mesh.face_texture, (std::vector<int32_t>{0, 0, -1, 1}));
  ASSERT_EQ(mesh.wedge_uvs.size(), 12u);
  const std::vector<Vec2f> expected_uvs = {
      {0, 0}, {1, 0}, {1, 1}, {0, 0}, {1, 1}, {0, 1}, {0, 0}, {0, 0}, {0, 0}, {1, 0}, {1, 1}, {1, 1}};
  EXPECT_EQ(mesh.wedge_uvs, expected_uvs);
  ASSERT_TRUE(mesh.HasNormals());
  // Vertices 0 and 2 have corners with normals (0,0,1) and (1,0,0): their
  // normalized mean. 1 and 3 only (0,0,1), 4 only (1,0,0).
  const float h = std::sqrt(0.5f);
  EXPECT_NEAR((mesh.normals[0] - Vec3f(h, 0, h)).norm(), 0.0f, 1e-6f);
  EXPECT_NEAR((mesh.normals[2] - Vec3f(h, 0, h)).norm(), 0.0f, 1e-6f);
  EXPECT_EQ(mesh.normals[1], Vec3f(0, 0, 1));
  EXPECT_EQ(mesh.normals[3], Vec3f(0, 0, 1));
  EXPECT_EQ(mesh.normals[4], Vec3f(1, 0, 0));
  EXPECT_FALSE(mesh.HasColors());
}

TEST(ObjIo, KeepsSharedNormalsAsWrittenAndFillsMissingFromFaces) {
  ScratchDir dir;
  // Vertex 0's corners use two vn entries with the same value (kept as
  // written, not normalized); vertex 3 has no normal on any corner and gets
  // its face's normal.
  WriteTextFile(dir.File("n.obj"),
                "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nvn 0 0 2\nvn 0 0 2\n"
                "f 1//1 2//1 3//1\nf 1//2 4 2//2\n");
  const Mesh mesh = ReadObjMesh(dir.File("n.obj"));
  ASSERT_TRUE(mesh.HasNormals());
  EXPECT_EQ(mesh.normals[0], Vec3f(0, 0, 2));
  // Face (0, 3, 1): (p3 - p0) x (p1 - p0) = (0,0,1) x (1,0,0) = (0,1,0).
  EXPECT_EQ(mesh.normals[3], Vec3f(0, 1, 0));
  EXPECT_TRUE(mesh.wedge_uvs.empty());
  EXPECT_TRUE(mesh.face_texture.empty());
}

TEST(ObjIo, ReadsVertexColors) {
  ScratchDir dir;
  WriteTextFile(dir.File("c.obj"), "v 0 0 0 1 0 0\nv 1 0 0 0 0.5 0\nv 0 1 0 0 0 1\nf 1 2 3\n");
  const Mesh mesh = ReadObjMesh(dir.File("c.obj"));
  ASSERT_TRUE(mesh.HasColors());
  EXPECT_EQ(mesh.colors[0], (Rgb8{255, 0, 0}));
  EXPECT_EQ(mesh.colors[1], (Rgb8{0, 128, 0}));  // round(0.5 * 255) = 128
  EXPECT_EQ(mesh.colors[2], (Rgb8{0, 0, 255}));
}

TEST(ObjIo, MtlInSubfolderPrefixesTexturePaths) {
  ScratchDir dir;
  std::filesystem::create_directories(dir.path() / "mat");
  WriteTextFile(dir.File("s.obj"), "mtllib mat/a.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nusemtl a\nf 1/1 2/1 3/1\n");
  WriteTextFile(dir.File("mat/a.mtl"), "newmtl a\nmap_Kd tex/a.png\n");
  const Mesh mesh = ReadObjMesh(dir.File("s.obj"));
  ASSERT_EQ(mesh.textures.size(), 1u);
  EXPECT_EQ(mesh.textures[0].path, "mat/tex/a.png");
  EXPECT_EQ(mesh.face_texture, (std::vector<int32_t>{0}));
}

TEST(ObjIo, MissingMtlWarnsAndReadsUntextured) {
  ScratchDir dir;
  WriteTextFile(dir.File("m.obj"), kObj);
  LogCapture log;
  const Mesh mesh = ReadObjMesh(dir.File("m.obj"));
  EXPECT_THAT(log.text(), HasSubstr(dir.File("m.obj") + ":2: material library 'mats.mtl' not found"));
  EXPECT_THAT(log.text(), HasSubstr("material 'wood' is not defined"));
  EXPECT_EQ(mesh.NumFaces(), 4u);
  EXPECT_TRUE(mesh.textures.empty());
  EXPECT_TRUE(mesh.face_texture.empty());
  EXPECT_EQ(mesh.wedge_uvs.size(), 12u);  // coordinates are still read
}

TEST(ObjIo, WritesAndReadsBackTexturedMeshExactly) {
  ScratchDir dir;
  WriteTextFile(dir.File("m.obj"), kObj);
  WriteTextFile(dir.File("mats.mtl"), kMtl);
  Mesh mesh = ReadObjMesh(dir.File("m.obj"));
  mesh.colors = {{0, 0, 0}, {255, 255, 255}, {1, 2, 3}, {128, 64, 32}, {7, 200, 99}};
  mesh.positions[4] = {0.1f, 1e-7f, -123456.79f};
  WriteObjMesh(mesh, dir.File("out.obj"));
  EXPECT_TRUE(std::filesystem::exists(dir.File("out.mtl")));
  const Mesh back = ReadObjMesh(dir.File("out.obj"));
  EXPECT_EQ(back.positions, mesh.positions);
  EXPECT_EQ(back.faces, mesh.faces);
  EXPECT_EQ(back.colors, mesh.colors);
  EXPECT_EQ(back.normals, mesh.normals);
  EXPECT_EQ(back.wedge_uvs, mesh.wedge_uvs);
  EXPECT_EQ(back.face_texture, mesh.face_texture);
  ASSERT_EQ(back.textures.size(), mesh.textures.size());
  for (size_t t = 0; t < mesh.textures.size(); ++t) EXPECT_EQ(back.textures[t].path, mesh.textures[t].path);
  // The 12 wedges hold 7 distinct (vertex, uv) pairs: vt lines are shared.
  const std::string text = testing::ReadTextFile(dir.File("out.obj"));
  size_t vt_lines = 0;
  for (size_t pos = text.find("\nvt "); pos != std::string::npos; pos = text.find("\nvt ", pos + 1)) ++vt_lines;
  EXPECT_EQ(vt_lines, 7u);
}

TEST(ObjIo, WritesPlainMeshWithoutMtl) {
  ScratchDir dir;
  Mesh mesh;
  mesh.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  mesh.faces = {{0, 1, 2}};
  WriteObjMesh(mesh, dir.File("p.obj"));
  EXPECT_FALSE(std::filesystem::exists(dir.File("p.mtl")));
  EXPECT_THAT(testing::ReadTextFile(dir.File("p.obj")), HasSubstr("\nf 1 2 3\n"));
  const Mesh back = ReadObjMesh(dir.File("p.obj"));
  EXPECT_EQ(back.positions, mesh.positions);
  EXPECT_EQ(back.faces, mesh.faces);
}

TEST(ObjIo, FailedWriteLeavesNoFiles) {
  ScratchDir dir;
  Mesh bad;
  bad.positions = {{0, 0, 0}};
  bad.faces = {{0, 0, 1}};
  bad.wedge_uvs.assign(3, Vec2f::Zero());
  bad.textures = {{"a.png"}};
  EXPECT_THAT(ErrorOf([&] { WriteObjMesh(bad, dir.File("bad.obj")); }), HasSubstr("face 0"));
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

TEST(ObjIo, ReadsFilesWrittenByOpenMesh) {
  ScratchDir dir;
  OpenMesh::TriMesh_ArrayKernelT<> om;
  om.request_vertex_normals();
  om.request_vertex_texcoords2D();
  std::vector<OpenMesh::VertexHandle> v;
  const float xyz[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0.5f}, {0, 1, -0.25f}};
  for (int i = 0; i < 4; ++i) {
    v.push_back(om.add_vertex(OpenMesh::Vec3f(xyz[i][0], xyz[i][1], xyz[i][2])));
    om.set_normal(v.back(), OpenMesh::Vec3f(0, 0.6f, 0.8f));
    om.set_texcoord2D(v.back(), OpenMesh::Vec2f(0.25f * static_cast<float>(i), 0.5f));
  }
  om.add_face(v[0], v[1], v[2]);
  om.add_face(v[0], v[2], v[3]);
  OpenMesh::IO::Options options;
  options += OpenMesh::IO::Options::VertexNormal;
  options += OpenMesh::IO::Options::VertexTexCoord;
  ASSERT_TRUE(OpenMesh::IO::write_mesh(om, dir.File("om.obj"), options, 9));
  const Mesh mesh = ReadObjMesh(dir.File("om.obj"));
  ASSERT_EQ(mesh.NumVertices(), 4u);
  ASSERT_EQ(mesh.NumFaces(), 2u);
  EXPECT_EQ(mesh.faces[0], (Face{0, 1, 2}));
  EXPECT_EQ(mesh.faces[1], (Face{0, 2, 3}));
  ASSERT_TRUE(mesh.HasNormals());
  ASSERT_TRUE(mesh.HasWedgeUvs());
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(mesh.positions[i], Vec3f(xyz[i][0], xyz[i][1], xyz[i][2]));
    EXPECT_EQ(mesh.normals[i], Vec3f(0, 0.6f, 0.8f));
  }
  for (size_t c = 0; c < 6; ++c) {
    EXPECT_EQ(mesh.wedge_uvs[c], Vec2f(0.25f * static_cast<float>(mesh.faces[c / 3][c % 3]), 0.5f));
  }
}

TEST(ObjIo, ReadsFilesWrittenByCgal) {
  using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
  CGAL::Surface_mesh<Kernel::Point_3> sm;
  const auto a = sm.add_vertex({0, 0, 0});
  const auto b = sm.add_vertex({2, 0, 0.125});
  const auto c = sm.add_vertex({0, 3, -1});
  const auto d = sm.add_vertex({1, 1, 1});
  sm.add_face(a, b, c, d);
  ScratchDir dir;
  ASSERT_TRUE(CGAL::IO::write_OBJ(dir.File("cgal.obj"), sm));
  const Mesh mesh = ReadObjMesh(dir.File("cgal.obj"));
  ASSERT_EQ(mesh.NumVertices(), 4u);
  EXPECT_EQ(mesh.positions[1], Vec3f(2, 0, 0.125f));
  EXPECT_EQ(mesh.positions[3], Vec3f(1, 1, 1));
  ASSERT_EQ(mesh.NumFaces(), 2u);  // the quad, fan-triangulated
  EXPECT_EQ(mesh.faces[0], (Face{0, 1, 2}));
  EXPECT_EQ(mesh.faces[1], (Face{0, 2, 3}));
}

struct BadObj {
  const char* name;
  const char* contents;
  const char* location;
  const char* message;
};

class ObjIoBadInput : public ::testing::TestWithParam<BadObj> {};

TEST_P(ObjIoBadInput, ThrowsNamingFileLineAndElement) {
  ScratchDir dir;
  const std::string path = dir.File(std::string(GetParam().name) + ".obj");
  WriteTextFile(path, GetParam().contents);
  WriteTextFile(dir.File("bad.mtl"), "map_Kd a.png\n");
  WriteTextFile(dir.File("noimage.mtl"), "newmtl a\nmap_Kd -s 1 2\n");
  const std::string what = ErrorOf([&] { ReadObjMesh(path); });
  EXPECT_THAT(what, HasSubstr(GetParam().location));
  EXPECT_THAT(what, HasSubstr(GetParam().message));
  if (std::string(GetParam().location).front() == ':') {
    EXPECT_THAT(what, HasSubstr(path + GetParam().location));
  }
}

#define TRI "v 0 0 0\nv 1 0 0\nv 0 1 0\n"
INSTANTIATE_TEST_SUITE_P(
    Cases,
    ObjIoBadInput,
    ::testing::Values(
        BadObj{"zero_index", TRI "f 0 1 2\n", ":4: face 0", "vertex index 0 out of range"},
        BadObj{"index_range", TRI "f 1 2 4\n", ":4: face 0", "vertex index 4 out of range (3 defined so far"},
        BadObj{"negative_range", TRI "f -1 -2 -4\n", ":4: face 0", "vertex index -4 out of range"},
        BadObj{"forward_ref", "v 0 0 0\nv 1 0 0\nf 1 2 3\nv 0 1 0\n", ":3: face 0", "vertex index 3 out of range"},
        BadObj{"vt_range", TRI "vt 0 0\nf 1/1 2/2 3/1\n", ":5: face 0", "texture coordinate index 2 out of range"},
        BadObj{"vn_range", TRI "vn 0 0 1\nf 1//1 2//1 3//-2\n", ":5: face 0", "normal index -2 out of range"},
        BadObj{"face_number", TRI "f 1 2 x\n", ":4: face 0", "malformed vertex index 'x'"},
        BadObj{"empty_vn", TRI "vt 0 0\nf 1/1/ 2/1/ 3/1/\n", ":5: face 0", "empty normal index"},
        BadObj{"two_corners", TRI "f 1 2\n", ":4: face 0", "need 3 or more"},
        BadObj{"mixed_vt", TRI "vt 0 0\nf 1/1 2 3/1\n", ":5: face 0", "with and without texture coordinates"},
        BadObj{"number", "v 0 0 0\nv 1 x 0\n", ":2: vertex 1", "malformed number 'x'"},
        BadObj{"v_count", "v 0 0\n", ":1: vertex 0", "found 2 numbers"},
        BadObj{"v_count5", "v 0 0 0 1 1\n", ":1: vertex 0", "found 5 numbers"},
        BadObj{"v_many", "v 0 0 0 1 1 1 1\n", ":1: vertex 0", "more than 6 numbers"},
        BadObj{"nan", "v 0 0 0\nv 1 nan 0\n", ":2: vertex 1", "not finite"},
        BadObj{"inf", "v 0 0 0\nv 1 -1e40 0\n", ":2: vertex 1", "not finite"},
        BadObj{"color_range", "v 0 0 0 1 2 0\n", ":1: vertex 0", "outside [0, 1]"},
        BadObj{"mixed_colors", "v 0 0 0 1 0 0\nv 1 0 0\n", ":2: vertex 1", "has no color but vertex 0 has one"},
        BadObj{"vn_count", "vn 0 1\n", ":1: normal 0", "expected 3 numbers, found 2"},
        BadObj{"vt_count", "vt 0 1 0 1\n", ":1: texture coordinate 0", "more than 3 numbers"},
        BadObj{"vt_empty", "vt\n", ":1: texture coordinate 0", "expected 'u [v [w]]'"},
        BadObj{"mtl_before_newmtl", "mtllib bad.mtl\n", "bad.mtl:1: map_Kd", "map_Kd before any newmtl"},
        BadObj{"mtl_no_image", "mtllib noimage.mtl\n", "noimage.mtl:2: map_Kd", "names no image file"}),
    [](const auto& info) { return std::string(info.param.name); });
#undef TRI

TEST(ObjIo, MissingFileNamesIt) {
  ScratchDir dir;
  const std::string path = dir.File("absent.obj");
  EXPECT_THAT(ErrorOf([&] { ReadObjMesh(path); }), HasSubstr(path + ": cannot open file"));
}

}  // namespace
}  // namespace meshloc::mesh
