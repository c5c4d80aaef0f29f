// Watertight, manifold iso-surface extraction for the screened Poisson
// reconstruction (internal to poisson.cc and its tests).
//
// Method. The implicit function is continuous and trilinear inside every
// leaf of the adaptive tree, so it can be sampled exactly at any grid point.
// Extraction runs on the uniform grid of `grid_depth` (the finest depth the
// tree reaches) but only where the surface is: it starts from the grid cells
// holding samples and follows the surface from cell to cell across faces
// whose corners change sign (so memory and time follow the surface area,
// never the volume). Within a cell, marching cubes is done face by face:
// each face contributes oriented segments between the crossing points of
// its edges (an ambiguous face is resolved by the sign of its bilinear
// centre value, computed from the four values in sorted order so that both
// cells sharing the face decide the same), and the segments of the six
// faces chain into closed cycles, each triangulated by a fan (or around an
// added centroid vertex when a fan diagonal would join two points of one
// face, which a neighbouring cell could also join). Crossing points are
// keyed by their global grid edge and every corner value is computed once,
// so neighbouring cells share vertices exactly: every edge of the output
// lies in exactly two triangles and the mesh is closed and oriented
// (outward normals, counter-clockwise). Grid corners on the boundary of the
// unit cube count as outside, so the surface never leaves the cube.
// This over-tessellates regions where the tree is coarser than grid_depth
// (the function there is trilinear on coarse cells, so the extra triangles
// are flat); it is the price of crack-freeness without transition cells.
#pragma once

#include <vector>

#include "libmesh/mesh.h"
#include "libmesh/poisson_solver.h"

namespace meshloc::mesh::poisson {

struct ExtractReport {
  size_t cells_visited = 0;
  size_t corner_evaluations = 0;
};

// Positions in unit-cube coordinates. `seeds` are points near the surface
// (the samples). Deterministic.
void ExtractIsoSurface(const Octree& tree,
                       const Solution& solution,
                       const std::vector<Vec3d>& seeds,
                       int grid_depth,
                       double iso_value,
                       std::vector<Vec3d>* positions,
                       std::vector<Face>* faces,
                       ExtractReport* report);

}  // namespace meshloc::mesh::poisson
