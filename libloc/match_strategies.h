// From the 2D-2D matches of one query against its top-k database views to
// 2D-3D correspondences for pose estimation: the three strategies of MeshLoc
// (Panek, Kukelova & Sattler, ECCV 2022, Sec. 3 "Stage 3" and Sec. 4).
//
//  (I) individual: every matched database keypoint with a lifted 3D point
//      gives its own correspondence (query keypoint, 3D point), so a query
//      keypoint matched in k views yields up to k (slightly different)
//      correspondences.
//  (M) merged: one correspondence per query keypoint q. Each candidate 3D
//      point p_i (one per observation of q with a lifted point) is scored
//      against *all* database observations f_j of q (lifted or not: every
//      observation is a measurement of the same physical point in a view of
//      known pose) by the MSAC cost sum_j min(e_ij^2, t^2), e_ij the
//      reprojection error of p_i in view j in pixels (the paper's footnote: an
//      MSAC-like cost rather than the inlier count). The best candidate is
//      refined by Gauss-Newton on the squared reprojection errors of its
//      inliers (e_ij < t). A candidate needs at least `merge_min_inliers`
//      inliers, itself included (the paper: two); when no candidate has them,
//      all of q's individual correspondences are kept (the fallback).
//  (T) triangulated: the baseline without a dense model. For each query
//      keypoint matched in at least two views, the database keypoints are
//      triangulated with the known database poses. Robustly, as COLMAP
//      triangulates tracks: every pair of observations (at most 256 pairs,
//      evenly strided) gives a two-view DLT point, scored by its inliers over
//      all observations (reprojection error below
//      `triangulation_max_error_px`); the best pair's inliers are then
//      triangulated together (multi-view DLT on the normalized, undistorted
//      coordinates, then Gauss-Newton on the pixel errors) and the inliers
//      recomputed. The gate: at least two inliers, all in front of their
//      cameras, and a largest pairwise triangulation angle among them of at
//      least `triangulation_min_angle_deg`. (Removing the worst observation
//      of a least-squares fit instead fails: one 50 px outlier spreads
//      10+ px errors over the good views.) T ignores lifted points.
//
// Reprojection errors in database views are measured like the query's
// (correspondences.h): in the undistorted image plane, scaled by (fx, fy).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "libmesh/camera.h"
#include "libmesh/json_io.h"
#include "libmesh/rigid3.h"

namespace meshloc::loc {

enum class MatchStrategy { kIndividual, kMerged, kTriangulated };
// "I", "M", "T" (the paper's letters).
std::string MatchStrategyToString(MatchStrategy strategy);
// Takes "I" / "M" / "T" (either case) and "individual" / "merged" /
// "triangulated"; throws meshloc::Error listing them otherwise.
MatchStrategy MatchStrategyFromString(const std::string& name);

// A database view the query was matched against.
struct DbView {
  std::string name;
  Camera camera;  // the camera the observations' db keypoints are pixels of
  Rigid3 cam_from_world;
};

// One 2D-2D match (query keypoint, database keypoint) with the database
// keypoint's lifted 3D point when it has one.
struct DbObservation {
  uint32_t query_keypoint = 0;                               // index into QueryMatchSet::query_keypoints_px
  uint32_t view = 0;                                         // index into QueryMatchSet::views
  Eigen::Vector2d db_keypoint_px = Eigen::Vector2d::Zero();  // pixels of views[view].camera
  Eigen::Vector3d point_in_world = Eigen::Vector3d::Zero();  // valid when has_point
  bool has_point = false;
};

// Everything the strategies need about one query.
struct QueryMatchSet {
  std::vector<Eigen::Vector2d> query_keypoints_px;  // pixels of the query camera
  std::vector<DbView> views;
  std::vector<DbObservation> observations;
};

struct MatchStrategyOptions {
  MatchStrategy strategy = MatchStrategy::kIndividual;
  // M: inlier threshold t of the consensus, pixels of the database views (> 0).
  double merge_max_error_px = 4.0;
  // M: inliers a candidate needs, itself included (>= 1; the paper: 2).
  int merge_min_inliers = 2;
  // T: gate on every observation's reprojection error, pixels (> 0).
  double triangulation_max_error_px = 4.0;
  // T: the largest angle between two observation rays must reach this,
  // degrees ([0, 90)).
  double triangulation_min_angle_deg = 1.0;
  // Gauss-Newton iterations refining a merged or triangulated point (>= 0).
  int point_refinement_iterations = 10;

  // Throws meshloc::Error naming the bad field.
  void Check() const;
  Json ToJson() const;
};

// The strategy's output, parallel arrays over the correspondences.
struct Correspondences2D3D {
  std::vector<Eigen::Vector2d> points2D_px;  // query keypoints, pixels of the query camera
  std::vector<Eigen::Vector3d> points3D;     // world frame
  std::vector<uint32_t> query_keypoint;      // which query keypoint
  std::vector<uint32_t> view;                // a database view it came from (for I: the view)

  size_t size() const { return points3D.size(); }
};

struct MatchStrategyReport {
  size_t num_observations = 0;             // 2D-2D matches given
  size_t num_observations_with_point = 0;  // of which lifted
  size_t num_query_keypoints = 0;          // query keypoints with >= 1 observation
  size_t num_correspondences = 0;          // output
  // M
  size_t num_merged = 0;    // query keypoints merged into one point (>= 2 candidates)
  size_t num_single = 0;    // query keypoints with exactly one candidate, kept as is
  size_t num_fallback = 0;  // query keypoints without consensus, all candidates kept
  // T
  size_t num_triangulated = 0;
  size_t num_triangulation_rejected = 0;  // >= 2 views but the gate failed
  size_t num_single_view = 0;             // matched in one view only: nothing to triangulate

  Json ToJson() const;
};

// Applies options.strategy. Observations must index existing keypoints and
// views (throws meshloc::Error otherwise); the views' cameras must pass
// Camera::Check.
Correspondences2D3D BuildCorrespondences(const QueryMatchSet& matches,
                                         const MatchStrategyOptions& options,
                                         MatchStrategyReport* report = nullptr);

// Multi-view linear triangulation (DLT): the point minimizing the algebraic
// error of x_j ~ [R_j | t_j] X over the views, from normalized coordinates
// `normalized[j]` in camera j. Returns false with fewer than two views or a
// degenerate (rank-deficient or at-infinity) solution.
bool TriangulateDlt(const std::vector<Rigid3>& cams_from_world,
                    const std::vector<Eigen::Vector2d>& normalized,
                    Eigen::Vector3d* point_in_world);

// Gauss-Newton on sum_j |(fx_j, fy_j) * (pi(R_j X + t_j) - normalized_j)|^2
// for `iterations` steps (stopping early when a step no longer decreases the
// cost). `focals[j]` = (fx, fy) of view j. Leaves the point unchanged when it
// is behind a camera.
void RefinePoint(const std::vector<Rigid3>& cams_from_world,
                 const std::vector<Eigen::Vector2d>& normalized,
                 const std::vector<Eigen::Vector2d>& focals,
                 int iterations,
                 Eigen::Vector3d* point_in_world);

// Keypoint clustering for dense matchers (LoFTR and the like detect a fresh
// keypoint per pair, so one physical query point appears as many keypoints a
// fraction of a pixel apart): greedily, in index order, each query keypoint
// joins the first earlier cluster whose seed lies within `radius_px`
// (Euclidean, pixels), else seeds a new one; cluster positions are the mean
// of their members. Rewrites `matches` to the clusters (query_keypoints_px
// becomes the cluster means, observations are renumbered) and returns the
// number of clusters. `radius_px` <= 0 leaves `matches` unchanged.
size_t ClusterQueryKeypoints(double radius_px, QueryMatchSet* matches);

}  // namespace meshloc::loc
