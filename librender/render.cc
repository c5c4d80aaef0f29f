#include "librender/render.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <numbers>
#include <set>
#include <sstream>

#include "libmesh/error.h"

namespace meshloc::render {
namespace {

using mesh::Vec3f;
using Clock = std::chrono::steady_clock;

constexpr RenderStyle kAllStyles[] = {RenderStyle::kDepth,
                                      RenderStyle::kNormal,
                                      RenderStyle::kColored,
                                      RenderStyle::kTextured,
                                      RenderStyle::kAo,
                                      RenderStyle::kTricolor,
                                      RenderStyle::kMask};
constexpr int kNumStyles = 7;

int StyleIndex(RenderStyle style) {
  return static_cast<int>(style);
}

Json Vec3ToJson(const Eigen::Vector3f& v) {
  return Json::array({v.x(), v.y(), v.z()});
}

// The rays of one view: pixel position -> world direction whose ray
// parameter is z-depth (see render.h).
struct ViewRays {
  const Camera* camera = nullptr;
  bool pinhole = true;
  float inv_fx = 1, inv_fy = 1, cx = 0, cy = 0;
  Eigen::Matrix3f world_from_cam;
  Eigen::Matrix3f cam_from_world;
  Vec3f origin;

  ViewRays(const Camera& cam, const Rigid3& pose) : camera(&cam) {
    pinhole = !cam.HasDistortion();
    inv_fx = static_cast<float>(1.0 / cam.FocalLengthX());
    inv_fy = static_cast<float>(1.0 / cam.FocalLengthY());
    cx = static_cast<float>(cam.PrincipalPointX());
    cy = static_cast<float>(cam.PrincipalPointY());
    const Eigen::Matrix3d r = pose.rotation.toRotationMatrix();
    cam_from_world = r.cast<float>();
    world_from_cam = r.transpose().cast<float>();
    origin = CameraCenter(pose).cast<float>();
  }

  // Direction in the camera frame with z = 1; false outside the camera's
  // valid (invertible) domain.
  bool CamDirection(double px, double py, Vec3f* dir_cam) const {
    if (pinhole) {
      *dir_cam = Vec3f((static_cast<float>(px) - cx) * inv_fx, (static_cast<float>(py) - cy) * inv_fy, 1.0f);
      return true;
    }
    const auto normalized = camera->CamFromImg(Eigen::Vector2d(px, py));
    if (!normalized) return false;
    *dir_cam = Vec3f(static_cast<float>(normalized->x()), static_cast<float>(normalized->y()), 1.0f);
    return true;
  }
};

// Per-tile ray and hit arrays (structure of arrays, reused across tiles).
struct TileRays {
  std::vector<Vec3f> dir;  // world
  std::vector<uint8_t> valid;
  std::vector<float> t, u, v;
  std::vector<uint32_t> prim;

  void Resize(size_t n) {
    dir.resize(n);
    valid.resize(n);
    t.resize(n);
    u.resize(n);
    v.resize(n);
    prim.resize(n);
  }
};

void TraceRays(RTCScene scene, const Vec3f& origin, size_t n, int packet_size, TileRays* rays) {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  if (packet_size == 16) {
    for (size_t base = 0; base < n; base += 16) {
      alignas(64) RTCRayHit16 rh;
      alignas(64) int valid[16];
      const size_t count = std::min<size_t>(16, n - base);
      for (size_t k = 0; k < 16; ++k) {
        const bool ok = k < count && rays->valid[base + k];
        valid[k] = ok ? -1 : 0;
        const Vec3f& d = ok ? rays->dir[base + k] : rays->dir[base];
        rh.ray.org_x[k] = origin.x();
        rh.ray.org_y[k] = origin.y();
        rh.ray.org_z[k] = origin.z();
        rh.ray.dir_x[k] = d.x();
        rh.ray.dir_y[k] = d.y();
        rh.ray.dir_z[k] = d.z();
        rh.ray.tnear[k] = 0.0f;
        rh.ray.tfar[k] = std::numeric_limits<float>::infinity();
        rh.ray.time[k] = 0.0f;
        rh.ray.mask[k] = kRayMaskAll;
        rh.ray.id[k] = 0;
        rh.ray.flags[k] = 0;
        rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
        rh.hit.primID[k] = RTC_INVALID_GEOMETRY_ID;
      }
      rtcIntersect16(valid, scene, &context, &rh);
      for (size_t k = 0; k < count; ++k) {
        const bool hit = valid[k] != 0 && rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID;
        rays->prim[base + k] = hit ? rh.hit.primID[k] : kNoHit;
        rays->t[base + k] = rh.ray.tfar[k];
        rays->u[base + k] = rh.hit.u[k];
        rays->v[base + k] = rh.hit.v[k];
      }
    }
    return;
  }
  for (size_t i = 0; i < n; ++i) {
    rays->prim[i] = kNoHit;
    if (!rays->valid[i]) continue;
    RTCRayHit rh;
    rh.ray.org_x = origin.x();
    rh.ray.org_y = origin.y();
    rh.ray.org_z = origin.z();
    rh.ray.dir_x = rays->dir[i].x();
    rh.ray.dir_y = rays->dir[i].y();
    rh.ray.dir_z = rays->dir[i].z();
    rh.ray.tnear = 0.0f;
    rh.ray.tfar = std::numeric_limits<float>::infinity();
    rh.ray.time = 0.0f;
    rh.ray.mask = kRayMaskAll;
    rh.ray.id = 0;
    rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene, &context, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;
    rays->prim[i] = rh.hit.primID;
    rays->t[i] = rh.ray.tfar;
    rays->u[i] = rh.hit.u;
    rays->v[i] = rh.hit.v;
  }
}

// Everything a tile needs, shared read-only by all tiles of one view.
struct ViewContext {
  const Scene* scene = nullptr;
  const std::vector<MipTexture>* textures = nullptr;
  const RenderOptions* options = nullptr;
  ViewRays rays;
  int width = 0, height = 0;
  bool want[kNumStyles] = {};
  bool any_color = false;
  const std::vector<Vec3f>* normals = nullptr;
  const std::vector<float>* ao = nullptr;
  std::array<std::pair<Eigen::Vector3f, Eigen::Vector3f>, 3> lights;
  float* depth = nullptr;
  mesh::ImageU8* images[kNumStyles] = {};
};

struct Timers {
  std::atomic<int64_t> trace_ns{0};
  std::atomic<int64_t> shade_ns[kNumStyles] = {};
  std::atomic<uint64_t> hits{0};
  std::atomic<uint64_t> extra_rays{0};
};

int64_t NanosSince(Clock::time_point start) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - start).count();
}

Vec3f InterpolatedNormal(const ViewContext& ctx, uint32_t prim, float u, float v) {
  const mesh::Face& f = ctx.scene->mesh().faces[prim];
  const auto& n = *ctx.normals;
  Vec3f normal = (1.0f - u - v) * n[f[0]] + u * n[f[1]] + v * n[f[2]];
  const float len = normal.norm();
  if (len > 0.0f) return normal / len;
  return ctx.scene->FaceNormal(prim);
}

// The interpolated normal in the camera frame, turned to face the camera.
Vec3f CameraFacingNormal(const ViewContext& ctx, uint32_t prim, float u, float v, const Vec3f& dir_world) {
  Vec3f n = InterpolatedNormal(ctx, prim, u, v);
  if (n.dot(dir_world) > 0.0f) n = -n;
  return ctx.rays.cam_from_world * n;
}

// Barycentrics (u, v) of the point where the ray origin + s d meets the
// plane of face `prim` (ray differentials for texture LOD).
bool PlaneBarycentrics(const mesh::Mesh& m, uint32_t prim, const Vec3f& o, const Vec3f& d, float* bu, float* bv) {
  const mesh::Face& f = m.faces[prim];
  const Vec3f& p0 = m.positions[f[0]];
  const Vec3f e1 = m.positions[f[1]] - p0;
  const Vec3f e2 = m.positions[f[2]] - p0;
  const Vec3f n = e1.cross(e2);
  const float denom = d.dot(n);
  const float nn = n.squaredNorm();
  if (denom == 0.0f || nn == 0.0f) return false;
  const float s = (p0 - o).dot(n) / denom;
  const Vec3f q = o + s * d - p0;
  *bu = q.cross(e2).dot(n) / nn;
  *bv = e1.cross(q).dot(n) / nn;
  return std::isfinite(*bu) && std::isfinite(*bv);
}

Eigen::Vector3f ShadeTextured(
    const ViewContext& ctx, uint32_t prim, float u, float v, const Vec3f& dir_cam, float sample_spacing_px) {
  const mesh::Mesh& m = ctx.scene->mesh();
  const int32_t tex = m.face_texture.empty() ? 0 : m.face_texture[prim];
  if (tex < 0) {
    const auto& c = ctx.options->untextured_color;
    return Eigen::Vector3f(c[0], c[1], c[2]);
  }
  const MipTexture& texture = (*ctx.textures)[tex];
  const mesh::Vec2f* uv = &m.wedge_uvs[3 * size_t(prim)];
  auto uv_at = [&](float bu, float bv) -> mesh::Vec2f { return (1.0f - bu - bv) * uv[0] + bu * uv[1] + bv * uv[2]; };
  const mesh::Vec2f uv0 = uv_at(u, v);
  // Ray differentials one sample to the right and one down: their UV offsets
  // in texels give the footprint (pinhole differentials also for distorted
  // cameras, where distortion changes them by a few percent at most).
  float footprint = 0.0f;
  const Vec3f ddx = ctx.rays.world_from_cam * Vec3f(sample_spacing_px * ctx.rays.inv_fx, 0.0f, 0.0f);
  const Vec3f ddy = ctx.rays.world_from_cam * Vec3f(0.0f, sample_spacing_px * ctx.rays.inv_fy, 0.0f);
  const Vec3f d = ctx.rays.world_from_cam * dir_cam;
  const Eigen::Vector2f scale(static_cast<float>(texture.width()), static_cast<float>(texture.height()));
  float bu, bv;
  if (PlaneBarycentrics(m, prim, ctx.rays.origin, d + ddx, &bu, &bv)) {
    footprint = std::max(footprint, (uv_at(bu, bv) - uv0).cwiseProduct(scale).norm());
  }
  if (PlaneBarycentrics(m, prim, ctx.rays.origin, d + ddy, &bu, &bv)) {
    footprint = std::max(footprint, (uv_at(bu, bv) - uv0).cwiseProduct(scale).norm());
  }
  return texture.Sample(uv0.x(), uv0.y(), footprint);
}

// RGB in [0, 255] of a color style at a hit.
Eigen::Vector3f ShadeColor(const ViewContext& ctx,
                           RenderStyle style,
                           uint32_t prim,
                           float u,
                           float v,
                           const Vec3f& dir_world,
                           const Vec3f& dir_cam,
                           float sample_spacing_px) {
  const mesh::Mesh& m = ctx.scene->mesh();
  const mesh::Face& f = m.faces[prim];
  const float w0 = 1.0f - u - v;
  switch (style) {
    case RenderStyle::kColored: {
      Eigen::Vector3f c = Eigen::Vector3f::Zero();
      for (int k = 0; k < 3; ++k) {
        c[k] = w0 * m.colors[f[0]][k] + u * m.colors[f[1]][k] + v * m.colors[f[2]][k];
      }
      return c;
    }
    case RenderStyle::kTextured:
      return ShadeTextured(ctx, prim, u, v, dir_cam, sample_spacing_px);
    case RenderStyle::kAo: {
      const auto& ao = *ctx.ao;
      const float g = 255.0f * std::clamp(w0 * ao[f[0]] + u * ao[f[1]] + v * ao[f[2]], 0.0f, 1.0f);
      return Eigen::Vector3f(g, g, g);
    }
    case RenderStyle::kTricolor: {
      const Vec3f n = CameraFacingNormal(ctx, prim, u, v, dir_world);
      Eigen::Vector3f c = Eigen::Vector3f::Zero();
      for (const auto& [direction, color] : ctx.lights) c += std::max(0.0f, n.dot(direction)) * color;
      return 255.0f * c.cwiseMin(1.0f);
    }
    default:
      return Eigen::Vector3f::Zero();
  }
}

uint8_t ToByte(float x) {
  return static_cast<uint8_t>(std::clamp(x + 0.5f, 0.0f, 255.0f));
}

// Fills the tile's rays for sub-pixel offset (ox, oy) in pixels.
size_t MakeTileRays(const ViewContext& ctx,
                    int x0,
                    int y0,
                    int x1,
                    int y1,
                    double ox,
                    double oy,
                    TileRays* rays,
                    std::vector<Vec3f>* dir_cam) {
  size_t n = 0;
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x, ++n) {
      Vec3f dc;
      const bool ok = ctx.rays.CamDirection(x + ox, y + oy, &dc);
      rays->valid[n] = ok;
      (*dir_cam)[n] = ok ? dc : Vec3f(0, 0, 1);
      rays->dir[n] = ctx.rays.world_from_cam * (*dir_cam)[n];
    }
  }
  return n;
}

void RenderTile(const ViewContext& ctx, int x0, int y0, int x1, int y1, Timers* timers) {
  const RenderOptions& opt = *ctx.options;
  const size_t n = size_t(x1 - x0) * (y1 - y0);
  thread_local TileRays rays;
  thread_local std::vector<Vec3f> dir_cam;
  rays.Resize(n);
  dir_cam.resize(n);
  const auto& bg = opt.background;

  auto start = Clock::now();
  MakeTileRays(ctx, x0, y0, x1, y1, 0.5, 0.5, &rays, &dir_cam);
  TraceRays(ctx.scene->rtc_scene(), ctx.rays.origin, n, opt.packet_size, &rays);
  timers->trace_ns += NanosSince(start);

  uint64_t hits = 0;
  for (size_t i = 0; i < n; ++i) hits += rays.prim[i] != kNoHit;
  timers->hits += hits;

  const int tw = x1 - x0;
  if (ctx.want[StyleIndex(RenderStyle::kDepth)]) {
    start = Clock::now();
    for (size_t i = 0; i < n; ++i) {
      const int x = x0 + static_cast<int>(i) % tw, y = y0 + static_cast<int>(i) / tw;
      ctx.depth[size_t(y) * ctx.width + x] = rays.prim[i] == kNoHit ? 0.0f : rays.t[i];
    }
    timers->shade_ns[StyleIndex(RenderStyle::kDepth)] += NanosSince(start);
  }
  if (ctx.want[StyleIndex(RenderStyle::kMask)]) {
    start = Clock::now();
    mesh::ImageU8& img = *ctx.images[StyleIndex(RenderStyle::kMask)];
    for (size_t i = 0; i < n; ++i) {
      img.at(x0 + static_cast<int>(i) % tw, y0 + static_cast<int>(i) / tw, 0) = rays.prim[i] == kNoHit ? 0 : 255;
    }
    timers->shade_ns[StyleIndex(RenderStyle::kMask)] += NanosSince(start);
  }
  if (ctx.want[StyleIndex(RenderStyle::kNormal)]) {
    start = Clock::now();
    mesh::ImageU8& img = *ctx.images[StyleIndex(RenderStyle::kNormal)];
    for (size_t i = 0; i < n; ++i) {
      const int x = x0 + static_cast<int>(i) % tw, y = y0 + static_cast<int>(i) / tw;
      if (rays.prim[i] == kNoHit) {
        for (int c = 0; c < 3; ++c) img.at(x, y, c) = bg[c];
        continue;
      }
      const Vec3f nc = CameraFacingNormal(ctx, rays.prim[i], rays.u[i], rays.v[i], rays.dir[i]);
      for (int c = 0; c < 3; ++c) img.at(x, y, c) = ToByte((nc[c] + 1.0f) * 127.5f);
    }
    timers->shade_ns[StyleIndex(RenderStyle::kNormal)] += NanosSince(start);
  }
  if (!ctx.any_color) return;

  const int k = static_cast<int>(std::lround(std::sqrt(static_cast<double>(opt.spp))));
  const float spacing = 1.0f / static_cast<float>(k);
  thread_local std::vector<Eigen::Vector3f> accum[kNumStyles];
  for (RenderStyle style : kAllStyles) {
    if (!ctx.want[StyleIndex(style)] || !IsColorStyle(style)) continue;
    accum[StyleIndex(style)].assign(n, Eigen::Vector3f::Zero());
  }
  for (int sy = 0; sy < k; ++sy) {
    for (int sx = 0; sx < k; ++sx) {
      if (k > 1) {
        start = Clock::now();
        MakeTileRays(ctx, x0, y0, x1, y1, (sx + 0.5) / k, (sy + 0.5) / k, &rays, &dir_cam);
        TraceRays(ctx.scene->rtc_scene(), ctx.rays.origin, n, opt.packet_size, &rays);
        timers->trace_ns += NanosSince(start);
        timers->extra_rays += n;
      }
      for (RenderStyle style : kAllStyles) {
        if (!ctx.want[StyleIndex(style)] || !IsColorStyle(style)) continue;
        start = Clock::now();
        auto& acc = accum[StyleIndex(style)];
        for (size_t i = 0; i < n; ++i) {
          if (rays.prim[i] == kNoHit) {
            acc[i] += Eigen::Vector3f(bg[0], bg[1], bg[2]);
          } else {
            acc[i] += ShadeColor(ctx, style, rays.prim[i], rays.u[i], rays.v[i], rays.dir[i], dir_cam[i], spacing);
          }
        }
        timers->shade_ns[StyleIndex(style)] += NanosSince(start);
      }
    }
  }
  const float inv = 1.0f / static_cast<float>(k * k);
  for (RenderStyle style : kAllStyles) {
    if (!ctx.want[StyleIndex(style)] || !IsColorStyle(style)) continue;
    mesh::ImageU8& img = *ctx.images[StyleIndex(style)];
    const auto& acc = accum[StyleIndex(style)];
    for (size_t i = 0; i < n; ++i) {
      const int x = x0 + static_cast<int>(i) % tw, y = y0 + static_cast<int>(i) / tw;
      for (int c = 0; c < 3; ++c) img.at(x, y, c) = ToByte(acc[i][c] * inv);
    }
  }
}

}  // namespace

std::string RenderStyleToString(RenderStyle style) {
  switch (style) {
    case RenderStyle::kDepth:
      return "depth";
    case RenderStyle::kNormal:
      return "normal";
    case RenderStyle::kColored:
      return "colored";
    case RenderStyle::kTextured:
      return "textured";
    case RenderStyle::kAo:
      return "ao";
    case RenderStyle::kTricolor:
      return "tricolor";
    case RenderStyle::kMask:
      return "mask";
  }
  return "depth";
}

RenderStyle RenderStyleFromString(const std::string& name) {
  for (RenderStyle style : kAllStyles) {
    if (RenderStyleToString(style) == name) return style;
  }
  throw Error({"", -1, "style"},
              "unknown render style '" + name + "' (expected depth, normal, colored, textured, ao, tricolor or mask)");
}

std::vector<RenderStyle> ParseRenderStyles(const std::string& comma_separated) {
  std::vector<RenderStyle> styles;
  std::stringstream in(comma_separated);
  std::string name;
  while (std::getline(in, name, ',')) {
    if (name.empty()) continue;
    const RenderStyle style = RenderStyleFromString(name);
    ThrowUnless(std::find(styles.begin(), styles.end(), style) == styles.end(),
                {"", -1, "style"},
                "render style '" + name + "' is listed twice");
    styles.push_back(style);
  }
  ThrowUnless(!styles.empty(), {"", -1, "style"}, "no render style given");
  return styles;
}

bool IsColorStyle(RenderStyle style) {
  return style == RenderStyle::kColored || style == RenderStyle::kTextured || style == RenderStyle::kAo ||
         style == RenderStyle::kTricolor;
}

void TricolorOptions::Check() const {
  auto color_ok = [](const Eigen::Vector3f& c) { return c.allFinite() && c.minCoeff() >= 0.0f; };
  ThrowUnless(color_ok(blue_color), {"", -1, "tricolor.blue_color"}, "must be finite and >= 0");
  ThrowUnless(color_ok(yellow_color), {"", -1, "tricolor.yellow_color"}, "must be finite and >= 0");
  ThrowUnless(std::isfinite(blue_intensity) && blue_intensity >= 0,
              {"", -1, "tricolor.blue_intensity"},
              "must be finite and >= 0");
  ThrowUnless(std::isfinite(yellow_intensity) && yellow_intensity >= 0,
              {"", -1, "tricolor.yellow_intensity"},
              "must be finite and >= 0");
  ThrowUnless(std::isfinite(yellow_angle_1_deg) && std::isfinite(yellow_angle_2_deg),
              {"", -1, "tricolor.yellow_angle_deg"},
              "must be finite");
}

Json TricolorOptions::ToJson() const {
  return Json{{"blue_color", Vec3ToJson(blue_color)},
              {"blue_intensity", blue_intensity},
              {"yellow_color", Vec3ToJson(yellow_color)},
              {"yellow_intensity", yellow_intensity},
              {"yellow_angle_1_deg", yellow_angle_1_deg},
              {"yellow_angle_2_deg", yellow_angle_2_deg}};
}

std::array<std::pair<Eigen::Vector3f, Eigen::Vector3f>, 3> TricolorOptions::Lights() const {
  constexpr float kDegToRad = std::numbers::pi_v<float> / 180.0f;
  const float a1 = yellow_angle_1_deg * kDegToRad;
  const float a2 = yellow_angle_2_deg * kDegToRad;
  return {{{Eigen::Vector3f(0.0f, -1.0f, 0.0f), blue_color * blue_intensity},
           {Eigen::Vector3f(std::sin(a1), 0.0f, std::cos(a1)), yellow_color * yellow_intensity},
           {Eigen::Vector3f(std::sin(a2), 0.0f, std::cos(a2)), yellow_color * yellow_intensity}}};
}

void RenderOptions::Check() const {
  const int k = static_cast<int>(std::lround(std::sqrt(static_cast<double>(spp))));
  ThrowUnless(spp >= 1 && spp <= 256 && k * k == spp,
              {"", -1, "spp"},
              "must be a perfect square in [1, 256] (1, 4, 9, 16, ...), got " + std::to_string(spp));
  ThrowUnless(num_threads >= 0, {"", -1, "num_threads"}, "must be >= 0 (0 = all cores)");
  ThrowUnless(tile_size >= 4 && tile_size <= 256 && tile_size % 4 == 0,
              {"", -1, "tile_size"},
              "must be a multiple of 4 in [4, 256]");
  ThrowUnless(packet_size == 1 || packet_size == 16, {"", -1, "packet_size"}, "must be 1 or 16");
  tricolor.Check();
}

Json RenderOptions::ToJson() const {
  return Json{{"max_side", max_side},
              {"spp", spp},
              {"background", Json::array({background[0], background[1], background[2]})},
              {"untextured_color", Json::array({untextured_color[0], untextured_color[1], untextured_color[2]})},
              {"tricolor", tricolor.ToJson()}};
}

Json RenderStats::ToJson() const {
  Json shade = Json::object();
  for (const auto& [style, seconds] : shade_cpu_seconds) shade[RenderStyleToString(style)] = seconds;
  const double rays = static_cast<double>(primary_rays + extra_rays);
  return Json{{"primary_rays", primary_rays},
              {"extra_rays", extra_rays},
              {"hits", hits},
              {"seconds", seconds},
              {"trace_cpu_seconds", trace_cpu_seconds},
              {"rays_per_second", seconds > 0 ? rays / seconds : 0.0},
              {"shade_cpu_seconds", shade}};
}

Renderer::Renderer(const Scene& scene, std::vector<MipTexture> textures)
    : scene_(scene), textures_(std::move(textures)) {}

void Renderer::CheckStyle(RenderStyle style) const {
  const mesh::Mesh& m = scene_.mesh();
  const ErrorLocation where{scene_.source(), -1, "style '" + RenderStyleToString(style) + "'"};
  switch (style) {
    case RenderStyle::kColored:
      ThrowUnless(m.HasColors(), where, "the mesh has no vertex colors");
      break;
    case RenderStyle::kTextured:
      ThrowUnless(m.HasWedgeUvs(), where, "the mesh has no texture coordinates (wedge UVs)");
      ThrowUnless(!m.textures.empty(), where, "the mesh names no texture image");
      ThrowUnless(textures_.size() == m.textures.size(),
                  where,
                  "the renderer holds " + std::to_string(textures_.size()) + " textures, the mesh names " +
                      std::to_string(m.textures.size()) + " (load them with LoadTextures)");
      break;
    case RenderStyle::kAo:
      ThrowUnless(
          m.FindVertexScalar("ao") != nullptr, where, "the mesh has no per-vertex scalar 'ao' (bake it with ml-ao)");
      break;
    default:
      break;
  }
}

RenderOutput Renderer::Render(const Camera& camera,
                              const Rigid3& cam_from_world,
                              const std::vector<RenderStyle>& styles,
                              const RenderOptions& options) const {
  const auto start = Clock::now();
  options.Check();
  camera.Check();
  ThrowUnless(cam_from_world.rotation.coeffs().allFinite() && cam_from_world.translation.allFinite(),
              {scene_.source(), -1, "cam_from_world"},
              "pose is not finite");
  std::set<RenderStyle> unique(styles.begin(), styles.end());
  ThrowUnless(unique.size() == styles.size(), {scene_.source(), -1, "styles"}, "a render style is listed twice");
  for (RenderStyle style : styles) CheckStyle(style);

  RenderOutput out;
  out.camera = options.max_side > 0 ? camera.RescaledToMaxSide(options.max_side) : camera;
  out.cam_from_world = cam_from_world;
  out.cam_from_world.rotation.normalize();

  ViewContext ctx{.rays = ViewRays(out.camera, out.cam_from_world)};
  ctx.scene = &scene_;
  ctx.textures = &textures_;
  ctx.options = &options;
  ctx.width = static_cast<int>(out.camera.width);
  ctx.height = static_cast<int>(out.camera.height);
  ctx.lights = options.tricolor.Lights();
  for (RenderStyle style : styles) {
    ctx.want[StyleIndex(style)] = true;
    ctx.any_color = ctx.any_color || IsColorStyle(style);
    if (style == RenderStyle::kDepth) {
      out.depth.assign(size_t(ctx.width) * ctx.height, 0.0f);
      ctx.depth = out.depth.data();
    } else {
      out.images.emplace(style, mesh::ImageU8(ctx.width, ctx.height, style == RenderStyle::kMask ? 1 : 3));
    }
    if (style == RenderStyle::kNormal || style == RenderStyle::kTricolor) ctx.normals = &scene_.VertexNormals();
    if (style == RenderStyle::kAo) ctx.ao = scene_.mesh().FindVertexScalar("ao");
  }
  for (auto& [style, image] : out.images) ctx.images[StyleIndex(style)] = &image;

  const int ts = options.tile_size;
  const int tiles_x = (ctx.width + ts - 1) / ts;
  const int tiles_y = (ctx.height + ts - 1) / ts;
  Timers timers;
  tbb::task_arena arena(options.num_threads > 0 ? options.num_threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(
        tbb::blocked_range<int>(0, tiles_x * tiles_y, 1),
        [&](const tbb::blocked_range<int>& range) {
          for (int tile = range.begin(); tile != range.end(); ++tile) {
            const int x0 = (tile % tiles_x) * ts;
            const int y0 = (tile / tiles_x) * ts;
            RenderTile(ctx, x0, y0, std::min(x0 + ts, ctx.width), std::min(y0 + ts, ctx.height), &timers);
          }
        },
        tbb::simple_partitioner());
  });

  out.stats.primary_rays = uint64_t(ctx.width) * ctx.height;
  out.stats.extra_rays = timers.extra_rays;
  out.stats.hits = timers.hits;
  out.stats.trace_cpu_seconds = static_cast<double>(timers.trace_ns.load()) * 1e-9;
  for (RenderStyle style : styles) {
    out.stats.shade_cpu_seconds[style] = static_cast<double>(timers.shade_ns[StyleIndex(style)].load()) * 1e-9;
  }
  out.stats.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return out;
}

mesh::DepthMap ToDepthMap(const RenderOutput& output, const std::string& mesh_hash, const std::string& options_json) {
  ThrowUnless(
      !output.depth.empty(), {"", -1, "depth"}, "the render output holds no depth (style 'depth' not rendered)");
  mesh::DepthMap map;
  map.camera = output.camera;
  map.cam_from_world = output.cam_from_world;
  map.mesh_hash = mesh_hash;
  map.options_json = options_json;
  map.z = output.depth;
  return map;
}

}  // namespace meshloc::render
