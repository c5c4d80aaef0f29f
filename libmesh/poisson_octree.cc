#include "libmesh/poisson_octree.h"

#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <numeric>

namespace meshloc::mesh::poisson {
namespace {

void SortUnique(std::vector<uint64_t>* keys) {
  tbb::parallel_sort(keys->begin(), keys->end());
  keys->erase(std::unique(keys->begin(), keys->end()), keys->end());
}

// The cells of `keys` (depth d) and their 26 neighbours inside the grid,
// dilated one axis at a time (each pass at most triples the set, then
// de-duplicates), which keeps the peak memory at about 3x the result
// instead of 27x the input.
std::vector<uint64_t> Dilate(std::vector<uint64_t> keys, int depth) {
  const uint32_t last = (uint32_t{1} << depth) - 1;
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<uint64_t> out;
    out.reserve(keys.size() * 3);
    for (uint64_t key : keys) {
      uint32_t c[3];
      MortonDecode(key, &c[0], &c[1], &c[2]);
      out.push_back(key);
      const uint32_t v = c[axis];
      if (v > 0) {
        c[axis] = v - 1;
        out.push_back(MortonEncode(c[0], c[1], c[2]));
      }
      if (v < last) {
        c[axis] = v + 1;
        out.push_back(MortonEncode(c[0], c[1], c[2]));
      }
    }
    std::vector<uint64_t>().swap(keys);
    SortUnique(&out);
    out.shrink_to_fit();
    keys = std::move(out);
  }
  return keys;
}

uint32_t CellCoord(uint32_t grid_coord, int grid_depth, int depth) {
  uint64_t c = grid_depth >= depth ? (uint64_t{grid_coord} >> (grid_depth - depth))
                                   : (uint64_t{grid_coord} << (depth - grid_depth));
  const uint64_t last = (uint64_t{1} << depth) - 1;
  return static_cast<uint32_t>(std::min(c, last));
}

}  // namespace

void NodeKeys::Assign(std::vector<uint64_t> group_keys, int depth) {
  group_keys.shrink_to_fit();
  group_keys_ = std::move(group_keys);
  size_ = 8 * group_keys_.size();
  index_.Build(group_keys_, 3 * (depth - 1));
}

void NodeKeys::Root() {
  group_keys_ = {0};
  size_ = 1;
  index_ = SortedKeyIndex{};
}

size_t NodeKeys::MemoryBytes() const {
  return group_keys_.capacity() * sizeof(uint64_t) + index_.bucket_start.capacity() * sizeof(uint32_t);
}

void FirstChild::Assign(const std::vector<bool>& internal) {
  const size_t num_groups = (internal.size() + 7) / 8;
  internal_.assign(num_groups, 0);
  internal_before_.assign(num_groups, 0);
  uint32_t before = 0;
  for (size_t g = 0; g < num_groups; ++g) {
    internal_before_[g] = before;
    for (size_t c = 0; c < 8 && 8 * g + c < internal.size(); ++c) {
      if (internal[8 * g + c]) internal_[g] |= static_cast<uint8_t>(1u << c);
    }
    before += kBitCount[internal_[g]];
  }
}

size_t FirstChild::MemoryBytes() const {
  return internal_.capacity() * sizeof(uint8_t) + internal_before_.capacity() * sizeof(uint32_t);
}

void CornerKeys::Assign(std::vector<uint64_t> keys, int depth) {
  const int key_bits = 3 * (depth + 1);
  if (key_bits <= 32) {
    narrow_.assign(keys.begin(), keys.end());
    std::vector<uint64_t>().swap(keys);
    wide_.clear();
    index_.Build(narrow_, key_bits);
  } else {
    keys.shrink_to_fit();
    wide_ = std::move(keys);
    narrow_.clear();
    index_.Build(wide_, key_bits);
  }
}

size_t CornerKeys::MemoryBytes() const {
  return narrow_.capacity() * sizeof(uint32_t) + wide_.capacity() * sizeof(uint64_t) +
         index_.bucket_start.capacity() * sizeof(uint32_t);
}

int Octree::Descend(const Vec3d& p, std::array<int32_t, kMaxDepth + 1>* path) const {
  const auto c = CellOf(p, max_depth);
  return DescendGrid(c[0], c[1], c[2], max_depth, path);
}

int Octree::DescendGrid(
    uint32_t x, uint32_t y, uint32_t z, int grid_depth, std::array<int32_t, kMaxDepth + 1>* path) const {
  int32_t node = 0;
  int depth = 0;
  (*path)[0] = 0;
  while (depth < max_depth) {
    const int32_t child = levels[depth].first_child[node];
    if (child < 0) break;
    ++depth;
    const uint32_t cx = CellCoord(x, grid_depth, depth) & 1u;
    const uint32_t cy = CellCoord(y, grid_depth, depth) & 1u;
    const uint32_t cz = CellCoord(z, grid_depth, depth) & 1u;
    node = child + static_cast<int32_t>(cx | (cy << 1) | (cz << 2));
    (*path)[depth] = node;
  }
  return depth;
}

size_t Octree::NumNodes() const {
  size_t n = 0;
  for (const auto& level : levels) n += level.keys.size();
  return n;
}

size_t Octree::MemoryBytes() const {
  size_t bytes = 0;
  for (const auto& l : levels) {
    bytes += l.keys.MemoryBytes() + l.first_child.MemoryBytes() + l.corner_keys.MemoryBytes() +
             l.group_corners.capacity() * sizeof(l.group_corners[0]);
  }
  return bytes;
}

namespace {

// The kernel density W (EstimateSplatDepths) at depth k of the query
// positions query(wanted[i]) (sorted indices; the queries in Morton order
// share their cells' lookups): the weights of the 27 functions around each
// query, from every sample within their supports. point_keys: the points'
// cells at depth key_depth >= k (their depth-k cells by a shift, instead of
// a CellOf per point and depth).
template <class Query>
std::vector<double> KernelDensity(const std::vector<Vec3d>& points,
                                  const std::vector<uint64_t>& point_keys,
                                  int key_depth,
                                  const Query& query,
                                  const std::vector<uint32_t>& wanted,
                                  int k) {
  const size_t n = points.size();
  const int key_shift = 3 * (key_depth - k);
  const double resolution = static_cast<double>(uint64_t{1} << k);
  const int64_t size = int64_t{1} << k;
  auto key_of = [&](const Vec3d& p) {
    const auto c = CellOf(p, k);
    return MortonEncode(c[0], c[1], c[2]);
  };
  auto cell_key = [&](size_t s) { return point_keys[s] >> key_shift; };
  // The functions around the wanted samples (their cells, dilated), and
  // the cells of the samples that reach them (dilated once more). The
  // wanted samples are dense at depth k (EstimateSplatDepths), so these
  // sets stay a few times the wanted samples' cells.
  std::vector<uint64_t> cells;
  cells.reserve(wanted.size());
  for (uint32_t s : wanted) cells.push_back(key_of(query(s)));
  SortUnique(&cells);
  cells = Dilate(std::move(cells), k);
  const std::vector<uint64_t> near = Dilate(cells, k);
  SortedKeyIndex cell_index, near_index;
  cell_index.Build(cells, 3 * k);
  near_index.Build(near, 3 * k);
  // The indices in `cells` of the 27 cells around the cell `key` (-1:
  // outside the grid or not in `cells`), looked up once per run of samples
  // in one cell (the samples are in Morton order).
  auto neighbours = [&](uint64_t key, std::array<int32_t, 27>* out) {
    uint32_t c[3];
    MortonDecode(key, &c[0], &c[1], &c[2]);
    for (int i = 0; i < 27; ++i) {
      const int64_t q[3] = {int64_t{c[0]} + i % 3 - 1, int64_t{c[1]} + (i / 3) % 3 - 1, int64_t{c[2]} + i / 9 - 1};
      const bool inside = q[0] >= 0 && q[1] >= 0 && q[2] >= 0 && q[0] < size && q[1] < size && q[2] < size;
      (*out)[i] =
          inside
              ? cell_index.Find(
                    cells,
                    MortonEncode(static_cast<uint32_t>(q[0]), static_cast<uint32_t>(q[1]), static_cast<uint32_t>(q[2])))
              : -1;
    }
  };
  // The 27 B-spline values of the functions around p (its cell's).
  auto values = [&](const Vec3d& p, double b[27]) {
    const auto c = CellOf(p, k);
    double w[3][3];
    for (int a = 0; a < 3; ++a) QuadraticWeights(std::clamp(p[a] * resolution - c[a], 0.0, 1.0), w[a]);
    // Nested per axis instead of i % 3, i / 3 % 3, i / 9 (the same products
    // in the same order; the index arithmetic was a tenth of this pass).
    for (int az = 0, i = 0; az < 3; ++az) {
      for (int ay = 0; ay < 3; ++ay) {
        const double wxy[3] = {w[0][0] * w[1][ay], w[0][1] * w[1][ay], w[0][2] * w[1][ay]};
        for (int ax = 0; ax < 3; ++ax, ++i) b[i] = wxy[ax] * w[2][az];
      }
    }
  };
  std::vector<double> weight(cells.size(), 0.0);
  {
    uint64_t last = ~uint64_t{0};
    bool use = false;
    std::array<int32_t, 27> around;
    for (size_t s = 0; s < n; ++s) {
      const uint64_t key = cell_key(s);
      if (key != last) {
        last = key;
        use = near_index.Find(near, key) >= 0;
        if (use) neighbours(key, &around);
      }
      if (!use) continue;
      double b[27];
      values(points[s], b);
      for (int i = 0; i < 27; ++i) {
        if (around[i] >= 0) weight[around[i]] += b[i];
      }
    }
  }
  // A plane through the cells' centres gives each of its samples 19/32 of
  // a cell's samples: the normal axis's sum_a b_a(1/2)^2 (the in-plane
  // axes integrate to 1).
  constexpr double kPlane = 19.0 / 32.0;
  std::vector<double> density(wanted.size());
  constexpr size_t kChunk = 4096;
  tbb::parallel_for(size_t{0}, (wanted.size() + kChunk - 1) / kChunk, [&](size_t chunk) {
    uint64_t last = ~uint64_t{0};
    std::array<int32_t, 27> around;
    const size_t end = std::min(wanted.size(), (chunk + 1) * kChunk);
    for (size_t i = chunk * kChunk; i < end; ++i) {
      const Vec3d& p = query(wanted[i]);
      const uint64_t key = key_of(p);
      if (key != last) {
        last = key;
        neighbours(key, &around);
      }
      double b[27];
      values(p, b);
      double sum = 0.0;
      for (int j = 0; j < 27; ++j) {
        if (around[j] >= 0) sum += b[j] * weight[around[j]];
      }
      density[i] = sum / kPlane;
    }
  });
  return density;
}

// D (EstimateSplatDepths) at the query positions query(0 .. num_queries),
// in the Morton order of their cells (queries_are_points: the queries are
// the points themselves): the kernel level k of each query is the finest
// depth up to the kernel depth at which the query's cell holds samples and
// the 27 cells around it hold at least 36 samples_per_node, as many as a
// plane through them whose 9 cells each hold 4 samples_per_node. So the
// kernel is only evaluated where the samples are dense (around sparse ones
// its cells would be 27 per query). The test reads the cells around the
// query, not its own cell alone: a surface that clips only a corner of a
// cell leaves few samples in it, and with the cell's own count (>= 4
// samples_per_node, the rule before) those samples fell to a coarse level
// and, capped at k + 2 below, to a far too shallow depth: on the noisy
// 300 k sphere at depth 8, 2 % of the samples got 3 to 63 times the mean
// area (depth 5 instead of 8.3), which screened and splatted them far too
// strongly. Then D = k + log4(W / samples_per_node), the areal law
// carrying the smooth estimate to the depth where a cell holds
// samples_per_node, at most k + 2 below the kernel depth (around the cell
// at k + 1 fewer than 36 samples_per_node, about 4 per cell of the surface,
// so by the same law fewer than samples_per_node per cell at k + 2): an
// outlier whose coarse cell also holds a surface gets the surface's density
// in the kernel there, not its depth.
template <class Query>
std::vector<double> DensityDepths(const std::vector<Vec3d>& points,
                                  int max_depth,
                                  double samples_per_node,
                                  size_t num_queries,
                                  const Query& query,
                                  bool queries_are_points) {
  const size_t n = points.size();
  const int kd = std::max(0, max_depth - 2);
  const double log4 = std::log(4.0);
  // The points' cells at the kernel depth: by a shift their cells at every
  // depth <= kd (runs of the Morton order), for the levels and the kernel.
  std::vector<uint64_t> keys(n);
  tbb::parallel_for(size_t{0}, n, [&](size_t s) {
    const auto c = CellOf(points[s], kd);
    keys[s] = MortonEncode(c[0], c[1], c[2]);
  });
  assert(std::is_sorted(keys.begin(), keys.end()));
  // The kernel level k of every query: the finest depth <= kd at which
  // the query's cell holds samples and the 27 cells around it hold at
  // least 36 samples_per_node, what a plane through them gives when each
  // of its 9 cells holds 4 samples_per_node (nested: a cell's 27 contain
  // those of either child, so each depth overwrites the coarser levels).
  std::vector<uint64_t> query_keys;
  if (!queries_are_points) {
    query_keys.resize(num_queries);
    tbb::parallel_for(size_t{0}, num_queries, [&](size_t q) {
      const auto c = CellOf(query(q), kd);
      query_keys[q] = MortonEncode(c[0], c[1], c[2]);
    });
    assert(std::is_sorted(query_keys.begin(), query_keys.end()));
  }
  const std::vector<uint64_t>& at_queries = queries_are_points ? keys : query_keys;
  std::vector<int> level(num_queries, 0);
  for (int k = 1; k <= kd; ++k) {
    const int shift = 3 * (kd - k);
    const int64_t size = int64_t{1} << k;
    // The points' cells at depth k with their counts, and the queries'
    // cells (runs of both orders) with the first query of each.
    std::vector<uint64_t> cells;
    std::vector<uint32_t> counts;
    for (size_t begin = 0; begin < n;) {
      size_t end = begin + 1;
      while (end < n && (keys[end] >> shift) == (keys[begin] >> shift)) ++end;
      cells.push_back(keys[begin] >> shift);
      counts.push_back(static_cast<uint32_t>(end - begin));
      begin = end;
    }
    std::vector<size_t> runs;
    for (size_t q = 0; q < num_queries; ++q) {
      if (q == 0 || (at_queries[q] >> shift) != (at_queries[q - 1] >> shift)) runs.push_back(q);
    }
    runs.push_back(num_queries);
    SortedKeyIndex index;
    index.Build(cells, 3 * k);
    tbb::parallel_for(size_t{0}, runs.size() - 1, [&](size_t r) {
      uint32_t c[3];
      MortonDecode(at_queries[runs[r]] >> shift, &c[0], &c[1], &c[2]);
      uint64_t around = 0;
      bool own = false;
      for (int i = 0; i < 27; ++i) {
        const int64_t q[3] = {int64_t{c[0]} + i % 3 - 1, int64_t{c[1]} + (i / 3) % 3 - 1, int64_t{c[2]} + i / 9 - 1};
        if (q[0] < 0 || q[1] < 0 || q[2] < 0 || q[0] >= size || q[1] >= size || q[2] >= size) continue;
        const int32_t j = index.Find(
            cells, MortonEncode(static_cast<uint32_t>(q[0]), static_cast<uint32_t>(q[1]), static_cast<uint32_t>(q[2])));
        if (j < 0) continue;
        around += counts[j];
        own = own || i == 13;
      }
      if (own && static_cast<double>(around) >= 36.0 * samples_per_node) {
        std::fill(level.begin() + static_cast<std::ptrdiff_t>(runs[r]),
                  level.begin() + static_cast<std::ptrdiff_t>(runs[r + 1]),
                  k);
      }
    });
  }
  std::vector<std::vector<uint32_t>> wanted(kd + 1);
  for (size_t q = 0; q < num_queries; ++q) wanted[level[q]].push_back(static_cast<uint32_t>(q));
  std::vector<double> depth(num_queries, 0.0);
  for (int k = 0; k <= kd; ++k) {
    if (wanted[k].empty()) continue;
    const std::vector<double> density = KernelDensity(points, keys, kd, query, wanted[k], k);
    for (size_t i = 0; i < wanted[k].size(); ++i) {
      const double above = std::log(density[i] / samples_per_node) / log4;
      depth[wanted[k][i]] = k + (k < kd ? std::min(2.0, above) : above);
    }
  }
  return depth;
}

}  // namespace

void EstimateSplatDepths(const std::vector<Vec3d>& points,
                         int max_depth,
                         double samples_per_node,
                         std::vector<int>* depths,
                         std::vector<double>* areas) {
  const size_t n = points.size();
  const std::vector<double> depth = DensityDepths(
      points, max_depth, samples_per_node, n, [&](size_t s) -> const Vec3d& { return points[s]; }, true);
  const double log4 = std::log(4.0);
  depths->resize(n);
  areas->resize(n);
  for (size_t s = 0; s < n; ++s) {
    (*areas)[s] = std::exp(-depth[s] * log4) / samples_per_node;
    (*depths)[s] = static_cast<int>(std::ceil(std::clamp(depth[s], 0.0, static_cast<double>(max_depth))));
  }
}

std::vector<double> EstimateDensityDepths(const std::vector<Vec3d>& points,
                                          int max_depth,
                                          double samples_per_node,
                                          const std::vector<Vec3d>& queries) {
  // In the Morton order of their finest cells, so that the kernel's
  // neighbour lookups are shared along runs of one cell.
  std::vector<uint64_t> keys(queries.size());
  tbb::parallel_for(size_t{0}, queries.size(), [&](size_t q) {
    const auto c = CellOf(queries[q], max_depth);
    keys[q] = MortonEncode(c[0], c[1], c[2]);
  });
  std::vector<uint32_t> order(queries.size());
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return keys[a] < keys[b]; });
  std::vector<uint64_t>().swap(keys);
  const std::vector<double> sorted = DensityDepths(
      points,
      max_depth,
      samples_per_node,
      queries.size(),
      [&](size_t i) -> const Vec3d& { return queries[order[i]]; },
      false);
  std::vector<double> depth(queries.size());
  for (size_t i = 0; i < order.size(); ++i) depth[order[i]] = sorted[i];
  return depth;
}

Octree BuildOctree(const std::vector<Vec3d>& points,
                   const std::vector<int>& sample_depth,
                   int max_depth,
                   int full_depth) {
  Octree tree;
  tree.max_depth = max_depth;
  tree.levels.resize(max_depth + 1);
  full_depth = std::min(full_depth, max_depth);

  // The marked cells A_d: each sample's cell at its depth, dilated, with all
  // ancestors; complete grids up to full_depth.
  std::vector<std::vector<uint64_t>> marked(max_depth + 1);
  for (size_t i = 0; i < points.size(); ++i) {
    const int d = sample_depth[i];
    const auto c = CellOf(points[i], d);
    marked[d].push_back(MortonEncode(c[0], c[1], c[2]));
  }
  for (int d = max_depth; d >= 1; --d) {
    if (d <= full_depth) {
      marked[d].resize(size_t{1} << (3 * d));
      for (size_t k = 0; k < marked[d].size(); ++k) marked[d][k] = k;
    } else {
      SortUnique(&marked[d]);
      marked[d] = Dilate(std::move(marked[d]), d);
    }
    for (uint64_t key : marked[d]) marked[d - 1].push_back(key >> 3);
  }

  // Nodes: the sibling closure of the marked cells, so that every internal
  // node (a parent of a marked cell) has all 8 children. marked[d] is
  // sorted, so its parents (the groups of depth d, the internal nodes of
  // depth d - 1) come out sorted.
  tree.levels[0].keys.Root();
  for (int d = 1; d <= max_depth; ++d) {
    std::vector<uint64_t> groups;
    uint64_t last_parent = ~uint64_t{0};
    for (uint64_t key : marked[d]) {
      const uint64_t parent = key >> 3;
      if (parent == last_parent) continue;
      last_parent = parent;
      groups.push_back(parent);
    }
    std::vector<uint64_t>().swap(marked[d]);
    tree.levels[d].keys.Assign(std::move(groups), d);
  }
  for (int d = 0; d <= max_depth; ++d) {
    auto& level = tree.levels[d];
    std::vector<bool> internal(level.keys.size(), false);
    if (d < max_depth) {
      // Both sorted: a merge.
      const auto& next = tree.levels[d + 1].keys;
      size_t n = 0;
      for (size_t g = 0; g < next.size(); g += 8) {
        const uint64_t parent = next[g] >> 3;
        while (level.keys[n] < parent) ++n;
        assert(level.keys[n] == parent);
        internal[n] = true;
      }
    }
    level.first_child.Assign(internal);
  }

  // Corners and the node -> corner table. A sibling group of 8 cells has
  // the 27 corners of its parent's 3 x 3 x 3 lattice, so generating them per
  // group keeps the temporary key array at 27/64 of one per node corner.
  for (int d = 0; d <= max_depth; ++d) {
    auto& level = tree.levels[d];
    const size_t num_nodes = level.keys.size();
    auto corner_key = [&](size_t n, uint32_t i) {
      uint32_t x, y, z;
      MortonDecode(level.keys[n], &x, &y, &z);
      return MortonEncode(x + (i & 1), y + ((i >> 1) & 1), z + (i >> 2));
    };
    std::vector<uint64_t> corners;
    if (d == 0) {
      for (uint32_t i = 0; i < 8; ++i) corners.push_back(corner_key(0, i));
    } else {
      assert(num_nodes % 8 == 0);
      const size_t num_groups = num_nodes / 8;
      corners.resize(num_groups * 27);
      tbb::parallel_for(size_t{0}, num_groups, [&](size_t g) {
        uint32_t x, y, z;
        MortonDecode(level.keys[8 * g], &x, &y, &z);
        for (uint32_t i = 0; i < 27; ++i) {
          corners[27 * g + i] = MortonEncode(x + i % 3, y + (i / 3) % 3, z + i / 9);
        }
      });
    }
    SortUnique(&corners);
    level.corner_keys.Assign(std::move(corners), d);
    level.group_corners.resize((num_nodes + 7) / 8);
    tbb::parallel_for(size_t{0}, level.group_corners.size(), [&](size_t g) {
      uint32_t x, y, z;
      MortonDecode(level.keys[8 * g], &x, &y, &z);
      for (uint32_t l = 0; l < 27; ++l) {
        level.group_corners[g][l] = level.FindCorner(MortonEncode(x + l % 3, y + (l / 3) % 3, z + l / 9));
      }
    });
  }
  return tree;
}

}  // namespace meshloc::mesh::poisson
