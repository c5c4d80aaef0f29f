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
// mass  integral phi_0 phi_o, stiffness integral phi_0' phi_o',
// and integral phi_0' phi_o (the divergence constraint).
double Mass1(int o) {
  return o == 0 ? 2.0 / 3.0 : 1.0 / 6.0;
}
double Stiff1(int o) {
  return o == 0 ? 2.0 : -1.0;
}
double Div1(int o) {
  return o == 0 ? 0.0 : (o > 0 ? -0.5 : 0.5);
}

int StencilIndex(int ox, int oy, int oz) {
  return (ox + 1) + 3 * (oy + 1) + 9 * (oz + 1);
}

struct Stencils {
  double stiffness[27];
  Vec3d divergence[27];
};

// Integrals over R^3 of the depth-d hats (cell size h): stiffness scales
// with h, the divergence constraint with h^2.
Stencils MakeStencils(int depth) {
  Stencils s;
  const double h = std::ldexp(1.0, -depth);
  for (int oz = -1; oz <= 1; ++oz) {
    for (int oy = -1; oy <= 1; ++oy) {
      for (int ox = -1; ox <= 1; ++ox) {
        const int i = StencilIndex(ox, oy, oz);
        s.stiffness[i] = h * (Stiff1(ox) * Mass1(oy) * Mass1(oz) + Mass1(ox) * Stiff1(oy) * Mass1(oz) +
                              Mass1(ox) * Mass1(oy) * Stiff1(oz));
        s.divergence[i] =
            h * h *
            Vec3d(Div1(ox) * Mass1(oy) * Mass1(oz), Mass1(ox) * Div1(oy) * Mass1(oz), Mass1(ox) * Mass1(oy) * Div1(oz));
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

// The 27 corners around `corner` (stencil order), -1 where the grid corner
// is not a corner of any node of the level.
std::array<int32_t, 27> Neighbors27(const OctreeLevel& level, int32_t corner) {
  std::array<int32_t, 27> out;
  out.fill(-1);
  for (int b = 0; b < 8; ++b) {
    const int32_t n = level.corner_nodes[corner][b];
    if (n < 0) continue;
    for (int i = 0; i < 8; ++i) {
      const int ox = (b & 1) + (i & 1) - 1, oy = ((b >> 1) & 1) + ((i >> 1) & 1) - 1, oz = (b >> 2) + (i >> 2) - 1;
      out[StencilIndex(ox, oy, oz)] = level.node_corners[n][i];
    }
  }
  return out;
}

bool IsInterior(const OctreeLevel& level, int32_t corner) {
  for (int b = 0; b < 8; ++b) {
    if (level.corner_nodes[corner][b] < 0) return false;
  }
  return true;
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
  const double n = std::ldexp(1.0, depth);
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
    f += w * solution.values[d][level.node_corners[n][i]];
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
  for (int i = 0; i < 8; ++i) f += CornerWeight(p, cell, d, i) * solution.values[d][level.node_corners[n][i]];
  return f;
}

Solution SolveScreenedPoisson(const Octree& tree,
                              const Samples& samples,
                              const SolverOptions& options,
                              std::vector<LevelReport>* reports) {
  const int max_depth = tree.max_depth;
  const size_t num_samples = samples.positions.size();
  reports->clear();

  // The normal field V: each sample's area-weighted normal splatted
  // trilinearly into the hats of its depth, normalized so that every splat
  // integrates to the sample's area (a hat integrates to h^3). Serial: a
  // fixed summation order keeps the result independent of threads.
  std::vector<std::vector<Vec3d>> field(max_depth + 1);
  for (int d = 0; d <= max_depth; ++d) field[d].assign(tree.levels[d].corner_keys.size(), Vec3d::Zero());
  double total_area = 0.0;
  for (size_t s = 0; s < num_samples; ++s) {
    const int d = samples.depths[s];
    const auto cell = CellOf(samples.positions[s], d);
    const int32_t n = tree.levels[d].FindNode(MortonEncode(cell[0], cell[1], cell[2]));
    assert(n >= 0);
    const double inv_volume = std::ldexp(1.0, 3 * d);
    for (int i = 0; i < 8; ++i) {
      const double w = CornerWeight(samples.positions[s], cell, d, i);
      field[d][tree.levels[d].node_corners[n][i]] += (w * samples.areas[s] * inv_volume) * samples.normals[s];
    }
    total_area += samples.areas[s];
  }

  // Divergence constraints <grad phi_{d,k}, V>, accumulated from fine to
  // coarse by restriction (a coarse hat is the sum of the fine hats around
  // it with weights prod {1/2, 1, 1/2}).
  std::vector<std::vector<double>> constraints(max_depth + 1);
  for (int d = max_depth; d >= 0; --d) {
    const auto& level = tree.levels[d];
    const Stencils stencils = MakeStencils(d);
    auto& c = constraints[d];
    c.assign(level.corner_keys.size(), 0.0);
    tbb::parallel_for(size_t{0}, c.size(), [&](size_t k) {
      const auto nbr = Neighbors27(level, static_cast<int32_t>(k));
      double sum = 0.0;
      for (int s = 0; s < 27; ++s) {
        if (nbr[s] >= 0) sum += stencils.divergence[s].dot(field[d][nbr[s]]);
      }
      if (d < max_depth) {
        const auto& fine = tree.levels[d + 1];
        uint32_t x, y, z;
        MortonDecode(level.corner_keys[k], &x, &y, &z);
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
      }
      c[k] = sum;
    });
    std::vector<Vec3d>().swap(field[d]);
  }

  // Screening samples aggregated per node and depth (weighted centroids, as
  // PoissonRecon does): weight alpha * 2^d * (A / N) * count.
  std::vector<std::vector<double>> screen_weight(max_depth + 1);
  std::vector<std::vector<Vec3d>> screen_position(max_depth + 1);
  for (int d = 0; d <= max_depth; ++d) {
    screen_weight[d].assign(tree.levels[d].keys.size(), 0.0);
    screen_position[d].assign(tree.levels[d].keys.size(), Vec3d::Zero());
  }
  if (options.point_weight > 0.0) {
    std::array<int32_t, kMaxDepth + 1> path;
    for (size_t s = 0; s < num_samples; ++s) {
      const int leaf = tree.Descend(samples.positions[s], &path);
      for (int d = 0; d <= leaf; ++d) {
        screen_weight[d][path[d]] += 1.0;
        screen_position[d][path[d]] += samples.positions[s];
      }
    }
    for (int d = 0; d <= max_depth; ++d) {
      const double scale = options.point_weight * std::ldexp(1.0, d) * total_area / std::max<size_t>(num_samples, 1);
      for (size_t n = 0; n < screen_weight[d].size(); ++n) {
        if (screen_weight[d][n] > 0.0) {
          screen_position[d][n] /= screen_weight[d][n];
          screen_weight[d][n] *= scale;
        }
      }
    }
  }

  Solution solution;
  solution.values.resize(max_depth + 1);
  for (int d = 0; d <= max_depth; ++d) {
    const auto& level = tree.levels[d];
    const size_t num_corners = level.corner_keys.size();
    const Stencils stencils = MakeStencils(d);
    LevelReport report;
    report.depth = d;
    report.nodes = level.keys.size();
    report.corners = num_corners;

    std::vector<double> coarse =
        d == 0 ? std::vector<double>(num_corners, 0.0) : Prolong(tree.levels[d - 1], solution.values[d - 1], level);

    std::vector<int32_t> active;
    for (size_t k = 0; k < num_corners; ++k) {
      if (IsInterior(level, static_cast<int32_t>(k))) active.push_back(static_cast<int32_t>(k));
    }
    const size_t na = active.size();
    report.unknowns = na;
    const auto element = ElementStiffness(d);
    // (K x)_k, summed over the 8 cells around the interior corner k.
    auto stiffness_term = [&](size_t a, const std::vector<double>& x) {
      double y = 0.0;
      for (int b = 0; b < 8; ++b) {
        const auto& corners = level.node_corners[level.corner_nodes[active[a]][b]];
        const auto& row = element[7 - b];
        for (int i = 0; i < 8; ++i) y += row[i] * x[corners[i]];
      }
      return y;
    };

    // Screened nodes and the trilinear weights of their centroids.
    std::vector<int32_t> screened;
    for (size_t n = 0; n < level.keys.size(); ++n) {
      if (screen_weight[d][n] > 0.0) screened.push_back(static_cast<int32_t>(n));
    }
    std::vector<int32_t> screened_index(level.keys.size(), -1);
    std::vector<std::array<double, 8>> screen_phi(screened.size());
    for (size_t m = 0; m < screened.size(); ++m) {
      const int32_t n = screened[m];
      screened_index[n] = static_cast<int32_t>(m);
      const auto cell = NodeCell(level, n);
      for (int i = 0; i < 8; ++i) screen_phi[m][i] = CornerWeight(screen_position[d][n], cell, d, i);
    }
    // value_at_nodes[m] = sum_i x[corner i] phi_i(centroid m).
    auto node_values = [&](const std::vector<double>& x, std::vector<double>* out) {
      out->resize(screened.size());
      tbb::parallel_for(size_t{0}, screened.size(), [&](size_t m) {
        double v = 0.0;
        for (int i = 0; i < 8; ++i) v += x[level.node_corners[screened[m]][i]] * screen_phi[m][i];
        (*out)[m] = v;
      });
    };
    // sum over the screened nodes incident to active corner a of
    // W phi_k(P) * values[m].
    auto screen_term = [&](size_t a, const std::vector<double>& values) {
      double sum = 0.0;
      for (int b = 0; b < 8; ++b) {
        const int32_t n = level.corner_nodes[active[a]][b];
        const int32_t m = screened_index[n];
        if (m < 0) continue;
        sum += screen_weight[d][n] * screen_phi[m][7 - b] * values[m];
      }
      return sum;
    };

    std::vector<double> coarse_at_nodes;
    node_values(coarse, &coarse_at_nodes);
    std::vector<double> rhs(na), diagonal(na);
    tbb::parallel_for(size_t{0}, na, [&](size_t a) {
      double b = constraints[d][active[a]];
      b -= stiffness_term(a, coarse);
      b -= screen_term(a, coarse_at_nodes);
      rhs[a] = b;
      double diag = stencils.stiffness[13];
      for (int bb = 0; bb < 8; ++bb) {
        const int32_t n = level.corner_nodes[active[a]][bb];
        const int32_t m = screened_index[n];
        if (m >= 0) diag += screen_weight[d][n] * screen_phi[m][7 - bb] * screen_phi[m][7 - bb];
      }
      diagonal[a] = diag;
    });
    std::vector<double>().swap(constraints[d]);

    // Jacobi-preconditioned conjugate gradients on (K + S) x = rhs. Vectors
    // that feed the matrix-vector product live on all corners (zero on the
    // non-interior ones).
    std::vector<double> x(num_corners, 0.0), p(num_corners, 0.0);
    std::vector<double> r = rhs, z(na), ap(na), p_at_nodes;
    auto multiply = [&](const std::vector<double>& in, std::vector<double>* out) {
      node_values(in, &p_at_nodes);
      tbb::parallel_for(
          size_t{0}, na, [&](size_t a) { (*out)[a] = stiffness_term(a, in) + screen_term(a, p_at_nodes); });
    };
    const double b_norm = std::sqrt(DeterministicSum(na, [&](size_t a) { return rhs[a] * rhs[a]; }));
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
          x[active[a]] += alpha * p[active[a]];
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
    for (size_t k = 0; k < num_corners; ++k) coarse[k] += x[k];
    solution.values[d] = std::move(coarse);
    reports->push_back(report);
  }
  return solution;
}

}  // namespace meshloc::mesh::poisson
