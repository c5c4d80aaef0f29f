#include "libsynth/city_scene.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "libmesh/mesh_io.h"
#include "librender/render.h"
#include "librender/scene.h"
#include "librender/texture.h"
#include "tests/support/test_support.h"

namespace meshloc::synth {
namespace {

using ::testing::HasSubstr;

// The tiny preset, built once for the tests that only read it.
const CityScene& TinyScene() {
  static const CityScene scene = [] {
    CitySceneOptions options = CitySceneOptions::Preset("tiny");
    options.num_threads = 2;
    return BuildCityScene(options);
  }();
  return scene;
}

// A camera at `center` looking horizontally along `forward` (world, z up):
// COLMAP axes x right, y down, z forward.
Rigid3 LookingHorizontally(const Eigen::Vector3d& center, const Eigen::Vector3d& forward) {
  const Eigen::Vector3d z = Eigen::Vector3d(forward.x(), forward.y(), 0.0).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d cam_from_world;
  cam_from_world.row(0) = x;
  cam_from_world.row(1) = y;
  cam_from_world.row(2) = z;
  return PoseFromCenter(Eigen::Quaterniond(cam_from_world), center);
}

void ExpectSameScene(const CityScene& a, const CityScene& b) {
  EXPECT_EQ(a.mesh.positions, b.mesh.positions);
  EXPECT_EQ(a.mesh.faces, b.mesh.faces);
  EXPECT_EQ(a.mesh.normals, b.mesh.normals);
  EXPECT_EQ(a.mesh.colors, b.mesh.colors);
  EXPECT_EQ(a.mesh.wedge_uvs, b.mesh.wedge_uvs);
  EXPECT_EQ(a.mesh.face_texture, b.mesh.face_texture);
  ASSERT_EQ(a.texture_images.size(), b.texture_images.size());
  for (size_t i = 0; i < a.texture_images.size(); ++i) {
    EXPECT_EQ(a.texture_images[i].width, b.texture_images[i].width);
    EXPECT_EQ(a.texture_images[i].pixels, b.texture_images[i].pixels) << "texture " << i;
  }
  EXPECT_EQ(a.lamp_positions, b.lamp_positions);
}

TEST(CitySceneOptions, CheckNamesTheBadField) {
  auto bad = [](auto mutate) {
    CitySceneOptions o;
    mutate(o);
    return testing::ErrorOf([&] { o.Check(); });
  };
  EXPECT_THAT(bad([](CitySceneOptions& o) { o.square_size_m = 10; }), HasSubstr("square_size_m"));
  EXPECT_THAT(bad([](CitySceneOptions& o) { o.square_size_m = std::nan(""); }), HasSubstr("square_size_m"));
  EXPECT_THAT(bad([](CitySceneOptions& o) { o.num_buildings = 7; }), HasSubstr("num_buildings"));
  EXPECT_THAT(bad([](CitySceneOptions& o) { o.num_buildings = 17; }), HasSubstr("num_buildings"));
  EXPECT_THAT(bad([](CitySceneOptions& o) { o.texel_size_m = 0; }), HasSubstr("texel_size_m"));
  EXPECT_THAT(bad([](CitySceneOptions& o) { o.tessellation_m = -1; }), HasSubstr("tessellation_m"));
  EXPECT_THAT(bad([](CitySceneOptions& o) { o.num_threads = -2; }), HasSubstr("num_threads"));
  EXPECT_NO_THROW(CitySceneOptions().Check());
  EXPECT_NO_THROW(CitySceneOptions::Preset("tiny").Check());
  EXPECT_THAT(testing::ErrorOf([] { CitySceneOptions::Preset("huge"); }), HasSubstr("huge"));
  CitySceneOptions o;
  o.num_buildings = 3;
  EXPECT_THAT(testing::ErrorOf([&] { BuildCityScene(o); }), HasSubstr("num_buildings"));
}

TEST(CitySceneOptions, ToJsonHasEveryField) {
  const Json j = CitySceneOptions::Preset("tiny").ToJson();
  for (const char* key :
       {"random_seed", "square_size_m", "num_buildings", "texel_size_m", "tessellation_m", "num_threads"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["square_size_m"], 60.0);
}

TEST(CityScene, TinyPresetCountsAndValidity) {
  const CityScene& scene = TinyScene();
  EXPECT_NO_THROW(scene.mesh.Validate("tiny"));
  EXPECT_EQ(scene.num_buildings, 8);
  EXPECT_GE(scene.mesh.NumFaces(), 20000u);
  EXPECT_LE(scene.mesh.NumFaces(), 400000u);
  ASSERT_EQ(scene.texture_images.size(), 10u);  // 8 buildings + ground + props
  ASSERT_EQ(scene.mesh.textures.size(), 10u);
  EXPECT_EQ(scene.mesh.textures[3].path, "textures/3.png");
  EXPECT_EQ(scene.mesh.colors.size(), scene.mesh.NumVertices());
  EXPECT_EQ(scene.mesh.normals.size(), scene.mesh.NumVertices());
  EXPECT_EQ(scene.mesh.wedge_uvs.size(), 3 * scene.mesh.NumFaces());
  for (int32_t t : scene.mesh.face_texture) {
    ASSERT_GE(t, 0);
    ASSERT_LT(t, 10);
  }
  EXPECT_GE(scene.lamp_positions.size(), 4u);
  EXPECT_GE(scene.num_props, 8);
  for (const mesh::ImageU8& image : scene.texture_images) EXPECT_EQ(image.channels, 3);
  const Json stats = scene.StatsJson();
  EXPECT_EQ(stats["faces"], scene.mesh.NumFaces());
  EXPECT_EQ(stats["buildings"], 8);
  EXPECT_GT(stats["texels"].get<uint64_t>(), 1000000u);
}

// Metric and z up: the ground lies at z = 0 and spans the square and its
// streets (60 m + 2 x 12 m), buildings are storeys of ~3 m (the tallest
// roof below 40 m), and every normal is unit length.
TEST(CityScene, TinySceneIsMetricWithinBounds) {
  const CityScene& scene = TinyScene();
  const auto [lo, hi] = scene.mesh.Bounds();
  EXPECT_FLOAT_EQ(lo.z(), 0.0f);
  EXPECT_NEAR(lo.x(), -42.0f, 1e-3f);
  EXPECT_NEAR(hi.y(), 42.0f, 1e-3f);
  EXPECT_GT(hi.z(), 8.0f);
  EXPECT_LT(hi.z(), 40.0f);
  for (const auto& n : scene.mesh.normals) ASSERT_NEAR(n.norm(), 1.0f, 1e-4f);
  EXPECT_GT(scene.open_area.sizes().minCoeff(), 30.0f);
  EXPECT_LT(scene.open_area.sizes().maxCoeff(), 60.0f);
}

TEST(CityScene, DeterministicForAnyThreadCount) {
  CitySceneOptions options = CitySceneOptions::Preset("tiny");
  options.num_threads = 1;
  const CityScene one = BuildCityScene(options);
  ExpectSameScene(one, TinyScene());  // built with 2 threads
  options.random_seed = 2;
  const CityScene other = BuildCityScene(options);
  EXPECT_NE(other.mesh.positions, one.mesh.positions);
}

TEST(CityScene, WalkableOnlyInTheOpenSquare) {
  const CityScene& scene = TinyScene();
  // Inside every building and prop footprint: not walkable.
  for (const Obstacle2D& o : scene.obstacles) {
    EXPECT_FALSE(scene.IsWalkable(o.center.x(), o.center.y(), 0.0f));
    EXPECT_EQ(o.Distance(o.center.x(), o.center.y()), 0.0f);
  }
  EXPECT_FALSE(scene.IsWalkable(scene.open_area.max().x() + 0.5f, 0.0f, 0.0f));
  EXPECT_FALSE(scene.IsWalkable(0.0f, 1000.0f));
  // Most of the square is free: count a grid of 1 m.
  int walkable = 0, total = 0;
  for (float x = scene.open_area.min().x(); x < scene.open_area.max().x(); x += 1.0f) {
    for (float y = scene.open_area.min().y(); y < scene.open_area.max().y(); y += 1.0f) {
      walkable += scene.IsWalkable(x, y);
      ++total;
    }
  }
  EXPECT_GT(walkable, total / 2);
  // Near the middle (within 10 m of the centre) there is room to stand.
  bool middle = false;
  for (float x = -10.0f; x <= 10.0f && !middle; x += 0.5f) middle = scene.IsWalkable(x, 0.0f, 1.0f);
  EXPECT_TRUE(middle);
}

// A walkable spot really is free: a ray from head height (1.7 m) straight
// down meets the ground (z = 0), not a bench, basin or column, and a ray
// from there straight up meets nothing below 2 m (tree crowns hang higher).
TEST(CityScene, WalkableSpotsAreFreeOfGeometry) {
  const CityScene& scene = TinyScene();
  render::Scene rt(scene.mesh);
  int checked = 0;
  for (float x = scene.open_area.min().x(); x < scene.open_area.max().x(); x += 0.7f) {
    for (float y = scene.open_area.min().y(); y < scene.open_area.max().y(); y += 0.7f) {
      if (!scene.IsWalkable(x, y, 0.3f)) continue;
      float t, u, v;
      const uint32_t down = render::IntersectRay(rt, {x, y, 1.7f}, {0, 0, -1}, 0.0f, 10.0f, &t, &u, &v);
      ASSERT_NE(down, render::kNoHit) << x << "," << y;
      ASSERT_NEAR(t, 1.7f, 1e-4f) << x << "," << y;
      const uint32_t up = render::IntersectRay(rt, {x, y, 0.01f}, {0, 0, 1}, 0.0f, 100.0f, &t, &u, &v);
      if (up != render::kNoHit) {
        ASSERT_GT(t, 2.0f) << x << "," << y;
      }
      ++checked;
    }
  }
  EXPECT_GT(checked, 500);
}

// Texture detail: every texture's mean neighbour difference exceeds 3
// levels (a flat or blurred texture gives < 1), and the facades of two
// buildings differ (mean absolute difference over their common area
// > 10 levels).
TEST(CityScene, TexturesHaveDetailAndDiffer) {
  const CityScene& scene = TinyScene();
  for (size_t t = 0; t < scene.texture_images.size(); ++t) {
    const mesh::ImageU8& im = scene.texture_images[t];
    double sum = 0.0;
    uint64_t n = 0;
    for (int y = 0; y + 1 < im.height; y += 2) {
      for (int x = 0; x + 1 < im.width; x += 2) {
        for (int c = 0; c < 3; ++c) {
          sum += std::abs(im.at(x, y, c) - im.at(x + 1, y, c)) + std::abs(im.at(x, y, c) - im.at(x, y + 1, c));
        }
        n += 6;
      }
    }
    EXPECT_GT(sum / static_cast<double>(n), 3.0) << "texture " << t;
  }
  const mesh::ImageU8& a = scene.texture_images[0];
  const mesh::ImageU8& b = scene.texture_images[1];
  double diff = 0.0;
  const int w = std::min(a.width, b.width), h = std::min(a.height, b.height);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) diff += std::abs(a.at(x, y, 0) - b.at(x, y, 0));
  }
  EXPECT_GT(diff / (w * h), 10.0);
}

// Write -> ReadMesh -> LoadTextures -> render textured: a camera standing
// in the square at 1.6 m looking horizontally at the middle of a side sees
// a facade (more than 90 % hit pixels, detailed), exactly as the in-memory
// scene renders, the colored style (vertex colours = mean albedo) gives
// about the same mean colour as the textured one (within 12 levels), and
// the texture adds detail: a mean horizontal neighbour difference above
// 1.5 levels and 1.5 times that of the vertex colours.
TEST(CityScene, WriteReadRenderRoundTrip) {
  const CityScene& scene = TinyScene();
  testing::ScratchDir dir;
  WriteCityScene(scene, dir.path().string());
  ASSERT_TRUE(std::filesystem::exists(dir.File("scene.ply")));
  for (size_t t = 0; t < scene.texture_images.size(); ++t) {
    ASSERT_TRUE(std::filesystem::exists(dir.path() / ("textures/" + std::to_string(t) + ".png")));
  }
  for (const auto& entry : std::filesystem::recursive_directory_iterator(dir.path())) {
    EXPECT_THAT(entry.path().filename().string(), ::testing::Not(HasSubstr(".tmp-")));
  }
  mesh::Mesh back = mesh::ReadMesh(dir.File("scene.ply"));
  EXPECT_EQ(back.positions, scene.mesh.positions);
  EXPECT_EQ(back.wedge_uvs, scene.mesh.wedge_uvs);
  EXPECT_EQ(back.face_texture, scene.mesh.face_texture);
  ASSERT_EQ(back.textures.size(), scene.mesh.textures.size());
  EXPECT_EQ(back.textures[0].path, "textures/0.png");

  render::Scene rt_back(back);
  render::Renderer from_file(rt_back, render::LoadTextures(back, dir.path().string()));
  std::vector<render::MipTexture> memory_textures;
  for (const auto& image : scene.texture_images) memory_textures.push_back(render::MipTexture::FromImage(image));
  render::Scene rt_memory(scene.mesh);
  render::Renderer from_memory(rt_memory, std::move(memory_textures));

  const Camera camera = Camera::Create(CameraModelId::kPinhole, 320, 240, {250, 250, 160, 120});
  const float y = scene.open_area.min().y() + 2.0f;
  float x = 0.0f;
  while (!scene.IsWalkable(x, y) && x < 20.0f) x += 0.5f;
  ASSERT_TRUE(scene.IsWalkable(x, y));
  const Rigid3 pose = LookingHorizontally({x, y, 1.6}, {0, -1, 0});
  render::RenderOptions options;
  options.num_threads = 2;
  const auto styles = std::vector<render::RenderStyle>{render::RenderStyle::kTextured, render::RenderStyle::kColored};
  const render::RenderOutput out = from_file.Render(camera, pose, styles, options);
  const render::RenderOutput ref = from_memory.Render(camera, pose, styles, options);
  EXPECT_GT(out.stats.hits, 0.9 * 320 * 240);
  const mesh::ImageU8& textured = out.images.at(render::RenderStyle::kTextured);
  EXPECT_EQ(textured.pixels, ref.images.at(render::RenderStyle::kTextured).pixels);
  const mesh::ImageU8& colored = out.images.at(render::RenderStyle::kColored);
  double mean_t = 0.0, mean_c = 0.0, energy = 0.0, energy_c = 0.0;
  for (int yy = 0; yy < 240; ++yy) {
    for (int xx = 0; xx < 320; ++xx) {
      for (int c = 0; c < 3; ++c) {
        mean_t += textured.at(xx, yy, c);
        mean_c += colored.at(xx, yy, c);
        if (xx + 1 < 320) {
          energy += std::abs(textured.at(xx, yy, c) - textured.at(xx + 1, yy, c));
          energy_c += std::abs(colored.at(xx, yy, c) - colored.at(xx + 1, yy, c));
        }
      }
    }
  }
  const double n = 320.0 * 240.0 * 3.0;
  EXPECT_NEAR(mean_t / n, mean_c / n, 12.0);
  EXPECT_GT(energy / n, 1.5);
  EXPECT_GT(energy, 1.5 * energy_c);
  if (std::getenv("MESHLOC_KEEP_TEST_OUTPUT") != nullptr) mesh::WriteImage(textured, dir.File("view.png"));
}

TEST(CityScene, WriteFailureLeavesNoScene) {
  const CityScene& scene = TinyScene();
  testing::ScratchDir dir;
  testing::WriteTextFile(dir.File("blocker"), "a file where the folder should be");
  EXPECT_THAT(testing::ErrorOf([&] { WriteCityScene(scene, dir.File("blocker")); }), HasSubstr("blocker"));
  EXPECT_FALSE(std::filesystem::exists(dir.File("blocker/scene.ply")));
  // A textures folder that cannot hold files: scene.ply is not written.
  std::filesystem::create_directories(dir.path() / "out");
  testing::WriteTextFile(dir.File("out/textures"), "not a folder");
  EXPECT_THAT(testing::ErrorOf([&] { WriteCityScene(scene, dir.File("out")); }), HasSubstr("textures"));
  EXPECT_FALSE(std::filesystem::exists(dir.File("out/scene.ply")));
}

}  // namespace
}  // namespace meshloc::synth
