#include "libmesh/dataset_verify.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "libmesh/dataset_manifest.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/json_io.h"
#include "tests/libmesh/dataset_fixtures.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

namespace fs = std::filesystem;
using testing::ErrorOf;
using ::testing::HasSubstr;
using testing::ScratchDir;

// Every item kind, with counts of all three sources.
Json ManifestJson() {
  return Json::parse(R"({
    "schema_version": 1, "name": "tiny",
    "items": [
      {"id": "db", "kind": "images", "path": "images/db", "pattern": "*.jpg", "count": {"equals": 3},
       "fix_hint": "copy the database images"},
      {"id": "query", "kind": "images", "path": "images/query", "pattern": "*.jpg",
       "count": {"from_json": {"file": "dataset.json", "pointer": "/counts/query_images"}}},
      {"id": "sparse", "kind": "colmap_model", "path": "sparse", "count": {"equals": 3}, "camera_models": ["PINHOLE"]},
      {"id": "queries", "kind": "query_list", "path": "queries.txt", "count": {"equals": 2},
       "camera_models": ["SIMPLE_RADIAL"], "covers": ["query"], "fix_hint": "write the query list"},
      {"id": "gt", "kind": "poses", "path": "queries_gt.txt", "count": {"equals": 2}},
      {"id": "pairs", "kind": "pairs", "path": "pairs", "pattern": "*.txt", "count": {"equals": 3}},
      {"id": "dense", "kind": "point_cloud", "path": "dense/fused.ply", "required_properties": ["nx", "ny", "nz"]},
      {"id": "vis", "kind": "visibility", "path": "dense/fused.ply.vis"},
      {"id": "mesh", "kind": "mesh", "path": "meshes/m.ply"},
      {"id": "optional", "kind": "file", "path": "notes.txt", "required": false, "fix_hint": "write notes"},
      {"id": "dataset_json", "kind": "json", "path": "dataset.json"}
    ]
  })");
}

DatasetManifest Manifest() {
  return ParseDatasetManifest(ManifestJson(), "tiny.json");
}

// A dataset that passes Manifest().
struct Canonical {
  ScratchDir dir;
  fs::path root = dir.path() / "data";
  Canonical() {
    const std::vector<std::string> db = {"db/a.jpg", "db/b.jpg", "db/c.jpg"};
    for (const std::string& name : db) testing::WriteJpeg(root / "images" / name);
    testing::WriteJpeg(root / "images/query/q1.jpg");
    testing::WriteJpeg(root / "images/query/q2.jpg");
    fs::create_directories(root / "sparse");
    WriteColmapModel(testing::FixtureModel(db), (root / "sparse").string(), ColmapModelFormat::kBinary);
    WriteQueryList({{"query/q1.jpg", testing::FixtureQueryCamera()}, {"query/q2.jpg", testing::FixtureQueryCamera()}},
                   File("queries.txt"));
    WritePoses({{"query/q1.jpg", testing::FixturePose(7)}, {"query/q2.jpg", testing::FixturePose(8)}},
               File("queries_gt.txt"));
    fs::create_directories(root / "pairs");
    WritePairs({{"query/q1.jpg", "db/a.jpg"}, {"query/q1.jpg", "db/b.jpg"}, {"query/q2.jpg", "db/c.jpg"}},
               File("pairs/top2.txt"));
    testing::WriteFusedPly(root / "dense/fused.ply", 5, true);
    testing::WriteMeshPly(root / "meshes/m.ply");
    WriteJsonFile({{"counts", {{"db_images", 3}, {"query_images", 2}}}}, File("dataset.json"));
  }
  std::string File(const std::string& relative) const { return (root / relative).string(); }
  DatasetVerifyReport Verify(const DatasetVerifyOptions& options = {}) const {
    return VerifyDataset(Manifest(), root.string(), options);
  }
};

std::string Describe(const DatasetVerifyReport& report) {
  return report.ToString(true);
}

// The report holds exactly these (kind, path) problems, in this order.
void ExpectProblems(const DatasetVerifyReport& report,
                    const std::vector<std::pair<DatasetProblemKind, std::string>>& expected) {
  ASSERT_EQ(report.problems.size(), expected.size()) << Describe(report);
  for (size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(report.problems[i].kind, expected[i].first) << i << "\n" << Describe(report);
    EXPECT_EQ(report.problems[i].path, expected[i].second) << i << "\n" << Describe(report);
  }
  EXPECT_FALSE(report.ok());
}

TEST(DatasetVerify, CompleteDatasetPasses) {
  Canonical c;
  const DatasetVerifyReport report = c.Verify();
  EXPECT_TRUE(report.ok()) << Describe(report);
  EXPECT_EQ(report.num_images_found, 5u);
  EXPECT_EQ(report.num_image_headers_read, 5u);
  ASSERT_EQ(report.items.size(), 11u);
  EXPECT_EQ(report.items[0].found, 3);
  EXPECT_EQ(report.items[0].expected, 3);
  EXPECT_EQ(report.items[1].expected, 2);  // from dataset.json
  EXPECT_EQ(report.items[6].found, 5);     // points
  EXPECT_FALSE(report.items[9].present);   // the optional file
  EXPECT_THAT(report.ToString(true), HasSubstr("OK"));
  EXPECT_THAT(report.ToString(true), HasSubstr("to get it: write notes"));
  EXPECT_EQ(report.ToJson()["ok"], true);
}

TEST(DatasetVerify, RemovedImageIsMissingAndMiscounted) {
  Canonical c;
  fs::remove(c.File("images/db/b.jpg"));
  ExpectProblems(c.Verify(),
                 {{DatasetProblemKind::kWrongCount, "images/db"},
                  {DatasetProblemKind::kMissing, "images/db/b.jpg"},
                  {DatasetProblemKind::kDanglingPair, "pairs/top2.txt:2"}});
  const DatasetVerifyReport report = c.Verify();
  EXPECT_THAT(report.problems[0].message, HasSubstr("2 images matching '*.jpg', expected 3"));
  EXPECT_EQ(report.problems[0].fix_hint, "copy the database images");
  EXPECT_THAT(report.problems[1].message, HasSubstr("image 2 of the model 'db/b.jpg' is not under images/"));
  EXPECT_THAT(report.ToString(true), HasSubstr("fix: copy the database images"));
  EXPECT_THAT(report.ToString(false), ::testing::Not(HasSubstr("fix:")));
}

TEST(DatasetVerify, QueryWithoutIntrinsics) {
  Canonical c;
  testing::WriteTextFile(c.File("queries.txt"),
                         "query/q1.jpg " + testing::FixtureQueryCamera().ToString() + "\nquery/q2.jpg\n");
  const DatasetVerifyReport report = c.Verify();
  // One problem: the covers check does not report the listed name again.
  ExpectProblems(report, {{DatasetProblemKind::kMissingIntrinsics, "queries.txt:2"}});
  EXPECT_THAT(report.problems[0].message, HasSubstr("query 'query/q2.jpg' has no intrinsics"));
}

TEST(DatasetVerify, QueryImageAbsentFromTheListHasNoIntrinsics) {
  Canonical c;
  testing::WriteJpeg(c.root / "images/query/q3.jpg");
  WriteJsonFile({{"counts", {{"db_images", 3}, {"query_images", 3}}}}, c.File("dataset.json"));
  ExpectProblems(c.Verify(), {{DatasetProblemKind::kMissingIntrinsics, "images/query/q3.jpg"}});
}

TEST(DatasetVerify, PairNamingAMissingImage) {
  Canonical c;
  testing::WriteTextFile(c.File("pairs/top2.txt"),
                         "# retrieval\nquery/q1.jpg db/a.jpg\nquery/q1.jpg db/zzz.jpg\nquery/q2.jpg db/c.jpg\n");
  const DatasetVerifyReport report = c.Verify();
  ExpectProblems(report, {{DatasetProblemKind::kDanglingPair, "pairs/top2.txt:3"}});
  EXPECT_THAT(report.problems[0].message, HasSubstr("'db/zzz.jpg'"));
}

TEST(DatasetVerify, CorruptColmapModel) {
  Canonical c;
  testing::WriteTextFile(c.File("sparse/images.bin"), "not a model");
  const DatasetVerifyReport report = c.Verify();
  ASSERT_EQ(report.problems.size(), 1u) << Describe(report);
  EXPECT_EQ(report.problems[0].kind, DatasetProblemKind::kBadFormat);
  EXPECT_THAT(report.problems[0].path, HasSubstr("sparse/images.bin"));
  EXPECT_EQ(report.problems[0].item_id, "sparse");
}

TEST(DatasetVerify, MissingModelFolderAndEmptyModelFolder) {
  Canonical c;
  fs::remove_all(c.File("sparse"));
  ExpectProblems(c.Verify(), {{DatasetProblemKind::kMissing, "sparse"}});
  fs::create_directories(c.File("sparse"));
  const DatasetVerifyReport report = c.Verify();
  ExpectProblems(report, {{DatasetProblemKind::kMissing, "sparse"}});
  EXPECT_THAT(report.problems[0].message, HasSubstr("no COLMAP model"));
}

TEST(DatasetVerify, WrongCountsFromEachSource) {
  Canonical c;
  Json json = ManifestJson();
  testing::SetCount(json, "queries", 5);
  const DatasetManifest manifest = ParseDatasetManifest(json, "tiny.json");
  WriteJsonFile({{"counts", {{"db_images", 3}, {"query_images", 4}}}}, c.File("dataset.json"));
  const DatasetVerifyReport report = VerifyDataset(manifest, c.root.string());
  ExpectProblems(report,
                 {{DatasetProblemKind::kWrongCount, "images/query"}, {DatasetProblemKind::kWrongCount, "queries.txt"}});
  EXPECT_THAT(report.problems[0].message, HasSubstr("2 images matching '*.jpg', expected 4"));
  EXPECT_THAT(report.problems[1].message, HasSubstr("2 queries, expected 5"));
}

TEST(DatasetVerify, CountFromAMissingOrIncompleteDatasetJson) {
  Canonical c;
  WriteJsonFile({{"counts", {{"db_images", 3}}}}, c.File("dataset.json"));
  DatasetVerifyReport report = c.Verify();
  ExpectProblems(report, {{DatasetProblemKind::kBadFormat, "dataset.json"}});
  EXPECT_THAT(report.problems[0].message, HasSubstr("/counts/query_images"));
  fs::remove(c.File("dataset.json"));
  report = c.Verify();
  ExpectProblems(report,
                 {{DatasetProblemKind::kMissing, "dataset.json"}, {DatasetProblemKind::kMissing, "dataset.json"}});
  EXPECT_EQ(report.problems[0].item_id, "query");
  EXPECT_EQ(report.problems[1].item_id, "dataset_json");
}

TEST(DatasetVerify, UnreadableImageAndDanglingSymlink) {
  Canonical c;
  testing::WriteTextFile(c.File("images/db/a.jpg"), "garbage, not a JPEG");
  fs::remove(c.File("images/db/c.jpg"));
  fs::create_symlink(c.dir.path() / "gone.jpg", c.File("images/db/c.jpg"));
  const DatasetVerifyReport report = c.Verify();
  ExpectProblems(report,
                 {{DatasetProblemKind::kMissing, "images/db/c.jpg"},
                  {DatasetProblemKind::kUnreadable, "images/db/a.jpg"},
                  {DatasetProblemKind::kMissing, "images/db/c.jpg"},
                  {DatasetProblemKind::kDanglingPair, "pairs/top2.txt:3"}});
  EXPECT_THAT(report.problems[0].message, HasSubstr("symlink whose target is gone"));
}

TEST(DatasetVerify, CameraModelsAndSizes) {
  Canonical c;
  // A query camera the manifest does not allow, and one whose size differs
  // from its image's.
  const Camera pinhole =
      Camera::Create(CameraModelId::kPinhole, testing::kFixtureWidth, testing::kFixtureHeight, {30, 30, 16, 12});
  const Camera wrong_size = Camera::Create(CameraModelId::kSimpleRadial, 64, 48, {28, 32, 24, 0.0});
  WriteQueryList({{"query/q1.jpg", pinhole}, {"query/q2.jpg", wrong_size}}, c.File("queries.txt"));
  const DatasetVerifyReport report = c.Verify();
  ExpectProblems(
      report,
      {{DatasetProblemKind::kBadCamera, "queries.txt:1"}, {DatasetProblemKind::kBadCamera, "images/query/q2.jpg"}});
  EXPECT_THAT(report.problems[0].message, HasSubstr("PINHOLE; allowed: SIMPLE_RADIAL"));
  EXPECT_THAT(report.problems[1].message, HasSubstr("image is 32x24 but queries.txt line 2 says 64x48"));
}

TEST(DatasetVerify, MalformedQueryLineAndDuplicate) {
  Canonical c;
  testing::WriteTextFile(c.File("queries.txt"),
                         "query/q1.jpg SIMPLE_RADIAL 32 24 28 16\nquery/q2.jpg " +
                             testing::FixtureQueryCamera().ToString() + "\nquery/q2.jpg " +
                             testing::FixtureQueryCamera().ToString() + "\n");
  const DatasetVerifyReport report = c.Verify();
  ExpectProblems(
      report, {{DatasetProblemKind::kBadFormat, "queries.txt:1"}, {DatasetProblemKind::kBadFormat, "queries.txt:3"}});
  EXPECT_THAT(report.problems[0].message, HasSubstr("query 'query/q1.jpg'"));
  EXPECT_THAT(report.problems[1].message, HasSubstr("listed twice (first on line 2)"));
}

TEST(DatasetVerify, BadPoseFile) {
  Canonical c;
  testing::WriteTextFile(c.File("queries_gt.txt"), "query/q1.jpg 1 0 0 0 0 0 0\nquery/q2.jpg 2 0 0 0 0 0 0\n");
  const DatasetVerifyReport report = c.Verify();
  ExpectProblems(report, {{DatasetProblemKind::kBadFormat, "queries_gt.txt:2"}});
  EXPECT_THAT(report.problems[0].message, HasSubstr("quaternion"));
}

TEST(DatasetVerify, PointCloudWithoutNormalsAndVisibilityMismatch) {
  Canonical c;
  PointCloud cloud;
  cloud.positions = {{0, 0, 0}, {1, 0, 0}};
  WritePlyPointCloud(cloud, c.File("dense/fused.ply"));
  const DatasetVerifyReport report = c.Verify();
  ExpectProblems(report,
                 {{DatasetProblemKind::kBadFormat, "dense/fused.ply"},
                  {DatasetProblemKind::kBadFormat, "dense/fused.ply"},
                  {DatasetProblemKind::kBadFormat, "dense/fused.ply"},
                  {DatasetProblemKind::kBadFormat, "dense/fused.ply.vis"}});
  EXPECT_THAT(report.problems[0].message, HasSubstr("'nx'"));
  EXPECT_THAT(report.problems[3].message, HasSubstr("holds 5 points but dense/fused.ply has 2"));
}

TEST(DatasetVerify, TruncatedVisibilityIsFoundUnlessQuick) {
  Canonical c;
  const std::string vis = testing::ReadTextFile(c.File("dense/fused.ply.vis"));
  testing::WriteTextFile(c.File("dense/fused.ply.vis"), vis.substr(0, vis.size() - 4));
  ExpectProblems(c.Verify(), {{DatasetProblemKind::kBadFormat, "dense/fused.ply.vis"}});
  DatasetVerifyOptions quick;
  quick.quick = true;
  EXPECT_TRUE(c.Verify(quick).ok());
}

TEST(DatasetVerify, MeshWithoutFacesAndMissingRoot) {
  Canonical c;
  testing::WriteFusedPly(c.root / "meshes/m.ply", 3, false);
  ExpectProblems(c.Verify(), {{DatasetProblemKind::kBadFormat, "meshes/m.ply"}});
  const DatasetVerifyReport report = VerifyDataset(Manifest(), c.File("nowhere"));
  ExpectProblems(report, {{DatasetProblemKind::kMissing, "."}});
}

TEST(DatasetVerify, QuickReadsASampleOfHeaders) {
  Canonical c;
  for (int i = 0; i < 20; ++i) testing::WriteJpeg(c.root / "images/extra" / (std::to_string(i) + ".jpg"));
  Json json = ManifestJson();
  json["items"].push_back({{"id", "extra"}, {"kind", "images"}, {"path", "images/extra"}, {"pattern", "*.jpg"}});
  const DatasetManifest manifest = ParseDatasetManifest(json, "tiny.json");
  DatasetVerifyOptions options;
  options.quick = true;
  options.quick_sample_images = 4;
  const DatasetVerifyReport report = VerifyDataset(manifest, c.root.string(), options);
  EXPECT_TRUE(report.ok()) << Describe(report);
  EXPECT_EQ(report.num_images_found, 25u);
  EXPECT_EQ(report.num_image_headers_read, 3u + 2u + 4u);  // db and query are below the sample size
}

TEST(DatasetVerify, OverlappingImageItemsCountAndReportEachFileOnce) {
  Canonical c;
  Json json = ManifestJson();
  json["items"].push_back({{"id", "all_queries"}, {"kind", "images"}, {"path", "images"}, {"pattern", "q*.jpg"}});
  const DatasetManifest manifest = ParseDatasetManifest(json, "tiny.json");
  testing::WriteTextFile(c.File("images/query/q1.jpg"), "not a JPEG");
  const DatasetVerifyReport report = VerifyDataset(manifest, c.root.string());
  ExpectProblems(report, {{DatasetProblemKind::kUnreadable, "images/query/q1.jpg"}});
  EXPECT_EQ(report.num_images_found, 5u);
  EXPECT_EQ(report.num_image_headers_read, 4u);
  EXPECT_EQ(report.items.back().found, 2);  // the overlapping item still counts its own files
}

TEST(DatasetVerify, ProblemsPerItemAreCapped) {
  Canonical c;
  fs::remove_all(c.File("images/db"));
  DatasetVerifyOptions options;
  options.max_problems_per_item = 1;
  const DatasetVerifyReport report = c.Verify(options);
  // db: missing folder; sparse: 3 missing images (1 listed); pairs: 3
  // dangling pairs (1 listed).
  EXPECT_EQ(report.problems.size(), 3u) << Describe(report);
  EXPECT_EQ(report.NumProblems(), 7u);
  EXPECT_THAT(report.ToString(false), HasSubstr("... and 2 more problems of item 'sparse'"));
}

TEST(DatasetVerify, ScenesResolveFromOptionsOrDatasetJson) {
  Canonical c;
  Json json = ManifestJson();
  json["items"][0]["count"] = {{"scene_count", "db"}};
  json["scenes"] = {{{"name", "small"}, {"counts", {{"db", 3}}}}, {{"name", "big"}, {"counts", {{"db", 300}}}}};
  const DatasetManifest manifest = ParseDatasetManifest(json, "scenes.json");
  EXPECT_THAT(ErrorOf([&] { VerifyDataset(manifest, c.root.string()); }), HasSubstr("pass the scene"));
  DatasetVerifyOptions options;
  options.scene = "small";
  EXPECT_TRUE(VerifyDataset(manifest, c.root.string(), options).ok());
  options.scene = "big";
  DatasetVerifyReport report = VerifyDataset(manifest, c.root.string(), options);
  ExpectProblems(report, {{DatasetProblemKind::kWrongCount, "images/db"}});
  EXPECT_THAT(report.problems[0].message, HasSubstr("expected 300 (db of scene big)"));
  options.scene = "huge";
  EXPECT_THAT(ErrorOf([&] { VerifyDataset(manifest, c.root.string(), options); }), HasSubstr("unknown scene 'huge'"));
  WriteJsonFile({{"scene", "small"}, {"counts", {{"db_images", 3}, {"query_images", 2}}}}, c.File("dataset.json"));
  report = VerifyDataset(manifest, c.root.string());
  EXPECT_TRUE(report.ok()) << Describe(report);
  EXPECT_EQ(report.scene, "small");
}

TEST(DatasetVerify, OptionsAndKindNames) {
  DatasetVerifyOptions options;
  options.max_problems_per_item = 0;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("max_problems_per_item"));
  for (const char* name :
       {"missing", "wrong_count", "unreadable", "bad_format", "bad_camera", "dangling_pair", "missing_intrinsics"}) {
    EXPECT_EQ(DatasetProblemKindToString(DatasetProblemKindFromString(name)), name);
  }
  EXPECT_THAT(ErrorOf([] { DatasetProblemKindFromString("odd"); }), HasSubstr("dangling_pair"));
}

}  // namespace
}  // namespace meshloc::mesh
