// Render throughput against the bare Embree limit, on one core.
//
// Anchors: a bare loop of rtcIntersect1 / rtcIntersect16 over the same pixels
// (rays built the same way, only t stored) — the cost floor of a depth map.
// Ours: Renderer::Render with depth, colored and tricolor, same scene, same
// cameras. Meshes: the Stanford dragon (test data, 871k triangles) and a
// generated 8 M-triangle terrain; 800 px and 1600 px ("full resolution",
// the max side of Aachen's database images) views. num_threads = 1 for the
// comparison. docs/RENDER.md holds the table.
//
// Run: build/bench/render_bench --benchmark_counters_tabular=true
// (MESHLOC_TESTDATA points at the fetched test data; default build/testdata).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include "libmesh/mesh_io.h"
#include "librender/ao_baker.h"
#include "librender/render.h"
#include "librender/scene.h"

namespace {

using meshloc::Camera;
using meshloc::CameraModelId;
using meshloc::Rigid3;
using meshloc::mesh::Mesh;
using meshloc::mesh::Vec3f;
namespace render = meshloc::render;

struct BenchScene {
  Mesh mesh;
  std::unique_ptr<render::Scene> scene;
  std::unique_ptr<render::Renderer> renderer;
  std::vector<Rigid3> views;
};

Rigid3 LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = (-up).cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r;
  r.row(0) = x;
  r.row(1) = y;
  r.row(2) = z;
  return meshloc::PoseFromCenter(Eigen::Quaterniond(r), eye);
}

void Finish(BenchScene* s) {
  render::PadPositionsForSharing(&s->mesh);
  s->mesh.colors.resize(s->mesh.NumVertices());
  for (size_t i = 0; i < s->mesh.colors.size(); ++i) {
    s->mesh.colors[i] = {static_cast<uint8_t>(i * 7), static_cast<uint8_t>(i * 13), static_cast<uint8_t>(i * 29)};
  }
  render::SceneOptions options;
  options.num_threads = 1;
  s->scene = std::make_unique<render::Scene>(s->mesh, options);
  s->renderer = std::make_unique<render::Renderer>(*s->scene);
  s->scene->VertexNormals();
}

BenchScene& Dragon() {
  static BenchScene* s = [] {
    auto* b = new BenchScene;
    const char* env = std::getenv("MESHLOC_TESTDATA");
    const std::filesystem::path dir = env ? env : "build/testdata";
    b->mesh = meshloc::mesh::ReadMesh((dir / "dragon/dragon_vrip.ply").string());
    Finish(b);
    const auto [lo, hi] = b->mesh.Bounds();
    const Eigen::Vector3d c = (0.5f * (lo + hi)).cast<double>();
    const double r = 0.5 * (hi - lo).cast<double>().norm();
    for (double angle : {0.3, 2.0, 4.1}) {
      const Eigen::Vector3d eye = c + 1.2 * r * Eigen::Vector3d(std::cos(angle), 0.35, std::sin(angle));
      b->views.push_back(LookAt(eye, c, Eigen::Vector3d::UnitY()));
    }
    return b;
  }();
  return *s;
}

// A 2001 x 2001 height field over 1000 x 1000 m: 8 M triangles.
BenchScene& Terrain() {
  static BenchScene* s = [] {
    auto* b = new BenchScene;
    const int n = 2000;
    b->mesh.positions.reserve(size_t(n + 1) * (n + 1) + 1);
    for (int j = 0; j <= n; ++j) {
      for (int i = 0; i <= n; ++i) {
        const float x = 1000.0f * i / n, y = 1000.0f * j / n;
        const float z = 30.0f * std::sin(x * 0.013f) * std::cos(y * 0.011f) + 4.0f * std::sin(x * 0.17f + y * 0.23f);
        b->mesh.positions.emplace_back(x, y, z);
      }
    }
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) {
        const uint32_t a = j * (n + 1) + i;
        b->mesh.faces.push_back({a, a + 1, a + n + 2});
        b->mesh.faces.push_back({a, a + n + 2, a + n + 1});
      }
    }
    Finish(b);
    const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
    b->views.push_back(LookAt({500, -100, 250}, {500, 500, 0}, up));
    b->views.push_back(LookAt({100, 100, 120}, {600, 700, 0}, up));
    b->views.push_back(LookAt({900, 500, 400}, {400, 500, 0}, up));
    return b;
  }();
  return *s;
}

BenchScene& SceneFor(int which) {
  return which == 0 ? Dragon() : Terrain();
}

// 4:3 camera with a 60 degree horizontal field of view.
Camera ViewCamera(int max_side) {
  const int w = max_side, h = max_side * 3 / 4;
  const double f = 0.5 * w / std::tan(30.0 * 3.14159265358979 / 180.0);
  return Camera::Create(CameraModelId::kPinhole, w, h, {f, f, w / 2.0, h / 2.0});
}

// The bare loop: same rays as the renderer (z = 1 camera directions rotated
// to the world, origin at the camera centre), t stored, nothing else.
void BareLoop(const BenchScene& s, const Camera& cam, const Rigid3& pose, int packet, std::vector<float>* depth) {
  const Eigen::Matrix3f world_from_cam = pose.rotation.toRotationMatrix().transpose().cast<float>();
  const Vec3f o = meshloc::CameraCenter(pose).cast<float>();
  const int w = static_cast<int>(cam.width), h = static_cast<int>(cam.height);
  const float ifx = static_cast<float>(1.0 / cam.FocalLengthX()), ify = static_cast<float>(1.0 / cam.FocalLengthY());
  const float cx = static_cast<float>(cam.PrincipalPointX()), cy = static_cast<float>(cam.PrincipalPointY());
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCScene scene = s.scene->rtc_scene();
  if (packet == 1) {
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const Vec3f d = world_from_cam * Vec3f((x + 0.5f - cx) * ifx, (y + 0.5f - cy) * ify, 1.0f);
        RTCRayHit rh;
        rh.ray.org_x = o.x(), rh.ray.org_y = o.y(), rh.ray.org_z = o.z();
        rh.ray.dir_x = d.x(), rh.ray.dir_y = d.y(), rh.ray.dir_z = d.z();
        rh.ray.tnear = 0.0f;
        rh.ray.tfar = INFINITY;
        rh.ray.time = 0.0f;
        rh.ray.mask = render::kRayMaskAll;
        rh.ray.id = 0;
        rh.ray.flags = 0;
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(scene, &context, &rh);
        (*depth)[size_t(y) * w + x] = rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? 0.0f : rh.ray.tfar;
      }
    }
    return;
  }
  // Packets of 16 = one row of a 16-pixel-wide strip (w is a multiple of 16).
  alignas(64) int valid[16];
  for (int& v : valid) v = -1;
  for (int y = 0; y < h; ++y) {
    for (int x0 = 0; x0 < w; x0 += 16) {
      alignas(64) RTCRayHit16 rh;
      for (int k = 0; k < 16; ++k) {
        const Vec3f d = world_from_cam * Vec3f((x0 + k + 0.5f - cx) * ifx, (y + 0.5f - cy) * ify, 1.0f);
        rh.ray.org_x[k] = o.x(), rh.ray.org_y[k] = o.y(), rh.ray.org_z[k] = o.z();
        rh.ray.dir_x[k] = d.x(), rh.ray.dir_y[k] = d.y(), rh.ray.dir_z[k] = d.z();
        rh.ray.tnear[k] = 0.0f;
        rh.ray.tfar[k] = INFINITY;
        rh.ray.time[k] = 0.0f;
        rh.ray.mask[k] = render::kRayMaskAll;
        rh.ray.id[k] = 0;
        rh.ray.flags[k] = 0;
        rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
      }
      rtcIntersect16(valid, scene, &context, &rh);
      for (int k = 0; k < 16; ++k) {
        (*depth)[size_t(y) * w + x0 + k] = rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID ? 0.0f : rh.ray.tfar[k];
      }
    }
  }
}

// Args: mesh (0 dragon, 1 terrain), view, max side.
void SetCounters(benchmark::State& state, const Camera& cam) {
  const double rays = static_cast<double>(cam.width * cam.height);
  state.counters["Mrays/s"] = benchmark::Counter(rays * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
  state.SetLabel(std::string(state.range(0) == 0 ? "dragon" : "terrain") + " view " + std::to_string(state.range(1)) +
                 " " + std::to_string(cam.width) + "x" + std::to_string(cam.height));
}

void BM_BareIntersect1(benchmark::State& state) {
  const BenchScene& s = SceneFor(static_cast<int>(state.range(0)));
  const Camera cam = ViewCamera(static_cast<int>(state.range(2)));
  std::vector<float> depth(cam.width * cam.height);
  for (auto _ : state) {
    BareLoop(s, cam, s.views[state.range(1)], 1, &depth);
    benchmark::DoNotOptimize(depth.data());
  }
  SetCounters(state, cam);
}

void BM_BareIntersect16(benchmark::State& state) {
  const BenchScene& s = SceneFor(static_cast<int>(state.range(0)));
  const Camera cam = ViewCamera(static_cast<int>(state.range(2)));
  std::vector<float> depth(cam.width * cam.height);
  for (auto _ : state) {
    BareLoop(s, cam, s.views[state.range(1)], 16, &depth);
    benchmark::DoNotOptimize(depth.data());
  }
  SetCounters(state, cam);
}

void RenderStyles(benchmark::State& state, const std::vector<render::RenderStyle>& styles, int packet) {
  const BenchScene& s = SceneFor(static_cast<int>(state.range(0)));
  const Camera cam = ViewCamera(static_cast<int>(state.range(2)));
  render::RenderOptions options;
  options.num_threads = 1;
  options.packet_size = packet;
  uint64_t hits = 0;
  for (auto _ : state) {
    render::RenderOutput out = s.renderer->Render(cam, s.views[state.range(1)], styles, options);
    benchmark::DoNotOptimize(out.depth.data());
    hits = out.stats.hits;
  }
  SetCounters(state, cam);
  state.counters["hit_fraction"] = static_cast<double>(hits) / static_cast<double>(cam.width * cam.height);
}

void BM_RenderDepth(benchmark::State& state) {
  RenderStyles(state, {render::RenderStyle::kDepth}, 16);
}
void BM_RenderDepthRays1(benchmark::State& state) {
  RenderStyles(state, {render::RenderStyle::kDepth}, 1);
}
void BM_RenderColored(benchmark::State& state) {
  RenderStyles(state, {render::RenderStyle::kColored}, 16);
}
void BM_RenderTricolor(benchmark::State& state) {
  RenderStyles(state, {render::RenderStyle::kTricolor}, 16);
}
void BM_RenderDepthColoredTricolor(benchmark::State& state) {
  RenderStyles(state, {render::RenderStyle::kDepth, render::RenderStyle::kColored, render::RenderStyle::kTricolor}, 16);
}

void Args(benchmark::internal::Benchmark* b) {
  b->ArgNames({"mesh", "view", "side"});
  for (int mesh : {0, 1}) {
    for (int view : {0, 1, 2}) b->Args({mesh, view, 800});
    b->Args({mesh, 0, 1600});
  }
  b->Unit(benchmark::kMillisecond)->MinTime(0.5);
}

// Per-vertex AO of the dragon, 128 rays a vertex, one thread (the MeshLab
// comparison in docs/RENDER.md; bench/ao_vs_meshlab.sh runs MeshLab).
void BM_BakeAoDragon(benchmark::State& state) {
  const BenchScene& s = Dragon();
  render::AoOptions options;
  options.num_rays = 128;
  options.num_threads = 1;
  options.packet_size = static_cast<int>(state.range(0));
  for (auto _ : state) {
    std::vector<float> ao = render::BakeAmbientOcclusion(*s.scene, options);
    benchmark::DoNotOptimize(ao.data());
  }
  state.counters["Mrays/s"] = benchmark::Counter(static_cast<double>(s.mesh.NumVertices()) * 128 * 1e-6,
                                                 benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_BakeAoDragon)->ArgName("packet")->Arg(1)->Arg(16)->Iterations(1)->Unit(benchmark::kSecond);

BENCHMARK(BM_BareIntersect1)->Apply(Args);
BENCHMARK(BM_BareIntersect16)->Apply(Args);
BENCHMARK(BM_RenderDepth)->Apply(Args);
BENCHMARK(BM_RenderDepthRays1)->Apply(Args);
BENCHMARK(BM_RenderColored)->Apply(Args);
BENCHMARK(BM_RenderTricolor)->Apply(Args);
BENCHMARK(BM_RenderDepthColoredTricolor)->Apply(Args);

}  // namespace

BENCHMARK_MAIN();
