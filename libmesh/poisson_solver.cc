#include "libmesh/poisson_solver.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cassert>
#include <cmath>

namespace meshloc::mesh::poisson {
namespace {

// Dot products and norms sum fixed blocks in parallel and the block sums in
// order, so the result does not depend on the thread count.
constexpr size_t kBlock = 8192;

template <typename F>
double DeterministicSum(size_t n, const F& term) {
  const size_t num_blocks = (n + kBlock - 1) / kBlock;
  std::vector<double> partial(num_blocks, 0.0);
  tbb::parallel_for(size_t{0}, num_blocks, [&](size_t b) {
    double s = 0.0;
    const size_t end = std::min(n, (b + 1) * kBlock);
    for (size_t i = b * kBlock; i < end; ++i) s += term(i);
    partial[b] = s;
  });
  double total = 0.0;
  for (double s : partial) total += s;
  return total;
}

// 1D integrals of hats of unit spacing at offset o in {-1, 0, 1}:
// mass  integral phi_0 phi_o, stiffness integral phi_0' phi_o'.
double Mass1(int o) {
  return o == 0 ? 2.0 / 3.0 : 1.0 / 6.0;
}
double Stiff1(int o) {
  return o == 0 ? 2.0 : -1.0;
}

int StencilIndex(int ox, int oy, int oz) {
  return (ox + 1) + 3 * (oy + 1) + 9 * (oz + 1);
}

struct Stencils {
  double stiffness[27];
};

// Integrals over R^3 of the depth-d hats (cell size h): stiffness scales
// with h.
Stencils MakeStencils(int depth) {
  Stencils s;
  const double h = std::ldexp(1.0, -depth);
  for (int oz = -1; oz <= 1; ++oz) {
    for (int oy = -1; oy <= 1; ++oy) {
      for (int ox = -1; ox <= 1; ++ox) {
        const int i = StencilIndex(ox, oy, oz);
        s.stiffness[i] = h * (Stiff1(ox) * Mass1(oy) * Mass1(oz) + Mass1(ox) * Stiff1(oy) * Mass1(oz) +
                              Mass1(ox) * Mass1(oy) * Stiff1(oz));
      }
    }
  }
  return s;
}

// The 8 x 8 stiffness matrix of one cell of size h (local corners
// a = ax + 2 ay + 4 az): h sum_axis s(a, b) prod_other m(a, b), with the unit
// 1D integrals s = +-1 and m = 1/3 (same end), 1/6 (other end). Summed over
// the 8 cells around a corner it is the 27-point stencil of MakeStencils;
// the matrix-vector product works cell by cell so that no neighbour table
// (27 indices per unknown) has to be stored.
std::array<std::array<double, 8>, 8> ElementStiffness(int depth) {
  const double h = std::ldexp(1.0, -depth);
  std::array<std::array<double, 8>, 8> k{};
  for (int a = 0; a < 8; ++a) {
    for (int b = 0; b < 8; ++b) {
      double sum = 0.0;
      for (int axis = 0; axis < 3; ++axis) {
        double term = 1.0;
        for (int o = 0; o < 3; ++o) {
          const bool same = ((a >> o) & 1) == ((b >> o) & 1);
          term *= o == axis ? (same ? 1.0 : -1.0) : (same ? 1.0 / 3.0 : 1.0 / 6.0);
        }
        sum += term;
      }
      k[a][b] = h * sum;
    }
  }
  return k;
}

// The divergence matrix of one cell of size h: E[a][b] = integral over the
// cell of grad phi_a * phi_b, per axis h^2 d(a, b) prod_other m(a, b), with
// the unit 1D integrals d = +-1/2 (phi_a' = +-1 times integral phi_b = 1/2)
// and m as in ElementStiffness. Summed over the cells around a corner it is
// the divergence stencil <grad phi_k, phi_j> wherever all cells around the
// corner are nodes; the tree dilates every sample's cell by one cell, so
// this holds for the splat's inner corners, and only at the rim of the
// sampled region can a cell around an outer corner be missing (its part of
// the integral is then dropped, see SolveScreenedPoisson).
std::array<std::array<Vec3d, 8>, 8> ElementDivergence(int depth) {
  const double h = std::ldexp(1.0, -depth);
  std::array<std::array<Vec3d, 8>, 8> e{};
  for (int a = 0; a < 8; ++a) {
    for (int b = 0; b < 8; ++b) {
      for (int axis = 0; axis < 3; ++axis) {
        double term = 1.0;
        for (int o = 0; o < 3; ++o) {
          const bool same = ((a >> o) & 1) == ((b >> o) & 1);
          term *= o == axis ? (((a >> o) & 1) ? 0.5 : -0.5) : (same ? 1.0 / 3.0 : 1.0 / 6.0);
        }
        e[a][b][axis] = h * h * term;
      }
    }
  }
  return e;
}

// Calls f(n) for every node of `level`, one cell parity (colour, the low
// three Morton bits) after the other, the nodes of a colour in parallel:
// cells of one colour share no corner, so f may add into per-corner arrays
// without races, and every corner receives its contributions in the same
// order for any thread count.
template <typename F>
void ForEachNodeByColor(const OctreeLevel& level, const F& f) {
  const size_t n = level.keys.size();
  for (uint64_t color = 0; color < 8; ++color) {
    tbb::parallel_for(size_t{0}, n, [&](size_t i) {
      if ((level.keys[i] & 7) == color) f(i);
    });
  }
}

std::array<uint32_t, 3> NodeCell(const OctreeLevel& level, int32_t node) {
  std::array<uint32_t, 3> c;
  MortonDecode(level.keys[node], &c[0], &c[1], &c[2]);
  return c;
}

// Values at the corners of level d of a function given at the corners of
// level d-1: linear interpolation along the coarse edges, faces and cells
// that contain each fine corner (exact for the refinable hats).
std::vector<double> Prolong(const OctreeLevel& coarse,
                            const std::vector<double>& coarse_values,
                            const OctreeLevel& fine) {
  std::vector<double> out(fine.corner_keys.size(), 0.0);
  tbb::parallel_for(size_t{0}, out.size(), [&](size_t k) {
    uint32_t c[3];
    MortonDecode(fine.corner_keys[k], &c[0], &c[1], &c[2]);
    uint32_t lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      lo[a] = c[a] >> 1;
      hi[a] = (c[a] + 1) >> 1;
    }
    double sum = 0.0, weight = 0.0;
    for (int m = 0; m < 8; ++m) {
      const uint32_t x = (m & 1) ? hi[0] : lo[0], y = (m & 2) ? hi[1] : lo[1], z = (m & 4) ? hi[2] : lo[2];
      // Skip duplicate combinations on even axes.
      if (((m & 1) && hi[0] == lo[0]) || ((m & 2) && hi[1] == lo[1]) || ((m & 4) && hi[2] == lo[2])) continue;
      const int32_t j = coarse.FindCorner(MortonEncode(x, y, z));
      assert(j >= 0);
      if (j < 0) continue;
      sum += coarse_values[j];
      weight += 1.0;
    }
    out[k] = weight > 0.0 ? sum / weight : 0.0;
  });
  return out;
}

}  // namespace

double CornerWeight(const Vec3d& p, const std::array<uint32_t, 3>& cell, int depth, int corner) {
  // 2^depth exactly, as ldexp gives it, without the library call (this runs
  // 8 times per depth per vertex and sample).
  const double n = static_cast<double>(uint64_t{1} << depth);
  double w = 1.0;
  for (int a = 0; a < 3; ++a) {
    const double t = std::clamp(p[a] * n - cell[a], 0.0, 1.0);
    w *= ((corner >> a) & 1) ? t : 1.0 - t;
  }
  return w;
}

double EvaluateImplicitGrid(
    const Octree& tree, const Solution& solution, uint32_t x, uint32_t y, uint32_t z, int grid_depth) {
  std::array<int32_t, kMaxDepth + 1> path;
  const int d = tree.DescendGrid(x, y, z, grid_depth, &path);
  const auto& level = tree.levels[d];
  const int32_t n = path[d];
  const auto cell = NodeCell(level, n);
  const double scale = std::ldexp(1.0, d - grid_depth);
  const double t[3] = {std::clamp(x * scale - cell[0], 0.0, 1.0),
                       std::clamp(y * scale - cell[1], 0.0, 1.0),
                       std::clamp(z * scale - cell[2], 0.0, 1.0)};
  double f = 0.0;
  for (int i = 0; i < 8; ++i) {
    const double w = ((i & 1) ? t[0] : 1 - t[0]) * ((i & 2) ? t[1] : 1 - t[1]) * ((i & 4) ? t[2] : 1 - t[2]);
    f += w * solution.values[d][level.NodeCorner(n, i)];
  }
  return f;
}

double EvaluateImplicit(const Octree& tree, const Solution& solution, const Vec3d& p) {
  std::array<int32_t, kMaxDepth + 1> path;
  const int d = tree.Descend(p, &path);
  const auto& level = tree.levels[d];
  const int32_t n = path[d];
  const auto cell = NodeCell(level, n);
  double f = 0.0;
  for (int i = 0; i < 8; ++i) f += CornerWeight(p, cell, d, i) * solution.values[d][level.NodeCorner(n, i)];
  return f;
}

Solution SolveScreenedPoisson(const Octree& tree,
                              const Samples& samples,
                              const SolverOptions& options,
                              std::vector<LevelReport>* reports) {
  const int max_depth = tree.max_depth;
  const size_t num_samples = samples.positions.size();
  reports->clear();
  double total_area = 0.0;
  for (size_t s = 0; s < num_samples; ++s) total_area += samples.areas[s];

  // Divergence constraints <grad phi_{d,k}, V>, from fine to coarse. At
  // each depth the normal field V of the samples splatted there is
  // integrated cell by cell, and the finer depth's constraints are added by
  // restriction (a coarse hat is the sum of the fine hats around it with
  // weights prod {1/2, 1, 1/2}). Each sample's area-weighted normal is
  // splatted into the hats of its depth with the quadratic B-spline centred
  // at the sample (weights on the 3 x 3 x 3 corners around its nearest
  // corner, summing to 1, normalized so that every splat integrates to the
  // sample's area: a hat integrates to h^3), as PoissonRecon splats
  // (Kazhdan, Bolitho & Hoppe 2006, sec. 4.2). The trilinear splat (8
  // corners) left the field as noisy as the samples: on the noisy 300 k
  // sphere at depth 8 the vertex error was 2.26e-4 with it, 2.04e-4 with
  // this one. All 27 corners are corners of nodes (the tree dilates every
  // sample's cell by one cell); the outermost cells around them need not
  // be nodes, and the field's integral over a missing cell is dropped,
  // which happens only at the rim of the sampled region. The field lives
  // only while its depth is processed. The splat is serial in sample order:
  // a fixed summation order keeps the result independent of threads.
  std::vector<std::vector<double>> constraints(max_depth + 1);
  for (int d = max_depth; d >= 0; --d) {
    const auto& level = tree.levels[d];
    std::vector<Vec3d> field(level.corner_keys.size(), Vec3d::Zero());
    const double inv_volume = std::ldexp(1.0, 3 * d);
    const double resolution = static_cast<double>(uint64_t{1} << d);
    for (size_t s = 0; s < num_samples; ++s) {
      if (samples.depths[s] != d) continue;
      int64_t nearest[3];
      double w[3][3];
      for (int a = 0; a < 3; ++a) {
        const double q = samples.positions[s][a] * resolution;
        nearest[a] = std::llround(q);
        const double t = q - static_cast<double>(nearest[a]);  // in [-1/2, 1/2]
        w[a][0] = 0.5 * (0.5 - t) * (0.5 - t);
        w[a][1] = 0.75 - t * t;
        w[a][2] = 0.5 * (0.5 + t) * (0.5 + t);
      }
      const Vec3d splat = (samples.areas[s] * inv_volume) * samples.normals[s];
      for (int oz = 0; oz < 3; ++oz) {
        for (int oy = 0; oy < 3; ++oy) {
          for (int ox = 0; ox < 3; ++ox) {
            const int32_t j = level.FindCorner(MortonEncode(static_cast<uint32_t>(nearest[0] + ox - 1),
                                                            static_cast<uint32_t>(nearest[1] + oy - 1),
                                                            static_cast<uint32_t>(nearest[2] + oz - 1)));
            assert(j >= 0);
            if (j < 0) continue;
            field[j] += (w[0][ox] * w[1][oy] * w[2][oz]) * splat;
          }
        }
      }
    }
    auto& c = constraints[d];
    c.assign(level.corner_keys.size(), 0.0);
    const auto divergence = ElementDivergence(d);
    ForEachNodeByColor(level, [&](size_t n) {
      const auto corners = level.NodeCorners(n);
      for (int a = 0; a < 8; ++a) {
        double sum = 0.0;
        for (int b = 0; b < 8; ++b) sum += divergence[a][b].dot(field[corners[b]]);
        c[corners[a]] += sum;
      }
    });
    std::vector<Vec3d>().swap(field);
    if (d == max_depth) continue;
    const auto& fine = tree.levels[d + 1];
    tbb::parallel_for(size_t{0}, c.size(), [&](size_t k) {
      uint32_t x, y, z;
      MortonDecode(level.corner_keys[k], &x, &y, &z);
      double sum = 0.0;
      for (int oz = -1; oz <= 1; ++oz) {
        for (int oy = -1; oy <= 1; ++oy) {
          for (int ox = -1; ox <= 1; ++ox) {
            const int64_t fx = 2 * int64_t{x} + ox, fy = 2 * int64_t{y} + oy, fz = 2 * int64_t{z} + oz;
            if (fx < 0 || fy < 0 || fz < 0) continue;
            const int32_t j = fine.FindCorner(
                MortonEncode(static_cast<uint32_t>(fx), static_cast<uint32_t>(fy), static_cast<uint32_t>(fz)));
            if (j < 0) continue;
            const double w = (ox == 0 ? 1.0 : 0.5) * (oy == 0 ? 1.0 : 0.5) * (oz == 0 ? 1.0 : 0.5);
            sum += w * constraints[d + 1][j];
          }
        }
      }
      c[k] += sum;
    });
  }

  // The node of every sample at the current depth (-1 once its leaf is
  // shallower), advanced one depth per level of the solve.
  std::vector<int32_t> sample_node(num_samples, 0);

  Solution solution;
  solution.values.resize(max_depth + 1);
  for (int d = 0; d <= max_depth; ++d) {
    const auto& level = tree.levels[d];
    const size_t num_corners = level.corner_keys.size();
    const size_t num_nodes = level.keys.size();
    const Stencils stencils = MakeStencils(d);
    LevelReport report;
    report.depth = d;
    report.nodes = num_nodes;
    report.corners = num_corners;
    if (d > 0) {
      const auto& parent = tree.levels[d - 1];
      tbb::parallel_for(size_t{0}, num_samples, [&](size_t s) {
        const int32_t p = sample_node[s];
        const int32_t child = p < 0 ? -1 : parent.first_child[p];
        if (child < 0) {
          sample_node[s] = -1;
          return;
        }
        const auto cell = CellOf(samples.positions[s], d);
        sample_node[s] = child + static_cast<int32_t>((cell[0] & 1u) | ((cell[1] & 1u) << 1) | ((cell[2] & 1u) << 2));
      });
    }

    std::vector<double> coarse =
        d == 0 ? std::vector<double>(num_corners, 0.0) : Prolong(tree.levels[d - 1], solution.values[d - 1], level);

    // Unknowns: the interior corners (all 8 incident cells are nodes), in
    // corner order, and their incident nodes (incident[a][b]: the node at
    // corner - 1 + b, b = bx + 2 by + 4 bz), built for this depth only.
    std::vector<int32_t> active, active_index(num_corners, -1);
    {
      std::vector<uint8_t> incident_count(num_corners, 0);
      for (size_t n = 0; n < num_nodes; ++n) {
        for (int i = 0; i < 8; ++i) ++incident_count[level.NodeCorner(n, i)];
      }
      for (size_t k = 0; k < num_corners; ++k) {
        if (incident_count[k] == 8) {
          active_index[k] = static_cast<int32_t>(active.size());
          active.push_back(static_cast<int32_t>(k));
        }
      }
    }
    const size_t na = active.size();
    report.unknowns = na;
    std::vector<std::array<int32_t, 8>> incident(na);
    tbb::parallel_for(size_t{0}, num_nodes, [&](size_t n) {
      for (int i = 0; i < 8; ++i) {
        const int32_t a = active_index[level.NodeCorner(n, i)];
        if (a >= 0) incident[a][7 - i] = static_cast<int32_t>(n);
      }
    });
    std::vector<int32_t>().swap(active_index);
    const auto element = ElementStiffness(d);
    // (K x)_k, summed over the 8 cells around the interior corner k.
    auto stiffness_term = [&](size_t a, const std::vector<double>& x) {
      double y = 0.0;
      for (int b = 0; b < 8; ++b) {
        const auto corners = level.NodeCorners(incident[a][b]);
        const auto& row = element[7 - b];
        for (int i = 0; i < 8; ++i) y += row[i] * x[corners[i]];
      }
      return y;
    };

    // Screening samples aggregated per node (weighted centroids, as
    // PoissonRecon does): weight alpha * 2^d * (A' / N) * count, with A' =
    // samples_per_node * A (see SolverOptions::samples_per_node), at the
    // centroid of the samples in the node (summed in sample order). Only
    // the nodes holding samples are stored.
    std::vector<int32_t> screened;
    std::vector<double> screen_weight;
    std::vector<std::array<double, 8>> screen_phi;
    std::vector<int32_t> screened_index(num_nodes, -1);
    if (options.point_weight > 0.0) {
      std::vector<uint64_t> by_node;
      by_node.reserve(num_samples);
      for (size_t s = 0; s < num_samples; ++s) {
        if (sample_node[s] >= 0)
          by_node.push_back((static_cast<uint64_t>(static_cast<uint32_t>(sample_node[s])) << 32) | s);
      }
      // Samples come in Morton order, so their nodes mostly already are.
      if (!std::is_sorted(by_node.begin(), by_node.end())) std::sort(by_node.begin(), by_node.end());
      const double scale = options.point_weight * options.samples_per_node * std::ldexp(1.0, d) * total_area /
                           std::max<size_t>(num_samples, 1);
      for (size_t begin = 0; begin < by_node.size();) {
        const int32_t n = static_cast<int32_t>(by_node[begin] >> 32);
        size_t end = begin;
        Vec3d sum = Vec3d::Zero();
        double count = 0.0;
        for (; end < by_node.size() && static_cast<int32_t>(by_node[end] >> 32) == n; ++end) {
          sum += samples.positions[by_node[end] & 0xffffffffu];
          count += 1.0;
        }
        screened_index[n] = static_cast<int32_t>(screened.size());
        screened.push_back(n);
        screen_weight.push_back(count * scale);
        const Vec3d centroid = sum / count;
        const auto cell = NodeCell(level, n);
        std::array<double, 8> phi;
        for (int i = 0; i < 8; ++i) phi[i] = CornerWeight(centroid, cell, d, i);
        screen_phi.push_back(phi);
        begin = end;
      }
    }
    // value_at_nodes[m] = sum_i x[corner i] phi_i(centroid m).
    auto node_values = [&](const std::vector<double>& x, std::vector<double>* out) {
      out->resize(screened.size());
      tbb::parallel_for(size_t{0}, screened.size(), [&](size_t m) {
        double v = 0.0;
        for (int i = 0; i < 8; ++i) v += x[level.NodeCorner(screened[m], i)] * screen_phi[m][i];
        (*out)[m] = v;
      });
    };
    // sum over the screened nodes incident to active corner a of
    // W phi_k(P) * values[m].
    auto screen_term = [&](size_t a, const std::vector<double>& values) {
      double sum = 0.0;
      for (int b = 0; b < 8; ++b) {
        const int32_t m = screened_index[incident[a][b]];
        if (m < 0) continue;
        sum += screen_weight[m] * screen_phi[m][7 - b] * values[m];
      }
      return sum;
    };

    // r = b - A coarse, the right-hand side of the correction. The
    // screening pulls f at the samples towards a common value t, not towards
    // 0: with the Dirichlet boundary (f = 0 on the cube) the additive
    // constant that KH13's free boundary leaves open is fixed, and 0 is the
    // value far outside, so pulling the samples there would flatten the
    // jump across the surface and shift the surface off the samples. t is
    // the screening-weighted mean of the coarser solution at this depth's
    // sample centroids (the iso-value as estimated so far, summed in node
    // order): the screening then evens f out over the samples without
    // moving its level, which suits closed objects (level near -1/2, as
    // PoissonRecon's Dirichlet mode targets 1/2 of its 0/1 indicator) and
    // open scenes (whose level is far from -1/2) alike.
    std::vector<double> coarse_at_nodes;
    node_values(coarse, &coarse_at_nodes);
    double weight_sum = 0.0, weighted_value = 0.0;
    for (size_t m = 0; m < coarse_at_nodes.size(); ++m) {
      weight_sum += screen_weight[m];
      weighted_value += screen_weight[m] * coarse_at_nodes[m];
    }
    const double target = weight_sum > 0.0 ? weighted_value / weight_sum : 0.0;
    for (double& v : coarse_at_nodes) v -= target;
    std::vector<double> r(na), diagonal(na);
    tbb::parallel_for(size_t{0}, na, [&](size_t a) {
      double b = constraints[d][active[a]];
      b -= stiffness_term(a, coarse);
      b -= screen_term(a, coarse_at_nodes);
      r[a] = b;
      double diag = stencils.stiffness[13];
      for (int bb = 0; bb < 8; ++bb) {
        const int32_t m = screened_index[incident[a][bb]];
        if (m >= 0) diag += screen_weight[m] * screen_phi[m][7 - bb] * screen_phi[m][7 - bb];
      }
      diagonal[a] = diag;
    });
    std::vector<double>().swap(constraints[d]);
    std::vector<double>().swap(coarse_at_nodes);

    // Jacobi-preconditioned conjugate gradients on (K + S) x = r. The
    // search direction feeds the matrix-vector product, so it lives on all
    // corners (zero on the non-interior ones); the rest on the unknowns.
    std::vector<double> x(na, 0.0), p(num_corners, 0.0);
    std::vector<double> z(na), ap(na), p_at_nodes;
    auto multiply = [&](const std::vector<double>& in, std::vector<double>* out) {
      node_values(in, &p_at_nodes);
      tbb::parallel_for(
          size_t{0}, na, [&](size_t a) { (*out)[a] = stiffness_term(a, in) + screen_term(a, p_at_nodes); });
    };
    const double b_norm = std::sqrt(DeterministicSum(na, [&](size_t a) { return r[a] * r[a]; }));
    report.initial_residual = b_norm;
    report.final_residual = b_norm;
    const int max_iterations = d <= options.full_depth ? options.coarse_iterations : options.max_iterations;
    if (na > 0 && b_norm > 0.0) {
      tbb::parallel_for(size_t{0}, na, [&](size_t a) {
        z[a] = r[a] / diagonal[a];
        p[active[a]] = z[a];
      });
      double rz = DeterministicSum(na, [&](size_t a) { return r[a] * z[a]; });
      int it = 0;
      double r_norm = b_norm;
      while (it < max_iterations && r_norm > options.tolerance * b_norm) {
        multiply(p, &ap);
        const double pap = DeterministicSum(na, [&](size_t a) { return p[active[a]] * ap[a]; });
        if (!(pap > 0.0)) break;
        const double alpha = rz / pap;
        tbb::parallel_for(size_t{0}, na, [&](size_t a) {
          x[a] += alpha * p[active[a]];
          r[a] -= alpha * ap[a];
          z[a] = r[a] / diagonal[a];
        });
        const double rz_next = DeterministicSum(na, [&](size_t a) { return r[a] * z[a]; });
        const double beta = rz_next / rz;
        rz = rz_next;
        tbb::parallel_for(size_t{0}, na, [&](size_t a) { p[active[a]] = z[a] + beta * p[active[a]]; });
        r_norm = std::sqrt(DeterministicSum(na, [&](size_t a) { return r[a] * r[a]; }));
        ++it;
      }
      report.iterations = it;
      report.final_residual = r_norm;
    }
    for (size_t a = 0; a < na; ++a) coarse[active[a]] += x[a];
    solution.values[d] = std::move(coarse);
    reports->push_back(report);
  }
  return solution;
}

}  // namespace meshloc::mesh::poisson
