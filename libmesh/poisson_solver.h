// The finite-element system of screened Poisson reconstruction and its
// cascadic solve (internal to poisson.cc and its tests).
//
// Basis (SolverOptions::degree 1). Trilinear "hat" B-splines centred at
// the grid corners of every depth d:
// phi_{d,k}(q) = prod_a max(0, 1 - |q_a 2^d - k_a|). They are
// interpolating and refinable (a depth-d hat is exactly a sum of depth-(d+1)
// hats with weights prod_a {1/2, 1, 1/2}), which is what makes the
// prolongation of coarse solutions and the restriction of fine constraints
// exact. Depth d contributes the hats of its *interior* corners: those whose
// 8 incident cells are all nodes of the tree, so every hat's support lies
// inside nodes of its own depth. The implicit function is the hierarchical
// sum f = sum_d sum_k x_{d,k} phi_{d,k}; inside a leaf of depth d it is
// trilinear in the values at the leaf's corners, and it vanishes on the
// boundary of the unit cube (no corner there is interior: Dirichlet
// boundary, as PoissonRecon's --dirichlet).
//
// Basis (degree 2). Quadratic B-splines centred on the nodes (cells) of
// every depth d: B_{d,n}(q) = prod_a b(q_a 2^d - n_a - 1/2), with b the
// centred quadratic B-spline (support [-3/2, 3/2]: the 3 x 3 x 3 cells
// around the node). They are refinable with the per-axis mask
// (1, 3, 3, 1) / 4 onto the depth-(d+1) functions 2 n - 1 .. 2 n + 2, so
// coarse solutions prolong and fine constraints restrict exactly, as for
// degree 1. Every node of depth d off the grid's boundary carries a
// function (Dirichlet: a boundary node's support would leave the cube), as
// in PoissonRecon; its support may reach 1 cell past the nodes of its
// depth, into coarser leaves, so inside a leaf of depth d f is given by the
// 27 depth-d coefficients around it plus the depth-(d+1) functions of its
// finer neighbours (the tree is graded: nothing finer reaches it). An
// earlier version kept only the nodes whose 26 neighbours are nodes: one
// function across the refined band instead of three, too few to follow the
// indicator's step (the solution rang around the surface). The coarser
// expansion is also needed at the depth-d cells next to the band that are
// not nodes (the children of the depth-(d-1) leaves next to an internal
// node: *ghosts*, numbered after the nodes), both for the coupling of the
// cascadic solve and for the constraints restricted from the functions
// beyond the band. Solution::values[d] holds, per node and ghost, the
// coefficient of the depth-d expansion of the total function of all depths
// <= d. Stiffness, mass and divergence are separable products of 1D
// integrals (5-entry tables), applied matrix-free per sibling group
// through a table of the 27 depth-(d-1) nodes around the group's parent
// (the 6 x 6 x 6 depth-d positions within 2 of the group; 27 bytes per
// node, for the depth being solved only).
//
// Energy (Kazhdan & Hoppe, "Screened Poisson Surface Reconstruction", ToG
// 2013, eq. 4):
//   E(f, t) = integral |grad f - V|^2 + alpha * sum_s a_s (f(p_s) - t)^2,
// minimized over f and the level t,
// with V the normal field splatted into the hats of each sample's depth
// (Kazhdan, Bolitho & Hoppe 2006, sec. 4.2), a_s the surface area sample s
// stands for (times samples_per_node, see SolverOptions::samples_per_node)
// and t the level f has at the samples. KH13 writes alpha * (A / N) *
// sum_s: the same sum for evenly spread samples; weighted by each sample's
// own area it is a quadrature of the surface integral of (f - t)^2 for any
// sampling, so sparse regions are not screened more weakly than dense ones
// (with A / N each, on fused.ply f at the sparse samples sat below the
// dense ones' level and the surface bulged 0.5-1.8 m in front of the data:
// mesh->GT near the data at depth 10 0.229 -> 0.184 m, GT->mesh 0.60 ->
// 0.37 m; see docs/POISSON.md). KH13 pull towards 0 with a free additive
// constant (PoissonRecon 8 runs with its default Neumann boundary under
// `colmap poisson_mesher`, whose log shows no --dirichlet); under the Dirichlet
// boundary here (f = 0 on the cube) the constant is fixed, and the level t
// is the free unknown instead: the minimum over t is the weighted mean of f
// at the samples, so the screening term is alpha times the a-weighted
// variance of f there (the iso-value is that mean too). A level fixed
// from the coarser solution (until 2026-12-15 night) pulled f towards a
// value the finer depths do not have at the surface, which moved the
// surface off the samples by an amount that depends on the normal's
// direction to the grid (see docs/POISSON.md). The Galerkin system is solved depth
// by depth from coarse to fine (a cascadic multigrid: one block
// Gauss-Seidel sweep over depths, preconditioned conjugate gradients inside
// each depth), the right-hand side at depth d having the coarser solution's
// stiffness and screening terms subtracted; with t eliminated, the
// screening at a depth acts on f less its weighted mean at that depth's
// sample centroids. As in KH13 sec. 4.3 the
// screening weight at depth d is scaled by 2^d so that its ratio to the
// stiffness (which scales with the cell size) is the same at every depth.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "libmesh/poisson_octree.h"

namespace meshloc::mesh::poisson {

struct Samples {
  std::vector<Vec3d> positions;  // unit cube
  std::vector<Vec3d> normals;    // unit length
  std::vector<double> areas;     // surface area each sample stands for (unit-cube units^2)
  std::vector<int> depths;       // splat depth of each sample
};

struct SolverOptions {
  double point_weight = 1.0;  // alpha; 0 = unscreened Poisson
  // The screening's areas are taken as PoissonRecon estimates them, so that
  // a point_weight means what it means to `colmap poisson_mesher`: there
  // each sample stands for the face area of a node at the depth where nodes
  // hold samples_per_node samples, samples_per_node times the area that
  // Samples::areas holds. With the plain areas the screening was weaker
  // than colmap's at the same point_weight (points->mesh at depth 8,
  // kitten 7.6e-4 vs colmap 7.2e-4, building 0.077 vs 0.073).
  double samples_per_node = 1.5;
  int max_iterations = 40;      // conjugate-gradient iterations per depth (deeper than full_depth)
  int coarse_iterations = 200;  // iterations at depths <= full_depth
  int full_depth = 5;
  double tolerance = 1e-4;  // stop when |r| <= tolerance * |b| at that depth
  int degree = 1;           // B-spline degree, 1 or 2 (see the top of this file)
};

struct LevelReport {
  int depth = 0;
  size_t nodes = 0;
  size_t corners = 0;
  size_t unknowns = 0;
  int iterations = 0;
  double initial_residual = 0.0;  // |b - A x0| with x0 = 0
  double final_residual = 0.0;
};

// Degree 1: values[d][c] is the total implicit function (all depths <= d)
// at corner c of level d, for every corner of the level's nodes. Degree 2:
// values[d][n] is the coefficient of node n of level d in the depth-d
// expansion of the total function of all depths <= d, followed by the
// ghosts' (see ghost_of).
struct Solution {
  int degree = 1;
  std::vector<std::vector<double>> values;
  // Degree 2: f at every sample (Samples order), evaluated in the solve at
  // the sample's leaf, where the neighbour tables are at hand; empty for
  // degree 1.
  std::vector<double> at_samples;
  // Degree 2: ghost_of[d][leaf] numbers the depth-(d-1) leaves next to an
  // internal node, whose 8 children (ghosts: no function of their own) carry
  // the coarser expansion's coefficients at values[d][nodes + 8 ghost +
  // child].
  std::vector<std::vector<int32_t>> ghost_of;
};

Solution SolveScreenedPoisson(const Octree& tree,
                              const Samples& samples,
                              const SolverOptions& options,
                              std::vector<LevelReport>* reports);

// Trilinear weight of corner i (bits x, y, z) of the cell `cell` at `depth`
// at the point p.
double CornerWeight(const Vec3d& p, const std::array<uint32_t, 3>& cell, int depth, int corner);
// The 8 corners' CornerWeight at once, bit for bit the same (the same
// products in the same order), with the per-axis factors computed once:
// called per corner, CornerWeight took 6 % of fused.ply at depth 8 in the
// per-sample density splat. Every per-cell evaluation uses this one;
// CornerWeight stays as the definition it is tested against.
inline void CornerWeights(const Vec3d& p, const std::array<uint32_t, 3>& cell, int depth, double weights[8]) {
  const double n = static_cast<double>(uint64_t{1} << depth);
  double t[3][2];
  for (int a = 0; a < 3; ++a) {
    t[a][1] = std::clamp(p[a] * n - cell[a], 0.0, 1.0);
    t[a][0] = 1.0 - t[a][1];
  }
  for (int i = 0; i < 8; ++i) weights[i] = 1.0 * t[0][i & 1] * t[1][(i >> 1) & 1] * t[2][(i >> 2) & 1];
}

// f(p) for p in the unit cube (either degree).
double EvaluateImplicit(const Octree& tree, const Solution& solution, const Vec3d& p);
// Degree 1: f at the integer point (x, y, z) of the depth `grid_depth` grid.
double EvaluateImplicitGrid(
    const Octree& tree, const Solution& solution, uint32_t x, uint32_t y, uint32_t z, int grid_depth);

// Degree 2: the depth-`depth` coefficient (of the total function's depth-
// `depth` expansion) of the cell (x, y, z) of that depth: a node's or a
// ghost's; 0 outside the grid (and, asserted not to happen for the cells
// next to a node, at a cell that is neither).
double Degree2Coefficient(const Octree& tree, const Solution& solution, int depth, int64_t x, int64_t y, int64_t z);
// Degree 2: f at the point (x, y, z) of the depth-`depth` grid, where
// `depth` is the finest depth having the point as a node corner (so no
// finer function is non-zero there): 1/8 of the 8 incident cells'
// coefficients, summed in a fixed order (the same bits for every caller).
double Degree2CornerValue(const Octree& tree, const Solution& solution, int depth, int64_t x, int64_t y, int64_t z);
// Degree 2: f at the midpoint of the depth-`depth` grid edge from (x, y, z)
// along `axis`, an edge no finer node touches (f on it is one quadratic).
double Degree2EdgeMidValue(
    const Octree& tree, const Solution& solution, int depth, int64_t x, int64_t y, int64_t z, int axis);

}  // namespace meshloc::mesh::poisson
