#include "libmesh/dataset_manifest.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "libmesh/json_io.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using ::testing::ElementsAre;
using testing::ErrorOf;
using ::testing::HasSubstr;

std::string ManifestPath(const std::string& name) {
  return std::string(MESHLOC_SOURCE_DIR) + "/data_manifests/" + name + ".json";
}

int64_t Equals(const DatasetManifest& m, const std::string& id) {
  const DatasetItem* item = m.FindItem(id);
  EXPECT_NE(item, nullptr) << id;
  return item && item->count.equals ? *item->count.equals : -1;
}

TEST(DatasetManifest, EveryShippedManifestParsesAndIsNamedAfterItsFile) {
  int n = 0;
  for (const auto& entry : std::filesystem::directory_iterator(std::string(MESHLOC_SOURCE_DIR) + "/data_manifests")) {
    if (entry.path().extension() != ".json" || entry.path().stem() == "schema") continue;
    const DatasetManifest m = ReadDatasetManifest(entry.path().string());
    EXPECT_EQ(m.name, entry.path().stem().string());
    EXPECT_FALSE(m.items.empty()) << m.name;
    EXPECT_FALSE(m.thresholds.empty()) << m.name;
    // Every required item says how to get it.
    for (const DatasetItem& item : m.items) EXPECT_FALSE(item.fix_hint.empty()) << m.name << " " << item.id;
    ++n;
  }
  EXPECT_EQ(n, 4);  // aachen_v1.1, 12scenes, colmap_workspace, synthetic
}

TEST(DatasetManifest, AachenCountsThresholdsAndPaperSettings) {
  const DatasetManifest m = ReadDatasetManifest(ManifestPath("aachen_v1.1"));
  EXPECT_EQ(Equals(m, "db_images"), 6697);
  EXPECT_EQ(Equals(m, "sparse"), 6697);
  EXPECT_EQ(Equals(m, "query_day_images"), 824);
  EXPECT_EQ(Equals(m, "query_night_images"), 191);
  // The query list holds the day and the night queries.
  EXPECT_EQ(Equals(m, "queries"), Equals(m, "query_day_images") + Equals(m, "query_night_images"));
  EXPECT_THAT(m.FindItem("queries")->covers, ElementsAre("query_day_images", "query_night_images"));
  ASSERT_EQ(m.thresholds.size(), 3u);
  EXPECT_EQ(m.thresholds[0].position_m, 0.25);
  EXPECT_EQ(m.thresholds[0].rotation_deg, 2.0);
  EXPECT_EQ(m.thresholds[1].position_m, 0.5);
  EXPECT_EQ(m.thresholds[1].rotation_deg, 5.0);
  EXPECT_EQ(m.thresholds[2].position_m, 5.0);
  EXPECT_EQ(m.thresholds[2].rotation_deg, 10.0);
  ASSERT_TRUE(m.paper_settings.has_value());
  EXPECT_EQ(m.paper_settings->retrieval_top_k, 50);
  EXPECT_EQ(m.paper_settings->pa_d_vol_m, 1.0);
  EXPECT_EQ(m.paper_settings->pa_d_step_m, 0.25);
  EXPECT_EQ(m.paper_settings->ransac_threshold_px.at("superglue"), 6.0);
  EXPECT_EQ(m.paper_settings->ransac_min_iterations, 10000);
  EXPECT_EQ(m.paper_settings->ransac_max_iterations, 100000);
  // The query ground truth is withheld by the benchmark: optional.
  EXPECT_FALSE(m.FindItem("queries_gt")->required);
  EXPECT_TRUE(m.checksums.empty());  // none published that we know of; never invented
}

TEST(DatasetManifest, TwelveScenesHasEveryScenePublishedCountsAndPaperSettings) {
  const DatasetManifest m = ReadDatasetManifest(ManifestPath("12scenes"));
  std::vector<std::string> names;
  for (const DatasetScene& s : m.scenes) names.push_back(s.name);
  EXPECT_THAT(names,
              ElementsAre("apt1/kitchen",
                          "apt1/living",
                          "apt2/bed",
                          "apt2/kitchen",
                          "apt2/living",
                          "apt2/luke",
                          "office1/gates362",
                          "office1/gates381",
                          "office1/lounge",
                          "office1/manolis",
                          "office2/5a",
                          "office2/5b"));
  int64_t total_test = 0;
  for (const DatasetScene& s : m.scenes) {
    total_test += s.counts.at("test_frames");
    // Where the scene's frame total is known, train + test add up to it.
    if (s.counts.contains("frames_total")) {
      EXPECT_EQ(s.counts.at("train_frames") + s.counts.at("test_frames"), s.counts.at("frames_total")) << s.name;
    } else {
      EXPECT_THAT(s.unverified_counts, ElementsAre("train_frames")) << s.name;
    }
  }
  EXPECT_EQ(m.FindScene("apt1/kitchen")->counts.at("test_frames"), 357);
  EXPECT_EQ(m.FindScene("apt1/kitchen")->counts.at("train_frames"), 744);
  EXPECT_EQ(m.FindScene("office1/gates381")->counts.at("test_frames"), 1053);
  EXPECT_EQ(total_test, 5792);  // the sum of the 12 per-scene test counts
  ASSERT_EQ(m.thresholds.size(), 3u);
  EXPECT_EQ(m.thresholds[0].position_m, 0.05);
  EXPECT_EQ(m.thresholds[0].rotation_deg, 5.0);
  ASSERT_TRUE(m.paper_settings.has_value());
  EXPECT_EQ(m.paper_settings->retrieval_top_k, 20);
  EXPECT_EQ(m.paper_settings->pa_d_vol_m, 0.25);
  EXPECT_EQ(m.paper_settings->pa_d_step_m, 0.05);
  EXPECT_EQ(m.paper_settings->ransac_threshold_px.at("superglue"), 6.0);
  // Database counts subtract the frames skipped for INF poses.
  const DatasetItem* db = m.FindItem("db_images");
  EXPECT_EQ(db->count.scene_count, "train_frames");
  ASSERT_TRUE(db->count.minus_json.has_value());
  EXPECT_EQ(db->count.minus_json->pointer, "/skipped_invalid_pose/train");
}

TEST(DatasetManifest, SyntheticCountsComeFromDatasetJson) {
  const DatasetManifest m = ReadDatasetManifest(ManifestPath("synthetic"));
  for (const char* id : {"db_images", "query_images", "sparse", "queries", "queries_gt"}) {
    const DatasetItem* item = m.FindItem(id);
    ASSERT_NE(item, nullptr) << id;
    ASSERT_TRUE(item->count.from_json.has_value()) << id;
    EXPECT_EQ(item->count.from_json->file, "dataset.json");
  }
  EXPECT_EQ(m.FindItem("pairs")->path, "pairs");
  EXPECT_EQ(m.FindItem("pairs")->pattern, "gt_top*.txt");  // K depends on the preset
  EXPECT_EQ(m.FindItem("gt_mesh")->path, "gt/scene.ply");
}

Json MinimalManifest() {
  return Json::parse(R"({
    "schema_version": 1, "name": "tiny",
    "items": [{"id": "db", "kind": "images", "path": "images/db", "pattern": "*.jpg", "count": {"equals": 2}}]
  })");
}

TEST(DatasetManifest, MinimalManifestDefaults) {
  const DatasetManifest m = ParseDatasetManifest(MinimalManifest(), "tiny.json");
  ASSERT_EQ(m.items.size(), 1u);
  EXPECT_EQ(m.items[0].kind, DatasetItemKind::kImages);
  EXPECT_TRUE(m.items[0].required);
  EXPECT_EQ(*m.items[0].count.equals, 2);
  EXPECT_FALSE(m.paper_settings.has_value());
}

// Each malformed manifest names the file and the JSON pointer of the field.
TEST(DatasetManifest, ErrorsNameTheFileAndTheJsonPointer) {
  struct Case {
    const char* what;
    std::function<void(Json&)> edit;
    const char* pointer;
    const char* message;
  };
  const std::vector<Case> cases = {
      {"unknown key", [](Json& j) { j["items"][0]["colour"] = 1; }, "/items/0/colour", "unknown field"},
      {"wrong type", [](Json& j) { j["items"][0]["required"] = "yes"; }, "/items/0/required", "true or false"},
      {"bad kind", [](Json& j) { j["items"][0]["kind"] = "photos"; }, "/items/0/kind", "unknown item kind"},
      {"two count sources",
       [](Json& j) { j["items"][0]["count"]["scene_count"] = "x"; },
       "/items/0/count",
       "exactly one"},
      {"negative count", [](Json& j) { j["items"][0]["count"]["equals"] = -1; }, "/items/0/count/equals", "negative"},
      {"bad camera model",
       [](Json& j) {
         j["items"][0]["camera_models"] = {"PINHOLE", "FISHEYE"};
       },
       "/items/0/camera_models/1",
       "FISHEYE"},
      {"escaping path", [](Json& j) { j["items"][0]["path"] = "../x"; }, "/items/0/path", "inside the dataset root"},
      {"duplicate id", [](Json& j) { j["items"].push_back(j["items"][0]); }, "/items/1/id", "used twice"},
      {"missing id", [](Json& j) { j["items"][0].erase("id"); }, "/items/0/id", "missing required field"},
      {"undefined scene count",
       [](Json& j) {
         j["items"][0]["count"] = {{"scene_count", "train_frames"}};
         j["scenes"] = {{{"name", "a"}, {"counts", {{"test_frames", 3}}}}};
       },
       "/scenes/0/counts",
       "no count 'train_frames'"},
      {"covers a non-images item",
       [](Json& j) {
         j["items"].push_back({{"id", "q"}, {"kind", "query_list"}, {"path", "queries.txt"}, {"covers", {"nope"}}});
       },
       "/items/1/covers/0",
       "no item with id 'nope'"},
      {"bad pointer",
       [](Json& j) {
         j["items"][0]["count"] = {{"from_json", {{"file", "dataset.json"}, {"pointer", "counts"}}}};
       },
       "/items/0/count/from_json/pointer",
       "JSON pointer"},
      {"bad threshold",
       [](Json& j) {
         j["evaluation"] = {{"thresholds", {{{"position_m", 0.25}}}}};
       },
       "/evaluation/thresholds/0",
       "position_m and rotation_deg"},
      {"bad checksum",
       [](Json& j) {
         j["checksums"] = {{{"file", "a.zip"}, {"algorithm", "md5"}, {"value", "XYZ"}, {"source", "s"}}};
       },
       "/checksums/0/value",
       "hex"},
      {"schema version", [](Json& j) { j["schema_version"] = 2; }, "/schema_version", "unsupported"},
  };
  for (const Case& c : cases) {
    Json json = MinimalManifest();
    c.edit(json);
    const std::string message = ErrorOf([&] { ParseDatasetManifest(json, "/data/tiny.json"); });
    EXPECT_THAT(message, HasSubstr("/data/tiny.json")) << c.what;
    EXPECT_THAT(message, HasSubstr(c.pointer)) << c.what << ": " << message;
    EXPECT_THAT(message, HasSubstr(c.message)) << c.what << ": " << message;
  }
}

TEST(DatasetManifest, DollarKeysAreCommentsAndBadJsonNamesTheFile) {
  Json json = MinimalManifest();
  json["$comment"] = "free text";
  json["items"][0]["$comment"] = "free text";
  EXPECT_NO_THROW(ParseDatasetManifest(json, "tiny.json"));

  testing::ScratchDir dir;
  testing::WriteTextFile(dir.File("bad.json"), "{\"schema_version\": 1,");
  EXPECT_THAT(ErrorOf([&] { ReadDatasetManifest(dir.File("bad.json")); }), HasSubstr("bad.json"));
}

TEST(DatasetManifest, KindNamesRoundTrip) {
  for (DatasetItemKind kind : {DatasetItemKind::kFile,
                               DatasetItemKind::kFolder,
                               DatasetItemKind::kImages,
                               DatasetItemKind::kColmapModel,
                               DatasetItemKind::kQueryList,
                               DatasetItemKind::kPoses,
                               DatasetItemKind::kPairs,
                               DatasetItemKind::kPointCloud,
                               DatasetItemKind::kVisibility,
                               DatasetItemKind::kMesh,
                               DatasetItemKind::kJson}) {
    EXPECT_EQ(DatasetItemKindFromString(DatasetItemKindToString(kind)), kind);
  }
  EXPECT_THAT(ErrorOf([] { DatasetItemKindFromString("nope"); }), HasSubstr("colmap_model"));
}

}  // namespace
}  // namespace meshloc::mesh
