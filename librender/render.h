// Ray-cast renderers: depth, normal, colored, textured, ao, tricolor, mask.
//
// One call renders any set of styles of one view from a single pass of
// primary rays (one ray through each pixel centre, shared by every style),
// plus spp - 1 extra sub-pixel rays a pixel for the color styles when
// supersampling. Work is split into square tiles run in parallel with TBB;
// each tile traces its rays in Embree packets of 16 (measured faster than
// rtcIntersect1 on one core: docs/RENDER.md) and every output pixel is written
// by exactly one tile, so the images do not depend on the thread count.
//
// Rays: for a pinhole camera the ray of pixel (x, y) is
// R^T ((x - cx) / fx, (y - cy) / fy, 1) from the camera centre, so the ray
// parameter of a hit *is* its z-depth along the optical axis (DESIGN.md's
// depth maps); a camera with distortion unprojects each pixel with
// Camera::CamFromImg (pixels outside its valid domain are misses).
// Pixel centres are at (i + 0.5, j + 0.5) (COLMAP convention).
//
// Shading conventions (defaults in docs/RENDER.md):
//  - depth: float z-depth in world units, 0 = no hit.
//  - mask: 255 where a surface is hit, 0 elsewhere.
//  - normal: the interpolated vertex normal (Scene::VertexNormals) in the
//    camera frame, turned to face the camera, written as (n + 1) / 2 * 255.
//  - colored: barycentric interpolation of the vertex colors (as stored, sRGB).
//  - textured: trilinear mip-mapped lookup at the interpolated wedge UV;
//    faces with texture index -1 get `untextured_color`.
//  - ao: the interpolated per-vertex scalar "ao" (in [0, 1]) as gray.
//  - tricolor: Lambertian shading of the interpolated normal (turned to face
//    the camera) by three directional lights fixed to the camera (MeshLoc
//    supplementary, "Tricolor rendering scheme"): see TricolorOptions.
// Pixels that hit nothing get `background` in the image styles. A view that
// sees no surface is not an error: it yields all-zero depth and mask and
// background images (RenderStats::hits = 0).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "libmesh/camera.h"
#include "libmesh/depth_map_io.h"
#include "libmesh/image_io.h"
#include "libmesh/json_io.h"
#include "libmesh/rigid3.h"
#include "librender/scene.h"
#include "librender/texture.h"

namespace meshloc::render {

enum class RenderStyle { kDepth, kNormal, kColored, kTextured, kAo, kTricolor, kMask };
// "depth", "normal", "colored", "textured", "ao", "tricolor", "mask".
std::string RenderStyleToString(RenderStyle style);
RenderStyle RenderStyleFromString(const std::string& name);
// "depth,colored" -> {kDepth, kColored}; throws on an unknown or repeated name.
std::vector<RenderStyle> ParseRenderStyles(const std::string& comma_separated);
// Styles whose pixels are averaged over the spp sub-pixel samples.
bool IsColorStyle(RenderStyle style);

// The tricolor lights, in the camera frame (x right, y down, z forward).
// Directions point from the surface towards the light; a surface with unit
// normal n receives color * intensity * max(0, n . direction) from each.
// The paper gives the geometry and only "slightly blue" / "slightly yellow"
// for the colors; the defaults below are ours (docs/RENDER.md).
struct TricolorOptions {
  // The blue light lies on the camera's vertical axis, above the camera
  // (towards -y), so it lights surfaces facing up in the image.
  Eigen::Vector3f blue_color{0.85f, 0.90f, 1.00f};
  float blue_intensity = 0.55f;
  // The yellow lights lie in the camera's horizontal (x-z) plane at these
  // angles from the positive optical axis, positive towards +x (a right-handed
  // rotation about +y): 112 deg is right and behind the camera, -129 deg left
  // and behind it, so both light the surfaces facing the camera.
  Eigen::Vector3f yellow_color{1.00f, 0.95f, 0.80f};
  float yellow_intensity = 0.55f;
  float yellow_angle_1_deg = 112.0f;
  float yellow_angle_2_deg = -129.0f;

  void Check() const;
  Json ToJson() const;
  // {direction, color * intensity} for the three lights.
  std::array<std::pair<Eigen::Vector3f, Eigen::Vector3f>, 3> Lights() const;
};

struct RenderOptions {
  // Renders the camera rescaled to this max side length (DESIGN.md); 0 = the
  // camera's own size. Never upscales.
  uint64_t max_side = 0;
  // Samples per pixel for the color styles: a perfect square k*k, sampled
  // on a regular k x k sub-pixel grid and box-filtered. depth, normal and
  // mask always use the single pixel-centre ray (averaging depths across an
  // edge would invent surfaces).
  int spp = 1;
  int num_threads = 0;  // 0 = all cores
  int tile_size = 16;   // pixels, square tiles; a multiple of 4
  // Rays per Embree call: 1 (rtcIntersect1) or 16 (rtcIntersect16).
  int packet_size = 16;
  mesh::Rgb8 background{0, 0, 0};
  mesh::Rgb8 untextured_color{128, 128, 128};
  TricolorOptions tricolor;

  // Throws meshloc::Error naming the bad field.
  void Check() const;
  // The options that change pixels (for cache keys and depth map headers).
  Json ToJson() const;
};

struct RenderStats {
  uint64_t primary_rays = 0;                        // pixel-centre rays
  uint64_t extra_rays = 0;                          // supersampling rays
  uint64_t hits = 0;                                // pixel-centre rays that hit the mesh
  double seconds = 0.0;                             // wall time of the whole call
  double trace_cpu_seconds = 0.0;                   // summed over threads
  std::map<RenderStyle, double> shade_cpu_seconds;  // per style, summed over threads

  Json ToJson() const;
};

struct RenderOutput {
  Camera camera;  // the camera actually rendered (after max_side)
  Rigid3 cam_from_world;
  std::vector<float> depth;                     // width * height when kDepth was requested
  std::map<RenderStyle, mesh::ImageU8> images;  // RGB, or 1 channel for mask
  RenderStats stats;
};

class Renderer {
 public:
  // `scene` (and its mesh) must outlive the renderer; `textures` are indexed
  // like mesh.textures (LoadTextures).
  explicit Renderer(const Scene& scene, std::vector<MipTexture> textures = {});

  const Scene& scene() const { return scene_; }

  // Throws meshloc::Error naming the scene's source when the mesh lacks what
  // `style` needs: colored without vertex colors, textured without wedge UVs
  // or loaded textures, ao without the vertex scalar "ao".
  void CheckStyle(RenderStyle style) const;

  // Renders `styles` (no repeats) of the view. Throws for a camera that fails
  // Camera::Check, bad options, or a style CheckStyle rejects.
  RenderOutput Render(const Camera& camera,
                      const Rigid3& cam_from_world,
                      const std::vector<RenderStyle>& styles,
                      const RenderOptions& options) const;

 private:
  const Scene& scene_;
  std::vector<MipTexture> textures_;
};

// The depth of `output` as a DepthMap with DESIGN.md's header attributes.
mesh::DepthMap ToDepthMap(const RenderOutput& output, const std::string& mesh_hash, const std::string& options_json);

}  // namespace meshloc::render
