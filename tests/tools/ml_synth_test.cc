// ml-synth on the tiny preset: the full layout, read back with libmesh's
// readers; determinism across thread counts; bad options and outputs.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <set>
#include <string>

#include "libmesh/colmap_model.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/image_io.h"
#include "libmesh/json_io.h"
#include "libmesh/mesh_io.h"
#include "libmesh/point_cloud.h"
#include "tests/support/test_support.h"

namespace meshloc {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::RunCommand;
using testing::ScratchDir;

testing::CommandResult Synth(const std::string& args) {
  return RunCommand(testing::ToolPath("ml-synth") + " --quiet " + args + " 2>&1");
}

std::map<std::string, std::string> ReadTree(const fs::path& root) {
  std::map<std::string, std::string> files;
  for (const auto& entry : fs::recursive_directory_iterator(root)) {
    if (entry.is_regular_file()) {
      files[fs::relative(entry.path(), root).string()] = testing::ReadTextFile(entry.path().string());
    }
  }
  return files;
}

TEST(MlSynth, TinyPresetWritesTheFullLayout) {
  ScratchDir dir;
  const std::string out = dir.File("synth");
  const auto run = Synth("--preset tiny --seed 3 --out '" + out + "'");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const fs::path root(out);

  const mesh::ColmapModel model = mesh::ReadColmapModel((root / "sparse").string());
  ASSERT_EQ(model.images.size(), 12u);
  std::set<std::string> db_names;
  for (const auto& [id, image] : model.images) {
    db_names.insert(image.name);
    EXPECT_TRUE(image.name.starts_with("db/"));
    const mesh::ImageU8 photo = mesh::ReadImageU8((root / "images" / image.name).string());
    EXPECT_EQ(uint64_t(photo.width), model.cameras.at(image.camera_id).width);
    EXPECT_EQ(photo.channels, 3);
  }
  const auto queries = mesh::ReadQueryList((root / "queries.txt").string());
  const auto gt = mesh::ReadPoses((root / "queries_gt.txt").string());
  ASSERT_EQ(queries.size(), 6u);
  ASSERT_EQ(gt.size(), 6u);
  int day = 0, night = 0;
  for (size_t i = 0; i < queries.size(); ++i) {
    EXPECT_EQ(queries[i].name, gt[i].name);
    EXPECT_EQ(queries[i].camera.model, CameraModelId::kSimpleRadial);
    EXPECT_TRUE(queries[i].camera.HasDistortion());
    day += queries[i].name.starts_with("query/day/");
    night += queries[i].name.starts_with("query/night/");
    EXPECT_TRUE(fs::exists(root / "images" / queries[i].name)) << queries[i].name;
  }
  EXPECT_EQ(day, 3);
  EXPECT_EQ(night, 3);

  for (const char* file : {"pairs/gt_top5.txt", "pairs/gt_top10.txt", "pairs/db_covis.txt"}) {
    const auto pairs = mesh::ReadPairs((root / file).string());
    EXPECT_FALSE(pairs.empty()) << file;
    for (const auto& [a, b] : pairs) EXPECT_TRUE(db_names.count(b)) << file << ": " << b;
  }

  mesh::PointCloud cloud = mesh::ReadPointCloud((root / "dense/fused.ply").string());
  mesh::ReadVisibility((root / "dense/fused.ply.vis").string(), int64_t(cloud.NumPoints()), &cloud);
  EXPECT_GT(cloud.NumPoints(), 10000u);
  EXPECT_TRUE(cloud.HasNormals());
  EXPECT_TRUE(cloud.HasColors());
  ASSERT_TRUE(cloud.HasVisibility());
  for (uint32_t v : cloud.visible_images) ASSERT_LT(v, 12u);

  const mesh::Mesh scene = mesh::ReadMesh((root / "gt/scene.ply").string());
  EXPECT_GT(scene.NumFaces(), 1000u);
  EXPECT_TRUE(scene.HasWedgeUvs());

  const Json dataset = ReadJsonFile((root / "dataset.json").string());
  EXPECT_EQ(dataset["random_seed"], 3);
  EXPECT_EQ(dataset["units"], "metres");
  EXPECT_EQ(dataset["counts"]["cloud_points"], cloud.NumPoints());
  EXPECT_EQ(dataset["conditions"], Json::array({"day", "night"}));
  EXPECT_TRUE(dataset["timings"].contains("scene"));
  const Json sidecar = ReadJsonFile((root / "ml-synth.options.json").string());
  EXPECT_EQ(sidecar["tool"], "ml-synth");
  // Nothing but the dataset in the parent folder (no staging folder left).
  for (const auto& entry : fs::directory_iterator(dir.path())) EXPECT_EQ(entry.path().filename(), "synth");
}

TEST(MlSynth, SameSeedGivesIdenticalFilesForAnyThreadCount) {
  ScratchDir dir;
  ASSERT_EQ(Synth("--preset tiny --threads 1 --out '" + dir.File("a") + "'").exit_code, 0);
  ASSERT_EQ(Synth("--preset tiny --threads 2 --out '" + dir.File("b") + "'").exit_code, 0);
  auto a = ReadTree(dir.path() / "a");
  auto b = ReadTree(dir.path() / "b");
  ASSERT_EQ(a.size(), b.size());
  // dataset.json differs in its wall times, the sidecar in --threads.
  Json ja = Json::parse(a.at("dataset.json")), jb = Json::parse(b.at("dataset.json"));
  ja.erase("timings");
  jb.erase("timings");
  EXPECT_EQ(ja, jb);
  for (const auto& [name, bytes] : a) {
    if (name == "dataset.json" || name == "ml-synth.options.json") continue;
    EXPECT_TRUE(b.at(name) == bytes) << name;
  }
}

TEST(MlSynth, BadOptionsGiveOneClearError) {
  ScratchDir dir;
  auto run = Synth("--preset tiny --num_db 0 --out '" + dir.File("x") + "'");
  EXPECT_NE(run.exit_code, 0);
  EXPECT_THAT(run.output, HasSubstr("ml-synth: error: cameras.num_db"));
  EXPECT_FALSE(fs::exists(dir.File("x")));
  run = Synth("--preset huge --out '" + dir.File("x") + "'");
  EXPECT_NE(run.exit_code, 0);
  EXPECT_THAT(run.output, HasSubstr("--preset"));
  run = Synth("--preset tiny");
  EXPECT_NE(run.exit_code, 0);
  EXPECT_THAT(run.output, HasSubstr("--out"));
}

TEST(MlSynth, UnwritableOutputLeavesNothingBehind) {
  ScratchDir dir;
  testing::WriteTextFile(dir.File("file"), "x");
  auto run = Synth("--preset tiny --out '" + dir.File("file") + "/synth'");
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_THAT(run.output, HasSubstr("file/synth"));
  // A folder that is not a dataset is not replaced.
  fs::create_directories(dir.path() / "mine");
  testing::WriteTextFile(dir.File("mine/notes.txt"), "keep");
  run = Synth("--preset tiny --out '" + dir.File("mine") + "'");
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_THAT(run.output, HasSubstr("not replacing it"));
  EXPECT_EQ(testing::ReadTextFile(dir.File("mine/notes.txt")), "keep");
  std::set<std::string> left;
  for (const auto& entry : fs::directory_iterator(dir.path())) left.insert(entry.path().filename().string());
  EXPECT_EQ(left, (std::set<std::string>{"file", "mine"}));
}

}  // namespace
}  // namespace meshloc
