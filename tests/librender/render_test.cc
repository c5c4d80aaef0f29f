#include "librender/render.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "librender/ray_queries.h"
#include "librender/scene.h"
#include "tests/librender/test_scenes.h"

namespace meshloc::render {
namespace {

using test_scenes::LookingDownZ;
using test_scenes::MakeGrid;
using test_scenes::MakePinhole;
using test_scenes::MakeSphere;
using ::testing::HasSubstr;

RenderOptions SingleThread() {
  RenderOptions options;
  options.num_threads = 1;
  return options;
}

// A tilted view of the plane z = 10: z-depth of every pixel is
// (10 - C.z) / w.z with w = R^T (x_n, y_n, 1), exact up to float rounding
// (~1e-7 relative), so 1e-4 relative is the bound with a wide margin.
TEST(RenderDepth, PlaneAtKnownDistanceMatchesClosedForm) {
  mesh::Mesh plane = MakeGrid(-100, 100, -100, 100, 10.0f, 4);
  Scene scene(plane);
  Renderer renderer(scene);
  const Camera camera = MakePinhole(64, 48, 50.0);
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(0.2, Eigen::Vector3d(1, 0.5, 0).normalized()));
  const Rigid3 pose = PoseFromCenter(rotation, Eigen::Vector3d(0.3, -0.2, 1.0));
  const RenderOutput out = renderer.Render(camera, pose, {RenderStyle::kDepth}, SingleThread());
  ASSERT_EQ(out.depth.size(), 64u * 48u);
  const Eigen::Matrix3d world_from_cam = pose.rotation.toRotationMatrix().transpose();
  const Eigen::Vector3d center = CameraCenter(pose);
  for (int y = 0; y < 48; ++y) {
    for (int x = 0; x < 64; ++x) {
      const Eigen::Vector3d d((x + 0.5 - 32) / 50.0, (y + 0.5 - 24) / 50.0, 1.0);
      const double expected = (10.0 - center.z()) / (world_from_cam * d).z();
      ASSERT_NEAR(out.depth[y * 64 + x], expected, 1e-4 * expected) << "pixel " << x << "," << y;
    }
  }
  EXPECT_EQ(out.stats.hits, 64u * 48u);
}

// Sphere of radius 1 at distance 5, 400 x 200 segments: the facets lie inside
// the sphere by at most the sagitta r (1 - cos(pi / 400)) = 3.1e-5, which at
// incidence cos >= 0.6 (rays within 0.8 r of the centre) changes a depth of
// about 4 by <= 5.2e-5 / 4 = 1.3e-5 relative, below the 1e-4 bound.
TEST(RenderDepth, SphereMatchesClosedForm) {
  mesh::Mesh sphere = MakeSphere({0, 0, 5}, 1.0f, 200, 400);
  Scene scene(sphere);
  Renderer renderer(scene);
  const Camera camera = MakePinhole(80, 80, 200.0);
  const RenderOutput out = renderer.Render(camera, LookingDownZ({0, 0, 0}), {RenderStyle::kDepth}, SingleThread());
  int checked = 0;
  for (int y = 0; y < 80; ++y) {
    for (int x = 0; x < 80; ++x) {
      const Eigen::Vector3d d((x + 0.5 - 40) / 200.0, (y + 0.5 - 40) / 200.0, 1.0);
      const Eigen::Vector3d c(0, 0, 5);
      const double b = d.dot(c);
      const double disc = b * b - d.squaredNorm() * (c.squaredNorm() - 1.0);
      const double perpendicular = (c - b / d.squaredNorm() * d).norm();
      if (disc < 0) {
        if (perpendicular > 1.01) {
          EXPECT_EQ(out.depth[y * 80 + x], 0.0f) << x << "," << y;
        }
        continue;
      }
      if (perpendicular > 0.8) continue;
      const double expected = (b - std::sqrt(disc)) / d.squaredNorm();
      EXPECT_NEAR(out.depth[y * 80 + x], expected, 1e-4 * expected) << x << "," << y;
      ++checked;
    }
  }
  EXPECT_GT(checked, 500);
}

// z-depth, not ray length: a depth pixel's 3D point (z * (x_n, y_n, 1))
// projects back onto the pixel centre.
TEST(RenderDepth, PointsProjectBackOntoPixelCentres) {
  mesh::Mesh sphere = MakeSphere({0.3f, -0.2f, 4}, 1.5f, 60, 120);
  Scene scene(sphere);
  Renderer renderer(scene);
  const Camera camera = Camera::Create(CameraModelId::kPinhole, 50, 40, {60.0, 62.0, 24.0, 21.0});
  const Rigid3 pose = PoseFromCenter(Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitY())),
                                     Eigen::Vector3d(0.1, 0.0, -0.5));
  const RenderOutput out = renderer.Render(camera, pose, {RenderStyle::kDepth}, SingleThread());
  const Rigid3 world_from_cam = pose.Inverse();
  int hits = 0;
  for (int y = 0; y < 40; ++y) {
    for (int x = 0; x < 50; ++x) {
      const float z = out.depth[y * 50 + x];
      if (z == 0.0f) continue;
      ++hits;
      const Eigen::Vector2d pixel(x + 0.5, y + 0.5);
      const Eigen::Vector2d n = *camera.CamFromImg(pixel);
      const Eigen::Vector3d point_in_world = world_from_cam * (double(z) * Eigen::Vector3d(n.x(), n.y(), 1.0));
      const auto back = camera.ProjectPoint(pose * point_in_world);
      ASSERT_TRUE(back.has_value());
      // Float ray parameters: 1e-6 relative of ~60 px offsets.
      EXPECT_NEAR(back->x(), pixel.x(), 1e-3);
      EXPECT_NEAR(back->y(), pixel.y(), 1e-3);
    }
  }
  EXPECT_GT(hits, 500);
}

// A distorted camera renders through Camera::CamFromImg: the plane depth is
// still (10 - 1) in the normalized direction's z = 1 frame.
TEST(RenderDepth, DistortedCameraUsesUnprojectedRays) {
  mesh::Mesh plane = MakeGrid(-100, 100, -100, 100, 10.0f);
  Scene scene(plane);
  Renderer renderer(scene);
  const Camera camera = Camera::Create(CameraModelId::kSimpleRadial, 40, 30, {40.0, 20.0, 15.0, 0.1});
  const RenderOutput out = renderer.Render(camera, LookingDownZ({0, 0, 1}), {RenderStyle::kDepth}, SingleThread());
  for (float z : out.depth) EXPECT_NEAR(z, 9.0f, 9e-4f);
}

TEST(RenderDepth, RescalesToMaxSide) {
  mesh::Mesh plane = MakeGrid(-100, 100, -100, 100, 10.0f);
  Scene scene(plane);
  Renderer renderer(scene);
  RenderOptions options = SingleThread();
  options.max_side = 50;
  const RenderOutput out = renderer.Render(
      MakePinhole(200, 100, 100.0), LookingDownZ({0, 0, 0}), {RenderStyle::kDepth, RenderStyle::kMask}, options);
  EXPECT_EQ(out.camera.width, 50u);
  EXPECT_EQ(out.camera.height, 25u);
  EXPECT_EQ(out.depth.size(), 50u * 25u);
  EXPECT_EQ(out.images.at(RenderStyle::kMask).width, 50);
}

// Two separate quads, red on x < 0 and blue on x > 0 at z = 5: every pixel
// whose centre ray lands more than one pixel footprint from an edge has
// exactly its quad's color; pixels beyond |x| > 2 are background.
TEST(RenderColored, TwoColorMeshHasExpectedPixels) {
  mesh::Mesh m = MakeGrid(-2, 0, -2, 2, 5.0f);
  m.colors.assign(m.positions.size(), {255, 0, 0});
  mesh::Mesh blue = MakeGrid(0, 2, -2, 2, 5.0f);
  blue.colors.assign(blue.positions.size(), {0, 0, 255});
  test_scenes::Append(blue, &m);
  Scene scene(m);
  Renderer renderer(scene);
  RenderOptions options = SingleThread();
  options.background = {10, 20, 30};
  const Camera camera = MakePinhole(60, 40, 40.0);
  const RenderOutput out = renderer.Render(camera, LookingDownZ({0, 0, 0}), {RenderStyle::kColored}, options);
  const mesh::ImageU8& img = out.images.at(RenderStyle::kColored);
  ASSERT_EQ(img.channels, 3);
  int red = 0, blue_count = 0, bg = 0;
  const double footprint = 5.0 / 40.0;  // world units per pixel at z = 5
  for (int y = 0; y < 40; ++y) {
    for (int x = 0; x < 60; ++x) {
      const double wx = (x + 0.5 - 30) / 40.0 * 5.0;
      const double wy = (y + 0.5 - 20) / 40.0 * 5.0;
      const bool near_edge =
          std::abs(wx) < footprint || std::abs(std::abs(wx) - 2) < footprint || std::abs(std::abs(wy) - 2) < footprint;
      if (near_edge) continue;
      const bool inside = std::abs(wx) < 2 && std::abs(wy) < 2;
      std::array<int, 3> expected = !inside  ? std::array<int, 3>{10, 20, 30}
                                    : wx < 0 ? std::array<int, 3>{255, 0, 0}
                                             : std::array<int, 3>{0, 0, 255};
      (!inside ? bg : wx < 0 ? red : blue_count)++;
      for (int c = 0; c < 3; ++c) ASSERT_EQ(img.at(x, y, c), expected[c]) << x << "," << y << " c" << c;
    }
  }
  EXPECT_GT(red, 20);
  EXPECT_GT(blue_count, 20);
  EXPECT_GT(bg, 20);
}

// Supersampling box-filters k*k sub-pixel samples: a pixel straddling the
// red/blue boundary at its exact middle gets half of each.
TEST(RenderColored, SupersamplingAveragesSubPixelSamples) {
  mesh::Mesh m = MakeGrid(-2, 0, -2, 2, 5.0f);
  m.colors.assign(m.positions.size(), {255, 0, 0});
  mesh::Mesh blue = MakeGrid(0, 2, -2, 2, 5.0f);
  blue.colors.assign(blue.positions.size(), {0, 0, 255});
  test_scenes::Append(blue, &m);
  Scene scene(m);
  Renderer renderer(scene);
  RenderOptions options = SingleThread();
  options.spp = 4;
  // cx = 30.5 puts the boundary x = 0 through the middle of column 30, so
  // its 2 x 2 samples at x = 30.25 and 30.75 fall one on each side.
  const Camera camera = Camera::Create(CameraModelId::kPinhole, 61, 40, {10.0, 10.0, 30.5, 20.0});
  const RenderOutput out = renderer.Render(camera, LookingDownZ({0, 0, 0}), {RenderStyle::kColored}, options);
  const mesh::ImageU8& img = out.images.at(RenderStyle::kColored);
  EXPECT_EQ(img.at(30, 20, 0), 128);
  EXPECT_EQ(img.at(30, 20, 2), 128);
  EXPECT_EQ(img.at(28, 20, 0), 255);
  EXPECT_EQ(out.stats.extra_rays, 4u * 61u * 40u);
}

// A plane facing the camera (camera-frame normal (0, 0, -1)) receives only
// the two yellow lights: n . l = -cos(112 deg) + -cos(-129 deg).
TEST(RenderTricolor, FrontalPlaneGetsTheTwoYellowLights) {
  mesh::Mesh plane = MakeGrid(-100, 100, -100, 100, 10.0f);
  Scene scene(plane);
  Renderer renderer(scene);
  const RenderOptions options = SingleThread();
  const RenderOutput out =
      renderer.Render(MakePinhole(8, 8, 10.0), LookingDownZ({0, 0, 0}), {RenderStyle::kTricolor}, options);
  const double deg = std::numbers::pi / 180.0;
  const double lambert = -std::cos(112 * deg) - std::cos(-129 * deg);
  const auto& t = options.tricolor;
  const mesh::ImageU8& img = out.images.at(RenderStyle::kTricolor);
  for (int c = 0; c < 3; ++c) {
    const double expected = 255.0 * std::min(1.0, lambert * t.yellow_intensity * t.yellow_color[c]);
    EXPECT_NEAR(img.at(4, 4, c), expected, 1.0) << "channel " << c;
  }
}

// A floor seen from above-front: its normal points up in the camera (-y), so
// the blue light adds blue_intensity * cos(tilt).
TEST(RenderTricolor, UpFacingSurfaceGetsTheBlueLight) {
  // World: floor y = 1 (camera y is down, so the floor is below the camera),
  // normal -y towards the camera; camera looks along +z.
  mesh::Mesh floor;
  floor.positions = {{-100, 1, 0}, {100, 1, 0}, {100, 1, 200}, {-100, 1, 200}};
  floor.faces = {{0, 2, 1}, {0, 3, 2}};
  Scene scene(floor);
  Renderer renderer(scene);
  const RenderOptions options = SingleThread();
  // Pixel row below the centre sees the floor.
  const RenderOutput out =
      renderer.Render(MakePinhole(9, 9, 4.0), LookingDownZ({0, 0, 0}), {RenderStyle::kTricolor}, options);
  const auto& t = options.tricolor;
  const mesh::ImageU8& img = out.images.at(RenderStyle::kTricolor);
  // Normal (0, -1, 0): yellow lights are horizontal (n . l = 0), blue is n . (0, -1, 0) = 1.
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(img.at(4, 8, c), 255.0 * t.blue_intensity * t.blue_color[c], 1.0) << "channel " << c;
  }
}

TEST(RenderNormal, EncodesCameraFacingNormal) {
  mesh::Mesh plane = MakeGrid(-100, 100, -100, 100, 10.0f);
  Scene scene(plane);
  Renderer renderer(scene);
  const RenderOutput out =
      renderer.Render(MakePinhole(8, 8, 10.0), LookingDownZ({0, 0, 0}), {RenderStyle::kNormal}, SingleThread());
  const mesh::ImageU8& img = out.images.at(RenderStyle::kNormal);
  // (0, 0, -1) -> (128, 128, 0).
  EXPECT_EQ(img.at(3, 3, 0), 128);
  EXPECT_EQ(img.at(3, 3, 1), 128);
  EXPECT_EQ(img.at(3, 3, 2), 0);
}

TEST(RenderAo, InterpolatesTheAoScalarAsGray) {
  mesh::Mesh plane = MakeGrid(-100, 100, -100, 100, 10.0f);
  plane.AddVertexScalar("ao", 0.5f);
  Scene scene(plane);
  Renderer renderer(scene);
  const RenderOutput out =
      renderer.Render(MakePinhole(8, 8, 10.0), LookingDownZ({0, 0, 0}), {RenderStyle::kAo}, SingleThread());
  EXPECT_EQ(out.images.at(RenderStyle::kAo).at(2, 5, 1), 128);
}

mesh::ImageU8 Checker(int size, int cell) {
  mesh::ImageU8 img(size, size, 3);
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const uint8_t v = ((x / cell + y / cell) % 2) ? 255 : 0;
      for (int c = 0; c < 3; ++c) img.at(x, y, c) = v;
    }
  }
  return img;
}

mesh::Mesh TexturedQuad(float half, float z) {
  mesh::Mesh quad;
  quad.positions = {{-half, -half, z}, {half, -half, z}, {half, half, z}, {-half, half, z}};
  quad.faces = {{0, 1, 2}, {0, 2, 3}};
  // Camera y is down and world y = camera y here, so v = 1 at y = -half (top).
  auto uv = [half](const mesh::Vec3f& p) {
    return mesh::Vec2f((p.x() + half) / (2 * half), (half - p.y()) / (2 * half));
  };
  for (const auto& f : quad.faces) {
    for (uint32_t v : f) quad.wedge_uvs.push_back(uv(quad.positions[v]));
  }
  quad.textures = {{"checker.png"}};
  return quad;
}

// Magnified: a 32 x 32 texture of 4 x 4 cells viewed on 40 px shows each
// cell's color inside the cell (bilinear between texels of one cell). Minified: a 1-texel checker of 256 x 256 texels
// shrunk onto ~16 pixels averages to mid gray through the mip levels (a point sample would be 0 or 255).
TEST(RenderTextured, MagnifiedAndMinifiedChecker) {
  mesh::Mesh quad = TexturedQuad(1.0f, 5.0f);
  Scene scene(quad);
  std::vector<MipTexture> big;
  big.push_back(MipTexture::FromImage(Checker(32, 8)));
  Renderer magnified(scene, std::move(big));
  const RenderOutput out =
      magnified.Render(MakePinhole(40, 40, 100.0), LookingDownZ({0, 0, 0}), {RenderStyle::kTextured}, SingleThread());
  const mesh::ImageU8& img = out.images.at(RenderStyle::kTextured);
  // The quad spans the 40 px; cell (0, 0) (black) is the top-left 10 x 10.
  EXPECT_EQ(img.at(5, 5, 0), 0);
  EXPECT_EQ(img.at(15, 5, 0), 255);
  EXPECT_EQ(img.at(5, 15, 0), 255);
  EXPECT_EQ(img.at(15, 15, 0), 0);
  EXPECT_EQ(img.at(35, 25, 0), 255);

  std::vector<MipTexture> fine;
  fine.push_back(MipTexture::FromImage(Checker(256, 1)));
  Renderer minified(scene, std::move(fine));
  const RenderOutput small =
      minified.Render(MakePinhole(40, 40, 40.0), LookingDownZ({0, 0, 0}), {RenderStyle::kTextured}, SingleThread());
  const mesh::ImageU8& s = small.images.at(RenderStyle::kTextured);
  for (int y = 15; y < 25; ++y) {
    for (int x = 15; x < 25; ++x) EXPECT_NEAR(s.at(x, y, 0), 127.5, 3.0) << x << "," << y;
  }
}

TEST(RenderErrors, StyleTheMeshCannotRender) {
  mesh::Mesh plane = MakeGrid(-1, 1, -1, 1, 5.0f);
  Scene scene(plane, {}, "plain.ply");
  Renderer renderer(scene);
  const Camera camera = MakePinhole(8, 8, 10.0);
  auto expect_error = [&](RenderStyle style, const std::string& what) {
    try {
      renderer.Render(camera, LookingDownZ({0, 0, 0}), {style}, SingleThread());
      ADD_FAILURE() << "no error for " << RenderStyleToString(style);
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), HasSubstr("plain.ply"));
      EXPECT_THAT(e.what(), HasSubstr("style '" + RenderStyleToString(style) + "'"));
      EXPECT_THAT(e.what(), HasSubstr(what));
    }
  };
  expect_error(RenderStyle::kTextured, "no texture coordinates");
  expect_error(RenderStyle::kColored, "no vertex colors");
  expect_error(RenderStyle::kAo, "no per-vertex scalar 'ao'");
}

TEST(RenderErrors, BadOptionsAndStyles) {
  mesh::Mesh plane = MakeGrid(-1, 1, -1, 1, 5.0f);
  Scene scene(plane);
  Renderer renderer(scene);
  RenderOptions options;
  options.spp = 3;
  EXPECT_THAT(
      [&] {
        renderer.Render(MakePinhole(8, 8, 10.0), LookingDownZ({0, 0, 0}), {RenderStyle::kDepth}, options);
      },
      ::testing::ThrowsMessage<Error>(HasSubstr("spp")));
  EXPECT_THAT([] { ParseRenderStyles("depth,shiny"); }, ::testing::ThrowsMessage<Error>(HasSubstr("'shiny'")));
  EXPECT_THAT([] { ParseRenderStyles("depth,depth"); }, ::testing::ThrowsMessage<Error>(HasSubstr("twice")));
  EXPECT_EQ(ParseRenderStyles("depth,tricolor,mask"),
            (std::vector<RenderStyle>{RenderStyle::kDepth, RenderStyle::kTricolor, RenderStyle::kMask}));
}

// Documented empty output: a camera looking away from the mesh.
TEST(RenderErrors, CameraSeeingNothingGivesEmptyOutput) {
  mesh::Mesh plane = MakeGrid(-1, 1, -1, 1, 5.0f);
  plane.colors.assign(plane.positions.size(), {200, 200, 200});
  Scene scene(plane);
  Renderer renderer(scene);
  const Rigid3 away = PoseFromCenter(Eigen::Quaterniond(Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitY())),
                                     Eigen::Vector3d(0, 0, 0));
  const RenderOutput out = renderer.Render(MakePinhole(16, 16, 10.0),
                                           away,
                                           {RenderStyle::kDepth, RenderStyle::kMask, RenderStyle::kColored},
                                           SingleThread());
  EXPECT_EQ(out.stats.hits, 0u);
  for (float z : out.depth) ASSERT_EQ(z, 0.0f);
  for (uint8_t m : out.images.at(RenderStyle::kMask).pixels) ASSERT_EQ(m, 0);
  for (uint8_t c : out.images.at(RenderStyle::kColored).pixels) ASSERT_EQ(c, 0);
}

// Tiles are written by one thread each and packets do not change hits: the
// output is identical for 1 and 2 threads and for packets of 1 and 16.
TEST(RenderDeterminism, SameImagesForAnyThreadCountAndPacketSize) {
  mesh::Mesh sphere = MakeSphere({0, 0, 4}, 1.5f, 40, 80);
  sphere.colors.resize(sphere.positions.size());
  for (size_t i = 0; i < sphere.colors.size(); ++i) {
    sphere.colors[i] = {static_cast<uint8_t>(i * 7), static_cast<uint8_t>(i * 13), static_cast<uint8_t>(i * 29)};
  }
  Scene scene(sphere);
  Renderer renderer(scene);
  const std::vector<RenderStyle> styles{
      RenderStyle::kDepth, RenderStyle::kColored, RenderStyle::kTricolor, RenderStyle::kNormal};
  RenderOptions a = SingleThread();
  a.spp = 4;
  RenderOptions b = a;
  b.num_threads = 2;
  b.packet_size = 1;
  const Camera camera = MakePinhole(70, 50, 60.0);
  const RenderOutput oa = renderer.Render(camera, LookingDownZ({0.1, 0, 0}), styles, a);
  const RenderOutput ob = renderer.Render(camera, LookingDownZ({0.1, 0, 0}), styles, b);
  EXPECT_EQ(oa.depth, ob.depth);
  for (const auto& [style, image] : oa.images) EXPECT_EQ(image.pixels, ob.images.at(style).pixels);
}

TEST(LiftPixels, AgreesWithTheDepthMapAndFlagsMisses) {
  mesh::Mesh sphere = MakeSphere({0, 0, 4}, 1.0f, 60, 120);
  Scene scene(sphere);
  Renderer renderer(scene);
  const Camera camera = MakePinhole(40, 40, 50.0);
  const Rigid3 pose = LookingDownZ({0, 0, 0});
  const RenderOutput out = renderer.Render(camera, pose, {RenderStyle::kDepth}, SingleThread());
  std::vector<Eigen::Vector2d> pixels;
  for (int y = 0; y < 40; y += 3) {
    for (int x = 0; x < 40; x += 3) pixels.emplace_back(x + 0.5, y + 0.5);
  }
  pixels.emplace_back(std::nan(""), 1.0);
  const std::vector<LiftedPoint> lifted = LiftPixels(scene, camera, pose, pixels);
  ASSERT_EQ(lifted.size(), pixels.size());
  int hits = 0;
  for (size_t i = 0; i + 1 < pixels.size(); ++i) {
    const int x = static_cast<int>(pixels[i].x()), y = static_cast<int>(pixels[i].y());
    const float z = out.depth[y * 40 + x];
    ASSERT_EQ(lifted[i].hit, z > 0.0f) << x << "," << y;
    if (!lifted[i].hit) continue;
    ++hits;
    // Same ray up to float rounding of its direction (double here, float in
    // the renderer): 1e-5 relative.
    EXPECT_NEAR(lifted[i].depth, z, 1e-5f * z);
    // On the unit sphere around (0, 0, 4), to the tessellation's sagitta.
    EXPECT_NEAR((lifted[i].point_in_world - Eigen::Vector3d(0, 0, 4)).norm(), 1.0, 2e-3);
    const auto back = camera.ProjectPoint(pose * lifted[i].point_in_world);
    EXPECT_NEAR(back->x(), pixels[i].x(), 1e-3);
    EXPECT_NEAR(back->y(), pixels[i].y(), 1e-3);
  }
  EXPECT_GT(hits, 20);
  EXPECT_FALSE(lifted.back().hit);
  EXPECT_EQ(lifted.back().face, kNoHit);
}

}  // namespace
}  // namespace meshloc::render
