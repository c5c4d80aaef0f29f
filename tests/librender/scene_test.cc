#include "librender/scene.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <limits>

#include "tests/librender/test_scenes.h"

namespace meshloc::render {
namespace {

using ::testing::HasSubstr;
using ::testing::ThrowsMessage;

TEST(Scene, SharesPaddedPositionsAndCopiesOthers) {
  mesh::Mesh m = test_scenes::MakeGrid(-1, 1, -1, 1, 2.0f);
  m.positions.shrink_to_fit();
  {
    Scene scene(m);
    EXPECT_TRUE(scene.copied_positions());
  }
  PadPositionsForSharing(&m);
  EXPECT_GT(m.positions.capacity(), m.positions.size());
  Scene scene(m);
  EXPECT_FALSE(scene.copied_positions());
  float t, u, v;
  EXPECT_EQ(IntersectRay(scene, {0.2f, 0.1f, 0}, {0, 0, 1}, 0, 100, &t, &u, &v) != kNoHit, true);
  EXPECT_FLOAT_EQ(t, 2.0f);
  EXPECT_EQ(IntersectRay(scene, {0.2f, 0.1f, 0}, {0, 0, -1}, 0, 100, &t, &u, &v), kNoHit);
  EXPECT_GE(scene.build_seconds(), 0.0);
}

TEST(Scene, EveryBuildModeFindsTheSameHit) {
  mesh::Mesh m = test_scenes::MakeSphere({0, 0, 5}, 1.0f, 20, 40);
  for (BuildQuality quality : {BuildQuality::kLow, BuildQuality::kMedium, BuildQuality::kHigh}) {
    for (bool compact : {false, true}) {
      SceneOptions options;
      options.build_quality = quality;
      options.compact = compact;
      options.robust = compact;
      options.num_threads = 1;
      Scene scene(m, options);
      float t, u, v;
      // Off the tessellation's vertices: t = 5 - sqrt(1 - 0.013^2 - 0.021^2)
      // on the exact sphere, the facets are within 3e-3 of it.
      ASSERT_NE(IntersectRay(scene, {0.013f, 0.021f, 0}, {0, 0, 1}, 0, 100, &t, &u, &v), kNoHit);
      EXPECT_NEAR(t, 4.0f, 3e-3f) << BuildQualityToString(quality) << " compact " << compact;
    }
  }
  EXPECT_EQ(BuildQualityFromString("high"), BuildQuality::kHigh);
  EXPECT_THAT([] { BuildQualityFromString("ultra"); }, ThrowsMessage<Error>(HasSubstr("'ultra'")));
}

TEST(Scene, MeshWithoutFacesIsAnError) {
  mesh::Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}};
  EXPECT_THAT([&] { Scene scene(m, {}, "points.ply"); },
              ThrowsMessage<Error>(::testing::AllOf(HasSubstr("points.ply"), HasSubstr("no faces"))));
}

TEST(Scene, NanTriangleIsAnErrorNamingTheVertex) {
  mesh::Mesh m = test_scenes::MakeGrid(-1, 1, -1, 1, 2.0f);
  m.positions[2].y() = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THAT(
      [&] { Scene scene(m, {}, "nan.ply"); },
      ThrowsMessage<Error>(::testing::AllOf(HasSubstr("nan.ply"), HasSubstr("vertex 2"), HasSubstr("not finite"))));
}

TEST(Scene, OutOfRangeFaceIsAnError) {
  mesh::Mesh m = test_scenes::MakeGrid(-1, 1, -1, 1, 2.0f);
  m.faces[1][2] = 99;
  EXPECT_THAT([&] { Scene scene(m, {}, "bad.ply"); }, ThrowsMessage<Error>(HasSubstr("bad.ply")));
}

// Degenerate (zero-area) triangles are accepted and never hit.
TEST(Scene, DegenerateTrianglesAreNeverHit) {
  mesh::Mesh m;
  m.positions = {{0, 0, 1}, {1, 0, 1}, {2, 0, 1}, {0, 0, 1}};
  m.faces = {{0, 1, 2}, {0, 3, 1}};
  Scene scene(m);
  float t, u, v;
  EXPECT_EQ(IntersectRay(scene, {0.5f, 0, 0}, {0, 0, 1}, 0, 100, &t, &u, &v), kNoHit);
  EXPECT_EQ(scene.FaceNormal(0), mesh::Vec3f::Zero());
}

TEST(Scene, ComputesAreaWeightedNormalsWhenTheMeshHasNone) {
  mesh::Mesh m = test_scenes::MakeGrid(-1, 1, -1, 1, 2.0f, 3);
  Scene scene(m);
  const auto& normals = scene.VertexNormals();
  ASSERT_EQ(normals.size(), m.positions.size());
  for (const auto& n : normals) EXPECT_NEAR((n - mesh::Vec3f(0, 0, 1)).norm(), 0.0f, 1e-6f);
}

}  // namespace
}  // namespace meshloc::render
