// ml-ao and ml-render end to end on tiny inputs.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "libmesh/colmap_model.h"
#include "libmesh/json_io.h"
#include "libmesh/ply_io.h"
#include "tests/librender/test_scenes.h"
#include "tests/support/test_support.h"

namespace meshloc::render {
namespace {

namespace fs = std::filesystem;
using meshloc::testing::RunCommand;
using meshloc::testing::ScratchDir;
using meshloc::testing::ToolPath;
using ::testing::HasSubstr;

TEST(MlAo, WritesTheAoScalarAndOptions) {
  ScratchDir dir;
  mesh::Mesh m = test_scenes::MakeGrid(-1, 1, -1, 1, 0.0f, 4);
  test_scenes::Append(test_scenes::MakeGrid(-1, 1, -1, 1, 0.5f, 4), &m);
  mesh::WritePlyMesh(m, dir.File("in.ply"));
  const auto result = RunCommand(ToolPath("ml-ao") + " --quiet --input " + dir.File("in.ply") + " --output " +
                                 dir.File("out.ply") + " --rays 32 --threads 1 --bake_colors");
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const mesh::Mesh out = mesh::ReadPlyMesh(dir.File("out.ply"));
  const std::vector<float>* ao = out.FindVertexScalar("ao");
  ASSERT_NE(ao, nullptr);
  ASSERT_EQ(ao->size(), m.positions.size());
  ASSERT_TRUE(out.HasColors());
  // The two planes face each other's backs (normals +z): the lower one is
  // covered by the upper one, the upper one is open.
  EXPECT_LT((*ao)[12], 0.6f);
  EXPECT_EQ((*ao)[25 + 12], 1.0f);
  const Json options = ReadJsonFile(dir.File("out.ply.options.json"));
  EXPECT_EQ(options.at("options").at("rays"), "32");
  EXPECT_EQ(options.at("report").at("num_vertices"), 50);
}

TEST(MlAo, MissingInputIsOneErrorLine) {
  ScratchDir dir;
  const auto result =
      RunCommand(ToolPath("ml-ao") + " --input " + dir.File("none.ply") + " --output " + dir.File("out.ply"));
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_THAT(result.output, HasSubstr("ml-ao: error:"));
  EXPECT_THAT(result.output, HasSubstr("none.ply"));
  EXPECT_FALSE(fs::exists(dir.File("out.ply")));
}

TEST(MlRender, RendersThenSkipsAndRejectsBadShards) {
  ScratchDir dir;
  mesh::Mesh sphere = test_scenes::MakeSphere({0, 0, 0}, 1.0f, 10, 20);
  mesh::WritePlyMesh(sphere, dir.File("m.ply"));
  mesh::ColmapModel model;
  model.cameras[1] = test_scenes::MakePinhole(40, 30, 30.0);
  model.cameras[1].camera_id = 1;
  mesh::ColmapImage image;
  image.image_id = 1;
  image.camera_id = 1;
  image.name = "a.jpg";
  image.cam_from_world = test_scenes::LookingDownZ({0, 0, -4});
  model.images[1] = image;
  fs::create_directories(dir.File("sparse"));
  mesh::WriteColmapModel(model, dir.File("sparse"), mesh::ColmapModelFormat::kBinary);
  const std::string base = ToolPath("ml-render") + " --mesh " + dir.File("m.ply") + " --model " + dir.File("sparse") +
                           " --output " + dir.File("out") + " --styles depth,tricolor,mask --threads 1";
  auto result = RunCommand(base);
  ASSERT_EQ(result.exit_code, 0) << result.output;
  EXPECT_THAT(result.output, HasSubstr("1 rendered (3 products, 0 up to date)"));
  EXPECT_TRUE(fs::exists(dir.File("out/a.jpg.depth.exr")));
  EXPECT_TRUE(fs::exists(dir.File("out/a.jpg.tricolor.png")));
  result = RunCommand(base);
  ASSERT_EQ(result.exit_code, 0) << result.output;
  EXPECT_THAT(result.output, HasSubstr("0 rendered (0 products, 3 up to date)"));
  result = RunCommand(base + " --shard 2/2");
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_THAT(result.output, HasSubstr("ml-render: error:"));
  EXPECT_THAT(result.output, HasSubstr("shard"));
  result = RunCommand(base + " --shard x");
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_THAT(result.output, HasSubstr("--shard"));
}

}  // namespace
}  // namespace meshloc::render
