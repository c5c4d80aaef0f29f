#include "libmesh/poisson_solver.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <optional>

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

// Subtracts from values[m] their mean weighted by weights[m] (summed as
// DeterministicSum does). The screening's level t is free (see the energy
// in poisson_solver.h): minimizing over it leaves the weighted variance of
// f at the screened centroids, so the screening term of the depth's system
// applies to f minus its weighted mean there, for the coarser solution on
// the right-hand side and for every search direction alike.
void SubtractWeightedMean(const std::vector<double>& weights, double weight_sum, std::vector<double>* values) {
  if (!(weight_sum > 0.0)) return;
  const double mean =
      DeterministicSum(values->size(), [&](size_t m) { return weights[m] * (*values)[m]; }) / weight_sum;
  tbb::parallel_for(size_t{0}, values->size(), [&](size_t m) { (*values)[m] -= mean; });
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
  // 2^depth exactly, as ldexp gives it, without the library call (the
  // reference definition: the hot loops use CornerWeights, which gives the
  // same bits).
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
  if (solution.degree == 2) {
    // Inside the leaf f is given by the 27 depth-d coefficients around it.
    const double resolution = static_cast<double>(uint64_t{1} << d);
    double w[3][3];
    for (int a = 0; a < 3; ++a) {
      QuadraticWeights(std::clamp(p[a] * resolution - cell[a], 0.0, 1.0), w[a]);
    }
    double f = 0.0;
    for (int i = 0; i < 27; ++i) {
      const int ax = i % 3, ay = (i / 3) % 3, az = i / 9;
      f += w[0][ax] * w[1][ay] * w[2][az] *
           Degree2Coefficient(
               tree, solution, d, int64_t{cell[0]} + ax - 1, int64_t{cell[1]} + ay - 1, int64_t{cell[2]} + az - 1);
    }
    if (d == tree.max_depth) return f;
    // The finer neighbours' depth-(d+1) functions reach into the leaf: their
    // own coefficients are the stored ones minus the prolonged coarser ones.
    const int e = d + 1;
    const auto fine_cell = CellOf(p, e);
    for (int a = 0; a < 3; ++a) {
      QuadraticWeights(std::clamp(p[a] * (2.0 * resolution) - fine_cell[a], 0.0, 1.0), w[a]);
    }
    const int64_t size = int64_t{1} << e;
    for (int i = 0; i < 27; ++i) {
      const int64_t q[3] = {int64_t{fine_cell[0]} + i % 3 - 1,
                            int64_t{fine_cell[1]} + (i / 3) % 3 - 1,
                            int64_t{fine_cell[2]} + i / 9 - 1};
      if (q[0] < 0 || q[1] < 0 || q[2] < 0 || q[0] >= size || q[1] >= size || q[2] >= size) continue;
      const int32_t k = tree.levels[e].FindNode(
          MortonEncode(static_cast<uint32_t>(q[0]), static_cast<uint32_t>(q[1]), static_cast<uint32_t>(q[2])));
      if (k < 0) continue;
      double prolonged = 0.0;
      for (int m = 0; m < 8; ++m) {
        int64_t c[3];
        double weight = 1.0;
        for (int a = 0; a < 3; ++a) {
          const bool side = (m >> a) & 1;
          c[a] = (q[a] >> 1) + (side ? ((q[a] & 1) ? 1 : -1) : 0);
          weight *= side ? 0.25 : 0.75;
        }
        prolonged += weight * Degree2Coefficient(tree, solution, d, c[0], c[1], c[2]);
      }
      f += w[0][i % 3] * w[1][(i / 3) % 3] * w[2][i / 9] * (solution.values[e][k] - prolonged);
    }
    return f;
  }
  double weights[8];
  CornerWeights(p, cell, d, weights);
  double f = 0.0;
  for (int i = 0; i < 8; ++i) f += weights[i] * solution.values[d][level.NodeCorner(n, i)];
  return f;
}

namespace {

Solution SolveDegree1(const Octree& tree,
                      const Samples& samples,
                      const SolverOptions& options,
                      std::vector<LevelReport>* reports) {
  const int max_depth = tree.max_depth;
  const size_t num_samples = samples.positions.size();
  reports->clear();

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
        // The B-splines centred on the corners nearest - 1 .. nearest + 1, at
        // q - nearest in [-1/2, 1/2].
        QuadraticWeights(q - static_cast<double>(nearest[a]) + 0.5, w[a]);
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
    // PoissonRecon does): weight alpha * 2^d * samples_per_node * the sum
    // of the samples' areas (see the energy in poisson_solver.h), at the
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
      const double scale = options.point_weight * options.samples_per_node * std::ldexp(1.0, d);
      for (size_t begin = 0; begin < by_node.size();) {
        const int32_t n = static_cast<int32_t>(by_node[begin] >> 32);
        size_t end = begin;
        Vec3d sum = Vec3d::Zero();
        double count = 0.0, area = 0.0;
        for (; end < by_node.size() && static_cast<int32_t>(by_node[end] >> 32) == n; ++end) {
          sum += samples.positions[by_node[end] & 0xffffffffu];
          count += 1.0;
          area += samples.areas[by_node[end] & 0xffffffffu];
        }
        screened_index[n] = static_cast<int32_t>(screened.size());
        screened.push_back(n);
        screen_weight.push_back(area * scale);
        const Vec3d centroid = sum / count;
        const auto cell = NodeCell(level, n);
        std::array<double, 8> phi;
        CornerWeights(centroid, cell, d, phi.data());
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
    // screening evens f out over the samples about its own weighted mean
    // there (the free level t of the energy), for the coarser solution here
    // and for the search directions in the product below.
    std::vector<double> coarse_at_nodes;
    node_values(coarse, &coarse_at_nodes);
    const double weight_sum = DeterministicSum(screen_weight.size(), [&](size_t m) { return screen_weight[m]; });
    SubtractWeightedMean(screen_weight, weight_sum, &coarse_at_nodes);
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
      SubtractWeightedMean(screen_weight, weight_sum, &p_at_nodes);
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

// ---- Degree 2: quadratic B-splines centred on the nodes ----

inline void QuadraticDerivatives(double t, double w[3]) {
  w[0] = t - 1.0;
  w[1] = 1.0 - 2.0 * t;
  w[2] = t;
}

// 1D integrals of unit-spacing quadratic B-splines, by 3-point Gauss-Legendre
// quadrature per cell (exact: the products are of degree <= 4).
struct Quadratic1D {
  // Over the whole line, for the offset o = j - i in [-2, 2] (index o + 2):
  // mass integral B_i B_j, stiffness B_i' B_j', divergence B_i' B_j.
  double mass[5], stiffness[5], divergence[5];

  Quadratic1D() {
    double cell_mass[3][3] = {}, cell_stiffness[3][3] = {}, cell_divergence[3][3] = {};
    const double r = std::sqrt(0.6) / 2.0;
    const double nodes[3] = {0.5 - r, 0.5, 0.5 + r}, weights[3] = {5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0};
    for (int q = 0; q < 3; ++q) {
      double w[3], dw[3];
      QuadraticWeights(nodes[q], w);
      QuadraticDerivatives(nodes[q], dw);
      for (int a = 0; a < 3; ++a) {
        for (int b = 0; b < 3; ++b) {
          cell_mass[a][b] += weights[q] * w[a] * w[b];
          cell_stiffness[a][b] += weights[q] * dw[a] * dw[b];
          cell_divergence[a][b] += weights[q] * dw[a] * w[b];
        }
      }
    }
    // Function 0 is local index 1 - c in cell c (c = -1, 0, 1); function o
    // is local o - c + 1 there.
    for (int o = -2; o <= 2; ++o) {
      mass[o + 2] = stiffness[o + 2] = divergence[o + 2] = 0.0;
      for (int c = -1; c <= 1; ++c) {
        const int a = 1 - c, b = o - c + 1;
        if (b < 0 || b > 2) continue;
        mass[o + 2] += cell_mass[a][b];
        stiffness[o + 2] += cell_stiffness[a][b];
        divergence[o + 2] += cell_divergence[a][b];
      }
    }
  }
};

const Quadratic1D& Quadratic() {
  static const Quadratic1D tables;
  return tables;
}

// Prolongation inside a sibling group: the functions 2P - 1 .. 2P + 2 of
// the children's depth (rows) from the functions P - 1 .. P + 1 of the
// parent's (columns), the refinement mask (1, 3, 3, 1) / 4 of each coarse
// function spread over its four fine ones.
constexpr double kGroupProlong[4][3] = {{0.75, 0.25, 0.0}, {0.25, 0.75, 0.0}, {0.0, 0.75, 0.25}, {0.0, 0.25, 0.75}};

// out[x + 4 y + 16 z] = sum kGroupProlong(x, i) (y, j) (z, k) in[i + 3 j + 9 k]: one axis at a time.
void ProlongGroup(const double in[27], double out[64]) {
  double a[4 * 3 * 3], b[4 * 4 * 3];
  for (int k = 0; k < 3; ++k) {
    for (int j = 0; j < 3; ++j) {
      const double* row = in + 3 * j + 9 * k;
      for (int x = 0; x < 4; ++x) {
        a[x + 4 * j + 12 * k] =
            kGroupProlong[x][0] * row[0] + kGroupProlong[x][1] * row[1] + kGroupProlong[x][2] * row[2];
      }
    }
  }
  for (int k = 0; k < 3; ++k) {
    for (int y = 0; y < 4; ++y) {
      for (int x = 0; x < 4; ++x) {
        const double* col = a + x + 12 * k;
        b[x + 4 * y + 16 * k] =
            kGroupProlong[y][0] * col[0] + kGroupProlong[y][1] * col[4] + kGroupProlong[y][2] * col[8];
      }
    }
  }
  for (int z = 0; z < 4; ++z) {
    for (int y = 0; y < 4; ++y) {
      for (int x = 0; x < 4; ++x) {
        const double* col = b + x + 4 * y;
        out[x + 4 * y + 16 * z] =
            kGroupProlong[z][0] * col[0] + kGroupProlong[z][1] * col[16] + kGroupProlong[z][2] * col[32];
      }
    }
  }
}

// The depth-d lattice positions the degree-2 solve works on, per sibling
// group of depth d >= 1 (parent P, internal): the 27 nodes of depth d - 1
// around P (coarse, l = qx + 3 qy + 9 qz for P + q - 1; they all exist
// inside the grid, the tree dilates every internal node's depth) and the
// first *extended index* of each one's 8 children (fine): a node group
// where that coarse node has children, else the ghost group of that leaf,
// -1 outside the grid. Fine index 2P - 2 + w (w in [0, 6)) along an axis is
// child w & 1 of the coarse node at q = w >> 1, so the table reaches every
// position within 2 of the group (the 125 functions that couple with a
// group node's function). Ghosts: the children of the depth-(d-1) leaves
// next to an internal node, numbered after the nodes (extended index
// num_nodes + 8 id + child); they carry the coarser expansion's
// coefficients and the constraints restricted through them, no unknowns.
struct LevelTables {
  std::vector<std::array<int32_t, 27>> coarse, fine;
  std::vector<int32_t> ghost_of;    // per node of depth d - 1: ghost group or -1
  std::vector<int32_t> ghost_leaf;  // per ghost group: its leaf of depth d - 1
  size_t num_nodes = 0;
  size_t Extended() const { return num_nodes + 8 * ghost_leaf.size(); }
};

LevelTables BuildLevelTables(const Octree& tree, int d) {
  LevelTables t;
  const auto& parent = tree.levels[d - 1];
  const auto& level = tree.levels[d];
  t.num_nodes = level.keys.size();
  const size_t num_groups = t.num_nodes / 8;
  t.coarse.resize(num_groups);
  t.fine.resize(num_groups);
  const int64_t n = int64_t{1} << (d - 1);
  tbb::parallel_for(size_t{0}, num_groups, [&](size_t g) {
    uint32_t x, y, z;
    MortonDecode(level.keys[8 * g] >> 3, &x, &y, &z);
    for (int l = 0; l < 27; ++l) {
      const int64_t q[3] = {int64_t{x} + l % 3 - 1, int64_t{y} + (l / 3) % 3 - 1, int64_t{z} + l / 9 - 1};
      int32_t node = -1;
      if (q[0] >= 0 && q[1] >= 0 && q[2] >= 0 && q[0] < n && q[1] < n && q[2] < n) {
        node = parent.FindNode(
            MortonEncode(static_cast<uint32_t>(q[0]), static_cast<uint32_t>(q[1]), static_cast<uint32_t>(q[2])));
        assert(node >= 0);
      }
      t.coarse[g][l] = node;
    }
  });
  // Ghost groups in leaf order (deterministic).
  t.ghost_of.assign(parent.keys.size(), -1);
  for (size_t g = 0; g < num_groups; ++g) {
    for (int l = 0; l < 27; ++l) {
      const int32_t c = t.coarse[g][l];
      if (c >= 0 && parent.first_child[c] < 0) t.ghost_of[c] = 0;
    }
  }
  for (size_t c = 0; c < t.ghost_of.size(); ++c) {
    if (t.ghost_of[c] < 0) continue;
    t.ghost_of[c] = static_cast<int32_t>(t.ghost_leaf.size());
    t.ghost_leaf.push_back(static_cast<int32_t>(c));
  }
  tbb::parallel_for(size_t{0}, num_groups, [&](size_t g) {
    for (int l = 0; l < 27; ++l) {
      const int32_t c = t.coarse[g][l];
      if (c < 0) {
        t.fine[g][l] = -1;
        continue;
      }
      const int32_t child = parent.first_child[c];
      t.fine[g][l] = child >= 0 ? child : static_cast<int32_t>(t.num_nodes + 8 * static_cast<size_t>(t.ghost_of[c]));
    }
  });
  return t;
}

// The extended index at window position (wx, wy, wz) in [0, 6)^3 of a
// group, or -1 (outside the grid).
inline int32_t WindowNode(const std::array<int32_t, 27>& fine, int wx, int wy, int wz) {
  const int32_t first = fine[(wx >> 1) + 3 * (wy >> 1) + 9 * (wz >> 1)];
  return first < 0 ? -1 : first + ((wx & 1) | ((wy & 1) << 1) | ((wz & 1) << 2));
}

// window[wx + 6 wy + 36 wz] = in at the window's positions (0 outside the
// grid and at extended indices >= in_size): 27 blocks of 8 consecutive
// values, one per coarse neighbour.
inline void GatherWindow(const std::array<int32_t, 27>& fine,
                         const std::vector<double>& in,
                         size_t in_size,
                         double window[216]) {
  for (int l = 0; l < 27; ++l) {
    const int32_t first = fine[l];
    const bool valid = first >= 0 && static_cast<size_t>(first) < in_size;
    const double* src = valid ? in.data() + first : nullptr;
    const int base = 2 * (l % 3) + 12 * ((l / 3) % 3) + 72 * (l / 9);
    for (int c = 0; c < 8; ++c) window[base + (c & 1) + 6 * ((c >> 1) & 1) + 36 * (c >> 2)] = valid ? src[c] : 0.0;
  }
}

// Calls f(i, j) for the 27 positions i = ax + 3 ay + 9 az around node n
// (offset a - 1 per axis) with their extended index j (-1 outside).
template <typename F>
inline void ForAround(const LevelTables& t, size_t n, const F& f) {
  const auto& fine = t.fine[n >> 3];
  const int cx = n & 1, cy = (n >> 1) & 1, cz = (n >> 2) & 1;
  for (int i = 0; i < 27; ++i) f(i, WindowNode(fine, 1 + cx + i % 3, 1 + cy + (i / 3) % 3, 1 + cz + i / 9));
}

// Degree-2 solve with ghosts (see LevelTables): every node not on the
// grid's boundary carries a function (Dirichlet: those on it would reach
// outside the cube).
Solution SolveDegree2(const Octree& tree,
                      const Samples& samples,
                      const SolverOptions& options,
                      std::vector<LevelReport>* reports) {
  const int max_depth = tree.max_depth;
  const size_t num_samples = samples.positions.size();
  const Quadratic1D& q1 = Quadratic();
  reports->clear();

  // The 125-entry stencils of one depth's functions over R^3 (offset
  // o + 2, index ox + 5 oy + 25 oz), without the factors of h.
  std::array<double, 125> stiffness_stencil;
  std::array<Vec3d, 125> divergence_stencil;
  for (int i = 0; i < 125; ++i) {
    const int ox = i % 5, oy = (i / 5) % 5, oz = i / 25;
    stiffness_stencil[i] = q1.stiffness[ox] * q1.mass[oy] * q1.mass[oz] + q1.mass[ox] * q1.stiffness[oy] * q1.mass[oz] +
                           q1.mass[ox] * q1.mass[oy] * q1.stiffness[oz];
    divergence_stencil[i] = Vec3d(q1.divergence[ox] * q1.mass[oy] * q1.mass[oz],
                                  q1.mass[ox] * q1.divergence[oy] * q1.mass[oz],
                                  q1.mass[ox] * q1.mass[oy] * q1.divergence[oz]);
  }

  // Divergence constraints <grad B_{d,j}, V> on every extended position,
  // fine to coarse. The normal field of the samples splatted at depth d is
  // V = sum v_m B_{d,m}, v_m = sum_s (area_s / h^3) N_s B_{d,m}(p_s) (the
  // splat integrates to the sample's area; the 27 cells around a sample's
  // cell are nodes, the tree dilates it), serial in sample order. Coarser
  // constraints get the finer ones by restriction (the transpose of the
  // prolongation), also through the ghosts: a function meets the field up
  // to 2 cells beyond it, past the dilated band, and dropping those
  // positions' constraints made the solution ring.
  std::vector<std::vector<double>> constraints(max_depth + 1);
  constraints[0].assign(1, 0.0);
  std::optional<LevelTables> upper;  // tables of depth d - 1 while d is processed
  if (max_depth >= 1) {
    LevelTables cur = BuildLevelTables(tree, max_depth);
    constraints[max_depth].assign(cur.Extended(), 0.0);
    for (int d = max_depth; d >= 1; --d) {
      const auto& level = tree.levels[d];
      const size_t num_nodes = level.keys.size();
      const size_t num_groups = num_nodes / 8;
      if (d >= 2) {
        upper.emplace(BuildLevelTables(tree, d - 1));
        constraints[d - 1].assign(upper->Extended(), 0.0);
      } else {
        upper.reset();
      }
      std::vector<Vec3d> field(num_nodes, Vec3d::Zero());
      const double resolution = static_cast<double>(uint64_t{1} << d);
      const double inv_volume = resolution * resolution * resolution;
      bool any = false;
      for (size_t s = 0; s < num_samples; ++s) {
        if (samples.depths[s] != d) continue;
        const auto cell = CellOf(samples.positions[s], d);
        const int32_t node = level.FindNode(MortonEncode(cell[0], cell[1], cell[2]));
        assert(node >= 0);
        if (node < 0) continue;
        any = true;
        double w[3][3];
        for (int a = 0; a < 3; ++a) {
          QuadraticWeights(std::clamp(samples.positions[s][a] * resolution - cell[a], 0.0, 1.0), w[a]);
        }
        const Vec3d splat = (samples.areas[s] * inv_volume) * samples.normals[s];
        ForAround(cur, static_cast<size_t>(node), [&](int i, int32_t j) {
          assert(j >= 0 && static_cast<size_t>(j) < num_nodes);
          if (j < 0 || static_cast<size_t>(j) >= num_nodes) return;
          field[j] += (w[0][i % 3] * w[1][(i / 3) % 3] * w[2][i / 9]) * splat;
        });
      }
      auto& c = constraints[d];
      const double h2 = 1.0 / (resolution * resolution);
      if (any) {
        tbb::parallel_for(size_t{0}, num_groups, [&](size_t g) {
          Vec3d window[216];
          for (int w = 0; w < 216; ++w) {
            const int32_t j = WindowNode(cur.fine[g], w % 6, (w / 6) % 6, w / 36);
            window[w] = j < 0 || static_cast<size_t>(j) >= num_nodes ? Vec3d::Zero() : field[j];
          }
          for (int child = 0; child < 8; ++child) {
            const int cx = child & 1, cy = (child >> 1) & 1, cz = child >> 2;
            double sum = 0.0;
            for (int i = 0; i < 125; ++i) {
              sum += divergence_stencil[i].dot(window[(cx + i % 5) + 6 * (cy + (i / 5) % 5) + 36 * (cz + i / 25)]);
            }
            c[8 * g + child] += h2 * sum;
          }
        });
        // The field's constraints on the ghosts in the groups' windows,
        // scattered from the field's nodes, serial.
        for (size_t g = 0; g < num_groups; ++g) {
          const auto& fine = cur.fine[g];
          bool has_ghost = false;
          for (int l = 0; l < 27 && !has_ghost; ++l) has_ghost = fine[l] >= static_cast<int32_t>(num_nodes);
          if (!has_ghost) continue;
          for (int child = 0; child < 8; ++child) {
            const Vec3d& v = field[8 * g + child];
            if (v.isZero()) continue;
            const int cx = child & 1, cy = (child >> 1) & 1, cz = child >> 2;
            for (int i = 0; i < 125; ++i) {
              const int32_t j = WindowNode(fine, cx + i % 5, cy + (i / 5) % 5, cz + i / 25);
              if (j < static_cast<int32_t>(num_nodes)) continue;
              // The ghost's function sees the field node at the opposite offset.
              c[j] += h2 * divergence_stencil[124 - i].dot(v);
            }
          }
        }
      }
      std::vector<Vec3d>().swap(field);
      // Restriction into depth d - 1, serial: fine index 2P + b takes 3/4
      // of coarse P and 1/4 of P - 1 (b = 0) or P + 1 (b = 1). A node's
      // targets are its parent's neighbours (coarse table), a ghost's are
      // its leaf's neighbours (that leaf's window at depth d - 1).
      auto& coarse = constraints[d - 1];
      auto restrict_from = [&](double value, int bx, int by, int bz, auto&& target_of) {
        for (int m = 0; m < 8; ++m) {
          const bool ox = m & 1, oy = (m >> 1) & 1, oz = (m >> 2) & 1;
          const double w = (ox ? 0.25 : 0.75) * (oy ? 0.25 : 0.75) * (oz ? 0.25 : 0.75);
          // Offsets -1, 0, 1 from the parent, as 0, 1, 2.
          const int32_t k = target_of(ox ? (bx ? 2 : 0) : 1, oy ? (by ? 2 : 0) : 1, oz ? (bz ? 2 : 0) : 1);
          if (k >= 0) coarse[k] += w * value;
        }
      };
      for (size_t n = 0; n < num_nodes; ++n) {
        if (c[n] == 0.0) continue;
        const auto& around = cur.coarse[n >> 3];
        restrict_from(c[n], n & 1, (n >> 1) & 1, (n >> 2) & 1, [&](int qx, int qy, int qz) {
          return around[qx + 3 * qy + 9 * qz];
        });
      }
      if (upper) {
        for (size_t id = 0; id < cur.ghost_leaf.size(); ++id) {
          const size_t leaf = static_cast<size_t>(cur.ghost_leaf[id]);
          for (int child = 0; child < 8; ++child) {
            const double value = c[num_nodes + 8 * id + child];
            if (value == 0.0) continue;
            const auto& fine = upper->fine[leaf >> 3];
            const int lx = leaf & 1, ly = (leaf >> 1) & 1, lz = (leaf >> 2) & 1;
            restrict_from(value, child & 1, (child >> 1) & 1, child >> 2, [&](int qx, int qy, int qz) {
              return WindowNode(fine, 1 + lx + qx, 1 + ly + qy, 1 + lz + qz);
            });
          }
        }
      }
      std::vector<double>(c.begin(), c.begin() + static_cast<std::ptrdiff_t>(num_nodes)).swap(c);
      if (upper) cur = std::move(*upper);
    }
  }

  std::vector<int32_t> sample_node(num_samples, 0);
  Solution solution;
  solution.degree = 2;
  solution.values.resize(max_depth + 1);
  solution.ghost_of.resize(max_depth + 1);
  solution.at_samples.assign(num_samples, 0.0);
  solution.values[0].assign(1, 0.0);
  {
    LevelReport report;
    report.nodes = tree.levels[0].keys.size();
    report.corners = tree.levels[0].corner_keys.size();
    reports->push_back(report);
  }
  // The previous depth's tables and its nodes with samples (for the
  // samples whose leaf is there: the next depth's functions reach them).
  std::optional<LevelTables> prev;
  std::vector<uint64_t> prev_by_node;
  std::vector<int32_t> prev_held;
  std::vector<uint32_t> prev_held_begin;
  for (int d = 1; d <= max_depth; ++d) {
    const auto& level = tree.levels[d];
    const auto& parent = tree.levels[d - 1];
    const size_t num_nodes = level.keys.size();
    const size_t num_groups = num_nodes / 8;
    const double resolution = static_cast<double>(uint64_t{1} << d);
    const double h = 1.0 / resolution;
    const uint32_t last = (uint32_t{1} << d) - 1;
    LevelReport report;
    report.depth = d;
    report.nodes = num_nodes;
    report.corners = level.corner_keys.size();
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
    LevelTables tables = BuildLevelTables(tree, d);
    const size_t num_extended = tables.Extended();

    // Unknowns: the nodes off the grid's boundary.
    std::vector<uint8_t> active(num_nodes, 0);
    tbb::parallel_for(size_t{0}, num_nodes, [&](size_t n) {
      const auto c = NodeCell(level, static_cast<int32_t>(n));
      bool inside = true;
      for (int a = 0; a < 3; ++a) inside = inside && c[a] > 0 && c[a] < last;
      active[n] = inside ? 1 : 0;
    });
    size_t na = 0;
    for (uint8_t a : active) na += a;
    report.unknowns = na;

    // The coarser solution's coefficients at every extended position:
    // nodes from the parent's 27 neighbours, ghosts from their leaf's 27
    // neighbours at depth d - 1 (that leaf's window in the previous
    // tables).
    const auto& coarse_values = solution.values[d - 1];
    std::vector<double> total(num_extended, 0.0);
    tbb::parallel_for(size_t{0}, num_groups, [&](size_t g) {
      double in[27], f[64];
      for (int l = 0; l < 27; ++l) {
        const int32_t c = tables.coarse[g][l];
        in[l] = c < 0 ? 0.0 : coarse_values[c];
      }
      ProlongGroup(in, f);
      for (int child = 0; child < 8; ++child) {
        total[8 * g + child] = f[(1 + (child & 1)) + 4 * (1 + ((child >> 1) & 1)) + 16 * (1 + (child >> 2))];
      }
    });
    // The coarse table is not needed any more (the CG and the next depth
    // use the fine one only).
    std::vector<std::array<int32_t, 27>>().swap(tables.coarse);
    if (prev) {
      tbb::parallel_for(size_t{0}, tables.ghost_leaf.size(), [&](size_t id) {
        double in[27], f[64];
        ForAround(*prev, static_cast<size_t>(tables.ghost_leaf[id]), [&](int i, int32_t j) {
          in[i] = j < 0 ? 0.0 : coarse_values[j];
        });
        ProlongGroup(in, f);
        for (int child = 0; child < 8; ++child) {
          total[num_nodes + 8 * id + child] =
              f[(1 + (child & 1)) + 4 * (1 + ((child >> 1) & 1)) + 16 * (1 + (child >> 2))];
        }
      });
    }

    // The nodes holding samples at this depth (in node order), each with
    // its samples' range in by_node; for the screening the weight alpha *
    // 2^d * samples_per_node * their area at the samples' centroid, kept as the per-axis
    // weights of the 3 x 3 x 3 functions around the node there.
    std::vector<uint64_t> by_node;
    by_node.reserve(num_samples);
    for (size_t s = 0; s < num_samples; ++s) {
      if (sample_node[s] >= 0)
        by_node.push_back((static_cast<uint64_t>(static_cast<uint32_t>(sample_node[s])) << 32) | s);
    }
    if (!std::is_sorted(by_node.begin(), by_node.end())) std::sort(by_node.begin(), by_node.end());
    const bool screening = options.point_weight > 0.0;
    const double scale = options.point_weight * options.samples_per_node * resolution;
    std::vector<int32_t> held;
    std::vector<uint32_t> held_begin;
    std::vector<double> screen_weight;
    // The centroid's coordinates in its cell, in single precision (12 bytes
    // instead of the 72 of the 9 weights, which are recomputed where used:
    // the held nodes were the solve's largest array after the vectors).
    std::vector<std::array<float, 3>> screen_t;
    auto screen_phi = [&](size_t m) {
      std::array<double, 9> phi;
      for (int a = 0; a < 3; ++a) QuadraticWeights(screen_t[m][a], &phi[3 * a]);
      return phi;
    };
    std::vector<int32_t> screened_index(screening ? num_nodes : 0, -1);
    for (size_t begin = 0; begin < by_node.size();) {
      const int32_t n = static_cast<int32_t>(by_node[begin] >> 32);
      size_t end = begin;
      Vec3d sum = Vec3d::Zero();
      double area = 0.0;
      for (; end < by_node.size() && static_cast<int32_t>(by_node[end] >> 32) == n; ++end) {
        sum += samples.positions[by_node[end] & 0xffffffffu];
        area += samples.areas[by_node[end] & 0xffffffffu];
      }
      const double count = static_cast<double>(end - begin);
      if (screening) {
        screened_index[n] = static_cast<int32_t>(held.size());
        screen_weight.push_back(area * scale);
        const Vec3d centroid = sum / count;
        const auto cell = NodeCell(level, n);
        std::array<float, 3> t;
        for (int a = 0; a < 3; ++a) t[a] = static_cast<float>(std::clamp(centroid[a] * resolution - cell[a], 0.0, 1.0));
        screen_t.push_back(t);
      }
      held.push_back(n);
      held_begin.push_back(static_cast<uint32_t>(begin));
      begin = end;
    }
    held_begin.push_back(static_cast<uint32_t>(by_node.size()));
    const size_t num_screened = screening ? held.size() : 0;

    // f_{<d} at the screened centroids, less its weighted mean (the free
    // level, see SubtractWeightedMean).
    std::vector<double> coarse_at(num_screened, 0.0);
    tbb::parallel_for(size_t{0}, num_screened, [&](size_t m) {
      const auto phi = screen_phi(m);
      double v = 0.0;
      ForAround(tables, static_cast<size_t>(held[m]), [&](int i, int32_t j) {
        if (j >= 0) v += phi[i % 3] * phi[3 + (i / 3) % 3] * phi[6 + i / 9] * total[j];
      });
      coarse_at[m] = v;
    });
    const double weight_sum = DeterministicSum(num_screened, [&](size_t m) { return screen_weight[m]; });
    SubtractWeightedMean(screen_weight, weight_sum, &coarse_at);

    // (K + S) applied to `in` (extended positions; the coarse solution, or
    // a search direction that is zero off the unknowns) at the unknowns,
    // gathered per sibling group from the 6 x 6 x 6 positions around it.
    // at_screened: `in` at the screened centroids (less their weighted mean).
    auto apply = [&](const std::vector<double>& in,
                     size_t in_size,
                     const std::vector<double>& at_screened,
                     std::vector<double>* out) {
      tbb::parallel_for(size_t{0}, num_groups, [&](size_t g) {
        bool any_active = false;
        for (int child = 0; child < 8; ++child) any_active = any_active || active[8 * g + child];
        if (!any_active) return;
        double window[216];
        GatherWindow(tables.fine[g], in, in_size, window);
        // The screened nodes among the 4 x 4 x 4 positions within 1 of the
        // group: weight times value, and their per-axis weights.
        double screen_value[64];
        std::array<double, 9> screen_w[64];
        bool screened_at[64] = {};
        if (screening) {
          for (int i = 0; i < 64; ++i) {
            const int32_t j = WindowNode(tables.fine[g], 1 + i % 4, 1 + (i / 4) % 4, 1 + i / 16);
            const int32_t m = j < 0 || static_cast<size_t>(j) >= num_nodes ? -1 : screened_index[j];
            if (m < 0) continue;
            screened_at[i] = true;
            screen_value[i] = screen_weight[m] * at_screened[m];
            screen_w[i] = screen_phi(m);
          }
        }
        double y[8];
        for (int child = 0; child < 8; ++child) {
          const int cx = child & 1, cy = (child >> 1) & 1, cz = child >> 2;
          double sum = 0.0;
          for (int oz = 0; oz < 5; ++oz) {
            for (int oy = 0; oy < 5; ++oy) {
              const double* row = window + cx + 6 * (cy + oy) + 36 * (cz + oz);
              const double* st = stiffness_stencil.data() + 5 * oy + 25 * oz;
              sum += st[0] * row[0] + st[1] * row[1] + st[2] * row[2] + st[3] * row[3] + st[4] * row[4];
            }
          }
          y[child] = h * sum;
        }
        if (screening) {
          // Each screened position k reaches the children within 1 of it;
          // the child is at offset c - k from k's node: function c - k + 1.
          for (int k = 0; k < 64; ++k) {
            if (!screened_at[k]) continue;
            const double* phi = screen_w[k].data();
            const int kx = k % 4, ky = (k / 4) % 4, kz = k / 16;
            for (int child = 0; child < 8; ++child) {
              const int fx = (child & 1) - kx + 2, fy = ((child >> 1) & 1) - ky + 2, fz = (child >> 2) - kz + 2;
              if (fx < 0 || fx > 2 || fy < 0 || fy > 2 || fz < 0 || fz > 2) continue;
              y[child] += screen_value[k] * phi[fx] * phi[3 + fy] * phi[6 + fz];
            }
          }
        }
        for (int child = 0; child < 8; ++child) {
          if (active[8 * g + child]) (*out)[8 * g + child] = y[child];
        }
      });
    };
    std::vector<double> r(num_nodes, 0.0);
    apply(total, num_extended, coarse_at, &r);
    for (size_t n = 0; n < num_nodes; ++n) r[n] = active[n] ? constraints[d][n] - r[n] : 0.0;
    std::vector<double>().swap(constraints[d]);
    std::vector<double>().swap(coarse_at);

    // The inverse of the diagonal (the Jacobi preconditioner), in single
    // precision: 4 bytes per node less at the solve's peak.
    std::vector<float> inverse_diagonal(num_nodes, 1.0f);
    tbb::parallel_for(size_t{0}, num_nodes, [&](size_t n) {
      if (!active[n]) return;
      double diag = h * stiffness_stencil[62];
      if (screening) {
        ForAround(tables, n, [&](int i, int32_t j) {
          if (j < 0 || static_cast<size_t>(j) >= num_nodes) return;
          const int32_t m = screened_index[j];
          if (m < 0) return;
          const auto phi = screen_phi(m);
          const double b = phi[2 - i % 3] * phi[5 - (i / 3) % 3] * phi[8 - i / 9];
          diag += screen_weight[m] * b * b;
        });
      }
      inverse_diagonal[n] = static_cast<float>(1.0 / diag);
    });

    // Jacobi-preconditioned conjugate gradients on (K + S) x = r, all
    // vectors on the nodes (zero off the unknowns; z = r / diagonal is not
    // stored).
    std::vector<double> x(num_nodes, 0.0), p(num_nodes, 0.0), ap(num_nodes, 0.0);
    std::vector<double> p_at(num_screened, 0.0);
    auto multiply = [&](const std::vector<double>& in, std::vector<double>* out) {
      tbb::parallel_for(size_t{0}, num_screened, [&](size_t m) {
        const auto phi = screen_phi(m);
        double v = 0.0;
        ForAround(tables, static_cast<size_t>(held[m]), [&](int i, int32_t j) {
          if (j >= 0 && static_cast<size_t>(j) < num_nodes)
            v += phi[i % 3] * phi[3 + (i / 3) % 3] * phi[6 + i / 9] * in[j];
        });
        p_at[m] = v;
      });
      SubtractWeightedMean(screen_weight, weight_sum, &p_at);
      apply(in, num_nodes, p_at, out);
    };
    const double b_norm = std::sqrt(DeterministicSum(num_nodes, [&](size_t n) { return r[n] * r[n]; }));
    report.initial_residual = b_norm;
    report.final_residual = b_norm;
    const int max_iterations = d <= options.full_depth ? options.coarse_iterations : options.max_iterations;
    if (na > 0 && b_norm > 0.0) {
      tbb::parallel_for(size_t{0}, num_nodes, [&](size_t n) { p[n] = r[n] * inverse_diagonal[n]; });
      double rz = DeterministicSum(num_nodes, [&](size_t n) { return r[n] * r[n] * inverse_diagonal[n]; });
      int it = 0;
      double r_norm = b_norm;
      while (it < max_iterations && r_norm > options.tolerance * b_norm) {
        multiply(p, &ap);
        const double pap = DeterministicSum(num_nodes, [&](size_t n) { return p[n] * ap[n]; });
        if (!(pap > 0.0)) break;
        const double alpha = rz / pap;
        tbb::parallel_for(size_t{0}, num_nodes, [&](size_t n) {
          x[n] += alpha * p[n];
          r[n] -= alpha * ap[n];
        });
        const double rz_next = DeterministicSum(num_nodes, [&](size_t n) { return r[n] * r[n] * inverse_diagonal[n]; });
        const double beta = rz_next / rz;
        rz = rz_next;
        tbb::parallel_for(size_t{0}, num_nodes, [&](size_t n) { p[n] = r[n] * inverse_diagonal[n] + beta * p[n]; });
        r_norm = std::sqrt(DeterministicSum(num_nodes, [&](size_t n) { return r[n] * r[n]; }));
        ++it;
      }
      report.iterations = it;
      report.final_residual = r_norm;
    }
    std::vector<double>().swap(r);
    std::vector<double>().swap(ap);
    std::vector<double>().swap(p);
    std::vector<float>().swap(inverse_diagonal);
    for (size_t n = 0; n < num_nodes; ++n) total[n] += x[n];

    // f at the samples. Those whose leaf is at this depth: the 27
    // coefficients around the leaf; those whose leaf is at depth d - 1 get
    // the depth-d functions of the nodes next to them (a leaf's finer
    // neighbours reach into it), through the previous tables.
    tbb::parallel_for(size_t{0}, held.size(), [&](size_t k) {
      const int32_t n = held[k];
      if (d < max_depth && level.first_child[n] >= 0) return;
      double local[27];
      ForAround(tables, static_cast<size_t>(n), [&](int i, int32_t j) { local[i] = j < 0 ? 0.0 : total[j]; });
      const auto cell = NodeCell(level, n);
      for (uint32_t b = held_begin[k]; b < held_begin[k + 1]; ++b) {
        const size_t s = by_node[b] & 0xffffffffu;
        double w[3][3];
        for (int a = 0; a < 3; ++a) {
          QuadraticWeights(std::clamp(samples.positions[s][a] * resolution - cell[a], 0.0, 1.0), w[a]);
        }
        double v = 0.0;
        for (int i = 0; i < 27; ++i) v += w[0][i % 3] * w[1][(i / 3) % 3] * w[2][i / 9] * local[i];
        solution.at_samples[s] += v;
      }
    });
    if (prev) {
      const size_t prev_nodes = parent.keys.size();
      tbb::parallel_for(size_t{0}, prev_held.size(), [&](size_t k) {
        const int32_t leaf = prev_held[k];
        if (parent.first_child[leaf] >= 0) return;
        // The depth-d cells within 1 of the sample's (a child of the leaf)
        // lie in the children of the leaf's 27 neighbours.
        const auto& fine = prev->fine[leaf >> 3];
        const int lx = leaf & 1, ly = (leaf >> 1) & 1, lz = (leaf >> 2) & 1;
        const auto leaf_cell = NodeCell(parent, leaf);
        bool any = false;
        int32_t first_child[27];
        for (int i = 0; i < 27; ++i) {
          const int32_t j = WindowNode(fine, 1 + lx + i % 3, 1 + ly + (i / 3) % 3, 1 + lz + i / 9);
          first_child[i] = j < 0 || static_cast<size_t>(j) >= prev_nodes ? -1 : parent.first_child[j];
          any = any || first_child[i] >= 0;
        }
        if (!any) return;
        for (uint32_t b = prev_held_begin[k]; b < prev_held_begin[k + 1]; ++b) {
          const size_t s = prev_by_node[b] & 0xffffffffu;
          const auto cell = CellOf(samples.positions[s], d);
          double w[3][3];
          for (int a = 0; a < 3; ++a) {
            QuadraticWeights(std::clamp(samples.positions[s][a] * resolution - cell[a], 0.0, 1.0), w[a]);
          }
          double v = 0.0;
          for (int i = 0; i < 27; ++i) {
            const int64_t q[3] = {
                int64_t{cell[0]} + i % 3 - 1, int64_t{cell[1]} + (i / 3) % 3 - 1, int64_t{cell[2]} + i / 9 - 1};
            // Parent offset from the leaf, in {0, 1, 2}.
            const int px = static_cast<int>((q[0] >> 1) - leaf_cell[0]) + 1;
            const int py = static_cast<int>((q[1] >> 1) - leaf_cell[1]) + 1;
            const int pz = static_cast<int>((q[2] >> 1) - leaf_cell[2]) + 1;
            const int32_t first = first_child[px + 3 * py + 9 * pz];
            if (first < 0) continue;
            const int32_t node = first + static_cast<int32_t>((q[0] & 1) | ((q[1] & 1) << 1) | ((q[2] & 1) << 2));
            v += w[0][i % 3] * w[1][(i / 3) % 3] * w[2][i / 9] * x[node];
          }
          solution.at_samples[s] += v;
        }
      });
    }
    solution.values[d] = std::move(total);
    solution.ghost_of[d] = tables.ghost_of;
    reports->push_back(report);
    prev.emplace(std::move(tables));
    prev_by_node = std::move(by_node);
    prev_held = std::move(held);
    prev_held_begin = std::move(held_begin);
  }
  return solution;
}

}  // namespace

double Degree2Coefficient(const Octree& tree, const Solution& solution, int depth, int64_t x, int64_t y, int64_t z) {
  const int64_t n = int64_t{1} << depth;
  if (x < 0 || y < 0 || z < 0 || x >= n || y >= n || z >= n) return 0.0;
  const uint32_t c[3] = {static_cast<uint32_t>(x), static_cast<uint32_t>(y), static_cast<uint32_t>(z)};
  const int32_t node = tree.levels[depth].FindNode(MortonEncode(c[0], c[1], c[2]));
  if (node >= 0) return solution.values[depth][node];
  if (depth == 0) return 0.0;
  const int32_t leaf = tree.levels[depth - 1].FindNode(MortonEncode(c[0] >> 1, c[1] >> 1, c[2] >> 1));
  const int32_t ghost = leaf < 0 ? -1 : solution.ghost_of[depth][leaf];
  assert(ghost >= 0);
  if (ghost < 0) return 0.0;
  const size_t child = (c[0] & 1) | ((c[1] & 1) << 1) | ((c[2] & 1) << 2);
  return solution.values[depth][tree.levels[depth].keys.size() + 8 * static_cast<size_t>(ghost) + child];
}

double Degree2CornerValue(const Octree& tree, const Solution& solution, int depth, int64_t x, int64_t y, int64_t z) {
  double sum = 0.0;
  for (int k = 0; k < 8; ++k) {
    sum += Degree2Coefficient(tree, solution, depth, x - 1 + (k & 1), y - 1 + ((k >> 1) & 1), z - 1 + (k >> 2));
  }
  return 0.125 * sum;
}

double Degree2EdgeMidValue(
    const Octree& tree, const Solution& solution, int depth, int64_t x, int64_t y, int64_t z, int axis) {
  // Along the edge the midpoint is the centre of cell c[axis]: weights 1/8,
  // 3/4, 1/8 on the cells c - 1, c, c + 1; across it the point is on a grid
  // plane: 1/2 on each of the two cells beside it.
  const int u = (axis + 1) % 3, v = (axis + 2) % 3;
  static constexpr double kAlong[3] = {0.125, 0.75, 0.125};
  double sum = 0.0;
  for (int k = 0; k < 12; ++k) {
    int64_t c[3] = {x, y, z};
    c[axis] += k % 3 - 1;
    c[u] -= (k / 3) & 1;
    c[v] -= (k / 6) & 1;
    sum += kAlong[k % 3] * Degree2Coefficient(tree, solution, depth, c[0], c[1], c[2]);
  }
  return 0.25 * sum;
}

Solution SolveScreenedPoisson(const Octree& tree,
                              const Samples& samples,
                              const SolverOptions& options,
                              std::vector<LevelReport>* reports) {
  return options.degree == 2 ? SolveDegree2(tree, samples, options, reports)
                             : SolveDegree1(tree, samples, options, reports);
}

}  // namespace meshloc::mesh::poisson
