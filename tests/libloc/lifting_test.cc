#include "libloc/lifting.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <random>

#include "libloc/localizer.h"
#include "libmesh/depth_map_io.h"
#include "librender/ray_queries.h"
#include "librender/render.h"
#include "librender/render_cache.h"
#include "tests/libloc/synthetic_scene.h"
#include "tests/librender/test_scenes.h"
#include "tests/support/test_support.h"

namespace meshloc::loc {
namespace {

using meshloc::testing::ErrorOf;
using meshloc::testing::ScratchDir;
using ::testing::HasSubstr;

// A hand-made 4 x 3 depth map with distinct values (and a hole at (2, 1)).
mesh::DepthMap SmallMap() {
  mesh::DepthMap d;
  d.camera = Camera::Create(CameraModelId::kPinhole, 4, 3, {4, 4, 2, 1.5});
  d.z = {1,
         2,
         3,
         4,  //
         5,
         6,
         0,
         8,  //
         9,
         10,
         11,
         12};
  return d;
}

TEST(InterpolateDepth, PixelCentreReturnsThatPixel) {
  const mesh::DepthMap d = SmallMap();
  for (int j = 0; j < 3; ++j) {
    for (int i = 0; i < 4; ++i) {
      EXPECT_EQ(InterpolateDepth(d, Eigen::Vector2d(i + 0.5, j + 0.5)), d.At(i, j)) << i << "," << j;
    }
  }
}

TEST(InterpolateDepth, BilinearBetweenCentres) {
  const mesh::DepthMap d = SmallMap();
  // Halfway between the centres of (0,0) and (1,0): the mean.
  EXPECT_FLOAT_EQ(InterpolateDepth(d, Eigen::Vector2d(1.0, 0.5)), 1.5f);
  // The corner shared by (0,0), (1,0), (0,1), (1,1): the mean of the four.
  EXPECT_FLOAT_EQ(InterpolateDepth(d, Eigen::Vector2d(1.0, 1.0)), (1 + 2 + 5 + 6) / 4.0f);
  // A quarter of the way: weights 0.75 / 0.25 along x.
  EXPECT_FLOAT_EQ(InterpolateDepth(d, Eigen::Vector2d(0.75, 2.5)), 0.75f * 9 + 0.25f * 10);
}

TEST(InterpolateDepth, InvalidNeighbourDropsTheKeypoint) {
  const mesh::DepthMap d = SmallMap();
  // Every neighbourhood touching the hole at pixel (2, 1) is dropped ...
  EXPECT_EQ(InterpolateDepth(d, Eigen::Vector2d(2.0, 1.0)), 0.0f);
  EXPECT_EQ(InterpolateDepth(d, Eigen::Vector2d(3.0, 2.0)), 0.0f);
  EXPECT_EQ(InterpolateDepth(d, Eigen::Vector2d(2.5, 1.5)), 0.0f);
  // ... but a keypoint on the row of centres above it only uses that row.
  EXPECT_FLOAT_EQ(InterpolateDepth(d, Eigen::Vector2d(3.0, 0.5)), 3.5f);
}

TEST(InterpolateDepth, EdgesClampAndOutsideIsDropped) {
  const mesh::DepthMap d = SmallMap();
  // The outer half pixel uses the border pixels.
  EXPECT_EQ(InterpolateDepth(d, Eigen::Vector2d(0.1, 0.2)), 1.0f);
  EXPECT_EQ(InterpolateDepth(d, Eigen::Vector2d(4.0, 3.0)), 12.0f);
  EXPECT_FLOAT_EQ(InterpolateDepth(d, Eigen::Vector2d(0.0, 1.0)), 3.0f);  // between (0,0) and (0,1)
  EXPECT_EQ(InterpolateDepth(d, Eigen::Vector2d(-0.01, 1.0)), 0.0f);
  EXPECT_EQ(InterpolateDepth(d, Eigen::Vector2d(4.01, 1.0)), 0.0f);
  EXPECT_EQ(InterpolateDepth(d, Eigen::Vector2d(std::nan(""), 1.0)), 0.0f);
}

TEST(ScaleKeypoints, ScalesBorderToBorderAndRejectsOtherAspect) {
  const std::vector<Eigen::Vector2f> kps = {{0, 0}, {1600, 1200}, {800, 600}};
  const auto scaled = ScaleKeypoints(kps, {0, 1, 2}, 1600, 1200, 800, 600, {});
  EXPECT_EQ(scaled[1], Eigen::Vector2d(800, 600));
  EXPECT_EQ(scaled[2], Eigen::Vector2d(400, 300));
  // 1600 x 1200 at max side 1000 rounds to 1000 x 750 exactly; 1001 x 750 is
  // within rounding; 1000 x 800 is another camera.
  EXPECT_NO_THROW(ScaleKeypoints(kps, {0}, 1600, 1200, 1001, 750, {}));
  EXPECT_THAT(ErrorOf([&] {
                ScaleKeypoints(kps, {0}, 1600, 1200, 1000, 800, {"f.h5", -1, "image 'a'"});
              }),
              HasSubstr("f.h5: image 'a'"));
  const std::vector<Eigen::Vector2f> nan = {{std::nanf(""), 1}};
  EXPECT_THAT(ErrorOf([&] {
                ScaleKeypoints(nan, {0}, 10, 10, 10, 10, {"f.h5", -1, "image 'a'"});
              }),
              HasSubstr("keypoint 0 is not finite"));
  // 0 x 0 (no image_size in the file) is the target size.
  EXPECT_EQ(ScaleKeypoints(kps, {1}, 0, 0, 800, 600, {})[0], Eigen::Vector2d(1600, 1200));
}

// Renders the room's depth from `pose` at the camera's size (or max_side).
mesh::DepthMap RenderDepth(const render::Scene& scene, const Camera& camera, const Rigid3& pose, uint64_t max_side) {
  render::Renderer renderer(scene);
  render::RenderOptions options;
  options.max_side = max_side;
  options.num_threads = 1;
  const render::RenderOutput out = renderer.Render(camera, pose, {render::RenderStyle::kDepth}, options);
  return render::ToDepthMap(out, "room", "{}");
}

// Keypoints uniform over the image, away from the room's edges (creases
// where two walls meet are the only places bilinear depth is not exact on
// a plane up to the 1/z curvature).
std::vector<Eigen::Vector2d> RandomPixels(const Camera& camera, int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ux(0, double(camera.width)), uy(0, double(camera.height));
  std::vector<Eigen::Vector2d> px;
  for (int i = 0; i < n; ++i) px.emplace_back(ux(rng), uy(rng));
  return px;
}

TEST(LiftFromDepthMap, MatchesTheRayCastPoint) {
  mesh::Mesh room = testing::MakeRoom();
  render::Scene scene(room);
  const Camera camera = Camera::Create(CameraModelId::kPinhole, 320, 240, {200, 200, 160, 120});
  const Rigid3 pose = testing::LookAt({-1, 0.3, 0.2}, {4, 1, -0.5});
  const mesh::DepthMap depth = RenderDepth(scene, camera, pose, 0);
  const std::vector<Eigen::Vector2d> pixels = RandomPixels(camera, 2000, 3);
  const LiftedKeypoints lifted = LiftFromDepthMap(depth, pixels);
  const auto cast = render::LiftPixels(scene, camera, pose, pixels);
  size_t compared = 0, off_plane = 0;
  for (size_t i = 0; i < pixels.size(); ++i) {
    ASSERT_TRUE(cast[i].hit);  // the room encloses the camera
    if (!lifted.valid[i]) continue;
    ++compared;
    // On a plane, z-depth is 1/(a x + b y + c) in the pixel coordinates; over
    // one pixel at f = 200 px and depths of 2-6 m bilinear interpolation is
    // off by (dz/dx)^2 / z / 8 ~ z (tan / f)^2 / 8 < 1e-4 m even at grazing
    // tan = 5 (plus float32 rounding, ~1e-6 m). Across a crease (two walls
    // in one 2x2 block) the error is up to a pixel footprint: count those.
    const double error = (lifted.points_in_world[i] - cast[i].point_in_world).norm();
    if (error > 2e-4) ++off_plane;
    EXPECT_LT(error, 0.05) << i;
  }
  // A closed room has no holes; a pixel centre may still slip through a seam
  // between two walls (the scene is not built robust).
  EXPECT_GE(compared, pixels.size() * 995 / 1000);
  // Creases in view: at most 4 lines, each a band of about one pixel width
  // and <= 400 px long, of 76,800 pixels: ~2 % (measured 41 of 2000).
  EXPECT_LT(off_plane, pixels.size() / 20);
}

TEST(LiftFromDepthMap, BackgroundAndSilhouettesAreDropped) {
  // A single quad in front of the camera, sky elsewhere.
  mesh::Mesh quad = render::test_scenes::MakeGrid(-1, 1, -1, 1, 5, 1);
  render::Scene scene(quad);
  const Camera camera = render::test_scenes::MakePinhole(100, 100, 100);
  const Rigid3 pose = render::test_scenes::LookingDownZ({0, 0, 0});
  const mesh::DepthMap depth = RenderDepth(scene, camera, pose, 0);
  // Centre: depth 5; far corner: background; on the silhouette (the quad
  // spans pixels 30..69, x = 30 is its left edge): dropped.
  const LiftedKeypoints lifted = LiftFromDepthMap(depth, {{50.5, 50.5}, {5, 5}, {30.0, 50.5}, {30.6, 50.5}});
  ASSERT_TRUE(lifted.valid[0]);
  EXPECT_NEAR(lifted.points_in_world[0].z(), 5.0, 1e-5);
  EXPECT_NEAR(lifted.points_in_world[0].x(), 0.5 / 20.0, 1e-5);  // x = 50 + 20 X
  EXPECT_FALSE(lifted.valid[1]);
  EXPECT_FALSE(lifted.valid[2]);
  EXPECT_TRUE(lifted.valid[3]);
}

TEST(DepthMapLifter, ScalesFullSizeKeypointsIntoASmallerDepthMap) {
  mesh::Mesh room = testing::MakeRoom();
  render::Scene scene(room);
  const Camera camera = Camera::Create(CameraModelId::kPinhole, 640, 480, {400, 400, 320, 240});
  const Rigid3 pose = testing::LookAt({-1, 0.3, 0.2}, {4, 1, -0.5});
  ScratchDir dir;
  const std::string name = "db/img.jpg";
  std::filesystem::create_directories(dir.path() / "db");
  mesh::WriteDepthMap(RenderDepth(scene, camera, pose, 320),
                      dir.File(render::ProductPath(name, render::RenderStyle::kDepth)));
  mesh::ColmapImage image;
  image.name = name;
  image.cam_from_world = pose;
  // Features detected on the full-size photo; a second set on a 400-px
  // rendering (keypoints scaled by 400 / 640).
  const std::vector<Eigen::Vector2d> pixels = RandomPixels(camera, 500, 5);
  ImageFeatures full, small;
  full.image_width = 640;
  full.image_height = 480;
  small.image_width = 400;
  small.image_height = 300;
  std::vector<uint32_t> indices;
  for (size_t i = 0; i < pixels.size(); ++i) {
    full.keypoints.push_back(pixels[i].cast<float>());
    small.keypoints.push_back((pixels[i] * (400.0 / 640.0)).cast<float>());
    indices.push_back(uint32_t(i));
  }
  const DepthMapLifter lifter(dir.path().string());
  const auto cast = render::LiftPixels(scene, camera, pose, pixels);
  for (const ImageFeatures* f : {&full, &small}) {
    const LiftedKeypoints lifted = lifter.Lift(image, camera, *f, indices);
    size_t near = 0;
    for (size_t i = 0; i < pixels.size(); ++i) {
      // A 320-px map has 2-px cells of the full image: the same planar bound
      // with f = 200 (see above), and float32 keypoints (~3e-5 px).
      if (lifted.valid[i] && (lifted.points_in_world[i] - cast[i].point_in_world).norm() < 1e-3) ++near;
    }
    EXPECT_GT(near, pixels.size() * 95 / 100);
  }
  EXPECT_EQ(lifter.num_reads(), 1u);  // the second lift came from the cache
  const DepthMapLifter uncached(dir.path().string(), 0);
  uncached.Lift(image, camera, full, indices);
  uncached.Lift(image, camera, full, indices);
  EXPECT_EQ(uncached.num_reads(), 2u);
}

TEST(DepthMapLifter, BadDepthMapsNameTheFileAndImage) {
  mesh::Mesh quad = render::test_scenes::MakeGrid(-1, 1, -1, 1, 5, 1);
  render::Scene scene(quad);
  const Camera camera = render::test_scenes::MakePinhole(100, 80, 100);
  const Rigid3 pose = render::test_scenes::LookingDownZ({0, 0, 0});
  ScratchDir dir;
  mesh::ColmapImage image;
  image.name = "a.jpg";
  image.cam_from_world = pose;
  ImageFeatures f;
  f.keypoints = {{50, 40}};
  f.image_width = 100;
  f.image_height = 80;
  const DepthMapLifter lifter(dir.path().string());
  const std::string path = dir.File("a.jpg.depth.exr");
  EXPECT_THAT(ErrorOf([&] { lifter.Lift(image, camera, f, {0}); }),
              ::testing::AllOf(HasSubstr(path), HasSubstr("image 'a.jpg'"), HasSubstr("depth map missing")));
  // A depth map of another camera (square instead of 5:4).
  mesh::WriteDepthMap(RenderDepth(scene, render::test_scenes::MakePinhole(80, 80, 100), pose, 0), path);
  EXPECT_THAT(ErrorOf([&] { lifter.Lift(image, camera, f, {0}); }),
              ::testing::AllOf(HasSubstr(path), HasSubstr("does not match the model camera 100x80")));
  // Rendered from another pose.
  mesh::WriteDepthMap(RenderDepth(scene, camera, render::test_scenes::LookingDownZ({0.5, 0, 0}), 0), path);
  EXPECT_THAT(ErrorOf([&] { lifter.Lift(image, camera, f, {0}); }),
              ::testing::AllOf(HasSubstr(path), HasSubstr("pose differs")));
  // Features of an image with another aspect ratio.
  mesh::WriteDepthMap(RenderDepth(scene, camera, pose, 0), path);
  f.image_height = 100;
  EXPECT_THAT(ErrorOf([&] { lifter.Lift(image, camera, f, {0}); }),
              ::testing::AllOf(HasSubstr(path), HasSubstr("different aspect ratio")));
}

TEST(LiftFromSfmModel, ByIndexWithChecks) {
  mesh::ColmapModel model;
  model.cameras[1] = Camera::Create(CameraModelId::kPinhole, 100, 80, {100, 100, 50, 40}, 1);
  mesh::ColmapImage image;
  image.image_id = 1;
  image.camera_id = 1;
  image.name = "a.jpg";
  image.points2D = {{10, 10}, {20, 20}, {30, 30}};
  image.point3D_ids = {7, mesh::kInvalidPoint3DId, 9};
  model.images[1] = image;
  model.points3D[7].point3D_id = 7;
  model.points3D[7].xyz = {1, 2, 3};
  model.points3D[9].point3D_id = 9;
  model.points3D[9].xyz = {4, 5, 6};
  ImageFeatures f;
  f.keypoints = {{5, 5}, {10, 10}, {15, 15}};  // detected at half size
  f.image_width = 50;
  f.image_height = 40;
  const LiftedKeypoints lifted = LiftFromSfmModel(model, image, f, {2, 1, 0}, 0.5, "sfm");
  EXPECT_TRUE(lifted.valid[0]);
  EXPECT_EQ(lifted.points_in_world[0], Eigen::Vector3d(4, 5, 6));
  EXPECT_FALSE(lifted.valid[1]);
  EXPECT_EQ(lifted.points_in_world[2], Eigen::Vector3d(1, 2, 3));
  f.keypoints[1] = {11, 10};  // 2 px off at full size
  EXPECT_THAT(ErrorOf([&] { LiftFromSfmModel(model, image, f, {1}, 0.5, "sfm"); }),
              ::testing::AllOf(HasSubstr("sfm: image 'a.jpg'"), HasSubstr("keypoint 1 lies 2")));
  f.keypoints.pop_back();
  EXPECT_THAT(ErrorOf([&] { LiftFromSfmModel(model, image, f, {0}, 0.5, "sfm"); }),
              HasSubstr("2 keypoints but the SfM model has 3 points2D"));
}

TEST(LiftingSource, Names) {
  for (const auto s : {LiftingSource::kDepth, LiftingSource::kRaycast, LiftingSource::kSfm}) {
    EXPECT_EQ(LiftingSourceFromString(LiftingSourceToString(s)), s);
  }
  EXPECT_THAT(ErrorOf([] { LiftingSourceFromString("mvs"); }), HasSubstr("valid: depth, raycast, sfm"));
}

}  // namespace
}  // namespace meshloc::loc
