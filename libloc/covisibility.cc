#include "libloc/covisibility.h"

#include <algorithm>
#include <numeric>

#include "libmesh/error.h"

namespace meshloc::loc {

namespace {

int Find(std::vector<int>* parent, int x) {
  while ((*parent)[size_t(x)] != x) {
    (*parent)[size_t(x)] = (*parent)[size_t((*parent)[size_t(x)])];
    x = (*parent)[size_t(x)];
  }
  return x;
}

// SplitMix64 of (seed, index): independent RANSAC seeds per component.
uint64_t MixSeed(uint64_t seed, uint64_t index) {
  uint64_t z = seed + 0x9E3779B97F4A7C15ull * (index + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

}  // namespace

CovisibilityComponents FindCovisibilityComponents(const QueryMatchSet& matches, bool require_point) {
  const size_t num_views = matches.views.size();
  std::vector<int> parent(num_views);
  std::iota(parent.begin(), parent.end(), 0);
  std::vector<char> used(num_views, 0);
  // First view seen per query keypoint; later views are joined to it.
  std::vector<int> first_view(matches.query_keypoints_px.size(), -1);
  for (const DbObservation& o : matches.observations) {
    if (require_point && !o.has_point) continue;
    if (o.view >= num_views || o.query_keypoint >= first_view.size()) continue;
    used[o.view] = 1;
    int& f = first_view[o.query_keypoint];
    if (f < 0) {
      f = int(o.view);
      continue;
    }
    const int a = Find(&parent, f), b = Find(&parent, int(o.view));
    if (a != b) parent[size_t(std::max(a, b))] = std::min(a, b);
  }
  CovisibilityComponents out;
  out.view_component.assign(num_views, -1);
  std::vector<int> label_of_root(num_views, -1);
  for (size_t v = 0; v < num_views; ++v) {
    if (!used[v]) continue;
    const int root = Find(&parent, int(v));
    if (label_of_root[size_t(root)] < 0) label_of_root[size_t(root)] = out.num_components++;
    out.view_component[v] = label_of_root[size_t(root)];
  }
  out.keypoint_component.assign(matches.query_keypoints_px.size(), -1);
  for (size_t q = 0; q < first_view.size(); ++q) {
    if (first_view[q] >= 0) out.keypoint_component[q] = out.view_component[size_t(first_view[q])];
  }
  return out;
}

Json CovisibilityReport::ToJson() const {
  return {{"num_components", num_components},
          {"num_components_tried", num_components_tried},
          {"best_component", best_component},
          {"best_component_size", best_component_size}};
}

bool EstimatePoseWithCovisibility(const Correspondences2D3D& correspondences,
                                  const CovisibilityComponents& components,
                                  const Camera& camera,
                                  const AbsolutePoseOptions& options,
                                  Rigid3* cam_from_world,
                                  RansacReport* ransac_report,
                                  std::vector<char>* inlier_mask,
                                  CovisibilityReport* report) {
  options.Check();
  CovisibilityReport local;
  CovisibilityReport& rep = report != nullptr ? *report : local;
  rep = CovisibilityReport{};
  std::vector<std::vector<size_t>> members(size_t(std::max(components.num_components, 0)));
  for (size_t i = 0; i < correspondences.size(); ++i) {
    const uint32_t q = correspondences.query_keypoint[i];
    ThrowUnless(q < components.keypoint_component.size(),
                {"", -1, "correspondence " + std::to_string(i)},
                "query keypoint " + std::to_string(q) + " out of range of the components");
    const int c = components.keypoint_component[q];
    if (c >= 0 && size_t(c) < members.size()) members[size_t(c)].push_back(i);
  }
  std::vector<int> order;
  for (size_t c = 0; c < members.size(); ++c) {
    if (!members[c].empty()) order.push_back(int(c));
  }
  rep.num_components = int(order.size());
  std::stable_sort(
      order.begin(), order.end(), [&](int a, int b) { return members[size_t(a)].size() > members[size_t(b)].size(); });
  if (inlier_mask != nullptr) inlier_mask->assign(correspondences.size(), 0);

  bool found = false;
  RansacReport best_report;
  std::vector<char> best_mask;
  std::vector<Eigen::Vector2d> points2D;
  std::vector<Eigen::Vector3d> points3D;
  for (size_t k = 0; k < order.size(); ++k) {
    const std::vector<size_t>& idx = members[size_t(order[k])];
    if (found && idx.size() < best_report.num_inliers) break;
    points2D.clear();
    points3D.clear();
    for (const size_t i : idx) {
      points2D.push_back(correspondences.points2D_px[i]);
      points3D.push_back(correspondences.points3D[i]);
    }
    AbsolutePoseOptions component_options = options;
    component_options.random_seed = MixSeed(options.random_seed, uint64_t(order[k]));
    Rigid3 pose;
    RansacReport r;
    std::vector<char> mask;
    const bool ok = EstimateAbsolutePose(points2D, points3D, camera, component_options, &pose, &r, &mask);
    ++rep.num_components_tried;
    if (k == 0 && !ok) best_report = r;
    if (!ok) continue;
    const bool better = !found || r.num_inliers > best_report.num_inliers ||
                        (r.num_inliers == best_report.num_inliers && r.score < best_report.score);
    if (!better) continue;
    found = true;
    best_report = r;
    *cam_from_world = pose;
    rep.best_component = order[k];
    rep.best_component_size = idx.size();
    best_mask.assign(correspondences.size(), 0);
    for (size_t j = 0; j < idx.size(); ++j) best_mask[idx[j]] = mask[j];
  }
  if (ransac_report != nullptr) *ransac_report = best_report;
  if (found && inlier_mask != nullptr) *inlier_mask = best_mask;
  return found;
}

}  // namespace meshloc::loc
