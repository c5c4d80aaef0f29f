#include "librender/ao_baker.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>

#include "libmesh/error.h"

namespace meshloc::render {
namespace {

using mesh::Vec3f;

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

float UnitFloat(uint64_t bits) {
  return static_cast<float>(bits >> 40) * (1.0f / 16777216.0f);  // 24 bits -> [0, 1)
}

float RadicalInverse2(uint32_t i) {
  i = (i << 16) | (i >> 16);
  i = ((i & 0x00FF00FFu) << 8) | ((i & 0xFF00FF00u) >> 8);
  i = ((i & 0x0F0F0F0Fu) << 4) | ((i & 0xF0F0F0F0u) >> 4);
  i = ((i & 0x33333333u) << 2) | ((i & 0xCCCCCCCCu) >> 2);
  i = ((i & 0x55555555u) << 1) | ((i & 0xAAAAAAAAu) >> 1);
  return static_cast<float>(i >> 8) * (1.0f / 16777216.0f);
}

// Orthonormal basis around unit n (Duff et al., "Building an Orthonormal
// Basis, Revisited", JCGT 2017).
void Basis(const Vec3f& n, Vec3f* t, Vec3f* b) {
  const float sign = std::copysign(1.0f, n.z());
  const float a = -1.0f / (sign + n.z());
  const float c = n.x() * n.y() * a;
  *t = Vec3f(1.0f + sign * n.x() * n.x() * a, sign * c, -sign * n.x());
  *b = Vec3f(c, sign + n.y() * n.y() * a, -n.y());
}

float Fract(float x) {
  return x - std::floor(x);
}

}  // namespace

void AoOptions::Check() const {
  ThrowUnless(num_rays >= 1 && num_rays <= (1 << 20), {"", -1, "num_rays"}, "must be in [1, 2^20]");
  ThrowUnless(std::isfinite(max_distance) && max_distance >= 0,
              {"", -1, "max_distance"},
              "must be finite and >= 0 (0 = unbounded)");
  ThrowUnless(std::isfinite(offset) && offset >= 0, {"", -1, "offset"}, "must be finite and >= 0 (0 = automatic)");
  ThrowUnless(num_threads >= 0, {"", -1, "num_threads"}, "must be >= 0 (0 = all cores)");
  ThrowUnless(packet_size == 1 || packet_size == 16, {"", -1, "packet_size"}, "must be 1 or 16");
}

Json AoOptions::ToJson() const {
  return Json{{"num_rays", num_rays}, {"max_distance", max_distance}, {"offset", offset}, {"random_seed", random_seed}};
}

Json AoReport::ToJson() const {
  return Json{{"num_vertices", num_vertices},
              {"num_rays", num_rays},
              {"vertices_without_normal", vertices_without_normal},
              {"offset", offset},
              {"seconds", seconds},
              {"rays_per_second", seconds > 0 ? static_cast<double>(num_rays) / seconds : 0.0}};
}

std::vector<float> BakeAmbientOcclusion(const Scene& scene,
                                        const AoOptions& options,
                                        AoReport* report,
                                        const ProgressCallback& progress) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  const mesh::Mesh& m = scene.mesh();
  const std::vector<Vec3f>& normals = scene.VertexNormals();
  const auto [lo, hi] = m.Bounds();
  const double diagonal = (hi - lo).cast<double>().norm();
  const float offset = static_cast<float>(options.offset > 0 ? options.offset : 1e-5 * diagonal);
  const float tfar =
      options.max_distance > 0 ? static_cast<float>(options.max_distance) : std::numeric_limits<float>::infinity();
  const int n_rays = options.num_rays;
  // The Hammersley set shared by all vertices (before their rotation).
  std::vector<float> base_u1(n_rays), base_u2(n_rays);
  for (int j = 0; j < n_rays; ++j) {
    base_u1[j] = (static_cast<float>(j) + 0.5f) / static_cast<float>(n_rays);
    base_u2[j] = RadicalInverse2(static_cast<uint32_t>(j));
  }

  const size_t nv = m.NumVertices();
  std::vector<float> ao(nv, 1.0f);
  std::atomic<uint64_t> done{0};
  std::atomic<uint64_t> without_normal{0};
  const uint64_t seed_mix = SplitMix64(options.random_seed);
  RTCScene rtc = scene.rtc_scene();

  auto bake_vertex = [&](size_t i) {
    const Vec3f& n = normals[i];
    if (n.squaredNorm() < 0.5f) {
      ++without_normal;
      return;
    }
    Vec3f t, b;
    Basis(n, &t, &b);
    const uint64_t h = SplitMix64(seed_mix ^ SplitMix64(i));
    const float r1 = UnitFloat(h);
    const float r2 = UnitFloat(SplitMix64(h));
    const Vec3f origin = m.positions[i] + offset * n;
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    context.flags = RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
    int open = 0;
    auto direction = [&](int j) {
      const float u1 = Fract(base_u1[j] + r1);
      const float u2 = Fract(base_u2[j] + r2);
      const float r = std::sqrt(u1);
      const float phi = 2.0f * std::numbers::pi_v<float> * u2;
      const float z = std::sqrt(std::max(0.0f, 1.0f - u1));
      return Vec3f(r * std::cos(phi) * t + r * std::sin(phi) * b + z * n);
    };
    if (options.packet_size == 16) {
      for (int base = 0; base < n_rays; base += 16) {
        alignas(64) RTCRay16 ray;
        alignas(64) int valid[16];
        const int count = std::min(16, n_rays - base);
        for (int k = 0; k < 16; ++k) {
          valid[k] = k < count ? -1 : 0;
          const Vec3f d = direction(base + std::min(k, count - 1));
          ray.org_x[k] = origin.x();
          ray.org_y[k] = origin.y();
          ray.org_z[k] = origin.z();
          ray.dir_x[k] = d.x();
          ray.dir_y[k] = d.y();
          ray.dir_z[k] = d.z();
          ray.tnear[k] = 0.0f;
          ray.tfar[k] = tfar;
          ray.time[k] = 0.0f;
          ray.mask[k] = kRayMaskAll;
          ray.id[k] = 0;
          ray.flags[k] = 0;
        }
        rtcOccluded16(valid, rtc, &context, &ray);
        // rtcOccluded sets tfar to -inf for occluded rays.
        for (int k = 0; k < count; ++k) open += ray.tfar[k] >= 0.0f;
      }
    } else {
      for (int j = 0; j < n_rays; ++j) {
        const Vec3f d = direction(j);
        RTCRay ray;
        ray.org_x = origin.x();
        ray.org_y = origin.y();
        ray.org_z = origin.z();
        ray.dir_x = d.x();
        ray.dir_y = d.y();
        ray.dir_z = d.z();
        ray.tnear = 0.0f;
        ray.tfar = tfar;
        ray.time = 0.0f;
        ray.mask = kRayMaskAll;
        ray.id = 0;
        ray.flags = 0;
        rtcOccluded1(rtc, &context, &ray);
        open += ray.tfar >= 0.0f;
      }
    }
    ao[i] = static_cast<float>(open) / static_cast<float>(n_rays);
  };

  tbb::task_arena arena(options.num_threads > 0 ? options.num_threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, nv, 1024), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t i = r.begin(); i != r.end(); ++i) bake_vertex(i);
      const uint64_t now = done += r.size();
      if (progress) progress(now, nv);
    });
  });

  if (report != nullptr) {
    report->num_vertices = nv;
    report->num_rays = uint64_t(nv - without_normal.load()) * n_rays;
    report->vertices_without_normal = without_normal;
    report->offset = offset;
    report->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return ao;
}

}  // namespace meshloc::render
