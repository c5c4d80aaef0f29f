#include "libmesh/dataset_import.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <string>
#include <vector>

#include "libmesh/colmap_model.h"
#include "libmesh/dataset_manifest.h"
#include "libmesh/dataset_verify.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/json_io.h"
#include "tests/libmesh/dataset_fixtures.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

namespace fs = std::filesystem;
using ::testing::ElementsAre;
using testing::ErrorOf;
using ::testing::HasSubstr;
using testing::ScratchDir;

size_t CountEntries(const fs::path& dir) {
  size_t n = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator(dir)) ++n;
  return n;
}

std::string Describe(const DatasetVerifyReport& report) {
  return report.ToString(true);
}

// ------------------------------------------------------------ 12 Scenes files

TEST(TwelveScenesPose, CameraToWorldIsInvertedAndRoundTrips) {
  ScratchDir dir;
  // A camera at centre (1, 2, 3) turned 30 degrees about the world's y axis:
  // the file holds world_from_cam = [R_wc | centre].
  const Eigen::Matrix3d r_wc = Eigen::AngleAxisd(M_PI / 6, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Vector3d centre(1, 2, 3);
  const Rigid3 world_from_cam(Eigen::Quaterniond(r_wc), centre);
  testing::WriteTextFile(dir.File("frame-000000.pose.txt"), testing::TwelveScenesPoseText(world_from_cam));
  const std::optional<Rigid3> cam_from_world = ReadTwelveScenesPose(dir.File("frame-000000.pose.txt"));
  ASSERT_TRUE(cam_from_world.has_value());
  // The camera centre maps to the origin of the camera frame and is the
  // file's translation; R_cw = R_wc^T. 1e-12: %.17g round-trips each entry,
  // and one quaternion conversion and inversion cost a few ulps.
  EXPECT_LT(((*cam_from_world) * centre).norm(), 1e-12);
  EXPECT_LT((CameraCenter(*cam_from_world) - centre).norm(), 1e-12);
  EXPECT_LT((cam_from_world->rotation.toRotationMatrix() - r_wc.transpose()).cwiseAbs().maxCoeff(), 1e-12);
  // A world point in front of the camera (along its +z) has positive depth.
  const Eigen::Vector3d ahead = centre + r_wc * Eigen::Vector3d(0, 0, 2);
  EXPECT_NEAR(((*cam_from_world) * ahead).z(), 2.0, 1e-12);
  // Back to camera-to-world: the file's matrix again.
  EXPECT_LT((cam_from_world->Inverse().ToMatrix() - world_from_cam.ToMatrix()).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(TwelveScenesPose, InfMarksAnInvalidFrame) {
  ScratchDir dir;
  testing::WriteTextFile(dir.File("p.txt"), "INF INF INF INF\nINF INF INF INF\nINF INF INF INF\n0 0 0 1\n");
  EXPECT_FALSE(ReadTwelveScenesPose(dir.File("p.txt")).has_value());
  testing::WriteTextFile(dir.File("q.txt"), "-inf 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
  EXPECT_FALSE(ReadTwelveScenesPose(dir.File("q.txt")).has_value());
}

TEST(TwelveScenesPose, MalformedFilesNameFileAndLine) {
  ScratchDir dir;
  const std::string path = dir.File("frame-000007.pose.txt");
  testing::WriteTextFile(path, "1 0 0 0\n0 1 0 0\n0 0 1\n0 0 0 1\n");
  EXPECT_THAT(ErrorOf([&] { ReadTwelveScenesPose(path); }), HasSubstr("frame-000007.pose.txt:3"));
  testing::WriteTextFile(path, "1 0 0 0\n0 1 0 0\n0 0 1 0\n");
  EXPECT_THAT(ErrorOf([&] { ReadTwelveScenesPose(path); }), HasSubstr("expected 4 rows"));
  testing::WriteTextFile(path, "1 0 0 0\n0 1 0 x\n0 0 1 0\n0 0 0 1\n");
  EXPECT_THAT(ErrorOf([&] { ReadTwelveScenesPose(path); }), HasSubstr("frame-000007.pose.txt:2: column 4"));
  testing::WriteTextFile(path, "2 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
  EXPECT_THAT(ErrorOf([&] { ReadTwelveScenesPose(path); }), HasSubstr("not a rotation"));
  testing::WriteTextFile(path, "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 1 1\n");
  EXPECT_THAT(ErrorOf([&] { ReadTwelveScenesPose(path); }), HasSubstr("0 0 0 1"));
  EXPECT_THAT(ErrorOf([&] { ReadTwelveScenesPose(dir.File("none.txt")); }), HasSubstr("does not exist"));
}

TEST(TwelveScenesInfo, IntrinsicsInTheColmapPixelConvention) {
  ScratchDir dir;
  testing::WriteTextFile(dir.File("info.txt"), testing::TwelveScenesInfoText(6));
  int64_t frames = 0;
  const Camera camera = ReadTwelveScenesInfo(dir.File("info.txt"), &frames);
  EXPECT_EQ(camera.model, CameraModelId::kPinhole);
  EXPECT_EQ(camera.width, 32u);
  EXPECT_EQ(camera.height, 24u);
  // fx fy unchanged; cx cy shifted by half a pixel from the integer-centre
  // convention of the sensor SDK.
  EXPECT_THAT(camera.params, ElementsAre(29.5, 29.5, 15.75, 12.25));
  EXPECT_EQ(frames, 6);

  testing::WriteTextFile(dir.File("bad.txt"), "m_colorWidth = 32\nm_colorHeight = 24\n");
  EXPECT_THAT(ErrorOf([&] { ReadTwelveScenesInfo(dir.File("bad.txt")); }),
              HasSubstr("bad.txt: m_calibrationColorIntrinsic: missing"));
  testing::WriteTextFile(dir.File("bad.txt"),
                         "m_colorWidth = 32\nm_colorHeight = 24\nm_calibrationColorIntrinsic = 1 0 0\n");
  EXPECT_THAT(ErrorOf([&] { ReadTwelveScenesInfo(dir.File("bad.txt")); }), HasSubstr("bad.txt:3"));
}

TEST(TwelveScenesSplit, FirstSequenceIsTheTestSet) {
  ScratchDir dir;
  testing::WriteTextFile(dir.File("split.txt"),
                         "sequence0 [frames=357]  [start=0 ; end=356]\nsequence1 [frames=358]\n");
  EXPECT_EQ(ReadTwelveScenesSplit(dir.File("split.txt")), 357);
  testing::WriteTextFile(dir.File("split.txt"), "sequence0 357\n");
  EXPECT_THAT(ErrorOf([&] { ReadTwelveScenesSplit(dir.File("split.txt")); }), HasSubstr("split.txt:1"));
}

// ----------------------------------------------------------------- importers

DatasetManifest TwelveScenesManifestForFixture() {
  return testing::ShippedManifestWith("12scenes", [](Json& json) {
    for (Json& scene : json["scenes"]) {
      if (scene["name"] == "apt1/kitchen") {
        scene["counts"] = {{"test_frames", testing::TwelveScenesSource::kTest},
                           {"train_frames", testing::TwelveScenesSource::kFrames - testing::TwelveScenesSource::kTest},
                           {"frames_total", testing::TwelveScenesSource::kFrames}};
      }
    }
  });
}

TEST(Import12Scenes, ImportsOneSceneThatPassesTheShippedManifest) {
  ScratchDir dir;
  const testing::TwelveScenesSource source(dir.path() / "12scenes");
  DatasetImportOptions options;
  options.source = source.root.string();
  options.scene = "apt1/kitchen";
  options.out = dir.File("out/apt1_kitchen");
  const DatasetImportReport report = Import12Scenes(options);
  EXPECT_EQ(report.num_db_images, 3u);  // frames 2, 3, 5 (4 is INF)
  EXPECT_EQ(report.num_query_images, 2u);
  EXPECT_EQ(report.num_skipped_train, 1u);
  EXPECT_EQ(report.num_skipped_test, 0u);
  EXPECT_THAT(report.skipped_frames, ElementsAre("frame-000004"));
  EXPECT_EQ(report.scene, "apt1/kitchen");

  const fs::path out = options.out;
  // Images are symlinks to the source frames, not copies.
  EXPECT_TRUE(fs::is_symlink(out / "images/db/frame-000002.color.jpg"));
  EXPECT_EQ(fs::read_symlink(out / "images/query/frame-000000.color.jpg"),
            source.scene_dir / "data/frame-000000.color.jpg");
  EXPECT_TRUE(fs::is_symlink(out / "meshes/provided.ply"));
  const ColmapModel model = ReadColmapModel((out / "sparse").string());
  ASSERT_EQ(model.images.size(), 3u);
  const ColmapImage& first = model.images.at(1);
  EXPECT_EQ(first.name, "db/frame-000002.color.jpg");
  // The fixture's frame i has cam_from_world FixturePose(i).
  const Rigid3 expected = testing::FixturePose(2);
  EXPECT_LT(RotationErrorDeg(first.cam_from_world, expected), 1e-9);
  EXPECT_LT(PositionError(first.cam_from_world, expected), 1e-12);
  const std::vector<QueryEntry> queries = ReadQueryList((out / "queries.txt").string());
  ASSERT_EQ(queries.size(), 2u);
  EXPECT_EQ(queries[1].name, "query/frame-000001.color.jpg");
  EXPECT_EQ(queries[1].camera.ToString(), model.cameras.at(1).ToString());
  const std::vector<PoseEntry> gt = ReadPoses((out / "queries_gt.txt").string());
  ASSERT_EQ(gt.size(), 2u);
  EXPECT_LT(PositionError(gt[1].cam_from_world, testing::FixturePose(1)), 1e-12);
  const Json dataset = ReadJsonFile((out / "dataset.json").string());
  EXPECT_EQ(dataset["scene"], "apt1/kitchen");
  EXPECT_EQ(dataset["skipped_invalid_pose"]["train"], 1);
  // Nothing but the output folder beside it (the staging folder is gone).
  EXPECT_EQ(CountEntries(dir.path() / "out"), 1u);

  const DatasetVerifyReport verified = VerifyDataset(TwelveScenesManifestForFixture(), options.out);
  EXPECT_TRUE(verified.ok()) << Describe(verified);
  EXPECT_EQ(verified.scene, "apt1/kitchen");  // from dataset.json
}

TEST(Import12Scenes, SceneFolderItselfAsSourceAndMissingPieces) {
  ScratchDir dir;
  const testing::TwelveScenesSource source(dir.path() / "12scenes");
  DatasetImportOptions options;
  options.source = source.scene_dir.string();
  options.out = dir.File("out");
  EXPECT_EQ(Import12Scenes(options).scene, "apt1/kitchen");

  fs::remove(source.scene_dir / "data/frame-000003.pose.txt");
  options.out = dir.File("out2");
  EXPECT_THAT(ErrorOf([&] { Import12Scenes(options); }), HasSubstr("frame-000003.pose.txt: file does not exist"));
  EXPECT_FALSE(fs::exists(options.out));
  EXPECT_EQ(CountEntries(dir.path()), 2u);  // 12scenes/ and out/: no staging folder left behind

  options.scene = "apt2/luke";
  options.source = source.root.string();
  EXPECT_THAT(ErrorOf([&] { Import12Scenes(options); }), HasSubstr("apt2/luke/info.txt"));
}

TEST(ImportAachen, KeepsBenchmarkNamesAndPassesTheShippedManifest) {
  ScratchDir dir;
  const testing::AachenSource source(dir.path() / "aachen_v1.1");
  testing::WriteTextFile(dir.File("pairs-query-netvlad2.txt"),
                         source.night[0] + " db/1.jpg\n" + source.night[0] + " db/3.jpg\n");
  testing::WriteFusedPly(dir.path() / "mvs/fused.ply", 4, true);
  DatasetImportOptions options;
  options.source = source.root.string();
  options.out = dir.File("data/aachen");
  options.pairs = {dir.File("pairs-query-netvlad2.txt")};
  options.fused = dir.File("mvs/fused.ply");
  const DatasetImportReport report = ImportAachen(options);
  EXPECT_EQ(report.num_db_images, 3u);
  EXPECT_EQ(report.num_query_images, 3u);
  EXPECT_EQ(report.num_pairs_files, 1u);
  const fs::path out = options.out;
  EXPECT_TRUE(fs::is_symlink(out / "images" / source.night[0]));
  EXPECT_TRUE(fs::is_symlink(out / "dense/fused.ply.vis"));
  const std::vector<QueryEntry> queries = ReadQueryList((out / "queries.txt").string());
  ASSERT_EQ(queries.size(), 3u);
  EXPECT_EQ(queries[2].name, "query/night/nexus5x_additional_night/IMG_20170702_003514.jpg");
  EXPECT_EQ(testing::ReadTextFile((out / "conditions.txt").string()),
            source.day[0] + " day\n" + source.day[1] + " day\n" + source.night[0] + " night\n");
  EXPECT_EQ(ReadPairs((out / "pairs/pairs-query-netvlad2.txt").string()).size(), 2u);

  const DatasetManifest manifest = testing::ShippedManifestWith("aachen_v1.1", [](Json& json) {
    testing::SetCount(json, "db_images", 3);
    testing::SetCount(json, "sparse", 3);
    testing::SetCount(json, "query_day_images", 2);
    testing::SetCount(json, "query_night_images", 1);
    testing::SetCount(json, "queries", 3);
  });
  const DatasetVerifyReport verified = VerifyDataset(manifest, options.out);
  EXPECT_TRUE(verified.ok()) << Describe(verified);
  // The real manifest's counts are Aachen's: the tiny copy is 6,694 short.
  const DatasetVerifyReport real = VerifyDataset(ReadDatasetManifest(manifest.source_path), options.out);
  EXPECT_FALSE(real.ok());
  EXPECT_EQ(real.problems[0].kind, DatasetProblemKind::kWrongCount);
  EXPECT_THAT(real.problems[0].message, HasSubstr("3 images matching '*.jpg', expected 6697"));
}

TEST(ImportAachen, MissingSourceImageIsAnErrorAndLeavesNothing) {
  ScratchDir dir;
  const testing::AachenSource source(dir.path() / "aachen_v1.1");
  fs::remove(source.root / "images/images_upright/db/2.jpg");
  DatasetImportOptions options;
  options.source = source.root.string();
  options.out = dir.File("aachen");
  const std::string message = ErrorOf([&] { ImportAachen(options); });
  EXPECT_THAT(message, HasSubstr("images_upright/db/2.jpg"));
  EXPECT_THAT(message, HasSubstr("1 database images of the model are missing"));
  EXPECT_EQ(CountEntries(dir.path()), 1u);  // only the source
}

TEST(ImportAachen, PairsNamingUnknownImagesAreRejected) {
  ScratchDir dir;
  const testing::AachenSource source(dir.path() / "aachen_v1.1");
  testing::WriteTextFile(dir.File("pairs.txt"), source.night[0] + " db/9.jpg\n");
  DatasetImportOptions options;
  options.source = source.root.string();
  options.out = dir.File("aachen");
  options.pairs = {dir.File("pairs.txt")};
  const std::string message = ErrorOf([&] { ImportAachen(options); });
  EXPECT_THAT(message, HasSubstr("pairs.txt"));
  EXPECT_THAT(message, HasSubstr("'db/9.jpg'"));
  EXPECT_FALSE(fs::exists(options.out));
}

TEST(ImportColmap, UndistortedAndReconstructionWorkspaces) {
  for (const bool undistorted : {true, false}) {
    ScratchDir dir;
    const testing::ColmapWorkspace workspace(dir.path() / "ws", undistorted);
    WriteQueryList({{"c.jpg", testing::FixtureQueryCamera()}}, dir.File("queries.txt"));
    DatasetImportOptions options;
    options.source = workspace.root.string();
    options.out = dir.File("data");
    options.queries = dir.File("queries.txt");
    const DatasetImportReport report = ImportColmapWorkspace(options);
    EXPECT_EQ(report.undistorted, undistorted);
    EXPECT_EQ(report.num_db_images, 3u);
    EXPECT_EQ(report.num_query_images, 1u);
    EXPECT_TRUE(fs::is_symlink(dir.path() / "data/images/sub/b.jpg"));
    EXPECT_TRUE(fs::is_symlink(dir.path() / "data/dense/fused.ply"));
    const DatasetVerifyReport verified = VerifyDataset(
        ReadDatasetManifest(std::string(MESHLOC_SOURCE_DIR) + "/data_manifests/colmap_workspace.json"), options.out);
    EXPECT_TRUE(verified.ok()) << Describe(verified);
  }
}

TEST(DatasetImport, RefusesANonEmptyOutputUnlessForced) {
  ScratchDir dir;
  const testing::ColmapWorkspace workspace(dir.path() / "ws");
  DatasetImportOptions options;
  options.source = workspace.root.string();
  options.out = dir.File("data");
  fs::create_directories(options.out);  // an empty folder is fine
  ImportColmapWorkspace(options);
  const std::string message = ErrorOf([&] { ImportColmapWorkspace(options); });
  EXPECT_THAT(message, HasSubstr("not empty; pass --force"));
  testing::WriteTextFile(dir.File("data/stale.txt"), "old");
  options.force = true;
  ImportColmapWorkspace(options);
  EXPECT_FALSE(fs::exists(dir.File("data/stale.txt")));
  EXPECT_TRUE(fs::exists(dir.File("data/dataset.json")));
  // The replaced folder's symlinks were removed, not their targets.
  EXPECT_TRUE(fs::exists(workspace.root / "images/a.jpg"));
  EXPECT_EQ(CountEntries(dir.path()), 2u);  // ws/ and data/

  testing::WriteTextFile(dir.File("file"), "x");
  options.out = dir.File("file");
  EXPECT_THAT(ErrorOf([&] { ImportColmapWorkspace(options); }), HasSubstr("not a folder"));
  options.source.clear();
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("source"));
}

}  // namespace
}  // namespace meshloc::mesh
