// ml-localize end to end on the synthetic room: features and matches written
// as hloc h5 files (feature_io.h), depth maps as the render cache writes them,
// then ml-localize -> ml-eval.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <hdf5.h>

#include <filesystem>
#include <string>
#include <tuple>
#include <vector>

#include "libloc/feature_io.h"
#include "libloc/localizer.h"
#include "libmesh/colmap_model.h"
#include "libmesh/depth_map_io.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/json_io.h"
#include "libmesh/mesh_io.h"
#include "librender/render.h"
#include "librender/render_cache.h"
#include "tests/libloc/synthetic_scene.h"
#include "tests/support/test_support.h"

namespace meshloc {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
using testing::RunCommand;
using testing::ScratchDir;

std::string Q(const std::string& path) {
  return "'" + path + "'";
}

// The "all" row of ml-eval's table.
std::string AllRow(const std::string& table) {
  const size_t start = table.find("\nall ");
  if (start == std::string::npos) return {};
  return table.substr(start + 1, table.find('\n', start + 1) - start - 1);
}

int CountOf(const std::string& text, const std::string& what) {
  int n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

class MlLocalizeTest : public ::testing::Test {
 protected:
  void SetUp() override {
    room_ = loc::testing::MakeRoom();
    scene_ = std::make_unique<render::Scene>(room_);
    loc::testing::SyntheticSceneOptions so;
    so.num_queries = 3;
    so.db_feature_max_side = 400;
    s_ = loc::testing::MakeSyntheticScene(so, *scene_);
    std::filesystem::create_directories(dir_.path() / "sparse");
    mesh::WriteColmapModel(s_.Model(), dir_.File("sparse"), mesh::ColmapModelFormat::kText);
    mesh::WriteQueryList(s_.QueryList(), dir_.File("queries.txt"));
    mesh::WritePoses(s_.GroundTruth(), dir_.File("queries_gt.txt"));
    mesh::WritePairs(s_.pairs, dir_.File("pairs.txt"));
    std::vector<std::pair<std::string, loc::ImageFeatures>> q, d;
    for (const auto& v : s_.queries) q.emplace_back(v.name, v.features);
    for (const auto& v : s_.db) d.emplace_back(v.name, v.features);
    loc::WriteFeatureFile(q, dir_.File("q.h5"));
    loc::WriteFeatureFile(d, dir_.File("db.h5"));
    std::vector<std::tuple<std::string, std::string, loc::PairMatches>> m;
    for (const auto& [key, matches] : s_.matches) m.emplace_back(key.first, key.second, matches);
    loc::WriteMatchFile(m, dir_.File("matches.h5"));
    mesh::WriteMesh(room_, dir_.File("room.ply"));
    render::Renderer renderer(*scene_);
    render::RenderOptions ro;
    ro.max_side = 320;
    for (const auto& v : s_.db) {
      const auto out = renderer.Render(v.camera, v.cam_from_world, {render::RenderStyle::kDepth}, ro);
      const std::filesystem::path path =
          dir_.path() / "depth" / render::ProductPath(v.name, render::RenderStyle::kDepth);
      std::filesystem::create_directories(path.parent_path());
      mesh::WriteDepthMap(render::ToDepthMap(out, "room", "{}"), path.string());
    }
  }

  // The common inputs; `extra` selects lifting, strategy and options.
  std::string Command(const std::string& extra, const std::string& output) const {
    return testing::ToolPath("ml-localize") + " --quiet --queries " + Q(dir_.File("queries.txt")) + " --pairs " +
           Q(pairs_.empty() ? dir_.File("pairs.txt") : pairs_) + " --query_features " +
           Q(query_features_.empty() ? dir_.File("q.h5") : query_features_) + " --db_features " +
           Q(db_features_.empty() ? dir_.File("db.h5") : db_features_) + " --matches " + Q(dir_.File("matches.h5")) +
           " --model " + Q(dir_.File("sparse")) + " --max_error_px 4 --min_iterations 500 --top_k 5 " + extra +
           " --output " + Q(output) + " 2>&1";
  }
  std::string Depth() const { return "--lifting depth --depth_dir " + Q(dir_.File("depth")); }

  testing::CommandResult Eval(const std::string& results) const {
    return RunCommand(testing::ToolPath("ml-eval") + " --results " + Q(results) + " --ground_truth " +
                      Q(dir_.File("queries_gt.txt")) + " --thresholds aachen 2>&1");
  }

  mesh::Mesh room_;
  std::unique_ptr<render::Scene> scene_;
  loc::testing::SyntheticScene s_;
  ScratchDir dir_;
  // Replacements for the default inputs (empty: the good files).
  std::string pairs_, query_features_, db_features_;
};

TEST_F(MlLocalizeTest, EveryLiftingAndStrategyLocalizesAllQueries) {
  const std::vector<std::string> variants = {
      Depth() + " --strategy I",
      Depth() + " --strategy M --covisibility --position_averaging --pa_half_extent 0.25 --pa_step 0.05",
      Depth() + " --strategy T --covisibility --threads 2",
      "--lifting raycast --mesh " + Q(dir_.File("room.ply")) + " --strategy I --position_averaging",
  };
  for (size_t i = 0; i < variants.size(); ++i) {
    SCOPED_TRACE(variants[i]);
    const std::string out = dir_.File("results/r" + std::to_string(i) + ".txt");
    std::filesystem::create_directories(dir_.path() / "results");
    const testing::CommandResult r = RunCommand(Command(variants[i], out));
    ASSERT_EQ(r.exit_code, 0) << r.output;
    EXPECT_EQ(mesh::ReadPoses(out).size(), 3u);
    EXPECT_TRUE(std::filesystem::exists(dir_.File("results/r" + std::to_string(i) + ".txt.options.json")));
    const Json log = ReadJsonFile(dir_.File("results/r" + std::to_string(i) + ".log.json"));
    EXPECT_EQ(log["summary"]["num_localized"], 3);
    EXPECT_EQ(log["queries"].size(), 3u);
    // All three within (0.25 m, 2 deg): 100 % in every column.
    const testing::CommandResult e = Eval(out);
    ASSERT_EQ(e.exit_code, 0) << e.output;
    EXPECT_EQ(CountOf(AllRow(e.output), "100.0%"), 3) << e.output;
  }
}

TEST_F(MlLocalizeTest, FileLevelProblemsAreErrorsAndLeaveNoOutput) {
  const std::string out = dir_.File("bad.txt");
  // A pair naming a database image that is not in the model.
  testing::WriteTextFile(dir_.File("pairs_bad_db.txt"), s_.queries[0].name + " db/nowhere.jpg\n");
  pairs_ = dir_.File("pairs_bad_db.txt");
  testing::CommandResult r = RunCommand(Command(Depth(), out));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.output,
              AllOf(HasSubstr("pairs_bad_db.txt: pair 0"), HasSubstr("'db/nowhere.jpg' is not in the database model")));
  // A pair naming a query that is not in the query list.
  testing::WriteTextFile(dir_.File("pairs_bad_q.txt"), "query/nobody.jpg " + s_.db[0].name + "\n");
  pairs_ = dir_.File("pairs_bad_q.txt");
  r = RunCommand(Command(Depth(), out));
  pairs_.clear();
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.output, HasSubstr("query 'query/nobody.jpg' is not in the query list"));
  // Lifting depth without --depth_dir.
  r = RunCommand(Command("--lifting depth", out));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.output, HasSubstr("--depth_dir"));
  // An unknown strategy.
  r = RunCommand(Command(Depth() + " --strategy X", out));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.output, HasSubstr("unknown match strategy 'X'"));
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_FALSE(std::filesystem::exists(dir_.File("bad.log.json")));
}

// Writes an h5 with one image whose keypoints hold a NaN (feature_io's
// writer refuses them, so through the HDF5 C API).
void WriteNanFeatures(const std::string& path, const std::string& name) {
  const hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  const hid_t lcpl = H5Pcreate(H5P_LINK_CREATE);
  H5Pset_create_intermediate_group(lcpl, 1);
  const hsize_t dims[2] = {3, 2};
  const hid_t space = H5Screate_simple(2, dims, nullptr);
  const hid_t set =
      H5Dcreate2(file, (name + "/keypoints").c_str(), H5T_IEEE_F32LE, space, lcpl, H5P_DEFAULT, H5P_DEFAULT);
  const float xy[6] = {1, 2, std::nanf(""), 4, 5, 6};
  H5Dwrite(set, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, xy);
  H5Dclose(set);
  H5Sclose(space);
  H5Pclose(lcpl);
  H5Fclose(file);
}

TEST_F(MlLocalizeTest, PerQueryProblemsAreLoggedCountedAndNamed) {
  // db.h5 without the first database image: every query retrieving it fails
  // with an error naming the file and the image.
  std::vector<std::pair<std::string, loc::ImageFeatures>> d;
  for (size_t i = 1; i < s_.db.size(); ++i) d.emplace_back(s_.db[i].name, s_.db[i].features);
  loc::WriteFeatureFile(d, dir_.File("db_missing.h5"));
  const std::string out = dir_.File("partial.txt");
  db_features_ = dir_.File("db_missing.h5");
  testing::CommandResult r = RunCommand(Command(Depth(), out));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, AllOf(HasSubstr("db_missing.h5"), HasSubstr(s_.db[0].name)));
  Json log = ReadJsonFile(dir_.File("partial.log.json"));
  EXPECT_EQ(log["summary"]["num_input_errors"], 3);
  EXPECT_EQ(log["summary"]["num_localized"], 0);
  EXPECT_THAT(log["queries"][0]["failure_reason"].get<std::string>(), HasSubstr("db_missing.h5"));
  EXPECT_TRUE(mesh::ReadPoses(out).empty());
  // With --fail_on_input_error the same is an error and nothing is written.
  const std::string strict = dir_.File("strict.txt");
  r = RunCommand(Command(Depth() + " --fail_on_input_error", strict));
  db_features_.clear();
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.output, AllOf(HasSubstr("query '" + s_.queries[0].name + "'"), HasSubstr("db_missing.h5")));
  EXPECT_FALSE(std::filesystem::exists(strict));

  // A depth map whose size does not match its camera (square, camera 4:3).
  const std::string depth_path =
      (dir_.path() / "depth" / render::ProductPath(s_.db[1].name, render::RenderStyle::kDepth)).string();
  mesh::DepthMap square = mesh::ReadDepthMap(depth_path);
  square.camera = Camera::Create(CameraModelId::kPinhole, 10, 10, {10, 10, 5, 5});
  square.z.assign(100, 1.0f);
  mesh::WriteDepthMap(square, depth_path);
  r = RunCommand(Command(Depth(), out));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, AllOf(HasSubstr(depth_path), HasSubstr("does not match the model camera 640x480")));
  log = ReadJsonFile(dir_.File("partial.log.json"));
  EXPECT_EQ(log["summary"]["num_input_errors"], 3);

  // NaN keypoints in the query features.
  WriteNanFeatures(dir_.File("q_nan.h5"), s_.queries[0].name);
  query_features_ = dir_.File("q_nan.h5");
  r = RunCommand(Command(Depth() + " --fail_on_input_error", strict));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.output, AllOf(HasSubstr("q_nan.h5"), HasSubstr(s_.queries[0].name), HasSubstr("non-finite")));
  EXPECT_FALSE(std::filesystem::exists(strict));
}

}  // namespace
}  // namespace meshloc
