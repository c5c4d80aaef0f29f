#include "libloc/sfm_baseline.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <random>

#include "libloc/feature_io.h"
#include "libmesh/colmap_model.h"
#include "libmesh/error.h"
#include "tests/support/test_support.h"

namespace meshloc::loc {
namespace {

using ::testing::HasSubstr;

// A textured wall 10 m in front of a row of six cameras: every wall point has
// its own random unit descriptor, seen (with 0.3 px keypoint noise and a
// little descriptor noise) by every camera it projects into.
struct WallScene {
  mesh::ColmapModel model;
  std::vector<Eigen::Vector3d> points;
  // Per image name: the wall point of each keypoint, in feature order.
  std::map<std::string, std::vector<size_t>> keypoint_point;
  std::string features_path;
};

WallScene MakeWallScene(const testing::ScratchDir& dir) {
  WallScene scene;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ux(-6.0, 6.0), uy(-3.0, 3.0);
  std::normal_distribution<float> gauss(0.0f, 1.0f);
  const int kPoints = 600, kDim = 128;
  std::vector<std::vector<float>> descriptors(kPoints, std::vector<float>(kDim));
  for (int p = 0; p < kPoints; ++p) {
    scene.points.emplace_back(ux(rng), uy(rng), 10.0 + 0.5 * std::sin(p));
    float norm = 0;
    for (float& d : descriptors[p]) {
      d = gauss(rng);
      norm += d * d;
    }
    for (float& d : descriptors[p]) d /= std::sqrt(norm);
  }
  const Camera camera = Camera::Create(CameraModelId::kPinhole, 640, 480, {500, 500, 320, 240}, 1);
  scene.model.cameras[1] = camera;
  std::vector<std::pair<std::string, ImageFeatures>> features;
  for (uint32_t i = 0; i < 6; ++i) {
    mesh::ColmapImage image;
    image.image_id = i + 1;
    image.camera_id = 1;
    image.name = "db/" + std::to_string(1000 + i) + ".jpg";
    const Eigen::Vector3d centre(-2.0 + 0.8 * i, 0.0, 0.0);
    image.cam_from_world = Rigid3(Eigen::Quaterniond::Identity(), -centre);
    ImageFeatures f;
    f.image_width = 640;
    f.image_height = 480;
    f.descriptor_dim = kDim;
    for (int p = 0; p < kPoints; ++p) {
      const Eigen::Vector3d x = image.cam_from_world * scene.points[p];
      const Eigen::Vector2d px(500 * x.x() / x.z() + 320 + 0.3 * gauss(rng),
                               500 * x.y() / x.z() + 240 + 0.3 * gauss(rng));
      if (px.x() < 0 || px.y() < 0 || px.x() > 640 || px.y() > 480) continue;
      f.keypoints.push_back(px.cast<float>());
      f.scores.push_back(1.0f);
      float norm = 0;
      std::vector<float> d = descriptors[p];
      for (float& v : d) {
        v += 0.02f * gauss(rng);
        norm += v * v;
      }
      for (float& v : d) f.descriptors.push_back(v / std::sqrt(norm));
      scene.keypoint_point[image.name].push_back(static_cast<size_t>(p));
    }
    features.emplace_back(image.name, f);
    scene.model.images[image.image_id] = image;
  }
  scene.features_path = dir.File("db.h5");
  WriteFeatureFile(features, scene.features_path);
  return scene;
}

TEST(PairsFromPoses, NearestCentresWithinTheRotationLimit) {
  testing::ScratchDir dir;
  WallScene scene = MakeWallScene(dir);
  // Turn the last camera around: no pair may include it.
  scene.model.images[6].cam_from_world.rotation = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY());
  const auto pairs = PairsFromPoses(scene.model, 2, 30.0);
  for (const auto& [a, b] : pairs) {
    EXPECT_NE(a, "db/1005.jpg");
    EXPECT_NE(b, "db/1005.jpg");
  }
  // Images are taken in name order and each lists its nearest first, so the
  // first pair is 1000's nearest neighbour.
  ASSERT_FALSE(pairs.empty());
  EXPECT_EQ(pairs.front(), (mesh::ImagePair{"db/1000.jpg", "db/1001.jpg"}));
  for (const auto& [a, b] : pairs) EXPECT_NE(a, b);
}

TEST(SfmBaseline, TriangulatesTheWallWithKeypointOrderKept) {
  testing::ScratchDir dir;
  const WallScene scene = MakeWallScene(dir);
  const FeatureFile features(scene.features_path);
  SfmBaselineOptions options;
  options.pairs_per_image = 3;
  options.num_threads = 2;
  const std::string out = dir.File("sfm");
  const SfmBaselineReport report = BuildSfmBaseline(scene.model, features, out, options);
  EXPECT_EQ(report.num_images, 6u);
  EXPECT_GT(report.num_raw_matches, 1000u);
  const mesh::ColmapModel sfm = mesh::ReadColmapModel(out + "/model");
  // Most wall points are seen by two or more cameras and get triangulated.
  EXPECT_GT(report.num_points3D, 400u);
  EXPECT_EQ(report.num_points3D, sfm.points3D.size());
  EXPECT_GT(report.mean_track_length, 2.0);
  // Point2D k of an image is keypoint k of its features: its 3D point is the
  // wall point that keypoint was made from (0.3 px noise at 10 m depth with
  // 0.8 m baselines: a few centimetres).
  size_t checked = 0;
  for (const auto& [id, image] : sfm.images) {
    const std::vector<size_t>& truth = scene.keypoint_point.at(image.name);
    ASSERT_EQ(image.points2D.size(), truth.size()) << image.name;
    for (size_t k = 0; k < image.points2D.size(); ++k) {
      if (image.point3D_ids[k] == mesh::kInvalidPoint3DId) continue;
      const Eigen::Vector3d& xyz = sfm.points3D.at(image.point3D_ids[k]).xyz;
      EXPECT_LT((xyz - scene.points[truth[k]]).norm(), 0.15) << image.name << " keypoint " << k;
      ++checked;
    }
  }
  EXPECT_GT(checked, 1000u);
  EXPECT_TRUE(std::filesystem::exists(out + "/database.db"));
  EXPECT_TRUE(std::filesystem::exists(out + "/pairs.txt"));
}

TEST(SfmBaseline, BadInputLeavesNothingBehind) {
  testing::ScratchDir dir;
  WallScene scene = MakeWallScene(dir);
  const FeatureFile features(scene.features_path);
  const std::string out = dir.File("sfm");
  // An image of the model without features.
  mesh::ColmapModel extra = scene.model;
  extra.images[7] = extra.images[1];
  extra.images[7].image_id = 7;
  extra.images[7].name = "db/missing.jpg";
  EXPECT_THAT(testing::ErrorOf([&] { BuildSfmBaseline(extra, features, out, {}); }), HasSubstr("db/missing.jpg"));
  // A COLMAP that fails: the error names the step; no output, no temporary folder.
  SfmBaselineOptions options;
  options.colmap_binary = "false";
  EXPECT_THAT(testing::ErrorOf([&] { BuildSfmBaseline(scene.model, features, out, options); }),
              HasSubstr("colmap database_creator"));
  EXPECT_FALSE(std::filesystem::exists(out));
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    EXPECT_THAT(entry.path().filename().string(), ::testing::Not(HasSubstr("sfm.tmp"))) << entry.path();
  }
  options = {};
  options.pairs_per_image = 0;
  EXPECT_THAT(testing::ErrorOf([&] { BuildSfmBaseline(scene.model, features, out, options); }),
              HasSubstr("pairs_per_image"));
}

}  // namespace
}  // namespace meshloc::loc
