#include "libmesh/normal_estimation.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/jet_estimate_normals.h>
#include <CGAL/mst_orient_normals.h>
#include <CGAL/pca_estimate_normals.h>
#include <CGAL/property_map.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <tuple>
#include <vector>

#include "libmesh/error.h"

namespace meshloc::mesh {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
// Position, normal, index into the input (the orientation step reorders).
using Entry = std::tuple<Kernel::Point_3, Kernel::Vector_3, uint32_t>;
using PointMap = CGAL::Nth_of_tuple_property_map<0, Entry>;
using NormalMap = CGAL::Nth_of_tuple_property_map<1, Entry>;

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

std::string NormalEstimationMethodToString(NormalEstimationMethod method) {
  return method == NormalEstimationMethod::kJet ? "jet" : "pca";
}

NormalEstimationMethod NormalEstimationMethodFromString(const std::string& name) {
  if (name == "jet") return NormalEstimationMethod::kJet;
  if (name == "pca") return NormalEstimationMethod::kPca;
  throw Error({"", -1, "method"}, "unknown normal estimation method '" + name + "' (expected jet or pca)");
}

void NormalEstimationOptions::Check() const {
  ThrowUnless(num_neighbors >= 3,
              {"", -1, "num_neighbors"},
              "must be >= 3 (a plane needs three points), got " + std::to_string(num_neighbors));
  ThrowUnless(num_threads >= 0, {"", -1, "num_threads"}, "must be >= 0 (0 = all cores)");
}

Json NormalEstimationReport::ToJson() const {
  return Json{{"method", method},
              {"num_neighbors", num_neighbors},
              {"input_points", input_points},
              {"oriented_points", oriented_points},
              {"dropped_unoriented", dropped_unoriented},
              {"seconds", {{"estimate", seconds_estimate}, {"orient", seconds_orient}}}};
}

PointCloud EstimateNormals(const PointCloud& cloud,
                           const NormalEstimationOptions& options,
                           NormalEstimationReport* report,
                           const std::string& source) {
  ThrowUnless(options.num_neighbors >= 3,
              {source, -1, "num_neighbors"},
              "must be >= 3 (a plane needs three points), got " + std::to_string(options.num_neighbors));
  options.Check();
  NormalEstimationReport local;
  NormalEstimationReport& rep = report ? *report : local;
  rep = NormalEstimationReport{};
  rep.method = NormalEstimationMethodToString(options.method);
  rep.num_neighbors = options.num_neighbors;
  const size_t n = cloud.NumPoints();
  rep.input_points = n;
  const size_t k = static_cast<size_t>(options.num_neighbors);
  // Each point needs k neighbours besides itself.
  ThrowUnless(n > k,
              {source, -1, "num_neighbors"},
              "normal estimation over " + std::to_string(k) + " neighbours needs more than " + std::to_string(k) +
                  " points, the cloud has " + std::to_string(n));
  ThrowUnless(n <= UINT32_MAX, {source, -1, ""}, "too many points for normal estimation");
  std::vector<Entry> entries(n);
  for (size_t i = 0; i < n; ++i) {
    const Vec3f& p = cloud.positions[i];
    ThrowUnless(p.allFinite(), {source, -1, "vertex " + std::to_string(i)}, "the position is not finite");
    entries[i] = Entry(Kernel::Point_3(p.x(), p.y(), p.z()), CGAL::NULL_VECTOR, static_cast<uint32_t>(i));
  }
  const auto params = CGAL::parameters::point_map(PointMap()).normal_map(NormalMap());
  const unsigned int k_cgal = static_cast<unsigned int>(k);

  auto start = std::chrono::steady_clock::now();
  tbb::task_arena arena(options.num_threads > 0 ? options.num_threads : tbb::task_arena::automatic);
  arena.execute([&] {
    // Each point's fit reads only its neighbourhood: the same normals for
    // any thread count.
    if (options.method == NormalEstimationMethod::kJet) {
      CGAL::jet_estimate_normals<CGAL::Parallel_if_available_tag>(entries, k_cgal, params);
    } else {
      CGAL::pca_estimate_normals<CGAL::Parallel_if_available_tag>(entries, k_cgal, params);
    }
  });
  rep.seconds_estimate = SecondsSince(start);

  start = std::chrono::steady_clock::now();
  // mst_orient_normals expects unit normals; a degenerate neighbourhood
  // (all neighbours coincident) can leave a zero vector, which it would
  // propagate: such points get +z and are oriented like the others.
  for (Entry& e : entries) {
    Kernel::Vector_3& v = std::get<1>(e);
    const double len2 = v.squared_length();
    v = len2 > 0.0 && std::isfinite(len2) ? v / std::sqrt(len2) : Kernel::Vector_3(0, 0, 1);
  }
  const auto first_unoriented = CGAL::mst_orient_normals(entries, k_cgal, params);
  const size_t oriented = static_cast<size_t>(first_unoriented - entries.begin());
  entries.erase(first_unoriented, entries.end());
  std::sort(
      entries.begin(), entries.end(), [](const Entry& a, const Entry& b) { return std::get<2>(a) < std::get<2>(b); });
  rep.seconds_orient = SecondsSince(start);
  rep.oriented_points = oriented;
  rep.dropped_unoriented = n - oriented;

  PointCloud out;
  out.positions.reserve(oriented);
  out.normals.reserve(oriented);
  if (cloud.HasColors()) out.colors.reserve(oriented);
  for (const NamedScalar& s : cloud.scalars) out.scalars.push_back({s.name, {}});
  if (cloud.HasVisibility()) out.visibility_offsets.push_back(0);
  for (const Entry& e : entries) {
    const uint32_t i = std::get<2>(e);
    const Kernel::Vector_3& v = std::get<1>(e);
    out.positions.push_back(cloud.positions[i]);
    out.normals.emplace_back(static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z()));
    if (cloud.HasColors()) out.colors.push_back(cloud.colors[i]);
    for (size_t s = 0; s < cloud.scalars.size(); ++s) out.scalars[s].values.push_back(cloud.scalars[s].values[i]);
    if (cloud.HasVisibility()) {
      out.visible_images.insert(out.visible_images.end(),
                                cloud.visible_images.begin() + static_cast<ptrdiff_t>(cloud.visibility_offsets[i]),
                                cloud.visible_images.begin() + static_cast<ptrdiff_t>(cloud.visibility_offsets[i + 1]));
      out.visibility_offsets.push_back(out.visible_images.size());
    }
  }
  return out;
}

}  // namespace meshloc::mesh
