#include "librender/ao_baker.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>
#include <tbb/task_arena.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <utility>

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

// Vertex indices sorted by the 63-bit Morton code of their position in the
// box [lo, hi] (21 bits an axis), ties by index: a deterministic order in
// which consecutive vertices are close in space. 16 bytes a vertex while
// sorting.
uint64_t SpreadBits(uint64_t v) {
  v &= 0x1FFFFFull;
  v = (v | v << 32) & 0x1F00000000FFFFull;
  v = (v | v << 16) & 0x1F0000FF0000FFull;
  v = (v | v << 8) & 0x100F00F00F00F00Full;
  v = (v | v << 4) & 0x10C30C30C30C30C3ull;
  v = (v | v << 2) & 0x1249249249249249ull;
  return v;
}

std::vector<uint32_t> MortonOrder(const std::vector<Vec3f>& positions, const Vec3f& lo, const Vec3f& hi) {
  const size_t nv = positions.size();
  std::vector<std::pair<uint64_t, uint32_t>> keys(nv);
  const Vec3f extent = (hi - lo).cwiseMax(Vec3f::Constant(std::numeric_limits<float>::min()));
  const float scale = static_cast<float>((1u << 21) - 1);
  for (size_t i = 0; i < nv; ++i) {
    const Vec3f u = ((positions[i] - lo).cwiseQuotient(extent) * scale).cwiseMax(0.0f).cwiseMin(scale);
    keys[i] = {SpreadBits(static_cast<uint64_t>(u.x())) | SpreadBits(static_cast<uint64_t>(u.y())) << 1 |
                   SpreadBits(static_cast<uint64_t>(u.z())) << 2,
               static_cast<uint32_t>(i)};
  }
  tbb::parallel_sort(keys.begin(), keys.end());
  std::vector<uint32_t> order(nv);
  for (size_t i = 0; i < nv; ++i) order[i] = keys[i].second;
  return order;
}

// Jacobi iterations of ao_i <- (2 ao_i + sum over the faces f of i of the ao
// of f's two other vertices) / (2 + 2 |faces of i|): for an interior
// manifold vertex (each neighbour on two of its faces) the mean of the
// vertex and its 1-ring neighbours. Vertices without a normal neither change
// nor contribute. One serial pass over the faces per iteration (a fixed
// summation order, so deterministic; about 10 ms per million faces).
void SmoothOverOneRing(const std::vector<mesh::Face>& faces,
                       const std::vector<Vec3f>& normals,
                       int iterations,
                       std::vector<float>* ao) {
  if (iterations <= 0) return;
  const size_t nv = ao->size();
  std::vector<uint8_t> has_normal(nv);
  for (size_t i = 0; i < nv; ++i) has_normal[i] = normals[i].squaredNorm() >= 0.5f;
  std::vector<float> sum(nv), weight(nv);
  for (int it = 0; it < iterations; ++it) {
    const std::vector<float>& value = *ao;
    for (size_t i = 0; i < nv; ++i) {
      sum[i] = 2.0f * value[i];
      weight[i] = 2.0f;
    }
    for (const mesh::Face& f : faces) {
      for (int k = 0; k < 3; ++k) {
        const uint32_t a = f[k];
        if (!has_normal[a]) continue;
        for (const uint32_t b : {f[(k + 1) % 3], f[(k + 2) % 3]}) {
          if (!has_normal[b]) continue;
          sum[a] += value[b];
          weight[a] += 1.0f;
        }
      }
    }
    for (size_t i = 0; i < nv; ++i) {
      if (has_normal[i]) (*ao)[i] = sum[i] / weight[i];
    }
  }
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
  ThrowUnless(smoothing_iterations >= 0 && smoothing_iterations <= 100,
              {"", -1, "smoothing_iterations"},
              "must be in [0, 100] (0 = off)");
}

Json AoOptions::ToJson() const {
  return Json{{"num_rays", num_rays},
              {"max_distance", max_distance},
              {"offset", offset},
              {"random_seed", random_seed},
              {"smoothing_iterations", smoothing_iterations}};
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

  // The frame of vertex i: basis, per-vertex rotation and ray origin; false
  // for a vertex without a normal (it keeps ao = 1).
  struct Frame {
    Vec3f t, b, n, origin;
    float r1, r2;
  };
  auto frame = [&](size_t i, Frame* f) {
    f->n = normals[i];
    if (f->n.squaredNorm() < 0.5f) return false;
    Basis(f->n, &f->t, &f->b);
    const uint64_t h = SplitMix64(seed_mix ^ SplitMix64(i));
    f->r1 = UnitFloat(h);
    f->r2 = UnitFloat(SplitMix64(h));
    f->origin = m.positions[i] + offset * f->n;
    return true;
  };
  // Ray j of a vertex: its own rotation of the shared Hammersley set, so the
  // direction depends only on (seed, vertex, j), however rays are batched.
  auto direction = [&](const Frame& f, int j) {
    const float u1 = Fract(base_u1[j] + f.r1);
    const float u2 = Fract(base_u2[j] + f.r2);
    const float r = std::sqrt(u1);
    const float phi = 2.0f * std::numbers::pi_v<float> * u2;
    const float z = std::sqrt(std::max(0.0f, 1.0f - u1));
    return Vec3f(r * std::cos(phi) * f.t + r * std::sin(phi) * f.b + z * f.n);
  };

  // Packets: the 16 lanes are 16 vertices consecutive in Morton (Z-curve)
  // order of their positions, all tracing their ray j, so the origins of a
  // packet are close and the packet traverses similar BVH nodes (on the
  // dragon 1.0-1.4x faster than the 16 rays of one vertex, most at few rays,
  // and 1.4x faster than rtcOccluded1; docs/RENDER.md).
  // Each vertex keeps its own directions, so neighbours' Monte-Carlo noise
  // stays independent (what the smoothing averages out).
  std::vector<uint32_t> order;
  if (options.packet_size == 16) order = MortonOrder(m.positions, lo, hi);

  auto bake_packets = [&](size_t begin, size_t end) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    context.flags = RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
    Frame lane[16];
    alignas(64) int valid[16];
    alignas(64) RTCRay16 ray;
    for (size_t g = begin; g < end; g += 16) {
      const size_t count = std::min<size_t>(16, end - g);
      bool any = false;
      for (size_t k = 0; k < 16; ++k) {
        const bool ok = k < count && frame(order[g + k], &lane[k]);
        if (k < count && !ok) ++without_normal;
        valid[k] = ok ? -1 : 0;
        any = any || ok;
        if (!ok) lane[k] = Frame{Vec3f::Zero(), Vec3f::Zero(), Vec3f::UnitZ(), Vec3f::Zero(), 0.0f, 0.0f};
      }
      if (!any) continue;
      int open[16] = {};
      for (int j = 0; j < n_rays; ++j) {
        for (int k = 0; k < 16; ++k) {
          const Vec3f d = direction(lane[k], j);
          ray.org_x[k] = lane[k].origin.x();
          ray.org_y[k] = lane[k].origin.y();
          ray.org_z[k] = lane[k].origin.z();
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
        for (int k = 0; k < 16; ++k) open[k] += ray.tfar[k] >= 0.0f;
      }
      for (size_t k = 0; k < count; ++k) {
        if (valid[k]) ao[order[g + k]] = static_cast<float>(open[k]) / static_cast<float>(n_rays);
      }
    }
  };

  auto bake_singles = [&](size_t begin, size_t end) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    context.flags = RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
    for (size_t i = begin; i != end; ++i) {
      Frame f;
      if (!frame(i, &f)) {
        ++without_normal;
        continue;
      }
      int open = 0;
      for (int j = 0; j < n_rays; ++j) {
        const Vec3f d = direction(f, j);
        RTCRay single;
        single.org_x = f.origin.x();
        single.org_y = f.origin.y();
        single.org_z = f.origin.z();
        single.dir_x = d.x();
        single.dir_y = d.y();
        single.dir_z = d.z();
        single.tnear = 0.0f;
        single.tfar = tfar;
        single.time = 0.0f;
        single.mask = kRayMaskAll;
        single.id = 0;
        single.flags = 0;
        rtcOccluded1(rtc, &context, &single);
        open += single.tfar >= 0.0f;
      }
      ao[i] = static_cast<float>(open) / static_cast<float>(n_rays);
    }
  };

  tbb::task_arena arena(options.num_threads > 0 ? options.num_threads : tbb::task_arena::automatic);
  arena.execute([&] {
    // Tasks of 1024 vertices (64 packets), so packets never straddle tasks.
    const size_t unit = options.packet_size == 16 ? 16 : 1;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, (nv + unit - 1) / unit, 1024 / unit),
                      [&](const tbb::blocked_range<size_t>& r) {
                        const size_t begin = r.begin() * unit;
                        const size_t end = std::min(nv, r.end() * unit);
                        if (unit == 16) {
                          bake_packets(begin, end);
                        } else {
                          bake_singles(begin, end);
                        }
                        const uint64_t now = done += end - begin;
                        if (progress) progress(now, nv);
                      });
  });
  SmoothOverOneRing(m.faces, normals, options.smoothing_iterations, &ao);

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
