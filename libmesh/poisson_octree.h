// The adaptive octree of the screened Poisson reconstruction (internal to
// poisson.cc and its tests).
//
// Flat arrays, one level per depth: the nodes of depth d are the cells of the
// 2^d x 2^d x 2^d grid over the unit cube that the tree holds, sorted by
// Morton key, so the 8 children of a node are consecutive at depth d+1.
// Every internal node has all 8 children, so every depth d >= 1 is a
// sequence of complete sibling groups and node n is child n % 8 of its
// parent: a depth stores one key per sibling group and the first child as a
// rank over one bit per node (NodeKeys, FirstChild: 1.6 bytes per node
// instead of 12; the tree is the largest structure the solve and the
// extraction hold). The corners of the nodes of each
// depth are stored once (sorted Morton keys of their integer grid
// coordinates in [0, 2^d]) with the node -> corner table the finite elements
// need, kept per sibling group (the 27 corners of the group's 3 x 3 x 3
// lattice: 13.5 indices per node instead of 8 per node and corner); the
// corner -> node incidence is built per depth by the solver while it solves
// that depth (it would be the largest table of the tree).
//
// Refinement follows the samples (memory proportional to the surface): each
// sample marks its cell at its own depth (the finest depth at which its cell
// still holds `samples_per_node` samples, so sparse regions stop refining
// early, as in Kazhdan & Hoppe 2013), every marked cell is dilated by one
// cell at its depth and all its ancestors are marked, and every depth up to
// `full_depth` is complete.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

namespace meshloc::mesh::poisson {

using Vec3d = Eigen::Vector3d;

constexpr int kMaxDepth = 16;

// Spreads the low 21 bits of v so that bit k lands on bit 3k.
inline uint64_t SpreadBits(uint64_t v) {
  v &= 0x1fffffULL;
  v = (v | (v << 32)) & 0x001f00000000ffffULL;
  v = (v | (v << 16)) & 0x001f0000ff0000ffULL;
  v = (v | (v << 8)) & 0x100f00f00f00f00fULL;
  v = (v | (v << 4)) & 0x10c30c30c30c30c3ULL;
  v = (v | (v << 2)) & 0x1249249249249249ULL;
  return v;
}

inline uint32_t CompactBits(uint64_t v) {
  v &= 0x1249249249249249ULL;
  v = (v | (v >> 2)) & 0x10c30c30c30c30c3ULL;
  v = (v | (v >> 4)) & 0x100f00f00f00f00fULL;
  v = (v | (v >> 8)) & 0x001f0000ff0000ffULL;
  v = (v | (v >> 16)) & 0x001f00000000ffffULL;
  v = (v | (v >> 32)) & 0x1fffffULL;
  return static_cast<uint32_t>(v);
}

// Interleaves the low 21 bits of x, y, z (x in the lowest bit). Inline: the
// lookups around every sample and corner encode their keys.
inline uint64_t MortonEncode(uint32_t x, uint32_t y, uint32_t z) {
  return SpreadBits(x) | (SpreadBits(y) << 1) | (SpreadBits(z) << 2);
}
inline void MortonDecode(uint64_t key, uint32_t* x, uint32_t* y, uint32_t* z) {
  *x = CompactBits(key);
  *y = CompactBits(key >> 1);
  *z = CompactBits(key >> 2);
}

// A radix index over a sorted array of keys of `key_bits` bits: where the
// keys of every value of their top bits start, with about 8 keys per bucket,
// so a lookup binary-searches a few keys in one or two cache lines instead
// of the whole array (these searches were a third of the reconstruction's
// time: the octree's corner tables, the solver's transfers between depths,
// the extraction's neighbours and corners). Costs half a byte per key.
// Inline: the splat and the transfers call it tens of millions of times.
struct SortedKeyIndex {
  std::vector<uint32_t> bucket_start;  // 2^bits + 1 entries
  int shift = 0;                       // key >> shift is the bucket

  template <typename Key>
  void Build(const std::vector<Key>& keys, int key_bits) {
    int bits = 0;
    while (bits < key_bits && bits < 24 && (size_t{8} << bits) < keys.size()) ++bits;
    shift = key_bits - bits;
    bucket_start.assign((size_t{1} << bits) + 1, 0);
    for (const Key key : keys) ++bucket_start[(uint64_t{key} >> shift) + 1];
    for (size_t b = 1; b < bucket_start.size(); ++b) bucket_start[b] += bucket_start[b - 1];
  }
  // Index of `key` in `keys` (the array it was built on), or -1.
  template <typename Key>
  int32_t Find(const std::vector<Key>& keys, uint64_t key) const {
    const uint64_t bucket = key >> shift;
    if (bucket + 1 >= bucket_start.size()) return -1;
    const Key* first = keys.data() + bucket_start[bucket];
    size_t count = bucket_start[bucket + 1] - bucket_start[bucket];
    // Branch-free lower bound (the buckets are short, the branches random).
    while (count > 1) {
      const size_t half = count / 2;
      first = uint64_t{first[half - 1]} < key ? first + half : first;
      count -= half;
    }
    if (count == 0 || uint64_t{*first} != key) return -1;
    return static_cast<int32_t>(first - keys.data());
  }
};

// The sorted Morton keys of one depth's nodes. Every internal node has all 8
// children, so every depth d >= 1 is a sequence of complete sibling groups
// and only the parent's key of each group is stored: node n's key is
// (group_key[n / 8] << 3) | (n % 8), 1 byte per node instead of 8. Depth 0
// is the root alone (key 0).
class NodeKeys {
 public:
  size_t size() const { return size_; }
  uint64_t operator[](size_t n) const { return (group_keys_[n >> 3] << 3) | (n & 7); }
  // Index of `key`, or -1.
  int32_t Find(uint64_t key) const {
    if (size_ == 1) return key == 0 ? 0 : -1;
    const int32_t g = index_.Find(group_keys_, key >> 3);
    return g < 0 ? -1 : 8 * g + static_cast<int32_t>(key & 7);
  }
  // `group_keys` sorted, unique; `depth` >= 1. Depth 0: Root().
  void Assign(std::vector<uint64_t> group_keys, int depth);
  void Root();
  size_t MemoryBytes() const;

 private:
  std::vector<uint64_t> group_keys_;
  SortedKeyIndex index_;
  size_t size_ = 0;
};

// The first child of every node (-1 for a leaf) as a rank over one bit per
// node: the children of the internal nodes fill the next depth in order, so
// the first child of the k-th internal node is node 8 k there. 5 bits per
// node instead of 32.
class FirstChild {
 public:
  int32_t operator[](size_t n) const {
    const unsigned mask = internal_[n >> 3], below = mask & ((1u << (n & 7)) - 1u);
    if (!((mask >> (n & 7)) & 1u)) return -1;
    return 8 * static_cast<int32_t>(internal_before_[n >> 3] + kBitCount[below]);
  }
  // internal[n]: whether node n has children.
  void Assign(const std::vector<bool>& internal);
  size_t MemoryBytes() const;

 private:
  // Bits set in a byte (std::popcount is a library call without -mpopcnt).
  static constexpr auto kBitCount = [] {
    std::array<uint8_t, 256> t{};
    for (int i = 1; i < 256; ++i) t[i] = static_cast<uint8_t>((i & 1) + t[i >> 1]);
    return t;
  }();

  std::vector<uint8_t> internal_;          // bit c of entry g: node 8 g + c is internal
  std::vector<uint32_t> internal_before_;  // internal nodes in the groups before g
};

// Sorted Morton keys of one depth's corners, 4 bytes each where they fit
// (3 (d + 1) <= 32 bits: depth <= 9), else 8.
class CornerKeys {
 public:
  size_t size() const { return narrow_.empty() ? wide_.size() : narrow_.size(); }
  uint64_t operator[](size_t k) const { return narrow_.empty() ? wide_[k] : narrow_[k]; }
  int32_t Find(uint64_t key) const { return narrow_.empty() ? index_.Find(wide_, key) : index_.Find(narrow_, key); }
  // `keys` sorted, unique, of 3 (depth + 1) bits.
  void Assign(std::vector<uint64_t> keys, int depth);
  size_t MemoryBytes() const;

 private:
  std::vector<uint32_t> narrow_;
  std::vector<uint64_t> wide_;
  SortedKeyIndex index_;
};

struct OctreeLevel {
  NodeKeys keys;           // the cells, in Morton order
  FirstChild first_child;  // index into the next level, -1 for a leaf
  CornerKeys corner_keys;  // the corners (integer coordinates in [0, 2^d])
  // group_corners[g][l]: the corner at lattice position l = lx + 3 ly + 9 lz
  // (l* in {0, 1, 2}) of the sibling group g (nodes 8g .. 8g+7, the cells
  // 2 p + {0, 1}^3 of the parent cell p); -1 where there is none (depth 0,
  // whose single node uses l* in {0, 1}).
  std::vector<std::array<int32_t, 27>> group_corners;

  // Corner i (i = bx + 2 by + 4 bz) of node n.
  int32_t NodeCorner(size_t n, int i) const {
    const int c = static_cast<int>(n & 7);
    return group_corners[n >> 3]
                        [((c & 1) + (i & 1)) + 3 * (((c >> 1) & 1) + ((i >> 1) & 1)) + 9 * ((c >> 2) + (i >> 2))];
  }
  std::array<int32_t, 8> NodeCorners(size_t n) const {
    std::array<int32_t, 8> out;
    for (int i = 0; i < 8; ++i) out[i] = NodeCorner(n, i);
    return out;
  }

  int32_t FindNode(uint64_t key) const { return keys.Find(key); }           // -1 if absent
  int32_t FindCorner(uint64_t key) const { return corner_keys.Find(key); }  // -1 if absent
};

struct Octree {
  int max_depth = 0;
  std::vector<OctreeLevel> levels;  // levels[d], d = 0 .. max_depth

  // Descends from the root to the leaf containing `p` (unit-cube
  // coordinates, clamped), recording the node index at every depth passed;
  // returns the leaf's depth. path[d] for d <= returned depth.
  int Descend(const Vec3d& p, std::array<int32_t, kMaxDepth + 1>* path) const;
  // The same for the integer point (x, y, z) of the depth `grid_depth` grid.
  int DescendGrid(uint32_t x, uint32_t y, uint32_t z, int grid_depth, std::array<int32_t, kMaxDepth + 1>* path) const;

  size_t NumNodes() const;
  size_t MemoryBytes() const;
};

// `points` in the unit cube; `sample_depth[i]` the depth at which sample i is
// inserted (<= max_depth). Deterministic.
Octree BuildOctree(const std::vector<Vec3d>& points,
                   const std::vector<int>& sample_depth,
                   int max_depth,
                   int full_depth);

// The three quadratic B-splines that are non-zero in a unit cell, at t in
// [0, 1]: local index a is the function centred a - 1 cells from the cell.
inline void QuadraticWeights(double t, double w[3]) {
  w[0] = 0.5 * (1.0 - t) * (1.0 - t);
  w[1] = 0.75 - (t - 0.5) * (t - 0.5);
  w[2] = 0.5 * t * t;
}

// The splat depth of every sample from a smooth density estimate, as
// PoissonRecon's (Kazhdan & Hoppe 2013, sec. 4.1). At depth k every sample
// adds the quadratic B-splines of the 27 depth-k cells around it,
// evaluated at itself, into those cells' weights; W_k(p_s) = sum_j
// B_j(p_s) weight_j / (19/32) estimates the samples in one depth-k cell of
// the surface around p_s (19/32 = sum_a b_a(1/2)^2: what a plane through
// the cells' centres gives per sample in a cell; the in-plane axes
// integrate to 1). The kernel is evaluated at k_s, the finest depth up to
// the kernel depth kd = max_depth - 2 (PoissonRecon's default) at which
// the 27 cells around the sample's hold at least 36 samples_per_node
// samples (a plane through them with 4 samples_per_node in each of its 9
// cells; the cells around, not the sample's own, so that a surface
// clipping a cell's corner is not taken for a sparse one), and the
// sample's depth D_s (where a cell holds samples_per_node) follows by the
// areal law, D = k_s + log4(W / samples_per_node), at most k_s + 2 below
// the kernel depth (the surface around the sample at k_s + 1 holds fewer
// than about 4 samples_per_node per cell). Below the kernel depth D does not
// depend on the requested depth, so a deeper --depth does not refine a
// sparse scan further. PoissonRecon walks from kd to coarser depths
// instead (the same rule); evaluating the kernel where the samples are
// sparser than its cells needs 27 cells per sample (seconds and gigabytes
// for 1 M points at depth 12). depths[s] = ceil(D_s) clamped to [0,
// max_depth]: where the normal is splatted and the tree refined.
// PoissonRecon splits the normal between ceil(D) and ceil(D) - 1;
// measured here, that smoothed the field too much (points->mesh at depth
// 8: kitten 8.1e-4 split, 5.2e-4 not, colmap 7.2e-4; building 0.072 /
// 0.066 / 0.073). areas[s] = 4^-D_s / samples_per_node (unclamped D): the
// surface a sample stands for. `points` in the unit cube, in Morton order
// of their cells (runs of one cell share their lookups). Deterministic.
void EstimateSplatDepths(const std::vector<Vec3d>& points,
                         int max_depth,
                         double samples_per_node,
                         std::vector<int>* depths,
                         std::vector<double>* areas);

// The same estimate D at arbitrary positions (any order; e.g. the mesh's
// vertices): the depth the samples around each query support, from the
// same kernel, levels and law as the samples' own, so a vertex on a
// sampled surface gets its samples' depth and a vertex of surface drawn
// across a hole a shallower one (PoissonRecon's --density is this estimate
// at the vertex). Unclamped (it may exceed max_depth). `points` as above.
std::vector<double> EstimateDensityDepths(const std::vector<Vec3d>& points,
                                          int max_depth,
                                          double samples_per_node,
                                          const std::vector<Vec3d>& queries);

// Cell coordinates of `p` at `depth`, clamped to the grid. Inline, with the
// grid size as an exact power of two instead of ldexp (it was 10 % of the
// reconstruction's time at depth 8 on 1 M points, called per sample and
// depth).
inline std::array<uint32_t, 3> CellOf(const Vec3d& p, int depth) {
  const double n = static_cast<double>(uint64_t{1} << depth);
  std::array<uint32_t, 3> c;
  for (int a = 0; a < 3; ++a) {
    const double v = std::floor(p[a] * n);
    c[a] = static_cast<uint32_t>(v < 0.0 ? 0.0 : (v > n - 1.0 ? n - 1.0 : v));
  }
  return c;
}

}  // namespace meshloc::mesh::poisson
