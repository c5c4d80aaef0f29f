#include "libsynth/photo_model.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>

#include "libmesh/error.h"
#include "libsynth/synth_random.h"

namespace meshloc::synth {
namespace {

using Vec3 = Eigen::Vector3f;

Json Vec3ToJson(const Vec3& v) {
  return Json::array({v.x(), v.y(), v.z()});
}

float Luminance(const Vec3& c) {
  return 0.2126f * c.x() + 0.7152f * c.y() + 0.0722f * c.z();
}

// 256-entry sRGB -> linear table and a 4096-entry linear -> sRGB byte table
// (the curve's steepest slope, 12.92, makes a 1/4095 step at most 0.8 of an
// output level, so the table costs no visible precision).
struct SrgbTables {
  std::array<float, 256> to_linear{};
  std::array<uint8_t, 4096> to_byte{};
  SrgbTables() {
    for (int i = 0; i < 256; ++i) to_linear[i] = SrgbToLinear(static_cast<float>(i) / 255.0f);
    for (int i = 0; i < 4096; ++i) {
      const float s = LinearToSrgb(static_cast<float>(i) / 4095.0f);
      to_byte[i] = static_cast<uint8_t>(std::clamp(std::lround(s * 255.0f), 0l, 255l));
    }
  }
};

const SrgbTables& Tables() {
  static const SrgbTables tables;
  return tables;
}

// A ray towards a light from a shaded point; `add` is the irradiance it
// contributes when unoccluded.
struct ShadowRay {
  Vec3 origin;
  Vec3 direction;  // unit
  float tfar = 0.0f;
  uint32_t pixel = 0;
  Vec3 add;
};

// Adds the contribution of every unoccluded ray to irradiance[pixel], tracing
// the rays in Embree packets of 16 (rtcOccluded16: stops at the first hit).
void TraceShadows(RTCScene scene, bool coherent, const std::vector<ShadowRay>& rays, std::vector<Vec3>* irradiance) {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  if (coherent) context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  for (size_t base = 0; base < rays.size(); base += 16) {
    alignas(64) RTCRay16 packet;
    alignas(64) int valid[16];
    const size_t count = std::min<size_t>(16, rays.size() - base);
    for (size_t k = 0; k < 16; ++k) {
      const bool ok = k < count;
      const ShadowRay& r = rays[base + (ok ? k : 0)];
      valid[k] = ok ? -1 : 0;
      packet.org_x[k] = r.origin.x();
      packet.org_y[k] = r.origin.y();
      packet.org_z[k] = r.origin.z();
      packet.dir_x[k] = r.direction.x();
      packet.dir_y[k] = r.direction.y();
      packet.dir_z[k] = r.direction.z();
      packet.tnear[k] = 0.0f;
      packet.tfar[k] = r.tfar;
      packet.time[k] = 0.0f;
      packet.mask[k] = render::kRayMaskAll;
      packet.id[k] = 0;
      packet.flags[k] = 0;
    }
    rtcOccluded16(valid, scene, &context, &packet);
    for (size_t k = 0; k < count; ++k) {
      // Embree sets tfar to -inf for occluded rays.
      if (packet.tfar[k] >= 0.0f) (*irradiance)[rays[base + k].pixel] += rays[base + k].add;
    }
  }
}

// Separable Gaussian blur with clamp-to-edge borders (3 sigma support).
void GaussianBlur(int width, int height, float sigma, std::vector<Vec3>* image) {
  if (sigma <= 0.0f) return;
  const int radius = std::max(1, static_cast<int>(std::ceil(3.0f * sigma)));
  std::vector<float> weights(2 * radius + 1);
  float sum = 0.0f;
  for (int i = -radius; i <= radius; ++i) {
    weights[i + radius] = std::exp(-0.5f * static_cast<float>(i * i) / (sigma * sigma));
    sum += weights[i + radius];
  }
  for (float& w : weights) w /= sum;
  std::vector<Vec3> tmp(image->size());
  const std::vector<Vec3>& src = *image;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      Vec3 acc = Vec3::Zero();
      for (int i = -radius; i <= radius; ++i) {
        const int xx = std::clamp(x + i, 0, width - 1);
        acc += weights[i + radius] * src[size_t(y) * width + xx];
      }
      tmp[size_t(y) * width + x] = acc;
    }
  }
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      Vec3 acc = Vec3::Zero();
      for (int i = -radius; i <= radius; ++i) {
        const int yy = std::clamp(y + i, 0, height - 1);
        acc += weights[i + radius] * tmp[size_t(yy) * width + x];
      }
      (*image)[size_t(y) * width + x] = acc;
    }
  }
}

// An approximately standard normal value from 64 random bits: the sum of
// four 16-bit uniforms (Irwin-Hall, variance 4/12) rescaled to unit
// variance; cheaper than Box-Muller for the millions of noise samples of a
// photo, and its tails (|x| <= 2 sqrt 3) do not matter for sensor noise.
float IrwinHallNormal(uint64_t bits) {
  float sum = 0.0f;
  for (int i = 0; i < 4; ++i) sum += static_cast<float>((bits >> (16 * i)) & 0xFFFF) * (1.0f / 65536.0f);
  return (sum - 2.0f) * 1.7320508f;
}

// Highlights above the knee are compressed smoothly towards 1 instead of
// clipping hard (a film-like shoulder).
float Shoulder(float v) {
  constexpr float kKnee = 0.8f;
  if (v <= kKnee) return v;
  return kKnee + (1.0f - kKnee) * (1.0f - std::exp(-(v - kKnee) / (1.0f - kKnee)));
}

void CheckColor(const Vec3& c, const char* field) {
  ThrowUnless(c.allFinite() && c.minCoeff() >= 0.0f, {"", -1, field}, "must be finite and >= 0");
}

void CheckNonNegative(float v, const char* field) {
  ThrowUnless(std::isfinite(v) && v >= 0.0f, {"", -1, field}, "must be finite and >= 0");
}

}  // namespace

std::string LightingConditionToString(LightingCondition condition) {
  return condition == LightingCondition::kDay ? "day" : "night";
}

LightingCondition LightingConditionFromString(const std::string& name) {
  if (name == "day") return LightingCondition::kDay;
  if (name == "night") return LightingCondition::kNight;
  throw Error({"", -1, "condition"}, "unknown lighting condition '" + name + "' (expected day or night)");
}

Eigen::Vector3f SunDirection(double azimuth_deg, double elevation_deg) {
  const double az = azimuth_deg * std::numbers::pi / 180.0;
  const double el = elevation_deg * std::numbers::pi / 180.0;
  return Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)).cast<float>();
}

float SrgbToLinear(float srgb) {
  return srgb <= 0.04045f ? srgb / 12.92f : std::pow((srgb + 0.055f) / 1.055f, 2.4f);
}

float LinearToSrgb(float linear) {
  linear = std::clamp(linear, 0.0f, 1.0f);
  return linear <= 0.0031308f ? 12.92f * linear : 1.055f * std::pow(linear, 1.0f / 2.4f) - 0.055f;
}

Eigen::Vector3f DecodeNormal(const uint8_t* rgb) {
  Vec3 n(rgb[0] / 127.5f - 1.0f, rgb[1] / 127.5f - 1.0f, rgb[2] / 127.5f - 1.0f);
  const float len = n.norm();
  return len > 0.0f ? Vec3(n / len) : Vec3(0.0f, 0.0f, -1.0f);
}

void PhotoModelOptions::Check() const {
  CheckColor(sun_color, "sun_color");
  CheckColor(sky_color, "sky_color");
  CheckColor(bounce_color, "bounce_color");
  CheckColor(sky_zenith, "sky_zenith");
  CheckColor(sky_horizon, "sky_horizon");
  CheckColor(lamp_color, "lamp_color");
  CheckColor(moon_color, "moon_color");
  CheckColor(night_sky_zenith, "night_sky_zenith");
  CheckColor(night_sky_horizon, "night_sky_horizon");
  CheckNonNegative(sun_intensity, "sun_intensity");
  CheckNonNegative(sky_intensity, "sky_intensity");
  CheckNonNegative(bounce_intensity, "bounce_intensity");
  CheckNonNegative(lamp_intensity, "lamp_intensity");
  CheckNonNegative(lamp_glow, "lamp_glow");
  CheckNonNegative(lamp_glow_radius_m, "lamp_glow_radius_m");
  CheckNonNegative(lamp_clearance_m, "lamp_clearance_m");
  CheckNonNegative(moon_intensity, "moon_intensity");
  CheckNonNegative(shadow_bias_m, "shadow_bias_m");
  CheckNonNegative(exposure_jitter_stops, "exposure_jitter_stops");
  CheckNonNegative(day_read_noise, "day_read_noise");
  CheckNonNegative(day_shot_noise, "day_shot_noise");
  CheckNonNegative(night_read_noise, "night_read_noise");
  CheckNonNegative(night_shot_noise, "night_shot_noise");
  ThrowUnless(std::isfinite(lamp_radius_m) && lamp_radius_m > 0.0f, {"", -1, "lamp_radius_m"}, "must be > 0");
  ThrowUnless(day_target_mean > 0.0f && day_target_mean <= 1.0f, {"", -1, "day_target_mean"}, "must be in (0, 1]");
  ThrowUnless(
      night_target_mean > 0.0f && night_target_mean <= 1.0f, {"", -1, "night_target_mean"}, "must be in (0, 1]");
  ThrowUnless(exposure_jitter_stops <= 4.0f, {"", -1, "exposure_jitter_stops"}, "must be <= 4");
  ThrowUnless(
      day_blur_sigma_px >= 0.0f && day_blur_sigma_px <= 10.0f, {"", -1, "day_blur_sigma_px"}, "must be in [0, 10]");
  ThrowUnless(night_blur_sigma_px >= 0.0f && night_blur_sigma_px <= 10.0f,
              {"", -1, "night_blur_sigma_px"},
              "must be in [0, 10]");
}

Json PhotoModelOptions::ToJson() const {
  return Json{{"sun_color", Vec3ToJson(sun_color)},
              {"sun_intensity", sun_intensity},
              {"sky_color", Vec3ToJson(sky_color)},
              {"sky_intensity", sky_intensity},
              {"bounce_color", Vec3ToJson(bounce_color)},
              {"bounce_intensity", bounce_intensity},
              {"sky_zenith", Vec3ToJson(sky_zenith)},
              {"sky_horizon", Vec3ToJson(sky_horizon)},
              {"lamp_color", Vec3ToJson(lamp_color)},
              {"lamp_intensity", lamp_intensity},
              {"lamp_radius_m", lamp_radius_m},
              {"lamp_glow_radius_m", lamp_glow_radius_m},
              {"lamp_glow", lamp_glow},
              {"lamp_clearance_m", lamp_clearance_m},
              {"night_shadows", night_shadows},
              {"moon_color", Vec3ToJson(moon_color)},
              {"moon_intensity", moon_intensity},
              {"night_sky_zenith", Vec3ToJson(night_sky_zenith)},
              {"night_sky_horizon", Vec3ToJson(night_sky_horizon)},
              {"shadow_bias_m", shadow_bias_m},
              {"day_target_mean", day_target_mean},
              {"night_target_mean", night_target_mean},
              {"exposure_jitter_stops", exposure_jitter_stops},
              {"day_blur_sigma_px", day_blur_sigma_px},
              {"night_blur_sigma_px", night_blur_sigma_px},
              {"day_read_noise", day_read_noise},
              {"day_shot_noise", day_shot_noise},
              {"night_read_noise", night_read_noise},
              {"night_shot_noise", night_shot_noise}};
}

PhotoRenderer::PhotoRenderer(const render::Renderer& renderer,
                             std::vector<Eigen::Vector3f> lamp_positions,
                             const PhotoModelOptions& options,
                             uint64_t random_seed)
    : renderer_(renderer), lamps_(std::move(lamp_positions)), options_(options), seed_(random_seed) {
  options_.Check();
  renderer_.CheckStyle(render::RenderStyle::kTextured);
}

Photo PhotoRenderer::Render(const PhotoRequest& request) const {
  const auto start = std::chrono::steady_clock::now();
  request.camera.Check();
  const PhotoModelOptions& o = options_;
  const bool night = request.condition == LightingCondition::kNight;

  render::RenderOptions render_options;
  render_options.num_threads = 1;
  render::RenderOutput out =
      renderer_.Render(request.camera,
                       request.cam_from_world,
                       {render::RenderStyle::kDepth, render::RenderStyle::kNormal, render::RenderStyle::kTextured},
                       render_options);
  const int width = static_cast<int>(request.camera.width);
  const int height = static_cast<int>(request.camera.height);
  const size_t num_pixels = size_t(width) * height;
  const mesh::ImageU8& albedo = out.images.at(render::RenderStyle::kTextured);
  const mesh::ImageU8& normals = out.images.at(render::RenderStyle::kNormal);

  Rigid3 pose = request.cam_from_world;
  pose.rotation.normalize();
  const Eigen::Matrix3f world_from_cam = pose.rotation.toRotationMatrix().transpose().cast<float>();
  const Vec3 center = CameraCenter(pose).cast<float>();
  const bool pinhole = !request.camera.HasDistortion();
  const float inv_fx = static_cast<float>(1.0 / request.camera.FocalLengthX());
  const float inv_fy = static_cast<float>(1.0 / request.camera.FocalLengthY());
  const float cx = static_cast<float>(request.camera.PrincipalPointX());
  const float cy = static_cast<float>(request.camera.PrincipalPointY());
  // Camera-frame direction (z = 1) of a pixel centre, the renderer's rays;
  // false outside a distorted camera's valid domain.
  auto cam_direction = [&](int x, int y, Vec3* dir) {
    if (pinhole) {
      *dir = Vec3((static_cast<float>(x) + 0.5f - cx) * inv_fx, (static_cast<float>(y) + 0.5f - cy) * inv_fy, 1.0f);
      return true;
    }
    const auto n = request.camera.CamFromImg(Eigen::Vector2d(x + 0.5, y + 0.5));
    if (!n) return false;
    *dir = Vec3(static_cast<float>(n->x()), static_cast<float>(n->y()), 1.0f);
    return true;
  };

  const Vec3 sun = request.sun_direction.normalized();
  const RTCScene rtc = renderer_.scene().rtc_scene();
  const float radius2 = o.lamp_radius_m * o.lamp_radius_m;
  const float glow2 = o.lamp_glow_radius_m * o.lamp_glow_radius_m;
  const SrgbTables& tables = Tables();

  std::vector<Vec3> radiance(num_pixels, Vec3::Zero());
  std::vector<Vec3> irradiance(size_t(width), Vec3::Zero());
  std::vector<Vec3> emission(size_t(width), Vec3::Zero());  // glowing lamp heads
  std::vector<ShadowRay> shadow_rays;
  // One row at a time: its shadow rays are traced together, which keeps
  // the packets coherent and the buffers small.
  for (int y = 0; y < height; ++y) {
    shadow_rays.clear();
    std::fill(irradiance.begin(), irradiance.end(), Vec3::Zero());
    std::fill(emission.begin(), emission.end(), Vec3::Zero());
    for (int x = 0; x < width; ++x) {
      const size_t i = size_t(y) * width + x;
      Vec3 dir_cam;
      if (!cam_direction(x, y, &dir_cam)) continue;  // outside the lens: black
      const Vec3 dir_world = world_from_cam * dir_cam;
      const float depth = out.depth[i];
      if (depth <= 0.0f) {
        const float up = std::clamp(dir_world.normalized().z(), 0.0f, 1.0f);
        const float t = std::sqrt(up);
        radiance[i] = night ? Vec3((1.0f - t) * o.night_sky_horizon + t * o.night_sky_zenith)
                            : Vec3((1.0f - t) * o.sky_horizon + t * o.sky_zenith);
        continue;
      }
      const Vec3 point = center + depth * dir_world;
      const Vec3 n = world_from_cam * DecodeNormal(&normals.pixels[3 * i]);
      const Vec3 origin = point + o.shadow_bias_m * n;
      const uint32_t xi = static_cast<uint32_t>(x);
      if (!night) {
        irradiance[xi] = o.sky_intensity * 0.5f * (1.0f + n.z()) * o.sky_color +
                         o.bounce_intensity * 0.5f * (1.0f - n.z()) * o.bounce_color;
        const float cos_sun = n.dot(sun);
        if (cos_sun > 0.0f) {
          shadow_rays.push_back(
              {origin, sun, std::numeric_limits<float>::infinity(), xi, o.sun_intensity * cos_sun * o.sun_color});
        }
        continue;
      }
      irradiance[xi] = o.moon_intensity * 0.5f * (1.0f + n.z()) * o.moon_color;
      for (const Vec3& lamp : lamps_) {
        const Vec3 to_lamp = lamp - point;
        const float d2 = to_lamp.squaredNorm();
        if (d2 >= radius2) continue;
        if (d2 < glow2) {
          emission[xi] = o.lamp_glow * o.lamp_color;
          continue;
        }
        const float d = std::sqrt(d2);
        const Vec3 l = to_lamp / d;
        const float cos_l = n.dot(l);
        if (cos_l <= 0.0f) continue;
        const float window = (1.0f - d2 / radius2) * (1.0f - d2 / radius2);
        const Vec3 add = o.lamp_intensity * cos_l * window / std::max(d2, 1.0f) * o.lamp_color;
        if (o.night_shadows && d > o.lamp_clearance_m) {
          shadow_rays.push_back({origin, l, d - o.lamp_clearance_m, xi, add});
        } else {
          irradiance[xi] += add;
        }
      }
    }
    TraceShadows(rtc, !night, shadow_rays, &irradiance);
    for (int x = 0; x < width; ++x) {
      const size_t i = size_t(y) * width + x;
      if (out.depth[i] <= 0.0f) continue;
      const uint8_t* a = &albedo.pixels[3 * i];
      radiance[i] =
          Vec3(tables.to_linear[a[0]], tables.to_linear[a[1]], tables.to_linear[a[2]]).cwiseProduct(irradiance[x]) +
          emission[x];
    }
  }

  // Auto exposure on the mean luminance (summed in double, in pixel order).
  double sum = 0.0;
  for (const Vec3& c : radiance) sum += Luminance(c);
  const double mean = sum / static_cast<double>(std::max<size_t>(num_pixels, 1));
  CounterRng exposure_rng(seed_, RandomPurpose::kExposure, request.image_key);
  const double target = night ? o.night_target_mean : o.day_target_mean;
  const double exposure = target / std::max(mean, 1e-9) * std::exp2(o.exposure_jitter_stops * exposure_rng.Normal());

  GaussianBlur(width, height, night ? o.night_blur_sigma_px : o.day_blur_sigma_px, &radiance);

  const float read = night ? o.night_read_noise : o.day_read_noise;
  const float shot = night ? o.night_shot_noise : o.day_shot_noise;
  Photo photo;
  photo.image = mesh::ImageU8(width, height, 3);
  for (size_t i = 0; i < num_pixels; ++i) {
    CounterRng noise(seed_, RandomPurpose::kSensorNoise, request.image_key, i);
    for (int c = 0; c < 3; ++c) {
      float v = static_cast<float>(radiance[i][c] * exposure);
      v += std::sqrt(shot * std::max(v, 0.0f) + read * read) * IrwinHallNormal(noise.NextU64());
      v = Shoulder(std::clamp(v, 0.0f, 4.0f));
      photo.image.pixels[3 * i + c] = tables.to_byte[std::min(4095, static_cast<int>(v * 4095.0f + 0.5f))];
    }
  }
  photo.depth = std::move(out.depth);
  photo.normal_cam = std::move(out.images.at(render::RenderStyle::kNormal));
  photo.exposure = exposure;
  photo.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return photo;
}

}  // namespace meshloc::synth
