// The photo model of the synthetic dataset: turns librender's textured
// albedo, depth and normals of one view into a photograph.
//
// Rendering goes through librender (one renderer for the whole suite, so
// photos and later renderings share ray and pixel conventions exactly); this
// file adds what a camera adds to a scene: light and a sensor.
//
//  1. albedo: librender's `textured` style (sRGB texels, trilinear
//     mip-mapped), linearized with the sRGB transfer function;
//  2. irradiance, in linear RGB (arbitrary units, the exposure normalizes):
//       day:   sun * max(0, n.s) * V_sun + sky * (1 + n_z) / 2
//              + bounce * (1 - n_z) / 2,
//       night: moon * (1 + n_z) / 2 + sum over lamps within lamp_radius_m
//              of lamp * max(0, n.l) / max(d, 1)^2 * (1 - (d / radius)^2)^2
//              * V_lamp,
//     with n the camera-facing surface normal, s the unit direction towards
//     the sun, V the ray-cast visibility (Embree rtcOccluded16 packets from
//     the surface point pushed shadow_bias_m along n), so buildings, props
//     and trees cast shadows; misses are sky (a zenith-to-horizon gradient);
//     lamp heads glow (surface points within lamp_glow_radius_m of a lamp);
//  3. auto exposure: the image's mean luminance is scaled to target_mean,
//     times 2^(exposure_jitter_stops * N(0, 1)) per image;
//  4. optics: separable Gaussian blur of sigma blur_sigma_px;
//  5. sensor: additive noise of variance shot_noise * v + read_noise^2 on
//     each linear channel value v (photon shot noise + read noise);
//  6. a soft highlight shoulder above 0.8, clamp, sRGB encoding, 8 bits.
//
// Every random number is drawn from a counter-based hash of (seed, image
// key, pixel, purpose) (synth_random.h), and one photo is rendered on the
// calling thread, so a photo depends only on its inputs.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "libmesh/camera.h"
#include "libmesh/image_io.h"
#include "libmesh/json_io.h"
#include "libmesh/rigid3.h"
#include "librender/render.h"

namespace meshloc::synth {

enum class LightingCondition { kDay, kNight };
// "day" / "night"; FromString throws meshloc::Error for anything else.
std::string LightingConditionToString(LightingCondition condition);
LightingCondition LightingConditionFromString(const std::string& name);

// Unit vector towards the sun: azimuth counter-clockwise from world +x in
// the ground plane, elevation above the horizon (degrees).
Eigen::Vector3f SunDirection(double azimuth_deg, double elevation_deg);

struct PhotoModelOptions {
  // Day light (linear RGB, relative units).
  Eigen::Vector3f sun_color{1.00f, 0.93f, 0.82f};
  float sun_intensity = 3.2f;
  Eigen::Vector3f sky_color{0.55f, 0.68f, 0.95f};
  float sky_intensity = 0.75f;
  Eigen::Vector3f bounce_color{0.60f, 0.55f, 0.48f};  // light reflected by the paving
  float bounce_intensity = 0.25f;
  // Radiance of a sky pixel at the zenith and at the horizon (day).
  Eigen::Vector3f sky_zenith{0.45f, 0.62f, 1.05f};
  Eigen::Vector3f sky_horizon{1.10f, 1.15f, 1.20f};

  // Night light.
  Eigen::Vector3f lamp_color{1.00f, 0.62f, 0.30f};  // sodium-like, warm
  float lamp_intensity = 9.0f;                      // irradiance at 1 m, facing the lamp
  float lamp_radius_m = 30.0f;                      // lamps farther than this contribute nothing
  float lamp_glow_radius_m = 0.45f;                 // surface within this of a lamp is the glowing head
  float lamp_glow = 12.0f;                          // radiance of the glowing head
  // Shadow rays stop this far before the lamp so the lamp's own head does
  // not shadow it.
  float lamp_clearance_m = 0.5f;
  bool night_shadows = true;  // ray-cast lamp shadows (the dominant night cost)
  Eigen::Vector3f moon_color{0.35f, 0.45f, 0.75f};
  float moon_intensity = 0.05f;
  Eigen::Vector3f night_sky_zenith{0.004f, 0.006f, 0.015f};
  Eigen::Vector3f night_sky_horizon{0.030f, 0.025f, 0.030f};  // town glow

  // Shadow ray origin offset along the normal, metres.
  float shadow_bias_m = 0.02f;

  // Exposure and sensor, per condition.
  float day_target_mean = 0.20f;  // mean linear luminance after exposure
  float night_target_mean = 0.045f;
  float exposure_jitter_stops = 0.25f;
  float day_blur_sigma_px = 0.45f;   // optics: a slight softness (0 = none)
  float night_blur_sigma_px = 1.1f;  // night: longer exposure, hand shake
  float day_read_noise = 0.004f;     // standard deviation, linear units
  float day_shot_noise = 0.0015f;    // variance per unit signal
  float night_read_noise = 0.012f;
  float night_shot_noise = 0.006f;

  // Throws meshloc::Error naming the bad field.
  void Check() const;
  Json ToJson() const;
};

struct PhotoRequest {
  Camera camera;
  Rigid3 cam_from_world;
  LightingCondition condition = LightingCondition::kDay;
  // Unit direction towards the sun, world frame (day only).
  Eigen::Vector3f sun_direction = SunDirection(135.0, 40.0);
  // Distinguishes the random streams of photos made with the same seed
  // (e.g. the image index, with queries offset); any value.
  uint64_t image_key = 0;
};

struct Photo {
  mesh::ImageU8 image;       // RGB, sRGB-encoded
  std::vector<float> depth;  // z-depth per pixel, world units, 0 = sky (librender's depth)
  mesh::ImageU8 normal_cam;  // librender's `normal` style: camera-facing normal in the camera frame
  double exposure = 1.0;     // the scale applied to the linear radiance
  double seconds = 0.0;      // wall time of Render
};

class PhotoRenderer {
 public:
  // `renderer` must hold the textures of its scene's mesh and outlive this.
  // Throws meshloc::Error for options that fail Check() or a mesh without
  // texture coordinates.
  PhotoRenderer(const render::Renderer& renderer,
                std::vector<Eigen::Vector3f> lamp_positions,
                const PhotoModelOptions& options,
                uint64_t random_seed);

  // Renders one photo on the calling thread (librender with one thread), so
  // photos of a dataset can be rendered in parallel. Throws meshloc::Error
  // for a camera that fails Camera::Check.
  Photo Render(const PhotoRequest& request) const;

  const PhotoModelOptions& options() const { return options_; }

 private:
  const render::Renderer& renderer_;
  std::vector<Eigen::Vector3f> lamps_;
  PhotoModelOptions options_;
  uint64_t seed_;
};

// The sRGB transfer function and its inverse on [0, 1].
float SrgbToLinear(float srgb);
float LinearToSrgb(float linear);

// The camera-frame unit normal encoded in a pixel of librender's `normal`
// style ((n + 1) / 2 * 255).
Eigen::Vector3f DecodeNormal(const uint8_t* rgb);

}  // namespace meshloc::synth
