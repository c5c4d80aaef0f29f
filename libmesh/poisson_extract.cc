#include "libmesh/poisson_extract.h"

#include <malloc.h>

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <deque>
#include <vector>

namespace meshloc::mesh::poisson {
namespace {

// An open-addressing hash map from 64-bit keys (never all ones) to values,
// with linear probing, kept between 35 % and 70 % full: about half the
// memory of std::unordered_map's node per entry, which dominates the
// extraction's memory (one entry per visited leaf, evaluated corner and
// crossed edge). Only looked up, never iterated, so its layout cannot change
// the output.
template <typename V>
class FlatKeyMap {
 public:
  static constexpr uint64_t kEmpty = ~uint64_t{0};

  explicit FlatKeyMap(size_t expected) {
    size_t capacity = 16;
    while (capacity * 7 < expected * 10) capacity *= 2;
    keys_.assign(capacity, kEmpty);
    values_.resize(capacity);
  }
  // The value of `key`, or nullptr.
  const V* Find(uint64_t key) const {
    for (size_t i = Slot(key);; i = (i + 1) & (keys_.size() - 1)) {
      if (keys_[i] == key) return &values_[i];
      if (keys_[i] == kEmpty) return nullptr;
    }
  }
  // Inserts (key, value) unless present; returns whether it inserted.
  bool Insert(uint64_t key, const V& value) {
    assert(key != kEmpty);
    if ((size_ + 1) * 10 > keys_.size() * 7) Grow();
    for (size_t i = Slot(key);; i = (i + 1) & (keys_.size() - 1)) {
      if (keys_[i] == key) return false;
      if (keys_[i] == kEmpty) {
        keys_[i] = key;
        values_[i] = value;
        ++size_;
        return true;
      }
    }
  }
  size_t size() const { return size_; }

 private:
  size_t Slot(uint64_t key) const {
    // Fibonacci hashing: Morton keys of neighbours differ in low bits.
    return static_cast<size_t>((key * 0x9E3779B97F4A7C15ULL) >> 20) & (keys_.size() - 1);
  }
  void Grow() {
    std::vector<uint64_t> old_keys(keys_.size() * 2, kEmpty);
    std::vector<V> old_values(values_.size() * 2);
    old_keys.swap(keys_);
    old_values.swap(values_);
    size_ = 0;
    for (size_t i = 0; i < old_keys.size(); ++i) {
      if (old_keys[i] != kEmpty) Insert(old_keys[i], old_values[i]);
    }
  }

  std::vector<uint64_t> keys_;
  std::vector<V> values_;
  size_t size_ = 0;
};

// A direct-mapped cache of the corner values: a value evicted by a
// colliding key is computed again the next time, bit for bit the same (it
// is read from the solution), so the cache bounds the memory without
// changing the output. The extraction walks the surface breadth first, so a
// value is reused within a short window (the leaves around the front): an
// unbounded map of every evaluated corner was the extraction's largest table
// (67 MB for the 2.5 M corners of the 300 k sphere at depth 10).
class CornerValueCache {
 public:
  static constexpr uint64_t kEmpty = ~uint64_t{0};

  explicit CornerValueCache(size_t capacity) : entries_(capacity, Entry{kEmpty, 0.0}) {
    assert((capacity & (capacity - 1)) == 0);
  }
  const double* Find(uint64_t key) const {
    const Entry& e = entries_[Slot(key)];
    return e.key == key ? &e.value : nullptr;
  }
  void Insert(uint64_t key, double value) { entries_[Slot(key)] = {key, value}; }

 private:
  struct Entry {
    uint64_t key;
    double value;
  };
  // The low bits of the Morton key, folded with the high ones: the corners
  // of one leaf and of its neighbours land in nearby slots (the lookups are
  // mostly cache misses), while far-apart corners that share their low
  // bits, and the corners of coarse leaves (whose low bits are zero),
  // spread over the table.
  size_t Slot(uint64_t key) const {
    return static_cast<size_t>(key ^ (key >> 20) ^ (key >> 40)) & (entries_.size() - 1);
  }
  std::vector<Entry> entries_;
};

// One bit per node of every depth (the visited leaves, the seed leaves):
// 1/8 byte per node instead of a hash entry per leaf.
class NodeBits {
 public:
  explicit NodeBits(const Octree& tree) {
    for (const auto& level : tree.levels) bits_.emplace_back((level.keys.size() + 63) / 64, 0);
  }
  bool Test(int depth, int32_t node) const { return (bits_[depth][node >> 6] >> (node & 63)) & 1; }
  // Sets the bit; returns whether it was clear.
  bool Set(int depth, int32_t node) {
    uint64_t& word = bits_[depth][node >> 6];
    const uint64_t mask = uint64_t{1} << (node & 63);
    if (word & mask) return false;
    word |= mask;
    return true;
  }

 private:
  std::vector<std::vector<uint64_t>> bits_;
};

using Point = std::array<uint32_t, 3>;  // a point of the finest (depth D) grid

// A finest edge: not split by any cell around it. `lo` is its lower end on
// the depth-D grid; it is an edge of a depth-`depth` node.
struct SubEdge {
  Point lo;
  int axis;
  int depth;
};

// A crossing of the iso-surface on a finest edge, as a leaf sees it.
struct Crossing {
  uint64_t key;     // the finest edge (global)
  uint32_t vertex;  // output vertex index
  uint8_t faces;    // bit f: lies on face f (2 axis + side) of the leaf
};

struct Segment {
  Crossing from, to;
};

uint64_t LeafKey(int depth, int32_t node) {
  return (static_cast<uint64_t>(depth) << 32) | static_cast<uint32_t>(node);
}

class Extractor {
 public:
  Extractor(
      const Octree& tree, const Solution& solution, double iso, std::vector<Vec3d>* positions, std::vector<Face>* faces)
      : tree_(tree),
        solution_(solution),
        depth_(tree.max_depth),
        size_(uint32_t{1} << tree.max_depth),
        iso_(iso),
        positions_(positions),
        faces_(faces),
        values_(CacheCapacity(tree)),
        edge_vertices_(1024) {}

  void Run(const std::vector<Vec3d>& seeds, ExtractReport* report) {
    // The seed leaves are walked in (depth, node) order, each followed by a
    // breadth-first walk over the sign changes.
    NodeBits seed_leaves(tree_), visited(tree_);
    size_t num_seeds = 0;
    std::array<int32_t, kMaxDepth + 1> path;
    for (const Vec3d& p : seeds) {
      const int d = tree_.Descend(p, &path);
      num_seeds += seed_leaves.Set(d, path[d]) ? 1 : 0;
    }
    // The output grows to a few vertices per seed leaf (1-5 measured: fused
    // 1.0, the sphere at depth 8 1.6, at depth 10 4.6). Reserving a
    // generous bound once avoids the copies of repeated growth, whose old
    // and new arrays coexist; capacity never written costs no resident
    // memory.
    positions_->reserve(8 * num_seeds + 1024);
    faces_->reserve(16 * num_seeds + 2048);
    std::deque<uint64_t> queue;
    for (int d = 0; d <= depth_; ++d) {
      const int32_t num_nodes = static_cast<int32_t>(tree_.levels[d].keys.size());
      for (int32_t node = 0; node < num_nodes; ++node) {
        if (!seed_leaves.Test(d, node) || !visited.Set(d, node)) continue;
        queue.push_back(LeafKey(d, node));
        while (!queue.empty()) {
          const uint64_t leaf = queue.front();
          queue.pop_front();
          neighbours_.clear();
          ProcessLeaf(static_cast<int>(leaf >> 32), static_cast<int32_t>(leaf & 0xffffffffu));
          ++report->cells_visited;
          for (uint64_t next : neighbours_) {
            if (visited.Set(static_cast<int>(next >> 32), static_cast<int32_t>(next & 0xffffffffu))) {
              queue.push_back(next);
            }
          }
        }
      }
    }
    report->corner_evaluations = corner_evaluations_;
  }

 private:
  // The node at depth e with cell coordinates (x, y, z), or -1 (none, or
  // outside the grid). The current leaf's 3 x 3 x 3 neighbourhood at its
  // own depth, where almost all lookups fall, is looked up once per leaf.
  int32_t NodeAt(int e, int64_t x, int64_t y, int64_t z) const {
    if (e == leaf_depth_) {
      const int64_t ox = x - leaf_cell_[0] + 1, oy = y - leaf_cell_[1] + 1, oz = z - leaf_cell_[2] + 1;
      if (ox >= 0 && ox < 3 && oy >= 0 && oy < 3 && oz >= 0 && oz < 3) return block_[ox + 3 * oy + 9 * oz];
    }
    return FindNodeAt(e, x, y, z);
  }
  int32_t FindNodeAt(int e, int64_t x, int64_t y, int64_t z) const {
    const int64_t n = int64_t{1} << e;
    if (x < 0 || y < 0 || z < 0 || x >= n || y >= n || z >= n) return -1;
    return tree_.levels[e].FindNode(
        MortonEncode(static_cast<uint32_t>(x), static_cast<uint32_t>(y), static_cast<uint32_t>(z)));
  }
  // Fills block_ for the leaf `node` at depth d with cell c: siblings are
  // found from the node's index (8 siblings are consecutive), the rest by
  // search.
  void FillBlock(int d, int32_t node, const std::array<int64_t, 3>& c) {
    leaf_depth_ = d;
    leaf_cell_ = c;
    const int32_t first_sibling = d == 0 ? node : (node & ~int32_t{7});
    for (int i = 0; i < 27; ++i) {
      const int64_t q[3] = {c[0] + i % 3 - 1, c[1] + (i / 3) % 3 - 1, c[2] + i / 9 - 1};
      bool sibling = d > 0;
      int child = 0;
      for (int a = 0; a < 3 && sibling; ++a) {
        sibling = q[a] >= 0 && (q[a] >> 1) == (c[a] >> 1);
        child |= static_cast<int>(q[a] & 1) << a;
      }
      block_[i] = sibling ? first_sibling + child : FindNodeAt(d, q[0], q[1], q[2]);
    }
  }
  // Whether the depth-e cell c lies inside the current leaf (which has no
  // children, so no such cell is a node other than the leaf itself).
  bool InsideLeaf(int e, const std::array<int64_t, 3>& c) const {
    if (e < leaf_depth_) return false;
    const int shift = e - leaf_depth_;
    return (c[0] >> shift) == leaf_cell_[0] && (c[1] >> shift) == leaf_cell_[1] && (c[2] >> shift) == leaf_cell_[2];
  }
  bool Internal(int e, int32_t node) const { return node >= 0 && e < depth_ && tree_.levels[e].first_child[node] >= 0; }

  // f at a grid point that is a corner of some node of depth `known`. The
  // value is read at the finest depth whose nodes have the point as a
  // corner: there it is the stored total solution (no finer hat is nonzero
  // at a point that is no finer node's corner; degree 2: the 8 incident
  // cells' coefficients there, and no finer function reaches the point
  // either), so the value depends only on the point and every leaf that
  // uses it agrees bit for bit. Cached.
  double CornerValue(const Point& p, int known) {
    const uint64_t key = MortonEncode(p[0], p[1], p[2]);
    if (const double* cached = values_.Find(key)) return *cached;
    ++corner_evaluations_;
    double v;
    if (p[0] == 0 || p[1] == 0 || p[2] == 0 || p[0] == size_ || p[1] == size_ || p[2] == size_) {
      v = iso_ + 1.0;  // the cube's boundary is outside
    } else {
      int e = known;
      int32_t index = CornerIndex(p, e);
      assert(index >= 0);
      while (e < depth_) {
        const int32_t finer = CornerIndex(p, e + 1);
        if (finer < 0) break;
        ++e;
        index = finer;
      }
      if (solution_.degree == 2) {
        const int shift = depth_ - e;
        v = Degree2CornerValue(tree_, solution_, e, p[0] >> shift, p[1] >> shift, p[2] >> shift);
      } else {
        v = solution_.values[e][index];
      }
    }
    values_.Insert(key, v);
    return v;
  }
  int32_t CornerIndex(const Point& p, int e) const {
    const int shift = depth_ - e;
    return tree_.levels[e].FindCorner(MortonEncode(p[0] >> shift, p[1] >> shift, p[2] >> shift));
  }

  // Degree 2: f along a finest edge is one quadratic (no finer function
  // reaches the edge), through f0, the midpoint value and f1; its crossing
  // of the iso-value in [0, 1] (one, as f0 and f1 lie on either side) instead
  // of the linear guess. Computed once per edge (the crossing is keyed by
  // the edge), so both leaves see the same vertex.
  double QuadraticRoot(const SubEdge& edge, double f0, double f1, double linear) const {
    const int shift = depth_ - edge.depth;
    const double fm = Degree2EdgeMidValue(
        tree_, solution_, edge.depth, edge.lo[0] >> shift, edge.lo[1] >> shift, edge.lo[2] >> shift, edge.axis);
    // g(s) = f(s) - iso = c + b s + a s^2.
    const double c = f0 - iso_;
    const double a = 2.0 * (f1 + f0 - 2.0 * fm);
    const double b = (f1 - f0) - a;
    if (std::abs(a) <= 1e-12 * (std::abs(b) + std::abs(c))) return linear;
    const double disc = b * b - 4.0 * a * c;
    if (!(disc >= 0.0)) return linear;
    // The numerically stable pair of roots.
    const double root = std::sqrt(disc);
    const double qq = -0.5 * (b + (b >= 0.0 ? root : -root));
    double best = linear, best_gap = INFINITY;
    for (const double s : {qq / a, qq != 0.0 ? c / qq : INFINITY}) {
      if (!(s >= 0.0 && s <= 1.0)) continue;
      const double gap = std::abs(s - linear);
      if (gap < best_gap) {
        best_gap = gap;
        best = s;
      }
    }
    return best;
  }

  // Appends the finest edges of the depth-e edge from the depth-e grid
  // point q along `axis`, in increasing order: the edge is split where one
  // of the (up to 4) depth-e cells around it has children.
  void FinestEdges(int e, const std::array<int64_t, 3>& q, int axis, std::vector<SubEdge>* out) const {
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    bool split = false;
    for (int k = 0; k < 4 && !split && e < depth_; ++k) {
      std::array<int64_t, 3> c = q;
      c[u] -= (k & 1) ? 0 : 1;
      c[v] -= (k & 2) ? 0 : 1;
      if (InsideLeaf(e, c)) continue;  // the leaf itself or a cell of it: no children
      split = Internal(e, NodeAt(e, c[0], c[1], c[2]));
    }
    if (!split) {
      const int shift = depth_ - e;
      out->push_back({{static_cast<uint32_t>(q[0] << shift),
                       static_cast<uint32_t>(q[1] << shift),
                       static_cast<uint32_t>(q[2] << shift)},
                      axis,
                      e});
      return;
    }
    std::array<int64_t, 3> half = {2 * q[0], 2 * q[1], 2 * q[2]};
    FinestEdges(e + 1, half, axis, out);
    half[axis] += 1;
    FinestEdges(e + 1, half, axis, out);
  }

  uint32_t EdgeVertex(const SubEdge& edge) {
    const uint64_t key = (MortonEncode(edge.lo[0], edge.lo[1], edge.lo[2]) << 2) | static_cast<uint64_t>(edge.axis);
    if (const uint32_t* cached = edge_vertices_.Find(key)) return *cached;
    Point hi = edge.lo;
    const uint32_t length = uint32_t{1} << (depth_ - edge.depth);
    hi[edge.axis] += length;
    const double f0 = CornerValue(edge.lo, edge.depth), f1 = CornerValue(hi, edge.depth);
    double s = std::clamp((iso_ - f0) / (f1 - f0), 0.0, 1.0);
    if (solution_.degree == 2) s = QuadraticRoot(edge, f0, f1, s);
    Vec3d p(edge.lo[0], edge.lo[1], edge.lo[2]);
    p[edge.axis] += s * length;
    positions_->push_back(p / static_cast<double>(size_));
    const uint32_t index = static_cast<uint32_t>(positions_->size() - 1);
    edge_vertices_.Insert(key, index);
    return index;
  }

  // The segments of the finest face at depth e in the plane `plane` (depth-e
  // grid coordinate along `axis`) with lower corner (u0, v0), as the current
  // leaf sees it: the face is on the leaf's -axis (side 0) or +axis (side 1)
  // boundary, oriented counter-clockwise seen from outside the leaf.
  // Appends to segments_; returns whether the face has a sign change.
  bool FaceSegments(int e, int axis, int side, int64_t plane, int64_t u0, int64_t v0) {
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    // (u, v) = (0,0), (1,0), (1,1), (0,1) is counter-clockwise seen from
    // +axis (e_u x e_v = e_axis); reversed for a face looking to -axis.
    static constexpr int kRing[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
    std::array<std::array<int64_t, 3>, 4> ring;
    for (int i = 0; i < 4; ++i) {
      const int r = side == 1 ? i : 3 - i;
      ring[i][axis] = plane;
      ring[i][u] = u0 + kRing[r][0];
      ring[i][v] = v0 + kRing[r][1];
    }
    polygon_.clear();
    forward_.clear();
    for (int i = 0; i < 4; ++i) {
      const auto& a = ring[i];
      const auto& b = ring[(i + 1) % 4];
      const int along = a[u] != b[u] ? u : v;
      const bool increasing = b[along] > a[along];
      const size_t begin = polygon_.size();
      FinestEdges(e, increasing ? a : b, along, &polygon_);
      if (!increasing) std::reverse(polygon_.begin() + static_cast<std::ptrdiff_t>(begin), polygon_.end());
      forward_.resize(polygon_.size(), increasing);
    }
    // Vertex j is the start of edge j in the walk.
    const size_t m = polygon_.size();
    inside_.resize(m);
    for (size_t j = 0; j < m; ++j) {
      const SubEdge& edge = polygon_[j];
      Point start = edge.lo;
      if (!forward_[j]) start[edge.axis] += uint32_t{1} << (depth_ - edge.depth);
      inside_[j] = CornerValue(start, edge.depth) < iso_;
    }
    crossings_.clear();
    for (size_t j = 0; j < m; ++j) {
      if (inside_[j] != inside_[(j + 1) % m]) crossings_.push_back(j);
    }
    if (crossings_.empty()) return false;
    // Crossings alternate between entering (outside -> inside along the
    // counter-clockwise walk) and leaving. Each segment runs from an
    // entering crossing to a leaving one: the next one (cutting off the
    // inside runs) or, where the face's centre is inside, the previous one
    // (cutting off the outside runs). The centre is the bilinear value of
    // the face's corners summed in sorted order, and both choices pair the
    // same crossings whichever side the face is seen from, so the two
    // leaves sharing the face produce the same segments, reversed.
    bool joined = false;
    const size_t k = crossings_.size();
    if (k > 2) {
      double c[4];
      for (int i = 0; i < 4; ++i) {
        const int shift = depth_ - e;
        const Point p = {static_cast<uint32_t>(ring[i][0] << shift),
                         static_cast<uint32_t>(ring[i][1] << shift),
                         static_cast<uint32_t>(ring[i][2] << shift)};
        c[i] = CornerValue(p, e);
      }
      std::sort(c, c + 4);
      joined = ((c[0] + c[1]) + (c[2] + c[3])) * 0.25 < iso_;
    }
    for (size_t t = 0; t < k; ++t) {
      const size_t j = crossings_[t];
      if (inside_[j]) continue;  // leaving
      const size_t partner = joined ? crossings_[(t + k - 1) % k] : crossings_[(t + 1) % k];
      segments_.push_back({MakeCrossing(polygon_[j]), MakeCrossing(polygon_[partner])});
    }
    return true;
  }

  Crossing MakeCrossing(const SubEdge& edge) {
    Crossing c;
    c.key = (MortonEncode(edge.lo[0], edge.lo[1], edge.lo[2]) << 2) | static_cast<uint64_t>(edge.axis);
    c.vertex = EdgeVertex(edge);
    c.faces = 0;
    for (int b = 0; b < 3; ++b) {
      if (b == edge.axis) continue;
      if (edge.lo[b] == leaf_lo_[b]) c.faces |= static_cast<uint8_t>(1 << (2 * b));
      if (edge.lo[b] == leaf_lo_[b] + leaf_size_) c.faces |= static_cast<uint8_t>(1 << (2 * b + 1));
    }
    return c;
  }

  // The part of the leaf's face (axis, side) across from the depth-e cell q:
  // split into the faces of q's children next to the leaf where q has
  // children, otherwise one finest face whose other leaf is q (or the
  // coarser leaf containing it).
  // `node`: q's node index (-1 if there is none).
  void TileFace(int e, const std::array<int64_t, 3>& q, int32_t node, int axis, int side) {
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    if (Internal(e, node)) {
      const int32_t first_child = tree_.levels[e].first_child[node];
      for (int k = 0; k < 4; ++k) {
        std::array<int64_t, 3> child = {2 * q[0], 2 * q[1], 2 * q[2]};
        child[axis] += side == 1 ? 0 : 1;
        child[u] += k & 1;
        child[v] += k >> 1;
        const int32_t index =
            first_child + static_cast<int32_t>((child[0] & 1) | ((child[1] & 1) << 1) | ((child[2] & 1) << 2));
        TileFace(e + 1, child, index, axis, side);
      }
      return;
    }
    const int64_t plane = side == 1 ? q[axis] : q[axis] + 1;
    if (!FaceSegments(e, axis, side, plane, q[u], q[v])) return;
    const int64_t n = int64_t{1} << e;
    if (q[axis] < 0 || q[axis] >= n) return;  // the cube's boundary
    if (node >= 0) {
      neighbours_.push_back(LeafKey(e, node));
    } else {
      std::array<int32_t, kMaxDepth + 1> path;
      const int d = tree_.DescendGrid(
          static_cast<uint32_t>(q[0]), static_cast<uint32_t>(q[1]), static_cast<uint32_t>(q[2]), e, &path);
      neighbours_.push_back(LeafKey(d, path[d]));
    }
  }

  void ProcessLeaf(int d, int32_t node) {
    std::array<int64_t, 3> c;
    {
      uint32_t x, y, z;
      MortonDecode(tree_.levels[d].keys[node], &x, &y, &z);
      c = {x, y, z};
    }
    const int shift = depth_ - d;
    leaf_size_ = uint32_t{1} << shift;
    for (int a = 0; a < 3; ++a) leaf_lo_[a] = static_cast<uint32_t>(c[a] << shift);
    // Shortcut (degree 1): on the leaf's faces the function is bilinear in the leaf's
    // corner values (finer nodes across a face add no hat on it), and every
    // finer value on them is an average of coarser ones, so corners of one
    // sign with a margin far above the rounding of those averages mean no
    // sign change anywhere on the leaf's boundary.
    bool any_inside = false, any_outside = false;
    double min_gap = INFINITY, max_abs = std::abs(iso_);
    for (int i = 0; i < 8; ++i) {
      Point p = leaf_lo_;
      for (int a = 0; a < 3; ++a) p[a] += ((i >> a) & 1) ? leaf_size_ : 0;
      const double value = CornerValue(p, d);
      (value < iso_ ? any_inside : any_outside) = true;
      min_gap = std::min(min_gap, std::abs(value - iso_));
      max_abs = std::max(max_abs, std::abs(value));
    }
    const bool one_sign = !(any_inside && any_outside) && min_gap > 1e-9 * max_abs;
    if (one_sign && solution_.degree == 1) return;

    FillBlock(d, node, c);
    // Degree 2: f on the leaf's faces is quadratic, so the finer values
    // across a face or edge (where a neighbour has children) need not share
    // the corners' sign; the shortcut holds only where no neighbour is
    // subdivided (then the leaf's 8 corners are all its boundary's values).
    if (one_sign) {
      bool finer_neighbour = false;
      for (int i = 0; i < 27 && !finer_neighbour; ++i) finer_neighbour = i != 13 && Internal(d, block_[i]);
      if (!finer_neighbour) return;
    }
    segments_.clear();
    for (int f = 0; f < 6; ++f) {
      const int axis = f / 2, side = f & 1;
      std::array<int64_t, 3> q = c;
      q[axis] += side == 1 ? 1 : -1;
      TileFace(d, q, NodeAt(d, q[0], q[1], q[2]), axis, side);
    }
    if (segments_.empty()) return;
    // Chain the segments into cycles: every crossing starts one segment and
    // ends one (it lies on a finest edge between two faces of the leaf's
    // boundary, which see it in opposite directions).
    order_.resize(segments_.size());
    for (size_t i = 0; i < order_.size(); ++i) order_[i] = static_cast<uint32_t>(i);
    std::sort(order_.begin(), order_.end(), [&](uint32_t a, uint32_t b) {
      return segments_[a].from.key < segments_[b].from.key;
    });
    used_.assign(segments_.size(), false);
    for (size_t s = 0; s < segments_.size(); ++s) {
      if (used_[s]) continue;
      cycle_.clear();
      size_t cur = s;
      while (!used_[cur]) {
        used_[cur] = true;
        cycle_.push_back(segments_[cur].from);
        const uint64_t next_key = segments_[cur].to.key;
        auto it = std::lower_bound(order_.begin(), order_.end(), next_key, [&](uint32_t a, uint64_t key) {
          return segments_[a].from.key < key;
        });
        if (it == order_.end() || segments_[*it].from.key != next_key) break;
        cur = *it;
      }
      assert(cur == s);
      Triangulate();
    }
  }

  // A cycle of k crossings: a triangle, a fan from its first vertex when no
  // fan diagonal joins two crossings on one face of the leaf (such a
  // diagonal could also be an edge of the leaf across that face), else a
  // fan around an added centroid vertex. Diagonals through the leaf's
  // interior belong to this leaf only, so the mesh stays manifold.
  void Triangulate() {
    const size_t k = cycle_.size();
    if (k < 3) return;
    if (k == 3) {
      faces_->push_back({cycle_[0].vertex, cycle_[1].vertex, cycle_[2].vertex});
      return;
    }
    bool fan = true;
    for (size_t i = 2; i + 1 < k && fan; ++i) fan = (cycle_[0].faces & cycle_[i].faces) == 0;
    if (fan) {
      for (size_t i = 1; i + 1 < k; ++i) faces_->push_back({cycle_[0].vertex, cycle_[i].vertex, cycle_[i + 1].vertex});
      return;
    }
    Vec3d centroid = Vec3d::Zero();
    for (const Crossing& c : cycle_) centroid += (*positions_)[c.vertex];
    positions_->push_back(centroid / static_cast<double>(k));
    const uint32_t center = static_cast<uint32_t>(positions_->size() - 1);
    for (size_t i = 0; i < k; ++i) faces_->push_back({cycle_[i].vertex, cycle_[(i + 1) % k].vertex, center});
  }

  const Octree& tree_;
  const Solution& solution_;
  const int depth_;
  const uint32_t size_;
  const double iso_;
  std::vector<Vec3d>* positions_;
  std::vector<Face>* faces_;
  // A power of two near the number of nodes, at most 2^20 (16 MB).
  static size_t CacheCapacity(const Octree& tree) {
    size_t capacity = 1024;
    while (capacity < (size_t{1} << 20) && capacity < tree.NumNodes()) capacity *= 2;
    return capacity;
  }

  CornerValueCache values_;
  FlatKeyMap<uint32_t> edge_vertices_;
  size_t corner_evaluations_ = 0;
  // Per-leaf scratch, reused.
  int leaf_depth_ = -1;
  std::array<int64_t, 3> leaf_cell_{};
  std::array<int32_t, 27> block_{};
  Point leaf_lo_{};
  uint32_t leaf_size_ = 0;
  std::vector<uint64_t> neighbours_;
  std::vector<SubEdge> polygon_;
  std::vector<bool> forward_, inside_, used_;
  std::vector<size_t> crossings_;
  std::vector<Segment> segments_;
  std::vector<uint32_t> order_;
  std::vector<Crossing> cycle_;
};

}  // namespace

void ExtractIsoSurface(const Octree& tree,
                       const Solution& solution,
                       const std::vector<Vec3d>& seeds,
                       double iso_value,
                       std::vector<Vec3d>* positions,
                       std::vector<Face>* faces,
                       ExtractReport* report) {
  positions->clear();
  faces->clear();
  // The solve frees its per-depth buffers, but glibc keeps freed blocks
  // below its (dynamically raised) mmap threshold in the heap; handing them
  // back here keeps them from adding to the extraction's peak (sphere at
  // depth 10: 100 MB of such blocks).
  malloc_trim(0);
  Extractor extractor(tree, solution, iso_value, positions, faces);
  extractor.Run(seeds, report);
}

}  // namespace meshloc::mesh::poisson
