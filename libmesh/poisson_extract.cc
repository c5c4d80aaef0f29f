#include "libmesh/poisson_extract.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <deque>
#include <vector>

namespace meshloc::mesh::poisson {
namespace {

// Cube corners c = bx + 2 by + 4 bz; edge e = 4 axis + (bit of axis+1) +
// 2 (bit of axis+2); face f = 2 axis + side.
struct CubeTables {
  int edge_corner[12][2];  // low and high corner along the edge's axis
  int face_corner[6][4];   // counter-clockwise seen from outside the cube
  int face_edge[6][4];     // edge between face_corner i and i+1
  bool edges_share_face[12][12];
};

int EdgeOf(int c0, int c1) {
  const int diff = c0 ^ c1;
  const int axis = diff == 1 ? 0 : (diff == 2 ? 1 : 2);
  const int u = (axis + 1) % 3, v = (axis + 2) % 3;
  return 4 * axis + ((c0 >> u) & 1) + 2 * ((c0 >> v) & 1);
}

CubeTables MakeTables() {
  CubeTables t{};
  for (int axis = 0; axis < 3; ++axis) {
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    for (int code = 0; code < 4; ++code) {
      const int base = ((code & 1) << u) | (((code >> 1) & 1) << v);
      t.edge_corner[4 * axis + code][0] = base;
      t.edge_corner[4 * axis + code][1] = base | (1 << axis);
    }
    for (int side = 0; side < 2; ++side) {
      // (u, v) = (0,0), (1,0), (1,1), (0,1) is counter-clockwise seen from
      // +axis, since e_u x e_v = e_axis.
      const int uv[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
      int ring[4];
      for (int i = 0; i < 4; ++i) ring[i] = (side << axis) | (uv[i][0] << u) | (uv[i][1] << v);
      const int f = 2 * axis + side;
      for (int i = 0; i < 4; ++i) t.face_corner[f][i] = side == 1 ? ring[i] : ring[3 - i];
      for (int i = 0; i < 4; ++i) t.face_edge[f][i] = EdgeOf(t.face_corner[f][i], t.face_corner[f][(i + 1) % 4]);
    }
  }
  bool on_face[12][6] = {};
  for (int f = 0; f < 6; ++f) {
    for (int i = 0; i < 4; ++i) on_face[t.face_edge[f][i]][f] = true;
  }
  for (int a = 0; a < 12; ++a) {
    for (int b = 0; b < 12; ++b) {
      bool share = false;
      for (int f = 0; f < 6; ++f) share = share || (on_face[a][f] && on_face[b][f]);
      t.edges_share_face[a][b] = share;
    }
  }
  return t;
}

const CubeTables& Tables() {
  static const CubeTables tables = MakeTables();
  return tables;
}

// An open-addressing hash map from 64-bit grid keys (never all ones) to
// values, with linear probing, kept between 35 % and 70 % full: about half
// the memory of std::unordered_map's node per entry, which dominates the
// extraction's memory (one entry per visited cell, evaluated corner and
// crossed edge). Only looked up, never iterated, so its layout cannot
// change the output.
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

struct Empty {};

class Extractor {
 public:
  Extractor(const Octree& tree,
            const Solution& solution,
            int grid_depth,
            double iso,
            std::vector<Vec3d>* positions,
            std::vector<Face>* faces)
      : tree_(tree),
        solution_(solution),
        grid_depth_(grid_depth),
        size_(uint32_t{1} << grid_depth),
        iso_(iso),
        positions_(positions),
        faces_(faces),
        values_(1024),
        edge_vertices_(1024) {}

  void Run(const std::vector<Vec3d>& seeds, ExtractReport* report) {
    std::vector<uint64_t> seed_cells;
    seed_cells.reserve(seeds.size());
    for (const Vec3d& p : seeds) {
      const auto c = CellOf(p, grid_depth_);
      seed_cells.push_back(MortonEncode(c[0], c[1], c[2]));
    }
    std::sort(seed_cells.begin(), seed_cells.end());
    seed_cells.erase(std::unique(seed_cells.begin(), seed_cells.end()), seed_cells.end());
    FlatKeyMap<Empty> visited(seed_cells.size() * 2);
    std::deque<uint64_t> queue;
    for (uint64_t key : seed_cells) {
      if (visited.Insert(key, {})) queue.push_back(key);
      while (!queue.empty()) {
        const uint64_t cell = queue.front();
        queue.pop_front();
        uint32_t x, y, z;
        MortonDecode(cell, &x, &y, &z);
        const int crossing_faces = ProcessCell(x, y, z);
        ++report->cells_visited;
        for (int f = 0; f < 6; ++f) {
          if (!((crossing_faces >> f) & 1)) continue;
          const int axis = f / 2;
          int64_t n[3] = {x, y, z};
          n[axis] += (f & 1) ? 1 : -1;
          if (n[axis] < 0 || n[axis] >= static_cast<int64_t>(size_)) continue;
          const uint64_t next =
              MortonEncode(static_cast<uint32_t>(n[0]), static_cast<uint32_t>(n[1]), static_cast<uint32_t>(n[2]));
          if (visited.Insert(next, {})) queue.push_back(next);
        }
      }
    }
    report->corner_evaluations = values_.size();
  }

 private:
  double CornerValue(uint32_t x, uint32_t y, uint32_t z) {
    const uint64_t key = MortonEncode(x, y, z);
    if (const double* cached = values_.Find(key)) return *cached;
    double v;
    if (x == 0 || y == 0 || z == 0 || x == size_ || y == size_ || z == size_) {
      v = iso_ + 1.0;  // the cube's boundary is outside
    } else {
      v = EvaluateImplicitGrid(tree_, solution_, x, y, z, grid_depth_);
    }
    values_.Insert(key, v);
    return v;
  }

  uint32_t EdgeVertex(uint32_t x, uint32_t y, uint32_t z, int edge, const double* values) {
    const auto& t = Tables();
    const int lo = t.edge_corner[edge][0], hi = t.edge_corner[edge][1];
    const uint32_t cx = x + (lo & 1), cy = y + ((lo >> 1) & 1), cz = z + (lo >> 2);
    const uint64_t key = (MortonEncode(cx, cy, cz) << 2) | static_cast<uint64_t>(edge / 4);
    if (const uint32_t* cached = edge_vertices_.Find(key)) return *cached;
    const double f0 = values[lo], f1 = values[hi];
    const double s = std::clamp((iso_ - f0) / (f1 - f0), 0.0, 1.0);
    Vec3d p(cx, cy, cz);
    p[edge / 4] += s;
    positions_->push_back(p / static_cast<double>(size_));
    const uint32_t index = static_cast<uint32_t>(positions_->size() - 1);
    edge_vertices_.Insert(key, index);
    return index;
  }

  // Emits the triangles of cell (x, y, z); returns a bit mask of the faces
  // with a sign change.
  int ProcessCell(uint32_t x, uint32_t y, uint32_t z) {
    const auto& t = Tables();
    double values[8];
    bool inside[8];
    int num_inside = 0;
    for (int c = 0; c < 8; ++c) {
      values[c] = CornerValue(x + (c & 1), y + ((c >> 1) & 1), z + (c >> 2));
      inside[c] = values[c] < iso_;
      num_inside += inside[c];
    }
    if (num_inside == 0 || num_inside == 8) return 0;

    int next[12];
    std::fill(next, next + 12, -1);
    int crossing_faces = 0;
    for (int f = 0; f < 6; ++f) {
      const int* q = t.face_corner[f];
      bool in[4];
      for (int i = 0; i < 4; ++i) in[i] = inside[q[i]];
      int crossings = 0;
      for (int i = 0; i < 4; ++i) crossings += in[i] != in[(i + 1) % 4];
      if (crossings == 0) continue;
      crossing_faces |= 1 << f;
      bool joined = false;
      if (crossings == 4) {
        double v[4] = {values[q[0]], values[q[1]], values[q[2]], values[q[3]]};
        std::sort(v, v + 4);
        joined = ((v[0] + v[1]) + (v[2] + v[3])) * 0.25 < iso_;
      }
      for (int i = 0; i < 4; ++i) {
        // A segment starts where the counter-clockwise walk enters the
        // inside and ends where it leaves it.
        if (in[i] || !in[(i + 1) % 4]) continue;
        int end;
        if (crossings == 2) {
          end = -1;
          for (int j = 0; j < 4; ++j) {
            if (in[j] && !in[(j + 1) % 4]) end = j;
          }
        } else {
          end = joined ? (i + 3) % 4 : (i + 1) % 4;
        }
        next[t.face_edge[f][i]] = t.face_edge[f][end];
      }
    }

    bool used[12] = {};
    int cycle_edges[12];
    uint32_t cycle[12];
    for (int e = 0; e < 12; ++e) {
      if (next[e] < 0 || used[e]) continue;
      int k = 0;
      int cur = e;
      while (cur >= 0 && !used[cur] && k < 12) {
        used[cur] = true;
        cycle_edges[k] = cur;
        cycle[k] = EdgeVertex(x, y, z, cur, values);
        ++k;
        cur = next[cur];
      }
      assert(cur == e);
      if (k < 3) continue;
      if (k == 3) {
        faces_->push_back({cycle[0], cycle[1], cycle[2]});
        continue;
      }
      bool fan = true;
      for (int i = 2; i + 1 < k; ++i) fan = fan && !t.edges_share_face[cycle_edges[0]][cycle_edges[i]];
      if (fan) {
        for (int i = 1; i + 1 < k; ++i) faces_->push_back({cycle[0], cycle[i], cycle[i + 1]});
      } else {
        Vec3d centroid = Vec3d::Zero();
        for (int i = 0; i < k; ++i) centroid += (*positions_)[cycle[i]];
        positions_->push_back(centroid / k);
        const uint32_t c = static_cast<uint32_t>(positions_->size() - 1);
        for (int i = 0; i < k; ++i) faces_->push_back({cycle[i], cycle[(i + 1) % k], c});
      }
    }
    return crossing_faces;
  }

  const Octree& tree_;
  const Solution& solution_;
  const int grid_depth_;
  const uint32_t size_;
  const double iso_;
  std::vector<Vec3d>* positions_;
  std::vector<Face>* faces_;
  FlatKeyMap<double> values_;
  FlatKeyMap<uint32_t> edge_vertices_;
};

}  // namespace

void ExtractIsoSurface(const Octree& tree,
                       const Solution& solution,
                       const std::vector<Vec3d>& seeds,
                       int grid_depth,
                       double iso_value,
                       std::vector<Vec3d>* positions,
                       std::vector<Face>* faces,
                       ExtractReport* report) {
  positions->clear();
  faces->clear();
  Extractor extractor(tree, solution, grid_depth, iso_value, positions, faces);
  extractor.Run(seeds, report);
}

}  // namespace meshloc::mesh::poisson
