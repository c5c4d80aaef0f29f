#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "libmesh/json_io.h"
#include "tests/libmesh/dataset_fixtures.h"
#include "tests/support/test_support.h"

namespace meshloc {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;
using testing::RunCommand;
using testing::ScratchDir;

std::string Quoted(const std::string& path) {
  return "'" + path + "'";
}

testing::CommandResult MlData(const std::string& args) {
  return RunCommand(testing::ToolPath("ml-data") + " " + args);
}

// A 12 Scenes scene imported with the tool, and the shipped 12scenes
// manifest with apt1/kitchen's counts set to the fixture's, as a file.
struct ImportedScene {
  ScratchDir dir;
  testing::TwelveScenesSource source{dir.path() / "12scenes"};
  std::string out = dir.File("data/apt1_kitchen");
  std::string manifest = dir.File("12scenes_fixture.json");

  ImportedScene() {
    Json json = ReadJsonFile(std::string(MESHLOC_SOURCE_DIR) + "/data_manifests/12scenes.json");
    for (Json& scene : json["scenes"]) {
      if (scene["name"] == "apt1/kitchen") scene["counts"] = {{"test_frames", 2}, {"train_frames", 4}};
    }
    WriteJsonFile(json, manifest);
  }
  testing::CommandResult Import() const {
    return MlData("import 12scenes --source " + Quoted(source.root.string()) + " --scene apt1/kitchen --out " +
                  Quoted(out));
  }
  testing::CommandResult Verify(const std::string& extra = "") const {
    return MlData("verify --manifest " + Quoted(manifest) + " --root " + Quoted(out) + " " + extra);
  }
};

TEST(MlData, Import12ScenesThenVerifyPasses) {
  ImportedScene s;
  const auto imported = s.Import();
  ASSERT_EQ(imported.exit_code, 0) << imported.output;
  EXPECT_THAT(imported.output, HasSubstr("imported 12scenes scene apt1/kitchen"));
  EXPECT_THAT(imported.output, HasSubstr("3 database images, 2 query images"));
  EXPECT_THAT(imported.output, HasSubstr("skipped 1 train and 0 test frames with invalid poses"));
  const auto verified = s.Verify("--json " + Quoted(s.dir.File("report.json")));
  EXPECT_EQ(verified.exit_code, 0) << verified.output;
  EXPECT_THAT(verified.output, HasSubstr("dataset 12scenes scene apt1/kitchen at "));
  EXPECT_THAT(verified.output, HasSubstr(": OK"));
  EXPECT_EQ(ReadJsonFile(s.dir.File("report.json"))["ok"], true);
}

TEST(MlData, MissingImageFailsWithTheItemAndAFixHint) {
  ImportedScene s;
  ASSERT_EQ(s.Import().exit_code, 0);
  fs::remove(s.out + "/images/query/frame-000001.color.jpg");
  const auto plain = s.Verify();
  EXPECT_EQ(plain.exit_code, 1) << plain.output;
  EXPECT_THAT(plain.output, HasSubstr("[wrong_count] images/query: 1 images matching '*.color.jpg', expected 2"));
  EXPECT_THAT(plain.output, HasSubstr("[missing] images/query/frame-000001.color.jpg: query 'query/frame-000001"));
  EXPECT_THAT(plain.output, Not(HasSubstr("fix:")));
  const auto hinted = s.Verify("--fix-hints");
  EXPECT_EQ(hinted.exit_code, 1);
  EXPECT_THAT(hinted.output, HasSubstr("fix: re-download the place's zip from http://graphics.stanford.edu"));
}

TEST(MlData, MissingIntrinsicsAndBadPoseFileFail) {
  ImportedScene s;
  ASSERT_EQ(s.Import().exit_code, 0);
  const std::string queries = testing::ReadTextFile(s.out + "/queries.txt");
  testing::WriteTextFile(s.out + "/queries.txt",
                         queries.substr(0, queries.find('\n') + 1) + "query/frame-000001.color.jpg\n");
  testing::WriteTextFile(s.out + "/queries_gt.txt", "query/frame-000000.color.jpg 1 0 0\n");
  const auto result = s.Verify();
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_THAT(result.output,
              HasSubstr("[missing_intrinsics] queries.txt:2: query 'query/frame-000001.color.jpg' has no intrinsics"));
  EXPECT_THAT(result.output, HasSubstr("[bad_format] queries_gt.txt:1"));
}

TEST(MlData, DanglingPairAndCorruptModelFail) {
  ImportedScene s;
  ASSERT_EQ(s.Import().exit_code, 0);
  fs::create_directories(s.out + "/pairs");
  testing::WriteTextFile(s.out + "/pairs/top.txt", "query/frame-000000.color.jpg db/frame-000099.color.jpg\n");
  testing::WriteTextFile(s.out + "/sparse/cameras.bin", "");
  const auto result = s.Verify();
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_THAT(result.output, HasSubstr("[bad_format] sparse/cameras.bin"));
  EXPECT_THAT(result.output, HasSubstr("[dangling_pair] pairs/top.txt:1: pair names 'db/frame-000099.color.jpg'"));
}

TEST(MlData, ImportRefusesNonEmptyOutputAndUsageErrors) {
  ImportedScene s;
  ASSERT_EQ(s.Import().exit_code, 0);
  const auto again = s.Import();
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_THAT(again.output, HasSubstr("ml-data: error: "));
  EXPECT_THAT(again.output, HasSubstr("pass --force"));
  EXPECT_EQ(MlData("import 12scenes --source " + Quoted(s.source.root.string()) +
                   " --scene apt1/kitchen --force --out " + Quoted(s.out))
                .exit_code,
            0);
  // Usage errors: CLI11's message and a non-zero status other than the
  // "problems found" status 1.
  for (const std::string args : {"", "import sevenscenes --source a --out b", "verify --root x"}) {
    const auto usage = MlData(args);
    EXPECT_NE(usage.exit_code, 0) << args;
    EXPECT_NE(usage.exit_code, 1) << args;
    EXPECT_THAT(usage.output, HasSubstr("--help")) << args << ": " << usage.output;
  }
  const auto bad_manifest =
      MlData("verify --manifest " + Quoted(s.source.scene_dir.string() + "/info.txt") + " --root " + Quoted(s.out));
  EXPECT_EQ(bad_manifest.exit_code, 1);
  EXPECT_THAT(bad_manifest.output, HasSubstr("info.txt"));
}

TEST(MlData, ImportAachenAndColmapThroughTheTool) {
  ScratchDir dir;
  const testing::AachenSource aachen(dir.path() / "aachen_v1.1");
  const auto a = MlData("import aachen --source " + Quoted(aachen.root.string()) + " --out " + Quoted(dir.File("a")));
  ASSERT_EQ(a.exit_code, 0) << a.output;
  EXPECT_THAT(a.output, HasSubstr("3 database images, 3 query images"));
  // The real manifest: the tiny copy has the wrong counts, and says so.
  const auto v = MlData("verify --quick --manifest " +
                        Quoted(std::string(MESHLOC_SOURCE_DIR) + "/data_manifests/aachen_v1.1.json") + " --root " +
                        Quoted(dir.File("a")));
  EXPECT_EQ(v.exit_code, 1);
  EXPECT_THAT(v.output, HasSubstr("[wrong_count] images/db: 3 images matching '*.jpg', expected 6697"));

  const testing::ColmapWorkspace workspace(dir.path() / "ws");
  const auto c = MlData("import colmap --model_format text --source " + Quoted(workspace.root.string()) + " --out " +
                        Quoted(dir.File("c")));
  ASSERT_EQ(c.exit_code, 0) << c.output;
  EXPECT_TRUE(fs::exists(dir.File("c/sparse/images.txt")));
  const auto cv =
      MlData("verify --manifest " + Quoted(std::string(MESHLOC_SOURCE_DIR) + "/data_manifests/colmap_workspace.json") +
             " --root " + Quoted(dir.File("c")));
  EXPECT_EQ(cv.exit_code, 0) << cv.output;
}

}  // namespace
}  // namespace meshloc
