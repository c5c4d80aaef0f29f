// Screened Poisson surface reconstruction (Kazhdan & Hoppe, "Screened
// Poisson Surface Reconstruction", ACM ToG 2013; Kazhdan, Bolitho & Hoppe,
// "Poisson Surface Reconstruction", SGP 2006): a watertight triangle mesh
// from an oriented point cloud, with per-vertex sample density and colors,
// optionally trimmed by density.
//
// Engines: `native` (this library: adaptive octree, quadratic (or
// trilinear) B-spline finite elements, cascadic multigrid, crack-free
// extraction; see
// poisson_octree.h, poisson_solver.h, poisson_extract.h) and `colmap` (the
// packaged `colmap poisson_mesher`, PoissonRecon 8 inside, run as a child
// process with the same depth / trim / point_weight / color).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "libmesh/json_io.h"
#include "libmesh/mesh.h"
#include "libmesh/point_cloud.h"
#include "libmesh/progress.h"
#include "libmesh/surface_trim.h"

namespace meshloc::mesh {

enum class PoissonEngine { kNative, kColmap };
std::string PoissonEngineToString(PoissonEngine engine);  // "native", "colmap"
PoissonEngine PoissonEngineFromString(const std::string& name);

struct PoissonOptions {
  // Maximum octree depth in [1, 16]: the finest cells are 1/2^depth of the
  // bounding cube. Where samples are sparse the tree stops earlier.
  int depth = 8;
  // Depths up to this one are complete grids (coarse solve); in [0, depth].
  int full_depth = 5;
  // Screening weight alpha >= 0 (0 = classic unscreened Poisson); COLMAP's
  // default is 1, PoissonRecon's 4.
  double point_weight = 1.0;
  // A sample is splatted (and the tree refined) at the depth where a cell
  // of the surface around it holds this many samples, from a smooth density
  // estimate (poisson_octree.h, EstimateSplatDepths); >= 1.
  double samples_per_node = 1.5;
  // Bounding cube side / largest bounding-box side; >= 1.
  double scale = 1.1;
  // Colour pull factor (COLMAP's --PoissonMeshing.color): colours splatted
  // at every depth are blended with weight color^depth, so finer depths
  // dominate where they have samples. 0 = no colours. >= 0.
  double color = 32.0;
  // Trim threshold on the density (an octree depth): keep the surface where
  // density >= trim; 0 = no trimming. In [0, 17).
  double trim = 0.0;
  // Islands below this fraction of the trimmed area are removed; [0, 1).
  double island_area_fraction = 0.001;
  // Conjugate-gradient iterations per depth and relative tolerance.
  // max_solver_iterations applies to the depths finer than full_depth; 0
  // = the degree's default: 40 for degree 1, 8 for degree 2 (PoissonRecon's
  // --iters default; the degree-2 CG converges more slowly, but iterations
  // past 8 changed no benchmark row: sphere d8 vertex error 1.786e-4 with 8,
  // 12, 40 or 300 at tolerance 1e-7; kitten, building, fused d8 the same).
  int max_solver_iterations = 0;
  double solver_tolerance = 1e-4;
  // B-spline degree of the native engine's basis: 2 (quadratic, centred on
  // the cells; PoissonRecon's default, as in colmap's PoissonRecon 8) or 1
  // (trilinear, at the grid corners). See poisson_solver.h. Degree 2 is
  // the default since 2026-12-15: on an MVS cloud (the synthetic fused.ply)
  // it is closer to the ground truth and to the points at every depth, and
  // on the noisy sphere at every depth; degree 1 fits the sparse scans
  // (kitten, building) better and is 10-30 % cheaper (docs/POISSON.md).
  int degree = 2;
  // 0 = all cores. The native result is the same for any value.
  int num_threads = 0;
  PoissonEngine engine = PoissonEngine::kNative;
  // `colmap` executable for the colmap engine.
  std::string colmap_path = "colmap";
  // Throws meshloc::Error naming the bad field.
  void Check() const;
};

struct PoissonReport {
  std::string engine;
  int degree = 0;  // the native engine's B-spline degree (0 for colmap)
  size_t input_points = 0;
  size_t skipped_normals = 0;  // zero or non-finite normals, left out
  size_t used_points = 0;
  int requested_depth = 0;
  int reached_depth = 0;  // finest depth any sample's density supports
  int tree_depth = 0;     // depth of the tree (its deepest leaves)
  std::vector<size_t> nodes_per_depth;
  size_t tree_memory_bytes = 0;  // the octree's arrays (keys, children, corners)
  std::vector<size_t> unknowns_per_depth;
  std::vector<int> iterations_per_depth;
  std::vector<double> initial_residual_per_depth;
  std::vector<double> final_residual_per_depth;
  double iso_value = 0.0;
  size_t vertices_before_trim = 0, faces_before_trim = 0;
  size_t vertices = 0, faces = 0;
  SurfaceTrimReport trim;
  // Seconds per phase: "setup", "octree", "solve", "extract", "attributes",
  // "trim", "total" (native) or "colmap" (colmap engine).
  std::vector<std::pair<std::string, double>> seconds;
  // Peak resident memory at the end of each phase (native), bytes.
  std::vector<std::pair<std::string, size_t>> peak_memory_after;
  size_t peak_memory_bytes = 0;  // getrusage(RUSAGE_SELF) max RSS at the end
  Json ToJson() const;
};

// Native engine. `source` names the input in error messages (its path).
// Throws meshloc::Error naming `source` when the cloud is empty, has no
// normals, has no usable normals, or spans no volume. Points with a zero or
// non-finite normal are skipped and counted (report->skipped_normals);
// duplicate points are kept (they weigh as much as their multiplicity).
// The mesh has the vertex scalar "density" (the octree depth the local
// sample density supports: the finest depth d whose interpolated sample
// count at the vertex is >= samples_per_node, plus up to 1 for the excess)
// and colours when the cloud has colours and options.color > 0. Untrimmed
// meshes are closed, oriented (outward, counter-clockwise) and manifold.
Mesh ReconstructPoisson(const PointCloud& cloud,
                        const PoissonOptions& options,
                        PoissonReport* report,
                        const std::string& source = "points");

// colmap engine: runs `colmap poisson_mesher` on the PLY at `input_path`
// (which must have normals) and writes `output_path` atomically. Throws
// meshloc::Error naming the file when colmap fails or cannot be run (with
// the tail of its log).
void RunColmapPoisson(const std::string& input_path,
                      const std::string& output_path,
                      const PoissonOptions& options,
                      PoissonReport* report);

// Peak resident memory of this process so far (getrusage), bytes.
size_t PeakMemoryBytes();

}  // namespace meshloc::mesh
