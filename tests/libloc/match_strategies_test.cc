#include "libloc/match_strategies.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <random>

#include "libloc/absolute_pose.h"
#include "libloc/covisibility.h"
#include "tests/libloc/synthetic_scene.h"
#include "tests/support/test_support.h"

namespace meshloc::loc {
namespace {

using meshloc::testing::ErrorOf;
using ::testing::HasSubstr;

// The match set of query `q`: every query-db match of the synthetic scene,
// the db keypoint lifted as a perfect depth map would (its noisy keypoint's
// ray at the true point's depth), so lifted points carry the db keypoint
// noise as in the paper's Sec. 3.
QueryMatchSet MatchSetOf(const testing::SyntheticScene& s, size_t q) {
  QueryMatchSet set;
  const testing::SyntheticView& query = s.queries[q];
  for (const auto& kp : query.features.keypoints) set.query_keypoints_px.push_back(kp.cast<double>());
  for (const testing::SyntheticView& d : s.db) {
    const uint32_t view = uint32_t(set.views.size());
    set.views.push_back({d.name, d.camera, d.cam_from_world});
    const PairMatches& m = s.matches.at({query.name, d.name});
    const Rigid3 world_from_cam = d.cam_from_world.Inverse();
    for (size_t i = 0; i < m.matches0.size(); ++i) {
      if (m.matches0[i] < 0) continue;
      const size_t k = size_t(m.matches0[i]);
      DbObservation o;
      o.query_keypoint = uint32_t(i);
      o.view = view;
      o.db_keypoint_px = d.features.keypoints[k].cast<double>();
      const double z = (d.cam_from_world * s.points[size_t(d.point_of_keypoint[k])]).z();
      const Eigen::Vector2d n = *d.camera.CamFromImg(o.db_keypoint_px);
      o.point_in_world = world_from_cam * (Eigen::Vector3d(n.x(), n.y(), 1.0) * z);
      o.has_point = true;
      set.observations.push_back(o);
    }
  }
  return set;
}

DbObservation Observation(uint32_t query_keypoint, uint32_t view, bool has_point) {
  DbObservation o;
  o.query_keypoint = query_keypoint;
  o.view = view;
  o.has_point = has_point;
  return o;
}

AbsolutePoseOptions TestPoseOptions() {
  AbsolutePoseOptions o;
  o.max_error_px = 4.0;  // 8 sigma of the 0.5 px keypoint noise
  o.min_iterations = 200;
  return o;
}

class StrategyOnSyntheticScene : public ::testing::TestWithParam<MatchStrategy> {};

TEST_P(StrategyOnSyntheticScene, RecoversThePose) {
  mesh::Mesh room = testing::MakeRoom();
  render::Scene scene(room);
  testing::SyntheticSceneOptions so;
  so.num_queries = 1;
  const testing::SyntheticScene s = testing::MakeSyntheticScene(so, scene);
  const QueryMatchSet set = MatchSetOf(s, 0);
  MatchStrategyOptions options;
  options.strategy = GetParam();
  MatchStrategyReport report;
  const Correspondences2D3D c = BuildCorrespondences(set, options, &report);
  ASSERT_GT(c.size(), 100u);
  Rigid3 pose;
  RansacReport ransac;
  ASSERT_TRUE(EstimateAbsolutePose(c.points2D_px, c.points3D, s.queries[0].camera, TestPoseOptions(), &pose, &ransac));
  // The bar is 0.25 m / 2 deg; with 0.5 px noise and ~hundreds of
  // inliers at 5 m the pose is good to about a centimetre, so expect 5 cm /
  // 0.5 deg (20x the measured errors' spread would still pass).
  EXPECT_LT(PositionError(pose, s.queries[0].cam_from_world), 0.05);
  EXPECT_LT(RotationErrorDeg(pose, s.queries[0].cam_from_world), 0.5);
  EXPECT_EQ(report.num_correspondences, c.size());
  switch (GetParam()) {
    case MatchStrategy::kIndividual:
      EXPECT_EQ(c.size(), report.num_observations_with_point);
      break;
    case MatchStrategy::kMerged:
      // One correspondence per query keypoint except for the fallbacks.
      EXPECT_GT(report.num_merged, report.num_query_keypoints / 2);
      EXPECT_LT(c.size(), report.num_observations);
      break;
    case MatchStrategy::kTriangulated:
      EXPECT_GT(report.num_triangulated, report.num_query_keypoints / 2);
      EXPECT_EQ(c.size(), report.num_triangulated);
      break;
  }
}

INSTANTIATE_TEST_SUITE_P(IMT,
                         StrategyOnSyntheticScene,
                         ::testing::Values(MatchStrategy::kIndividual,
                                           MatchStrategy::kMerged,
                                           MatchStrategy::kTriangulated),
                         [](const auto& info) { return MatchStrategyToString(info.param); });

// Three db views of one world point X, one query keypoint matched in all.
QueryMatchSet ThreeViewsOfOnePoint(const Eigen::Vector3d& x) {
  QueryMatchSet set;
  set.query_keypoints_px = {{100, 100}};
  const Camera camera = Camera::Create(CameraModelId::kPinhole, 640, 480, {400, 400, 320, 240});
  for (int v = 0; v < 3; ++v) {
    const Rigid3 pose = testing::LookAt(Eigen::Vector3d(-1.0 + v, 0.5 * v, 0), x);
    set.views.push_back({"v" + std::to_string(v), camera, pose});
    DbObservation o;
    o.view = uint32_t(v);
    o.db_keypoint_px = *camera.ProjectPoint(pose * x);
    o.point_in_world = x;
    o.has_point = true;
    set.observations.push_back(o);
  }
  return set;
}

TEST(MergedStrategy, ConsensusRejectsAWrongPoint) {
  const Eigen::Vector3d x(4, 1, 0.5);
  QueryMatchSet set = ThreeViewsOfOnePoint(x);
  // View 0's lifted point is wrong (1 m further along its own ray, as a depth
  // map of a wrong surface would give): it still projects onto its own
  // feature but 20+ px away from the others'.
  const Eigen::Vector3d c0 = CameraCenter(set.views[0].cam_from_world);
  set.observations[0].point_in_world = x + (x - c0).normalized();
  MatchStrategyOptions options;
  options.strategy = MatchStrategy::kMerged;
  MatchStrategyReport report;
  const Correspondences2D3D c = BuildCorrespondences(set, options, &report);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_LT((c.points3D[0] - x).norm(), 1e-9);
  EXPECT_EQ(report.num_merged, 1u);
  EXPECT_EQ(report.num_fallback, 0u);
}

TEST(MergedStrategy, RefinesTheBestPointOverItsInliers) {
  const Eigen::Vector3d x(4, 1, 0.5);
  QueryMatchSet set = ThreeViewsOfOnePoint(x);
  // Every lifted point is 2 cm off along its ray (depth noise); the db
  // keypoints are exact, so refinement lands on the true point.
  for (DbObservation& o : set.observations) {
    const Eigen::Vector3d c = CameraCenter(set.views[o.view].cam_from_world);
    o.point_in_world = x + 0.02 * (x - c).normalized();
  }
  MatchStrategyOptions options;
  options.strategy = MatchStrategy::kMerged;
  const Correspondences2D3D c = BuildCorrespondences(set, options);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_LT((c.points3D[0] - x).norm(), 1e-6);
}

TEST(MergedStrategy, FallsBackToAllMatchesWithoutConsensus) {
  const Eigen::Vector3d x(4, 1, 0.5);
  QueryMatchSet set = ThreeViewsOfOnePoint(x);
  set.observations.pop_back();
  // View 0's match is wrong: its db keypoint is 50 px off, lifted at the
  // true depth. Each candidate then agrees with its own feature only.
  DbObservation& o = set.observations[0];
  const DbView& v = set.views[0];
  o.db_keypoint_px += Eigen::Vector2d(50, 0);
  const Eigen::Vector2d n = *v.camera.CamFromImg(o.db_keypoint_px);
  o.point_in_world = v.cam_from_world.Inverse() * (Eigen::Vector3d(n.x(), n.y(), 1) * (v.cam_from_world * x).z());
  MatchStrategyOptions options;
  options.strategy = MatchStrategy::kMerged;
  MatchStrategyReport report;
  const Correspondences2D3D c = BuildCorrespondences(set, options, &report);
  EXPECT_EQ(c.size(), 2u);
  EXPECT_EQ(report.num_fallback, 1u);
  // A keypoint with a single lifted match is passed through as it is.
  set.observations.pop_back();
  EXPECT_EQ(BuildCorrespondences(set, options, &report).size(), 1u);
  EXPECT_EQ(report.num_single, 1u);
}

TEST(Triangulation, DltIsExactWithoutNoiseAndRefinementHelpsWithNoise) {
  const Eigen::Vector3d x(4, 1, 0.5);
  QueryMatchSet set = ThreeViewsOfOnePoint(x);
  std::vector<Rigid3> poses;
  std::vector<Eigen::Vector2d> normalized, focals;
  for (const DbObservation& o : set.observations) {
    poses.push_back(set.views[o.view].cam_from_world);
    normalized.push_back(*set.views[o.view].camera.CamFromImg(o.db_keypoint_px));
    focals.emplace_back(400, 400);
  }
  Eigen::Vector3d p;
  ASSERT_TRUE(TriangulateDlt(poses, normalized, &p));
  EXPECT_LT((p - x).norm(), 1e-9);
  // 1 px of error in one view: the refined point has the smallest pixel
  // error and stays within a few cm (1 px at 400 px focal, 4-5 m, baseline ~2 m).
  normalized[1].x() += 1.0 / 400;
  ASSERT_TRUE(TriangulateDlt(poses, normalized, &p));
  Eigen::Vector3d refined = p;
  RefinePoint(poses, normalized, focals, 10, &refined);
  auto cost = [&](const Eigen::Vector3d& y) {
    double c = 0;
    for (size_t j = 0; j < poses.size(); ++j) {
      const Eigen::Vector3d q = poses[j] * y;
      c += (400 * (q.head<2>() / q.z() - normalized[j])).squaredNorm();
    }
    return c;
  };
  EXPECT_LE(cost(refined), cost(p));
  EXPECT_LT((refined - x).norm(), 0.03);
  // Degenerate: two identical views.
  EXPECT_FALSE(TriangulateDlt({poses[0], poses[0]}, {normalized[0], normalized[0]}, &p));
}

TEST(TriangulatedStrategy, DropsAnOutlierObservationAndSingleViews) {
  const Eigen::Vector3d x(4, 1, 0.5);
  QueryMatchSet set = ThreeViewsOfOnePoint(x);
  // A fourth view whose db keypoint is a wrong match, 50 px off.
  set.views.push_back(set.views[2]);
  set.views[3].cam_from_world = testing::LookAt({0, -1, 0.3}, x);
  DbObservation bad = set.observations[2];
  bad.view = 3;
  bad.db_keypoint_px = *set.views[3].camera.ProjectPoint(set.views[3].cam_from_world * x) + Eigen::Vector2d(50, 0);
  set.observations.push_back(bad);
  // A second query keypoint seen in one view only.
  set.query_keypoints_px.emplace_back(200, 200);
  DbObservation single = set.observations[0];
  single.query_keypoint = 1;
  set.observations.push_back(single);
  MatchStrategyOptions options;
  options.strategy = MatchStrategy::kTriangulated;
  MatchStrategyReport report;
  const Correspondences2D3D c = BuildCorrespondences(set, options, &report);
  ASSERT_EQ(c.size(), 1u) << report.ToJson().dump();
  EXPECT_LT((c.points3D[0] - x).norm(), 1e-6);
  EXPECT_EQ(report.num_triangulated, 1u);
  EXPECT_EQ(report.num_single_view, 1u);
}

TEST(Covisibility, SplitsDisjointClustersAndTheLargerWins) {
  // Cluster A: views 0, 1 share query keypoints consistent with the true
  // pose (80 keypoints). Cluster B: views 2, 3 share 40 keypoints that are
  // consistent with another pose 3 m away. Both are perfect for their own
  // pose, so each component's RANSAC finds all its points; A wins.
  const Camera camera = Camera::Create(CameraModelId::kPinhole, 640, 480, {400, 400, 320, 240});
  const Rigid3 truth = testing::LookAt({0, 0, 0}, {4, 0, 0});
  const Rigid3 other = testing::LookAt({0, 3, 0}, {4, 3, 0.5});
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> ux(10, 630), uy(10, 470), depth(3, 8);
  QueryMatchSet set;
  for (int v = 0; v < 4; ++v) set.views.push_back({"v" + std::to_string(v), camera, truth});
  auto add_keypoints = [&](int n, const Rigid3& pose, uint32_t v0, uint32_t v1) {
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d px(ux(rng), uy(rng));
      const Eigen::Vector2d nrm = *camera.CamFromImg(px);
      const Eigen::Vector3d point = pose.Inverse() * (Eigen::Vector3d(nrm.x(), nrm.y(), 1) * depth(rng));
      const uint32_t q = uint32_t(set.query_keypoints_px.size());
      set.query_keypoints_px.push_back(px);
      for (const uint32_t v : {v0, v1}) {
        DbObservation o;
        o.query_keypoint = q;
        o.view = v;
        o.point_in_world = point;
        o.has_point = true;
        set.observations.push_back(o);
      }
    }
  };
  add_keypoints(40, other, 2, 3);
  add_keypoints(80, truth, 0, 1);
  const CovisibilityComponents comp = FindCovisibilityComponents(set, true);
  EXPECT_EQ(comp.num_components, 2);
  EXPECT_EQ(comp.view_component, (std::vector<int>{0, 0, 1, 1}));
  const Correspondences2D3D c = BuildCorrespondences(set, {});
  EXPECT_EQ(c.size(), 240u);
  Rigid3 pose;
  RansacReport ransac;
  CovisibilityReport report;
  std::vector<char> mask;
  ASSERT_TRUE(EstimatePoseWithCovisibility(c, comp, camera, TestPoseOptions(), &pose, &ransac, &mask, &report));
  EXPECT_EQ(report.num_components, 2);
  EXPECT_EQ(report.best_component, 0);
  EXPECT_EQ(report.best_component_size, 160u);
  EXPECT_EQ(ransac.num_inliers, 160u);
  EXPECT_LT(PositionError(pose, truth), 1e-6);
  // The mask marks only the winning component's correspondences.
  size_t marked = 0;
  for (size_t i = 0; i < c.size(); ++i) {
    marked += mask[i] ? 1 : 0;
    if (mask[i]) {
      EXPECT_EQ(comp.keypoint_component[c.query_keypoint[i]], 0);
    }
  }
  EXPECT_EQ(marked, 160u);
  // One shared keypoint joins the clusters.
  DbObservation bridge;
  bridge.query_keypoint = 0;
  bridge.view = 0;
  bridge.has_point = true;
  set.observations.push_back(bridge);
  EXPECT_EQ(FindCovisibilityComponents(set, true).num_components, 1);
  // Without a lifted point the bridge does not count for I / M.
  set.observations.back().has_point = false;
  EXPECT_EQ(FindCovisibilityComponents(set, true).num_components, 2);
  EXPECT_EQ(FindCovisibilityComponents(set, false).num_components, 1);
}

TEST(ClusterQueryKeypoints, MergesKeypointsWithinTheRadius) {
  QueryMatchSet set;
  set.query_keypoints_px = {{0, 0}, {0.5, 0}, {10, 10}, {10.2, 10.1}, {0.9, 0.3}, {30, 30}};
  set.views.push_back({});
  for (uint32_t i = 0; i < 6; ++i) set.observations.push_back(Observation(i, 0, false));
  EXPECT_EQ(ClusterQueryKeypoints(1.0, &set), 3u);
  EXPECT_EQ(set.query_keypoints_px.size(), 3u);
  EXPECT_NEAR(set.query_keypoints_px[0].x(), (0 + 0.5 + 0.9) / 3, 1e-12);
  EXPECT_NEAR(set.query_keypoints_px[1].x(), 10.1, 1e-12);
  std::vector<uint32_t> ids;
  for (const auto& o : set.observations) ids.push_back(o.query_keypoint);
  EXPECT_EQ(ids, (std::vector<uint32_t>{0, 0, 1, 1, 0, 2}));
  EXPECT_EQ(ClusterQueryKeypoints(0.0, &set), 3u);  // off: unchanged
}

TEST(MatchStrategy, NamesAndBadOptions) {
  EXPECT_EQ(MatchStrategyFromString("m"), MatchStrategy::kMerged);
  EXPECT_EQ(MatchStrategyFromString("triangulated"), MatchStrategy::kTriangulated);
  EXPECT_EQ(MatchStrategyToString(MatchStrategy::kIndividual), "I");
  EXPECT_THAT(ErrorOf([] { MatchStrategyFromString("X"); }), HasSubstr("valid: I, M, T"));
  MatchStrategyOptions o;
  o.merge_max_error_px = 0;
  EXPECT_THAT(ErrorOf([&] { o.Check(); }), HasSubstr("merge_max_error_px"));
  QueryMatchSet set;
  set.observations.push_back(Observation(3, 0, true));
  EXPECT_THAT(ErrorOf([&] { BuildCorrespondences(set, {}); }), HasSubstr("observation 0"));
}

}  // namespace
}  // namespace meshloc::loc
