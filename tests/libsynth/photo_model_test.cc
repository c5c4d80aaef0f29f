#include "libsynth/photo_model.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "librender/render.h"
#include "librender/scene.h"
#include "librender/texture.h"
#include "libsynth/camera_placement.h"
#include "tests/libsynth/synth_test_world.h"
#include "tests/support/test_support.h"

namespace meshloc::synth {
namespace {

using ::testing::HasSubstr;

// The courtyard with its renderer, flat gray texture by default so that
// pixel values depend on the lighting only.
struct Rig {
  test_world::Courtyard courtyard;
  render::Scene scene;
  render::Renderer renderer;
  explicit Rig(bool flat = true)
      : courtyard(flat),
        scene(courtyard.mesh),
        renderer(scene, {render::MipTexture::FromImage(courtyard.textures[0])}) {}
};

// Options without noise, blur or exposure jitter: a deterministic model.
PhotoModelOptions Clean() {
  PhotoModelOptions o;
  o.exposure_jitter_stops = 0;
  o.day_blur_sigma_px = 0;
  o.night_blur_sigma_px = 0;
  o.day_read_noise = o.day_shot_noise = o.night_read_noise = o.night_shot_noise = 0;
  return o;
}

// Looking straight down at the paving from 8 m above (-2, -2) (camera x =
// world +x, y = world -y, z = world -z), so the image shows flat ground with
// the pillar's shadow.
PhotoRequest TopDown(const Eigen::Vector3f& sun) {
  PhotoRequest r;
  r.camera = Camera::Create(CameraModelId::kPinhole, 200, 200, {150, 150, 100, 100});
  Eigen::Matrix3d world_from_cam;
  world_from_cam << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  r.cam_from_world = PoseFromCenter(Eigen::Quaterniond(world_from_cam.transpose()), {-2, -2, 8});
  r.sun_direction = sun;
  return r;
}

float LinearAt(const mesh::ImageU8& img, int x, int y, int c) {
  return SrgbToLinear(img.at(x, y, c) / 255.0f);
}

// The pixel of a world point in a request's camera.
Eigen::Vector2d PixelOf(const PhotoRequest& r, const Eigen::Vector3d& p) {
  return *r.camera.ProjectPoint(r.cam_from_world * p);
}

TEST(Srgb, RoundTripsAndMatchesTheStandard) {
  for (int i = 0; i <= 255; ++i) {
    const float s = i / 255.0f;
    EXPECT_NEAR(LinearToSrgb(SrgbToLinear(s)), s, 1e-5f);
  }
  // IEC 61966-2-1: 0.5 sRGB is 0.21404 linear.
  EXPECT_NEAR(SrgbToLinear(0.5f), 0.21404f, 1e-4f);
}

TEST(PhotoModel, PillarCastsAShadowWhereTheSunIsBlocked) {
  Rig rig;
  // Sun from +x at 45 deg elevation: the 4 m pillar at x in [-0.5, 0.5]
  // shades the ground for x in [-4.5, -0.5] (|y| < 0.5).
  const Eigen::Vector3f sun = SunDirection(0.0, 45.0);
  PhotoModelOptions o = Clean();
  o.day_target_mean = 0.35f;  // brighter shadow: finer relative quantization
  const PhotoRenderer renderer(rig.renderer, {}, o, 1);
  const PhotoRequest request = TopDown(sun);
  const Photo photo = renderer.Render(request);
  const Eigen::Vector2d shadow = PixelOf(request, {-3.0, 0.0, 0.0});
  const Eigen::Vector2d lit = PixelOf(request, {-3.0, -2.5, 0.0});
  // Up-facing ground: shadow gets sky only, lit gets sky + sun * cos 45.
  for (int c = 0; c < 3; ++c) {
    const float expected = (o.sky_intensity * o.sky_color[c] + o.sun_intensity * std::sqrt(0.5f) * o.sun_color[c]) /
                           (o.sky_intensity * o.sky_color[c]);
    const float measured = LinearAt(photo.image, int(lit.x()), int(lit.y()), c) /
                           LinearAt(photo.image, int(shadow.x()), int(shadow.y()), c);
    // Rounding to 8 bits moves the shadowed value (about 0.06 linear, sRGB
    // 0.28) by up to half a level, 1.4 % in linear, and the lit one by 0.5 %.
    EXPECT_NEAR(measured / expected, 1.0, 0.03) << "channel " << c;
  }
  // The depth and normal buffers are librender's: ground at 8 m.
  EXPECT_NEAR(photo.depth[size_t(int(lit.y())) * 200 + int(lit.x())], 8.0f, 1e-3f);
}

TEST(PhotoModel, NightIsDarkerAndLampsLightWarmly) {
  Rig rig;
  PhotoRequest request;
  request.camera = Camera::Create(CameraModelId::kPinhole, 160, 120, {120, 120, 80, 60});
  // Facing the +x wall from (4, 0, 1.6); the lamp at (10, 0, 4) lights it.
  request.cam_from_world = LookAtYawPitchRoll({4, 0, 1.6}, 0, 0, 0);
  const PhotoRenderer renderer(rig.renderer, rig.courtyard.lamps, Clean(), 1);
  request.condition = LightingCondition::kDay;
  const Photo day = renderer.Render(request);
  request.condition = LightingCondition::kNight;
  const Photo night = renderer.Render(request);
  double day_sum = 0, night_sum = 0, night_r = 0, night_b = 0;
  for (size_t i = 0; i < day.image.pixels.size(); i += 3) {
    day_sum += day.image.pixels[i] + day.image.pixels[i + 1] + day.image.pixels[i + 2];
    night_sum += night.image.pixels[i] + night.image.pixels[i + 1] + night.image.pixels[i + 2];
    night_r += night.image.pixels[i];
    night_b += night.image.pixels[i + 2];
  }
  // Night target mean 0.045 vs day 0.2 (linear): clearly darker, and the
  // sodium-like lamp makes it red over blue.
  EXPECT_LT(night_sum, 0.7 * day_sum);
  EXPECT_GT(night_r, 1.5 * night_b);
}

TEST(PhotoModel, NoiseMatchesTheSensorModel) {
  Rig rig;
  PhotoModelOptions o = Clean();
  o.day_read_noise = 0.01f;
  o.day_shot_noise = 0.002f;
  const PhotoRenderer renderer(rig.renderer, {}, o, 5);
  const PhotoRequest request = TopDown(SunDirection(0.0, 89.0));  // no visible shadow near the lit patch
  const Photo photo = renderer.Render(request);
  const Eigen::Vector2d centre = PixelOf(request, {-3.0, -4.0, 0.0});
  // A 40 x 40 patch of flat, evenly lit ground: its spread is the noise.
  std::vector<double> values;
  for (int y = -20; y < 20; ++y) {
    for (int x = -20; x < 20; ++x) values.push_back(LinearAt(photo.image, int(centre.x()) + x, int(centre.y()) + y, 1));
  }
  double mean = 0, var = 0;
  for (double v : values) mean += v;
  mean /= values.size();
  for (double v : values) var += (v - mean) * (v - mean);
  var /= values.size() - 1;
  const double expected = std::sqrt(o.day_shot_noise * mean + o.day_read_noise * o.day_read_noise);
  // 1600 samples: the sample std has a relative error of 1/sqrt(2 * 1600)
  // = 1.8 %; 8-bit quantization adds (0.003 / sqrt 12)^2, negligible; the
  // Irwin-Hall approximation has exactly unit variance. Allow 8 %.
  EXPECT_NEAR(std::sqrt(var) / expected, 1.0, 0.08) << "mean " << mean;
}

TEST(PhotoModel, SamePhotoTwiceAndDifferentNoisePerImage) {
  Rig rig(false);
  const PhotoRenderer renderer(rig.renderer, rig.courtyard.lamps, PhotoModelOptions(), 3);
  PhotoRequest request = TopDown(SunDirection(30.0, 40.0));
  const Photo a = renderer.Render(request);
  const Photo b = renderer.Render(request);
  EXPECT_EQ(a.image.pixels, b.image.pixels);
  request.image_key = 1;
  const Photo c = renderer.Render(request);
  EXPECT_NE(a.image.pixels, c.image.pixels);
}

TEST(PhotoModel, DistortedCameraRendersEveryPixel) {
  Rig rig(false);
  const PhotoRenderer renderer(rig.renderer, {}, PhotoModelOptions(), 3);
  PhotoRequest request;
  request.camera = Camera::Create(CameraModelId::kSimpleRadial, 120, 90, {100, 60, 45, -0.06});
  request.cam_from_world = LookAtYawPitchRoll({0, -5, 1.6}, 90, 0, 0);
  const Photo photo = renderer.Render(request);
  // Every pixel of the view inside the courtyard hits a wall or the ground
  // (the upper rows may see sky over the 8 m walls).
  size_t hits = 0;
  for (float z : photo.depth) hits += z > 0;
  EXPECT_GT(hits, photo.depth.size() * 6 / 10);
}

TEST(PhotoModelOptions, BadFieldsAreNamed) {
  PhotoModelOptions o;
  o.day_target_mean = 0;
  EXPECT_THAT(testing::ErrorOf([&] { o.Check(); }), HasSubstr("day_target_mean"));
  o = PhotoModelOptions();
  o.sun_color = Eigen::Vector3f(1, -1, 1);
  EXPECT_THAT(testing::ErrorOf([&] { o.Check(); }), HasSubstr("sun_color"));
  EXPECT_THAT(testing::ErrorOf([] { LightingConditionFromString("dusk"); }), HasSubstr("dusk"));
}

}  // namespace
}  // namespace meshloc::synth
