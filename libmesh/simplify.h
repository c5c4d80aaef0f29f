// Mesh simplification by quadric-error edge collapse.
//
// Garland & Heckbert, "Surface Simplification Using Quadric Error Metrics",
// SIGGRAPH 1997: every vertex carries the sum of the (area-weighted) plane
// quadrics of its faces; the edge whose merged quadric has the smallest
// minimum is collapsed first, to the point minimizing it. The placement is
// regularized towards the edge midpoint so flat and cylindrical regions
// (rank-deficient quadrics) keep well-shaped triangles, in the spirit of
// Lindstrom & Turk's robust solve ("Fast and Memory Efficient Polygonal
// Simplification", IEEE Visualization 1998). Boundary edges add plane
// quadrics perpendicular to their face (Garland & Heckbert, section 6).
//
// A collapse is rejected when it would break manifoldness (link condition),
// turn an adjacent face by more than `max_normal_change_deg`, or leave a
// triangle thinner than `min_triangle_quality` where the thinnest triangle
// around the edge was not thinner still before (so slivers can be removed). Vertex colors and per-vertex scalars are
// interpolated along the collapsed edge at the new position.
//
// Parallelism: the vertices are split into spatial cells (Morton order, a
// fixed number of cells that depends only on the mesh size). Each cell
// simplifies its interior (vertices whose neighbours are all in the cell) in
// parallel, with the cell-border vertices locked; a final serial pass over
// the whole mesh reaches the exact target in global cost order. The result
// therefore does not depend on `num_threads`.
#pragma once

#include <cstdint>
#include <string>

#include "libmesh/json_io.h"
#include "libmesh/mesh.h"
#include "libmesh/progress.h"

namespace meshloc::mesh {

struct SimplifyOptions {
  // Faces to keep; exactly this many are kept when reachable (a closed mesh
  // has an even face count, so an odd target on a closed mesh gives one
  // fewer). 0 = use `ratio`.
  int64_t target_faces = 0;
  // Fraction of the input faces to keep, in (0, 1]; used when target_faces
  // is 0.
  double ratio = 0.0;
  // Stop collapsing edges whose error exceeds this (world units): the
  // area-weighted RMS distance of the new vertex from the planes of the input
  // faces merged into it. 0 = no error stop.
  double max_error = 0.0;
  // Weight of the boundary quadrics relative to the face quadrics (per unit
  // squared edge length); --preserve_boundary raises it so that boundaries
  // stay where they are.
  double boundary_weight = 1.0;
  bool preserve_boundary = false;
  // The boundary weight used with preserve_boundary.
  double preserve_boundary_weight = 1000.0;
  // A collapse may turn no adjacent face normal by more than this, degrees in
  // (0, 180]. 90 only forbids flips; smaller keeps normals smoother.
  double max_normal_change_deg = 75.0;
  // Triangle quality 4*sqrt(3)*area / (sum of squared edge lengths), 1 for
  // equilateral, 0 for degenerate: a collapse that leaves a triangle worse
  // than this is rejected unless the worst triangle around the edge was
  // worse still before it. In [0, 1).
  double min_triangle_quality = 0.02;
  // Threads (0 = all cores); the result does not depend on it.
  int num_threads = 0;

  // Throws meshloc::Error naming the bad field.
  void Check() const;
};

struct SimplifyReport {
  int64_t input_vertices = 0;
  int64_t input_faces = 0;
  int64_t target_faces = 0;
  int64_t output_vertices = 0;
  int64_t output_faces = 0;
  int64_t collapses = 0;
  int64_t rejected_collapses = 0;  // the sum of the four below
  int64_t rejected_link = 0;       // would break manifoldness (link condition, too few faces left)
  int64_t rejected_boundary = 0;   // interior edge between two boundary vertices
  int64_t rejected_normal = 0;     // a face would turn by more than max_normal_change_deg
  int64_t rejected_quality = 0;    // a face would become thinner than min_triangle_quality
  int64_t locked_vertices = 0;     // on a non-manifold edge or of valence > 64: never moved
  // The serial pass stalled above the target and went on without the
  // min_triangle_quality rule.
  bool relaxed_quality_rule = false;
  bool stopped_by_error = false;   // some collapses were skipped for max_error
  int num_cells = 0;               // spatial cells of the parallel phase
  int64_t parallel_collapses = 0;  // collapses made in the parallel phase
  bool dropped_wedge_uvs = false;  // texture coordinates cannot survive collapses
  double seconds = 0.0;            // wall time of SimplifyMesh
  double parallel_seconds = 0.0;
  double serial_seconds = 0.0;

  Json ToJson() const;
  std::string ToString() const;
};

// The face target that `options` asks for on a mesh of `input_faces` faces;
// throws meshloc::Error when it is not in [1, input_faces].
int64_t ResolveTargetFaces(int64_t input_faces, const SimplifyOptions& options);

// Simplifies `input` (validated first; `source` names it in errors) to the
// target face count. Positions, faces, vertex colors and vertex scalars are
// kept; vertex normals are recomputed (area-weighted) when the input has any;
// face scalars follow their surviving faces; wedge UVs and textures are
// dropped (reported). Vertices and faces keep their input order. `progress`
// (optional) gets (faces removed, faces to remove).
Mesh SimplifyMesh(const Mesh& input,
                  const SimplifyOptions& options,
                  SimplifyReport* report = nullptr,
                  const std::string& source = "",
                  const ProgressCallback& progress = nullptr);

}  // namespace meshloc::mesh
