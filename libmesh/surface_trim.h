// Trimming a reconstructed surface by a per-vertex scalar (PoissonRecon's
// SurfaceTrimmer): the parts where the scalar (the sample density) is below
// a threshold are cut away, triangles that straddle the threshold are split
// along the iso-line of the linearly interpolated scalar, and connected
// pieces whose area is a small fraction of the whole are removed.
#pragma once

#include <cstddef>
#include <string>

#include "libmesh/json_io.h"
#include "libmesh/mesh.h"

namespace meshloc::mesh {

struct SurfaceTrimOptions {
  // Keep the surface where scalar >= threshold (for "density": an octree
  // depth, e.g. COLMAP's default 10 at depth 13).
  double threshold = 0.0;
  // Remove connected pieces (after cutting) whose area is below this
  // fraction of the total area of what was kept; 0 keeps every piece. In
  // [0, 1).
  double island_area_fraction = 0.001;
  std::string scalar = "density";
  // Throws meshloc::Error naming the bad field.
  void Check() const;
};

struct SurfaceTrimReport {
  size_t vertices_before = 0, faces_before = 0;
  size_t vertices_after = 0, faces_after = 0;
  size_t faces_split = 0;
  size_t islands_removed = 0;
  Json ToJson() const;
};

// Cuts `mesh` by its vertex scalar options.scalar. Every vertex attribute
// (normals, colors, scalars) is interpolated linearly at the new vertices;
// wedge UVs and face attributes are dropped (the reconstruction has none).
// Unused vertices are removed. Throws meshloc::Error naming `source` when
// the scalar is absent.
Mesh TrimSurface(const Mesh& mesh,
                 const SurfaceTrimOptions& options,
                 SurfaceTrimReport* report,
                 const std::string& source = "mesh");

}  // namespace meshloc::mesh
