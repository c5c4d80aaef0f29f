#include "libsynth/synth_dataset.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "libmesh/colmap_model.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/image_io.h"
#include "libmesh/json_io.h"
#include "libmesh/mesh_io.h"
#include "librender/render.h"
#include "librender/scene.h"
#include "libsynth/camera_placement.h"
#include "tests/libsynth/synth_test_world.h"
#include "tests/support/test_support.h"

namespace meshloc::synth {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::ScratchDir;

std::map<std::string, std::string> ReadTree(const fs::path& root) {
  std::map<std::string, std::string> files;
  for (const auto& entry : fs::recursive_directory_iterator(root)) {
    if (entry.is_regular_file()) {
      files[fs::relative(entry.path(), root).string()] = testing::ReadTextFile(entry.path().string());
    }
  }
  return files;
}

// One courtyard dataset shared by the tests that only read it.
class CourtyardDataset : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new ScratchDir();
    courtyard_ = new test_world::Courtyard();
    report_ = new SynthDatasetReport(
        GenerateSynthDataset(courtyard_->World(), test_world::SmallOptions(), (dir_->path() / "ds").string()));
  }
  static void TearDownTestSuite() {
    delete report_;
    delete courtyard_;
    delete dir_;
  }
  static fs::path Root() { return dir_->path() / "ds"; }

  static ScratchDir* dir_;
  static test_world::Courtyard* courtyard_;
  static SynthDatasetReport* report_;
};
ScratchDir* CourtyardDataset::dir_ = nullptr;
test_world::Courtyard* CourtyardDataset::courtyard_ = nullptr;
SynthDatasetReport* CourtyardDataset::report_ = nullptr;

TEST_F(CourtyardDataset, WritesTheCanonicalLayout) {
  const fs::path root = Root();
  const mesh::ColmapModel model = mesh::ReadColmapModel((root / "sparse").string());
  ASSERT_EQ(model.images.size(), 10u);
  for (const auto& [id, image] : model.images) {
    EXPECT_EQ(model.cameras.at(image.camera_id).model, CameraModelId::kPinhole);
    int w, h, c;
    mesh::ReadImageSize((root / "images" / image.name).string(), &w, &h, &c);
    EXPECT_EQ(w, 320);
    EXPECT_EQ(h, 240);
  }
  const auto queries = mesh::ReadQueryList((root / "queries.txt").string());
  const auto gt = mesh::ReadPoses((root / "queries_gt.txt").string());
  ASSERT_EQ(queries.size(), 4u);
  ASSERT_EQ(gt.size(), 4u);
  int night = 0;
  for (size_t i = 0; i < queries.size(); ++i) {
    EXPECT_EQ(queries[i].name, gt[i].name);
    EXPECT_EQ(queries[i].camera.model, CameraModelId::kSimpleRadial);
    night += queries[i].name.starts_with("query/night/");
    int w, h, c;
    mesh::ReadImageSize((root / "images" / queries[i].name).string(), &w, &h, &c);
    EXPECT_EQ(uint64_t(w), queries[i].camera.width);
    EXPECT_EQ(uint64_t(h), queries[i].camera.height);
  }
  EXPECT_EQ(night, 2);
  std::set<std::string> db_names;
  for (const auto& [id, image] : model.images) db_names.insert(image.name);
  for (const char* file : {"pairs/gt_top5.txt", "pairs/gt_top10.txt"}) {
    const auto pairs = mesh::ReadPairs((root / file).string());
    std::map<std::string, int> per_query;
    for (const auto& [q, d] : pairs) {
      EXPECT_TRUE(db_names.count(d)) << d;
      ++per_query[q];
    }
    // Every query overlaps the database (placement requires it).
    EXPECT_EQ(per_query.size(), 4u) << file;
  }
  const mesh::PointCloud cloud = mesh::ReadPointCloud((root / "dense/fused.ply").string());
  mesh::PointCloud with_vis = cloud;
  mesh::ReadVisibility((root / "dense/fused.ply.vis").string(), int64_t(cloud.NumPoints()), &with_vis);
  EXPECT_EQ(cloud.NumPoints(), report_->cloud_points);
  EXPECT_GT(cloud.NumPoints(), 1000u);
  EXPECT_TRUE(cloud.HasNormals());
  EXPECT_TRUE(cloud.HasColors());
  for (uint32_t v : with_vis.visible_images) ASSERT_LT(v, 10u);
  const Json dataset = ReadJsonFile((root / "dataset.json").string());
  EXPECT_EQ(dataset["units"], "metres");
  EXPECT_EQ(dataset["counts"]["db_images"], 10);
  EXPECT_EQ(dataset["counts"]["query_night"], 2);
  EXPECT_TRUE(dataset["timings"].contains("db_photos"));
  // No staging folder left beside the dataset.
  for (const auto& entry : fs::directory_iterator(dir_->path())) EXPECT_EQ(entry.path().filename(), "ds");
}

// Ground truth is consistent: a pixel of database view A lifted with A's
// rendered depth projects, through the written model, to where view B's
// rendered depth says the surface is (when B sees it).
TEST_F(CourtyardDataset, GroundTruthProjectionsLandWhereTheDepthMapsSay) {
  const mesh::ColmapModel model = mesh::ReadColmapModel((Root() / "sparse").string());
  const render::Scene scene(courtyard_->mesh);
  const render::Renderer renderer(scene);
  std::vector<std::pair<Camera, Rigid3>> views;
  std::vector<std::vector<float>> depths;
  for (const auto& [id, image] : model.images) {
    const Camera& camera = model.cameras.at(image.camera_id);
    views.emplace_back(camera, image.cam_from_world);
    depths.push_back(renderer.Render(camera, image.cam_from_world, {render::RenderStyle::kDepth}, {}).depth);
  }
  // Queries too: distorted cameras, as written in queries.txt / queries_gt.txt.
  const auto queries = mesh::ReadQueryList((Root() / "queries.txt").string());
  const auto gt = mesh::ReadPoses((Root() / "queries_gt.txt").string());
  for (size_t q = 0; q < queries.size(); ++q) {
    views.emplace_back(queries[q].camera, gt[q].cam_from_world);
    depths.push_back(renderer.Render(queries[q].camera, gt[q].cam_from_world, {render::RenderStyle::kDepth}, {}).depth);
  }
  size_t checked = 0;
  for (size_t a = 0; a < views.size(); ++a) {
    const auto& [cam_a, pose_a] = views[a];
    for (uint64_t y = 5; y < cam_a.height; y += 23) {
      for (uint64_t x = 5; x < cam_a.width; x += 23) {
        const float z = depths[a][y * cam_a.width + x];
        if (z <= 0) continue;
        const Eigen::Vector2d n = *cam_a.CamFromImg({x + 0.5, y + 0.5});
        const Eigen::Vector3d world = pose_a.Inverse() * (double(z) * Eigen::Vector3d(n.x(), n.y(), 1));
        for (size_t b = 0; b < views.size(); ++b) {
          const auto& [cam_b, pose_b] = views[b];
          const Eigen::Vector3d in_b = pose_b * world;
          const auto pixel = cam_b.ProjectPoint(in_b);
          if (!pixel || pixel->x() < 1 || pixel->y() < 1 || pixel->x() >= cam_b.width - 1 ||
              pixel->y() >= cam_b.height - 1) {
            continue;
          }
          // The nearest pixel centre is up to 0.7 px away; compare with the
          // closest depth of the 3x3 neighbourhood to tolerate the depth's
          // gradient there (at most ~0.4 m a pixel on the far paving), and
          // count only points B sees (not behind another surface).
          const int px = int(pixel->x()), py = int(pixel->y());
          float best = 1e9f;
          for (int dy = -1; dy <= 1; ++dy) {
            for (int dx = -1; dx <= 1; ++dx) {
              best = std::min(best, std::abs(depths[b][size_t(py + dy) * cam_b.width + px + dx] - float(in_b.z())));
            }
          }
          if (best > 0.5f) continue;  // occluded in B
          EXPECT_LT(best, 0.02f * float(in_b.z()) + 0.02f) << "view " << a << " -> " << b;
          ++checked;
        }
      }
    }
  }
  EXPECT_GT(checked, 500u);
}

TEST_F(CourtyardDataset, QueriesAreNoDuplicatesOfDatabaseViews) {
  const mesh::ColmapModel model = mesh::ReadColmapModel((Root() / "sparse").string());
  const auto gt = mesh::ReadPoses((Root() / "queries_gt.txt").string());
  const CameraPlacementOptions options = test_world::SmallOptions().cameras;
  for (const auto& query : gt) {
    for (const auto& [id, image] : model.images) {
      const double distance = PositionError(query.cam_from_world, image.cam_from_world);
      EXPECT_GE(distance, options.query_min_distance_m) << query.name << " vs " << image.name;
      if (distance < options.query_near_distance_m) {
        const double angle_deg =
            std::acos(std::clamp(
                ViewingDirection(query.cam_from_world).dot(ViewingDirection(image.cam_from_world)), -1.0, 1.0)) *
            180.0 / M_PI;
        EXPECT_GE(angle_deg, options.query_min_angle_deg) << query.name << " vs " << image.name;
      }
    }
    // Human height.
    const Eigen::Vector3d c = CameraCenter(query.cam_from_world);
    EXPECT_GE(c.z(), options.eye_height_min_m);
    EXPECT_LE(c.z(), options.eye_height_max_m);
  }
}

TEST(IsDuplicateOfDatabase, AppliesDistanceAndAngle) {
  CameraPlacementOptions o;
  const std::vector<PlacedView> db{{"db/0.jpg", Camera(), LookAtYawPitchRoll({0, 0, 1.6}, 0, 0, 0)}};
  EXPECT_TRUE(IsDuplicateOfDatabase(LookAtYawPitchRoll({1, 0, 1.6}, 90, 0, 0), db, o));   // too close
  EXPECT_TRUE(IsDuplicateOfDatabase(LookAtYawPitchRoll({3, 0, 1.6}, 10, 0, 0), db, o));   // near, same direction
  EXPECT_FALSE(IsDuplicateOfDatabase(LookAtYawPitchRoll({3, 0, 1.6}, 40, 0, 0), db, o));  // near, turned away
  EXPECT_FALSE(IsDuplicateOfDatabase(LookAtYawPitchRoll({5, 0, 1.6}, 0, 0, 0), db, o));   // far
}

TEST(SynthDataset, ByteIdenticalForOneAndTwoThreads) {
  ScratchDir dir;
  const test_world::Courtyard courtyard;
  SynthDatasetOptions o = test_world::SmallOptions();
  o.cameras.num_db = 6;
  o.cameras.num_queries = 2;
  o.num_threads = 1;
  GenerateSynthDataset(courtyard.World(), o, dir.File("one"));
  o.num_threads = 2;
  GenerateSynthDataset(courtyard.World(), o, dir.File("two"));
  auto one = ReadTree(dir.path() / "one");
  auto two = ReadTree(dir.path() / "two");
  ASSERT_EQ(one.size(), two.size());
  // dataset.json differs in its wall times only.
  Json json_one = Json::parse(one.at("dataset.json")), json_two = Json::parse(two.at("dataset.json"));
  json_one.erase("timings");
  json_two.erase("timings");
  EXPECT_EQ(json_one, json_two);
  one.erase("dataset.json");
  two.erase("dataset.json");
  for (const auto& [name, bytes] : one) EXPECT_TRUE(two.at(name) == bytes) << name;
  EXPECT_GT(one.size(), 15u);
}

TEST(SynthDataset, FailureLeavesNothingBehind) {
  ScratchDir dir;
  const test_world::Courtyard courtyard;
  SynthDatasetOptions o = test_world::SmallOptions();
  // A walkability test that accepts nothing: database placement fails after
  // the staging folder exists.
  SynthWorld world = courtyard.World();
  world.area.is_walkable = [](float, float, float) { return false; };
  EXPECT_THAT(testing::ErrorOf([&] { GenerateSynthDataset(world, o, dir.File("ds")); }), HasSubstr("db view 0"));
  EXPECT_TRUE(fs::is_empty(dir.path()));
  // An output path below a regular file cannot be created.
  testing::WriteTextFile(dir.File("file"), "x");
  EXPECT_THAT(testing::ErrorOf([&] { GenerateSynthDataset(courtyard.World(), o, dir.File("file") + "/ds"); }),
              HasSubstr("file/ds"));
  // A folder with other content is not replaced.
  fs::create_directories(dir.path() / "busy");
  testing::WriteTextFile(dir.File("busy/keep.txt"), "mine");
  EXPECT_THAT(testing::ErrorOf([&] { GenerateSynthDataset(courtyard.World(), o, dir.File("busy")); }),
              HasSubstr("not replacing it"));
  EXPECT_EQ(testing::ReadTextFile(dir.File("busy/keep.txt")), "mine");
  std::set<std::string> left;
  for (const auto& entry : fs::directory_iterator(dir.path())) left.insert(entry.path().filename().string());
  EXPECT_EQ(left, (std::set<std::string>{"busy", "file"}));
}

TEST(SynthDataset, ReplacesAPreviousDataset) {
  ScratchDir dir;
  const test_world::Courtyard courtyard;
  SynthDatasetOptions o = test_world::SmallOptions();
  o.cameras.num_db = 4;
  o.cameras.num_queries = 1;
  GenerateSynthDataset(courtyard.World(), o, dir.File("ds"));
  testing::WriteTextFile(dir.File("ds/stale.txt"), "old");
  o.cameras.num_db = 5;
  GenerateSynthDataset(courtyard.World(), o, dir.File("ds"));
  EXPECT_FALSE(fs::exists(dir.File("ds/stale.txt")));
  EXPECT_EQ(mesh::ReadColmapModel(dir.File("ds/sparse")).images.size(), 5u);
}

TEST(SynthDatasetOptions, BadFieldsAreNamedWithTheirSection) {
  SynthDatasetOptions o = SynthDatasetOptions::Preset("tiny");
  o.cameras.num_db = 0;
  EXPECT_THAT(testing::ErrorOf([&] { o.Check(); }), HasSubstr("cameras.num_db"));
  o = SynthDatasetOptions::Preset("tiny");
  o.cloud.noise_sigma_m = -1;
  EXPECT_THAT(testing::ErrorOf([&] { o.Check(); }), HasSubstr("cloud.noise_sigma_m"));
  o = SynthDatasetOptions::Preset("tiny");
  o.jpeg_quality = 101;
  EXPECT_THAT(testing::ErrorOf([&] { o.Check(); }), HasSubstr("jpeg_quality"));
  EXPECT_THAT(testing::ErrorOf([] { SynthDatasetOptions::Preset("huge"); }), HasSubstr("huge"));
}

}  // namespace
}  // namespace meshloc::synth
