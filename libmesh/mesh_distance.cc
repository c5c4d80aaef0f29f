#include "libmesh/mesh_distance.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Simple_cartesian.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "libmesh/error.h"

namespace meshloc::mesh {
namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using Triangle = Kernel::Triangle_3;
using Primitive = CGAL::AABB_triangle_primitive<Kernel, std::vector<Triangle>::const_iterator>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;

// Samples are split into blocks of this size; each block's sum is formed
// alone and the blocks are added in order, so the result is independent of
// the thread count.
constexpr int64_t kBlock = 4096;

// Hash of (seed, index) to 64 random bits (SplitMix64 finalizer), so sample i
// is the same whichever thread draws it.
uint64_t Mix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}
double Unit(uint64_t bits) {
  return static_cast<double>(bits >> 11) * 0x1.0p-53;
}

std::vector<Triangle> Triangles(const Mesh& mesh) {
  std::vector<Triangle> out;
  out.reserve(mesh.NumFaces());
  for (const Face& f : mesh.faces) {
    const Vec3f& a = mesh.positions[f[0]];
    const Vec3f& b = mesh.positions[f[1]];
    const Vec3f& c = mesh.positions[f[2]];
    if ((b - a).cross(c - a).squaredNorm() == 0) continue;  // no area: no samples, no nearest point
    out.emplace_back(Kernel::Point_3(a.x(), a.y(), a.z()),
                     Kernel::Point_3(b.x(), b.y(), b.z()),
                     Kernel::Point_3(c.x(), c.y(), c.z()));
  }
  return out;
}

struct OneSided {
  double sum_sq = 0;
  double max = 0;
};

// Area-uniform samples on `from`, distances to the triangles of `to`.
OneSided Measure(const std::vector<Triangle>& from, const Tree& to, int64_t n, uint64_t seed) {
  std::vector<double> cumulative(from.size());
  double total = 0;
  for (size_t i = 0; i < from.size(); ++i) {
    total += std::sqrt(from[i].squared_area());
    cumulative[i] = total;
  }
  const int64_t num_blocks = (n + kBlock - 1) / kBlock;
  std::vector<OneSided> blocks(num_blocks);
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, num_blocks, 1), [&](const tbb::blocked_range<int64_t>& r) {
    for (int64_t block = r.begin(); block != r.end(); ++block) {
      OneSided acc;
      for (int64_t i = block * kBlock; i < std::min(n, (block + 1) * kBlock); ++i) {
        const uint64_t h0 = Mix(seed ^ Mix(static_cast<uint64_t>(i)));
        const uint64_t h1 = Mix(h0), h2 = Mix(h1);
        const double pick = Unit(h0) * total;
        const size_t f = std::min<size_t>(
            std::upper_bound(cumulative.begin(), cumulative.end(), pick) - cumulative.begin(), from.size() - 1);
        // Uniform point in a triangle (Osada et al. 2002).
        const double s = std::sqrt(Unit(h1)), t = Unit(h2);
        const Triangle& tri = from[f];
        const double w0 = 1 - s, w1 = s * (1 - t), w2 = s * t;
        const Kernel::Point_3 p(w0 * tri[0].x() + w1 * tri[1].x() + w2 * tri[2].x(),
                                w0 * tri[0].y() + w1 * tri[1].y() + w2 * tri[2].y(),
                                w0 * tri[0].z() + w1 * tri[1].z() + w2 * tri[2].z());
        const double d2 = to.squared_distance(p);
        acc.sum_sq += d2;
        acc.max = std::max(acc.max, d2);
      }
      blocks[block] = acc;
    }
  });
  OneSided out;
  for (const OneSided& b : blocks) {
    out.sum_sq += b.sum_sq;
    out.max = std::max(out.max, b.max);
  }
  out.max = std::sqrt(out.max);
  return out;
}

}  // namespace

void MeshDistanceOptions::Check() const {
  ThrowUnless(num_samples >= 1,
              {"", -1, "MeshDistanceOptions"},
              "num_samples must be >= 1, got " + std::to_string(num_samples));
  ThrowUnless(num_threads >= 0, {"", -1, "MeshDistanceOptions"}, "num_threads must be >= 0");
}

Json MeshDistance::ToJson() const {
  return Json{{"rms", rms},
              {"max", max},
              {"rms_relative", rms_relative},
              {"max_relative", max_relative},
              {"bbox_diagonal", bbox_diagonal},
              {"reference_to_other_rms", reference_to_other_rms},
              {"reference_to_other_max", reference_to_other_max},
              {"other_to_reference_rms", other_to_reference_rms},
              {"other_to_reference_max", other_to_reference_max},
              {"num_samples", num_samples},
              {"seconds", seconds}};
}

std::string MeshDistance::ToString() const {
  return "MeshDistance(rms " + std::to_string(rms) + ", max " + std::to_string(max) + ", relative rms " +
         std::to_string(rms_relative) + ", max " + std::to_string(max_relative) + ")";
}

MeshDistance MeasureMeshDistance(const Mesh& reference, const Mesh& other, const MeshDistanceOptions& options) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  const std::vector<Triangle> ref_tris = Triangles(reference);
  const std::vector<Triangle> other_tris = Triangles(other);
  ThrowUnless(!ref_tris.empty(), {"", -1, "reference mesh"}, "no face of non-zero area to measure a distance on");
  ThrowUnless(!other_tris.empty(), {"", -1, "other mesh"}, "no face of non-zero area to measure a distance on");
  MeshDistance out;
  out.num_samples = options.num_samples;
  tbb::task_arena arena(options.num_threads > 0 ? options.num_threads : tbb::task_arena::automatic);
  arena.execute([&] {
    Tree ref_tree(ref_tris.begin(), ref_tris.end());
    Tree other_tree(other_tris.begin(), other_tris.end());
    // Build the trees and their distance-query search structures here, once,
    // before threads query them (the lazy build is not meant to race).
    for (Tree* tree : {&ref_tree, &other_tree}) {
      tree->build();
      tree->accelerate_distance_queries();
      tree->squared_distance(Kernel::Point_3(0, 0, 0));
    }
    const OneSided r2o = Measure(ref_tris, other_tree, options.num_samples, Mix(options.random_seed));
    const OneSided o2r = Measure(other_tris, ref_tree, options.num_samples, Mix(options.random_seed + 1));
    const auto n = static_cast<double>(options.num_samples);
    out.reference_to_other_rms = std::sqrt(r2o.sum_sq / n);
    out.reference_to_other_max = r2o.max;
    out.other_to_reference_rms = std::sqrt(o2r.sum_sq / n);
    out.other_to_reference_max = o2r.max;
    out.rms = std::sqrt((r2o.sum_sq + o2r.sum_sq) / (2 * n));
    out.max = std::max(r2o.max, o2r.max);
  });
  const auto [lo, hi] = reference.Bounds();
  out.bbox_diagonal = static_cast<double>((hi - lo).norm());
  if (out.bbox_diagonal > 0) {
    out.rms_relative = out.rms / out.bbox_diagonal;
    out.max_relative = out.max / out.bbox_diagonal;
  }
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

}  // namespace meshloc::mesh
