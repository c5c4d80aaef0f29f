// Watertight, manifold iso-surface extraction for the screened Poisson
// reconstruction (internal to poisson.cc and its tests).
//
// Method (after Kazhdan, Klein, Dalal & Hoppe, "Unconstrained isosurface
// extraction on arbitrary octrees", SGP 2007). The implicit function is
// continuous and trilinear inside every leaf of the adaptive tree, so the
// surface is extracted leaf by leaf at each leaf's own depth, only where
// the surface is: from the leaves holding samples it follows sign changes
// across leaf faces (memory and time follow the surface, never the volume).
// Each leaf's boundary is cut into *finest faces*: a face of the leaf where
// the leaf across is no finer, else the faces of the finer leaves across
// it; their sides are cut into *finest edges* (split wherever any cell
// around the edge is subdivided). Every vertex of this subdivision is a
// corner of some node, and its value is read at the finest depth whose
// nodes have it as a corner, where it is the stored solution exactly (degree
// 2: 1/8 of the 8 incident cells' coefficients there, summed in a fixed
// order; no finer function reaches such a point): both leaves sharing a
// finest face see the same corners, values and signs. Degree 2 places the
// vertex on a finest edge at the crossing of the quadratic through the
// end values and the midpoint value (f along such an edge is one quadratic
// except near a finer neighbour's functions), once per edge.
// Each finest face contributes oriented segments between the crossings of
// its finest edges (several crossings are paired by the sign of the face's
// bilinear centre value, computed in sorted order, so both sides pair
// alike); a leaf's segments chain into closed cycles, each triangulated by
// a fan (or around an added centroid vertex when a fan diagonal would join
// two crossings on one face of the leaf). Crossings are keyed by their
// finest edge and every corner value is computed once, so neighbouring
// leaves share vertices exactly: every output edge lies in exactly two
// triangles, once in each direction, and the mesh is closed and oriented
// (outward normals, counter-clockwise), whatever the depths of the leaves
// on either side. Grid corners on the boundary of the unit cube count as
// outside, so the surface never leaves the cube. Coarse leaves give few
// triangles (no over-tessellation of flat regions). Memory: the edge
// crossings' table, the output, a bounded cache of corner values (a value
// evicted from it is read again, bit for bit the same) and one bit per node
// for the visited leaves.
#pragma once

#include <vector>

#include "libmesh/mesh.h"
#include "libmesh/poisson_solver.h"

namespace meshloc::mesh::poisson {

struct ExtractReport {
  size_t cells_visited = 0;
  // Corner values read from the solution (the first use of a corner, and
  // again after its cache entry was evicted by a colliding corner).
  size_t corner_evaluations = 0;
};

// Positions in unit-cube coordinates. `seeds` are points near the surface
// (the samples). Deterministic.
void ExtractIsoSurface(const Octree& tree,
                       const Solution& solution,
                       const std::vector<Vec3d>& seeds,
                       double iso_value,
                       std::vector<Vec3d>* positions,
                       std::vector<Face>* faces,
                       ExtractReport* report);

}  // namespace meshloc::mesh::poisson
