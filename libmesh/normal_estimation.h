// Normals for point clouds that have none (e.g. a laser scan or an
// unoriented .xyz), so that screened Poisson reconstruction can run on them:
// CGAL's point-set processing, in two steps.
//  1. Direction: per point, over its k nearest neighbours, either a jet fit
//     (a degree-2 polynomial height field, Cazals & Pouget, "Estimating
//     differential quantities using polynomial fitting of osculating jets",
//     SGP 2003; CGAL::jet_estimate_normals) or PCA (the smallest-eigenvalue
//     eigenvector of the neighbourhood covariance;
//     CGAL::pca_estimate_normals). Both run in parallel with TBB.
//  2. Orientation: propagated from a seed through a minimum spanning tree of
//     the k-nearest-neighbour (Riemannian) graph, weighted by
//     1 - |n_i . n_j| (Hoppe et al., "Surface reconstruction from
//     unorganized points", SIGGRAPH 1992; CGAL::mst_orient_normals). The
//     seed is the highest point (largest z), whose normal is made to point
//     up (+z): for a closed object or a scene seen from above that is
//     outward. Points that the tree does not reach from the seed (other
//     connected components of the graph) have no reliable orientation and
//     are dropped and counted.
#pragma once

#include <cstddef>
#include <string>

#include "libmesh/json_io.h"
#include "libmesh/point_cloud.h"

namespace meshloc::mesh {

enum class NormalEstimationMethod { kJet, kPca };
std::string NormalEstimationMethodToString(NormalEstimationMethod method);  // "jet", "pca"
NormalEstimationMethod NormalEstimationMethodFromString(const std::string& name);

struct NormalEstimationOptions {
  // Neighbours per point (k) for both the fit and the orientation graph;
  // >= 3 (a plane needs three points). 12-24 suits evenly sampled scans;
  // larger is smoother and more robust to noise.
  int num_neighbors = 18;
  NormalEstimationMethod method = NormalEstimationMethod::kJet;
  // 0 = all cores. The result is the same for any value.
  int num_threads = 0;
  // Throws meshloc::Error naming the bad field.
  void Check() const;
};

struct NormalEstimationReport {
  std::string method;
  int num_neighbors = 0;
  size_t input_points = 0;
  size_t oriented_points = 0;
  size_t dropped_unoriented = 0;  // not reached by the orientation tree
  double seconds_estimate = 0.0;
  double seconds_orient = 0.0;
  Json ToJson() const;
};

// Returns the points of `cloud` that could be oriented, in their input
// order, with unit normals (existing normals are replaced), and their
// colours, scalars and visibility rows. `source` names the input in error
// messages. Throws meshloc::Error naming `source` when the cloud has fewer
// than num_neighbors + 1 points or a non-finite position (naming the
// vertex), and naming `num_neighbors` for a bad k.
PointCloud EstimateNormals(const PointCloud& cloud,
                           const NormalEstimationOptions& options,
                           NormalEstimationReport* report,
                           const std::string& source = "points");

}  // namespace meshloc::mesh
