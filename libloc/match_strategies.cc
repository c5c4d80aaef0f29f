#include "libloc/match_strategies.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <numbers>
#include <optional>
#include <unordered_map>

#include "libloc/correspondences.h"
#include "libmesh/error.h"

namespace meshloc::loc {

std::string MatchStrategyToString(MatchStrategy strategy) {
  switch (strategy) {
    case MatchStrategy::kIndividual:
      return "I";
    case MatchStrategy::kMerged:
      return "M";
    case MatchStrategy::kTriangulated:
      return "T";
  }
  return "unknown";
}

MatchStrategy MatchStrategyFromString(const std::string& name) {
  std::string lower = name;
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  if (lower == "i" || lower == "individual") return MatchStrategy::kIndividual;
  if (lower == "m" || lower == "merged") return MatchStrategy::kMerged;
  if (lower == "t" || lower == "triangulated") return MatchStrategy::kTriangulated;
  throw Error({}, "unknown match strategy '" + name + "' (valid: I, M, T, individual, merged, triangulated)");
}

void MatchStrategyOptions::Check() const {
  const ErrorLocation where{"", -1, "MatchStrategyOptions"};
  ThrowUnless(merge_max_error_px > 0 && std::isfinite(merge_max_error_px), where, "merge_max_error_px must be > 0");
  ThrowUnless(merge_min_inliers >= 1, where, "merge_min_inliers must be >= 1");
  ThrowUnless(triangulation_max_error_px > 0 && std::isfinite(triangulation_max_error_px),
              where,
              "triangulation_max_error_px must be > 0");
  ThrowUnless(triangulation_min_angle_deg >= 0 && triangulation_min_angle_deg < 90,
              where,
              "triangulation_min_angle_deg must be in [0, 90)");
  ThrowUnless(point_refinement_iterations >= 0, where, "point_refinement_iterations must be >= 0");
}

Json MatchStrategyOptions::ToJson() const {
  return {{"strategy", MatchStrategyToString(strategy)},
          {"merge_max_error_px", merge_max_error_px},
          {"merge_min_inliers", merge_min_inliers},
          {"triangulation_max_error_px", triangulation_max_error_px},
          {"triangulation_min_angle_deg", triangulation_min_angle_deg},
          {"point_refinement_iterations", point_refinement_iterations}};
}

Json MatchStrategyReport::ToJson() const {
  return {{"num_observations", num_observations},
          {"num_observations_with_point", num_observations_with_point},
          {"num_query_keypoints", num_query_keypoints},
          {"num_correspondences", num_correspondences},
          {"num_merged", num_merged},
          {"num_single", num_single},
          {"num_fallback", num_fallback},
          {"num_triangulated", num_triangulated},
          {"num_triangulation_rejected", num_triangulation_rejected},
          {"num_single_view", num_single_view}};
}

bool TriangulateDlt(const std::vector<Rigid3>& cams_from_world,
                    const std::vector<Eigen::Vector2d>& normalized,
                    Eigen::Vector3d* point_in_world) {
  if (cams_from_world.size() < 2 || cams_from_world.size() != normalized.size()) return false;
  // A^T A accumulated from the two rows x P3 - P1 and y P3 - P2 of each view;
  // its eigenvector of the smallest eigenvalue is the homogeneous point.
  Eigen::Matrix4d ata = Eigen::Matrix4d::Zero();
  for (size_t j = 0; j < cams_from_world.size(); ++j) {
    const Eigen::Matrix<double, 3, 4> p = cams_from_world[j].ToMatrix();
    const Eigen::RowVector4d r0 = normalized[j].x() * p.row(2) - p.row(0);
    const Eigen::RowVector4d r1 = normalized[j].y() * p.row(2) - p.row(1);
    ata += r0.transpose() * r0 + r1.transpose() * r1;
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> solver(ata);
  if (solver.info() != Eigen::Success) return false;
  const Eigen::Vector4d x = solver.eigenvectors().col(0);
  // The second-smallest eigenvalue near zero means a one-parameter family of
  // solutions (all rays parallel or one view repeated).
  if (!(solver.eigenvalues()(1) > 1e-14 * std::max(1.0, solver.eigenvalues()(3)))) return false;
  if (!(std::abs(x(3)) > 1e-12 * x.head<3>().norm())) return false;
  *point_in_world = x.head<3>() / x(3);
  return point_in_world->allFinite();
}

namespace {

double PointCost(const std::vector<Rigid3>& cams,
                 const std::vector<Eigen::Vector2d>& normalized,
                 const std::vector<Eigen::Vector2d>& focals,
                 const Eigen::Vector3d& point) {
  double cost = 0;
  for (size_t j = 0; j < cams.size(); ++j) {
    const double e2 = SquaredReprojectionErrorPx(
        cams[j].rotation.toRotationMatrix(), cams[j].translation, normalized[j], point, focals[j].x(), focals[j].y());
    if (e2 < 0) return std::numeric_limits<double>::infinity();
    cost += e2;
  }
  return cost;
}

}  // namespace

void RefinePoint(const std::vector<Rigid3>& cams_from_world,
                 const std::vector<Eigen::Vector2d>& normalized,
                 const std::vector<Eigen::Vector2d>& focals,
                 int iterations,
                 Eigen::Vector3d* point_in_world) {
  Eigen::Vector3d x = *point_in_world;
  double cost = PointCost(cams_from_world, normalized, focals, x);
  if (!std::isfinite(cost)) return;
  for (int it = 0; it < iterations; ++it) {
    Eigen::Matrix3d jtj = Eigen::Matrix3d::Zero();
    Eigen::Vector3d jtr = Eigen::Vector3d::Zero();
    for (size_t j = 0; j < cams_from_world.size(); ++j) {
      const Eigen::Matrix3d r = cams_from_world[j].rotation.toRotationMatrix();
      const Eigen::Vector3d p = r * x + cams_from_world[j].translation;
      const double inv_z = 1.0 / p.z();
      Eigen::Matrix<double, 2, 3> d_proj;
      d_proj << inv_z, 0, -p.x() * inv_z * inv_z, 0, inv_z, -p.y() * inv_z * inv_z;
      Eigen::Matrix<double, 2, 3> jac = d_proj * r;
      jac.row(0) *= focals[j].x();
      jac.row(1) *= focals[j].y();
      const Eigen::Vector2d res(focals[j].x() * (p.x() * inv_z - normalized[j].x()),
                                focals[j].y() * (p.y() * inv_z - normalized[j].y()));
      jtj += jac.transpose() * jac;
      jtr += jac.transpose() * res;
    }
    const Eigen::Vector3d step = jtj.ldlt().solve(-jtr);
    if (!step.allFinite()) return;
    const Eigen::Vector3d candidate = x + step;
    const double candidate_cost = PointCost(cams_from_world, normalized, focals, candidate);
    if (!(candidate_cost < cost)) break;
    x = candidate;
    const double decrease = cost - candidate_cost;
    cost = candidate_cost;
    if (decrease <= 1e-12 * std::max(cost, 1e-12)) break;
  }
  *point_in_world = x;
}

namespace {

// Per-observation data shared by M and T.
struct Measurement {
  size_t observation = 0;
  bool usable = false;  // the db keypoint undistorted
  Eigen::Vector2d normalized = Eigen::Vector2d::Zero();
};

void CheckIndices(const QueryMatchSet& matches) {
  for (size_t i = 0; i < matches.observations.size(); ++i) {
    const DbObservation& o = matches.observations[i];
    ThrowUnless(
        o.query_keypoint < matches.query_keypoints_px.size() && o.view < matches.views.size(),
        {"", -1, "observation " + std::to_string(i)},
        "query keypoint " + std::to_string(o.query_keypoint) + " or view " + std::to_string(o.view) + " out of range");
  }
}

void AddCorrespondence(const QueryMatchSet& matches,
                       uint32_t query_keypoint,
                       uint32_t view,
                       const Eigen::Vector3d& point,
                       Correspondences2D3D* out) {
  out->points2D_px.push_back(matches.query_keypoints_px[query_keypoint]);
  out->points3D.push_back(point);
  out->query_keypoint.push_back(query_keypoint);
  out->view.push_back(view);
}

// Triangulation angle: the largest angle between rays from two camera centres
// to the point, degrees.
double MaxTriangulationAngleDeg(const std::vector<Eigen::Vector3d>& centers, const Eigen::Vector3d& point) {
  double best = 0;
  for (size_t a = 0; a < centers.size(); ++a) {
    const Eigen::Vector3d ra = (point - centers[a]).normalized();
    for (size_t b = a + 1; b < centers.size(); ++b) {
      const Eigen::Vector3d rb = (point - centers[b]).normalized();
      const double angle = std::atan2(ra.cross(rb).norm(), ra.dot(rb));
      best = std::max(best, angle);
    }
  }
  return best * 180.0 / std::numbers::pi;
}

double SquaredErrorOrInf(const Rigid3& cam,
                         const Eigen::Vector2d& normalized,
                         const Eigen::Vector2d& focal,
                         const Eigen::Vector3d& point) {
  const double e2 = SquaredReprojectionErrorPx(
      cam.rotation.toRotationMatrix(), cam.translation, normalized, point, focal.x(), focal.y());
  return e2 < 0 ? std::numeric_limits<double>::infinity() : e2;
}

// Robust triangulation of one track: every pair of observations (evenly
// strided down to kMaxPairs when there are more) is triangulated by DLT and
// scored by its inlier count over all observations (error^2 < t2; ties: the
// lower sum of the inliers' squared errors), as COLMAP's track triangulation
// does with RANSAC over pairs; with <= 50 views exhaustive pairs are cheaper
// than drawing them. The best pair's inliers are then triangulated together
// (DLT + Gauss-Newton) and the inlier set recomputed once. Returns false
// without a point with >= 2 inliers.
bool TriangulateRobust(const std::vector<Rigid3>& cams,
                       const std::vector<Eigen::Vector2d>& normalized,
                       const std::vector<Eigen::Vector2d>& focals,
                       double t2,
                       int iterations,
                       Eigen::Vector3d* point,
                       std::vector<char>* inlier) {
  constexpr size_t kMaxPairs = 256;
  const size_t n = cams.size();
  const size_t num_pairs = n * (n - 1) / 2;
  const size_t stride = std::max<size_t>(1, num_pairs / kMaxPairs);
  size_t best_count = 0;
  double best_cost = std::numeric_limits<double>::infinity();
  Eigen::Vector3d best_point = Eigen::Vector3d::Zero();
  std::vector<Rigid3> pair_cams(2);
  std::vector<Eigen::Vector2d> pair_normalized(2);
  size_t pair_index = 0;
  for (size_t a = 0; a < n; ++a) {
    for (size_t b = a + 1; b < n; ++b, ++pair_index) {
      if (pair_index % stride != 0) continue;
      pair_cams[0] = cams[a];
      pair_cams[1] = cams[b];
      pair_normalized[0] = normalized[a];
      pair_normalized[1] = normalized[b];
      Eigen::Vector3d x;
      if (!TriangulateDlt(pair_cams, pair_normalized, &x)) continue;
      size_t count = 0;
      double cost = 0;
      for (size_t j = 0; j < n; ++j) {
        const double e2 = SquaredErrorOrInf(cams[j], normalized[j], focals[j], x);
        if (e2 < t2) {
          ++count;
          cost += e2;
        }
      }
      if (count > best_count || (count == best_count && cost < best_cost)) {
        best_count = count;
        best_cost = cost;
        best_point = x;
      }
    }
  }
  if (best_count < 2) return false;
  Eigen::Vector3d x = best_point;
  for (int round = 0; round < 2; ++round) {
    inlier->assign(n, 0);
    std::vector<Rigid3> in_cams;
    std::vector<Eigen::Vector2d> in_normalized, in_focals;
    for (size_t j = 0; j < n; ++j) {
      if (SquaredErrorOrInf(cams[j], normalized[j], focals[j], x) < t2) {
        (*inlier)[j] = 1;
        in_cams.push_back(cams[j]);
        in_normalized.push_back(normalized[j]);
        in_focals.push_back(focals[j]);
      }
    }
    if (in_cams.size() < 2) return false;
    if (round == 1) break;
    Eigen::Vector3d refined;
    if (!TriangulateDlt(in_cams, in_normalized, &refined)) refined = x;
    RefinePoint(in_cams, in_normalized, in_focals, iterations, &refined);
    x = refined;
  }
  *point = x;
  return true;
}

}  // namespace

Correspondences2D3D BuildCorrespondences(const QueryMatchSet& matches,
                                         const MatchStrategyOptions& options,
                                         MatchStrategyReport* report) {
  options.Check();
  CheckIndices(matches);
  MatchStrategyReport local;
  MatchStrategyReport& rep = report != nullptr ? *report : local;
  rep = MatchStrategyReport{};
  rep.num_observations = matches.observations.size();
  for (const DbObservation& o : matches.observations) rep.num_observations_with_point += o.has_point ? 1 : 0;

  // Observations grouped by query keypoint, in (keypoint, view, index) order
  // so the output does not depend on the order the caller listed them in.
  std::vector<size_t> order(matches.observations.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    const DbObservation& oa = matches.observations[a];
    const DbObservation& ob = matches.observations[b];
    if (oa.query_keypoint != ob.query_keypoint) return oa.query_keypoint < ob.query_keypoint;
    if (oa.view != ob.view) return oa.view < ob.view;
    return a < b;
  });

  std::vector<Rigid3> view_poses;
  std::vector<Eigen::Vector2d> view_focals;
  std::vector<Eigen::Vector3d> view_centers;
  for (const DbView& v : matches.views) {
    v.camera.Check(v.name);
    view_poses.push_back(v.cam_from_world);
    view_focals.emplace_back(v.camera.FocalLengthX(), v.camera.FocalLengthY());
    view_centers.push_back(CameraCenter(v.cam_from_world));
  }

  Correspondences2D3D out;
  const double merge_t2 = options.merge_max_error_px * options.merge_max_error_px;
  const double tri_t2 = options.triangulation_max_error_px * options.triangulation_max_error_px;
  std::vector<Measurement> group;
  std::vector<Rigid3> cams;
  std::vector<Eigen::Vector2d> normalized, focals;
  std::vector<Eigen::Vector3d> centers, inlier_centers;
  std::vector<char> inlier;
  for (size_t begin = 0; begin < order.size();) {
    const uint32_t q = matches.observations[order[begin]].query_keypoint;
    size_t end = begin;
    while (end < order.size() && matches.observations[order[end]].query_keypoint == q) ++end;
    ++rep.num_query_keypoints;

    if (options.strategy == MatchStrategy::kIndividual) {
      for (size_t k = begin; k < end; ++k) {
        const DbObservation& o = matches.observations[order[k]];
        if (o.has_point) AddCorrespondence(matches, q, o.view, o.point_in_world, &out);
      }
      begin = end;
      continue;
    }

    group.clear();
    for (size_t k = begin; k < end; ++k) {
      const DbObservation& o = matches.observations[order[k]];
      Measurement m;
      m.observation = order[k];
      const std::optional<Eigen::Vector2d> n = matches.views[o.view].camera.CamFromImg(o.db_keypoint_px);
      if (n && o.db_keypoint_px.allFinite()) {
        m.usable = true;
        m.normalized = *n;
      }
      group.push_back(m);
    }

    if (options.strategy == MatchStrategy::kMerged) {
      size_t num_candidates = 0;
      for (const Measurement& m : group) num_candidates += matches.observations[m.observation].has_point ? 1 : 0;
      if (num_candidates == 0) {
        begin = end;
        continue;
      }
      if (num_candidates == 1) {
        for (const Measurement& m : group) {
          const DbObservation& o = matches.observations[m.observation];
          if (o.has_point) AddCorrespondence(matches, q, o.view, o.point_in_world, &out);
        }
        ++rep.num_single;
        begin = end;
        continue;
      }
      // MSAC over the database measurements for each candidate point.
      double best_cost = std::numeric_limits<double>::infinity();
      int best = -1;
      for (size_t c = 0; c < group.size(); ++c) {
        const DbObservation& candidate = matches.observations[group[c].observation];
        if (!candidate.has_point) continue;
        double cost = 0;
        int inliers = 0;
        for (const Measurement& m : group) {
          if (!m.usable) continue;
          const uint32_t v = matches.observations[m.observation].view;
          const double e2 = SquaredReprojectionErrorPx(view_poses[v].rotation.toRotationMatrix(),
                                                       view_poses[v].translation,
                                                       m.normalized,
                                                       candidate.point_in_world,
                                                       view_focals[v].x(),
                                                       view_focals[v].y());
          if (e2 >= 0 && e2 < merge_t2) {
            cost += e2;
            ++inliers;
          } else {
            cost += merge_t2;
          }
        }
        if (inliers >= options.merge_min_inliers && cost < best_cost) {
          best_cost = cost;
          best = int(c);
        }
      }
      if (best < 0) {
        for (const Measurement& m : group) {
          const DbObservation& o = matches.observations[m.observation];
          if (o.has_point) AddCorrespondence(matches, q, o.view, o.point_in_world, &out);
        }
        ++rep.num_fallback;
        begin = end;
        continue;
      }
      const DbObservation& winner = matches.observations[group[size_t(best)].observation];
      Eigen::Vector3d point = winner.point_in_world;
      cams.clear();
      normalized.clear();
      focals.clear();
      for (const Measurement& m : group) {
        if (!m.usable) continue;
        const uint32_t v = matches.observations[m.observation].view;
        const double e2 = SquaredReprojectionErrorPx(view_poses[v].rotation.toRotationMatrix(),
                                                     view_poses[v].translation,
                                                     m.normalized,
                                                     point,
                                                     view_focals[v].x(),
                                                     view_focals[v].y());
        if (e2 >= 0 && e2 < merge_t2) {
          cams.push_back(view_poses[v]);
          normalized.push_back(m.normalized);
          focals.push_back(view_focals[v]);
        }
      }
      // One inlier (merge_min_inliers = 1) leaves the point where it is: it
      // already projects exactly onto its own feature.
      if (cams.size() >= 2) RefinePoint(cams, normalized, focals, options.point_refinement_iterations, &point);
      AddCorrespondence(matches, q, winner.view, point, &out);
      ++rep.num_merged;
      begin = end;
      continue;
    }

    // Triangulated.
    cams.clear();
    normalized.clear();
    focals.clear();
    centers.clear();
    uint32_t first_view = 0;
    for (const Measurement& m : group) {
      if (!m.usable) continue;
      const uint32_t v = matches.observations[m.observation].view;
      if (cams.empty()) first_view = v;
      cams.push_back(view_poses[v]);
      normalized.push_back(m.normalized);
      focals.push_back(view_focals[v]);
      centers.push_back(view_centers[v]);
    }
    if (cams.size() < 2) {
      ++rep.num_single_view;
      begin = end;
      continue;
    }
    bool accepted = false;
    Eigen::Vector3d point;
    if (TriangulateRobust(cams, normalized, focals, tri_t2, options.point_refinement_iterations, &point, &inlier)) {
      // The gate: at least two inliers, all of them within the threshold (by
      // construction) and a wide enough triangulation angle among them.
      inlier_centers.clear();
      for (size_t j = 0; j < cams.size(); ++j) {
        if (inlier[j]) inlier_centers.push_back(centers[j]);
      }
      accepted = MaxTriangulationAngleDeg(inlier_centers, point) >= options.triangulation_min_angle_deg;
    }
    if (accepted) {
      AddCorrespondence(matches, q, first_view, point, &out);
      ++rep.num_triangulated;
    } else {
      ++rep.num_triangulation_rejected;
    }
    begin = end;
  }
  rep.num_correspondences = out.size();
  return out;
}

size_t ClusterQueryKeypoints(double radius_px, QueryMatchSet* matches) {
  if (!(radius_px > 0)) return matches->query_keypoints_px.size();
  const std::vector<Eigen::Vector2d>& kps = matches->query_keypoints_px;
  // A hash grid of cell size radius_px: a seed within radius_px lies in one of
  // the 3 x 3 cells around the keypoint's own.
  auto cell_key = [radius_px](const Eigen::Vector2d& p, int dx, int dy) {
    const int64_t cx = int64_t(std::floor(p.x() / radius_px)) + dx;
    const int64_t cy = int64_t(std::floor(p.y() / radius_px)) + dy;
    return uint64_t(cx) * 0x9E3779B97F4A7C15ull ^ uint64_t(cy);
  };
  std::unordered_map<uint64_t, std::vector<uint32_t>> seeds_by_cell;  // cell -> cluster ids
  std::vector<Eigen::Vector2d> seeds;
  std::vector<Eigen::Vector2d> sums;
  std::vector<int> counts;
  std::vector<uint32_t> cluster_of(kps.size(), 0);
  const double r2 = radius_px * radius_px;
  for (size_t i = 0; i < kps.size(); ++i) {
    int found = -1;
    if (kps[i].allFinite()) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const auto it = seeds_by_cell.find(cell_key(kps[i], dx, dy));
          if (it == seeds_by_cell.end()) continue;
          for (const uint32_t c : it->second) {
            if ((seeds[c] - kps[i]).squaredNorm() <= r2 && (found < 0 || int(c) < found)) found = int(c);
          }
        }
      }
    }
    if (found < 0) {
      found = int(seeds.size());
      seeds.push_back(kps[i]);
      sums.push_back(Eigen::Vector2d::Zero());
      counts.push_back(0);
      if (kps[i].allFinite()) seeds_by_cell[cell_key(kps[i], 0, 0)].push_back(uint32_t(found));
    }
    cluster_of[i] = uint32_t(found);
    sums[size_t(found)] += kps[i];
    ++counts[size_t(found)];
  }
  std::vector<Eigen::Vector2d> means(seeds.size());
  for (size_t c = 0; c < seeds.size(); ++c) means[c] = sums[c] / double(counts[c]);
  matches->query_keypoints_px = std::move(means);
  for (DbObservation& o : matches->observations) {
    if (o.query_keypoint < cluster_of.size()) o.query_keypoint = cluster_of[o.query_keypoint];
  }
  return seeds.size();
}

}  // namespace meshloc::loc
