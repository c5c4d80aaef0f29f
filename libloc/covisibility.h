// Covisibility filtering without an SfM visibility graph (MeshLoc Sec. 3,
// "Covisibility filtering"): two database views are deemed covisible when
// some query keypoint is matched in both (a match with a lifted 3D point for
// I and M, any 2D-2D match for T, which does not lift). The connected
// components of that on-the-fly graph split the query's correspondences, pose
// estimation runs per component, and the pose with the most inliers wins.
//
// Components are tried from the largest down; a component with fewer
// correspondences than the best inlier count so far cannot win and ends the
// search (exact: inliers never exceed correspondences). Ties in the inlier
// count go to the lower MSAC score, then to the larger, earlier component.
// Component c's RANSAC seed is derived from (options.random_seed, c), so the
// result is deterministic.
#pragma once

#include <cstddef>
#include <vector>

#include "libloc/absolute_pose.h"
#include "libloc/match_strategies.h"
#include "libmesh/camera.h"
#include "libmesh/json_io.h"
#include "libmesh/rigid3.h"

namespace meshloc::loc {

struct CovisibilityComponents {
  int num_components = 0;               // components with at least one view
  std::vector<int> view_component;      // per view; -1 for a view with no usable match
  std::vector<int> keypoint_component;  // per query keypoint; -1 when unmatched
};

// Union-find over the views: all views that observe the same query keypoint
// are joined. `require_point`: only observations with a lifted point count.
// Components are numbered by their smallest view index.
CovisibilityComponents FindCovisibilityComponents(const QueryMatchSet& matches, bool require_point);

struct CovisibilityReport {
  int num_components = 0;        // components holding correspondences
  int num_components_tried = 0;  // RANSAC runs
  int best_component = -1;
  size_t best_component_size = 0;  // its correspondences

  Json ToJson() const;
};

// EstimateAbsolutePose per component of `components` (through each
// correspondence's query keypoint), best wins (see the file comment).
// `inlier_mask` (optional) gets one entry per correspondence, 0 outside the
// winning component. Returns false when no component yields a pose; `report`
// then holds the largest component's RANSAC report.
bool EstimatePoseWithCovisibility(const Correspondences2D3D& correspondences,
                                  const CovisibilityComponents& components,
                                  const Camera& camera,
                                  const AbsolutePoseOptions& options,
                                  Rigid3* cam_from_world,
                                  RansacReport* ransac_report,
                                  std::vector<char>* inlier_mask = nullptr,
                                  CovisibilityReport* report = nullptr);

}  // namespace meshloc::loc
