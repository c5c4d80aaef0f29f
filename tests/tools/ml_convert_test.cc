#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "libmesh/json_io.h"
#include "libmesh/mesh_io.h"
#include "libmesh/obj_io.h"
#include "libmesh/off_io.h"
#include "libmesh/ply_io.h"
#include "tests/support/test_support.h"

namespace meshloc {
namespace {

using ::testing::HasSubstr;
using testing::RunCommand;
using testing::ScratchDir;
using ::testing::StartsWith;

std::string Convert(const std::string& args) {
  return testing::ToolPath("ml-convert") + " " + args;
}

// Runs ml-convert keeping only its stderr.
testing::CommandResult RunForStderr(const std::string& args) {
  return RunCommand("{ " + Convert(args) + " 2>&1 1>/dev/null; }");
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  size_t start = 0;
  while (start < text.size()) {
    const size_t end = text.find('\n', start);
    lines.push_back(text.substr(start, end == std::string::npos ? std::string::npos : end - start));
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return lines;
}

std::string Quoted(const std::string& path) {
  return "'" + path + "'";
}

TEST(MlConvert, OffToPlyToObjRoundTrip) {
  ScratchDir dir;
  const std::string off = testing::TestDataFile("cgal/meshes/elephant.off");
  const std::string ply = dir.File("elephant.ply");
  const std::string obj = dir.File("elephant.obj");
  auto result =
      RunCommand(Convert("--quiet --input " + Quoted(off) + " --output " + Quoted(ply) + " --ply_format ascii"));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  EXPECT_EQ(mesh::ReadPlyHeader(ply).format, mesh::PlyFormat::kAscii);
  result = RunCommand(Convert("--quiet --input " + Quoted(ply) + " --output " + Quoted(obj)));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const mesh::Mesh original = mesh::ReadOffMesh(off);
  const mesh::Mesh back = mesh::ReadObjMesh(obj);
  EXPECT_EQ(back.positions, original.positions);
  EXPECT_EQ(back.faces, original.faces);

  // The options sidecar records what produced each output.
  const Json sidecar = ReadJsonFile(ply + ".options.json");
  EXPECT_EQ(sidecar["tool"], "ml-convert");
  EXPECT_EQ(sidecar["options"]["ply_format"], "ascii");
  EXPECT_EQ(sidecar["options"]["input"], off);
  EXPECT_TRUE(std::filesystem::exists(obj + ".options.json"));
}

TEST(MlConvert, PointCloudsConvertAutomaticallyFromXyz) {
  ScratchDir dir;
  const std::string xyz = testing::TestDataFile("cgal/points_3/kitten.xyz");
  const std::string drc = dir.File("kitten.drc");
  const std::string pwn = dir.File("kitten.pwn");
  auto result =
      RunCommand(Convert("-q --input " + Quoted(xyz) + " --output " + Quoted(drc) + " --draco_position_bits 0"));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  result = RunCommand(Convert("-q --input " + Quoted(drc) + " --output " + Quoted(pwn) + " --points"));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const mesh::PointCloud original = mesh::ReadPointCloud(xyz);
  const mesh::PointCloud back = mesh::ReadPointCloud(pwn);
  EXPECT_EQ(back.positions, original.positions);  // lossless Draco keeps order and values
  EXPECT_EQ(back.normals.size(), original.normals.size());
}

TEST(MlConvert, HelpAndVersionExitZero) {
  auto help = RunCommand(Convert("--help"));
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_THAT(help.output, HasSubstr("--input"));
  EXPECT_THAT(help.output, HasSubstr("--ply_format"));
  auto version = RunCommand(Convert("--version"));
  EXPECT_EQ(version.exit_code, 0);
  EXPECT_THAT(version.output, HasSubstr("ml-convert (meshloc)"));
}

struct BadRun {
  const char* name;
  const char* input_name;  // created in the scratch folder unless contents is null
  const char* input_contents;
  const char* output_name;
  const char* message;
  bool names_output = false;  // the error is about the output path
};

class MlConvertBadInput : public ::testing::TestWithParam<BadRun> {};

TEST_P(MlConvertBadInput, OneErrorLineExitOneNoOutput) {
  ScratchDir dir;
  const std::string input = dir.File(GetParam().input_name);
  if (GetParam().input_contents != nullptr) testing::WriteTextFile(input, GetParam().input_contents);
  const std::string output = dir.File(GetParam().output_name);
  const auto result = RunForStderr("--input " + Quoted(input) + " --output " + Quoted(output));
  EXPECT_EQ(result.exit_code, 1) << result.output;
  const std::vector<std::string> lines = Lines(result.output);
  ASSERT_EQ(lines.size(), 1u) << result.output;
  EXPECT_THAT(lines[0], StartsWith("ml-convert: error: "));
  EXPECT_THAT(lines[0], HasSubstr(GetParam().names_output ? output : input));
  EXPECT_THAT(lines[0], HasSubstr(GetParam().message));
  EXPECT_FALSE(std::filesystem::exists(output));
  EXPECT_FALSE(std::filesystem::exists(output + ".options.json"));
  // Nothing but the input (if any) is left in the folder: no temporary files.
  size_t entries = 0;
  for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator(dir.path())) ++entries;
  EXPECT_EQ(entries, GetParam().input_contents != nullptr ? 1u : 0u);
}

INSTANTIATE_TEST_SUITE_P(
    Cases,
    MlConvertBadInput,
    ::testing::Values(
        BadRun{"malformed", "bad.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1\n3 0 1 2\n", "out.ply", ":6: vertex 2"},
        BadRun{"missing", "absent.off", nullptr, "out.ply", "cannot open file"},
        BadRun{"unknown_input", "mesh.stl", "solid x\n", "out.ply", "unknown mesh file extension '.stl'"},
        BadRun{"unknown_output",
               "cube.off",
               "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
               "out.stl",
               "supported: .ply, .obj, .off, .drc",
               true}),
    [](const auto& info) { return std::string(info.param.name); });

}  // namespace
}  // namespace meshloc
