#include "libmesh/simplify.h"

#include <sys/mman.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>
#include <tbb/task_arena.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <new>
#include <numbers>
#include <utility>
#include <vector>

#include "libmesh/error.h"

namespace meshloc::mesh {
namespace {

using Vec3d = Eigen::Vector3d;
constexpr uint32_t kNone = std::numeric_limits<uint32_t>::max();

// Cells of the parallel phase hold about this many vertices: large enough that
// the locked cell borders are a small fraction of the mesh, small enough that
// a mesh of a million faces splits into dozens of tasks.
constexpr int64_t kVerticesPerCell = 8192;
// The parallel phase removes this share of each cell's proportional part of
// the faces to remove; the serial pass removes the rest in global cost order,
// which evens out the error between flat and detailed cells.
constexpr double kParallelShare = 0.85;
// Tikhonov weight (relative to the mean eigenvalue of the quadric) pulling
// the placement towards the edge midpoint: directions the quadric barely
// constrains (flat, cylindrical) stay near the midpoint instead of drifting,
// as Lindstrom & Turk's truncated solve does, at the cost of one 3x3 solve.
constexpr double kPlacementRegularization = 1e-3;

// The final fit turns no face by more than this per vertex move, degrees: the
// moves are small corrections, so a larger turn means the linearized step
// overshot (it is halved, then dropped).
constexpr double kFitMaxTurnDeg = 20.0;
// Tikhonov weight (relative to the mean eigenvalue of the fit's 3x3 system):
// directions no sample constrains (tangential on flat regions) stay put.
constexpr double kFitRegularization = 1e-2;

// Squared distance from p to triangle (a, b, c); *bary gets the barycentric
// coordinates of the nearest point. Region tests on the dot products of the
// edges with p (Voronoi regions of the corners, edges and interior); returns
// infinity for a degenerate triangle whose region test divides by zero.
double NearestOnTriangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c, Vec3d* bary) {
  const Vec3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) {
    *bary = {1, 0, 0};
    return ap.squaredNorm();
  }
  const Vec3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) {
    *bary = {0, 1, 0};
    return bp.squaredNorm();
  }
  const Vec3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) {
    *bary = {0, 0, 1};
    return cp.squaredNorm();
  }
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0 && d1 > d3) {
    const double t = d1 / (d1 - d3);
    *bary = {1 - t, t, 0};
    return (ap - t * ab).squaredNorm();
  }
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0 && d2 > d6) {
    const double t = d2 / (d2 - d6);
    *bary = {1 - t, 0, t};
    return (ap - t * ac).squaredNorm();
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 >= d3 && d5 >= d6 && (d4 - d3) + (d5 - d6) > 0) {
    const double t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    *bary = {0, 1 - t, t};
    return (bp - t * (c - b)).squaredNorm();
  }
  const double sum = va + vb + vc;
  if (!(sum > 0)) return std::numeric_limits<double>::infinity();
  const double v = vb / sum, w = vc / sum;
  *bary = {1 - v - w, v, w};
  return (ap - v * ab - w * ac).squaredNorm();
}

// Lindstrom-Turk weights of the volume and boundary terms (their paper's
// and CGAL's defaults: equal halves) and the least angle between a new
// constraint and the span of those before it (1 degree, as in the paper).
constexpr double kLtVolumeWeight = 0.5;
constexpr double kLtBoundaryWeight = 0.5;
const double kLtSin2Alpha = std::pow(std::sin(1.0 * std::numbers::pi / 180.0), 2);
// A constraint whose normal is shorter than this fraction of the scale of the
// terms it comes from is rounding noise, not geometry: in a direction in
// which the objective is flat (a planar star, a boundary term scaled by a
// zero edge length) the sums keep entries of rounding size, whose direction
// passes the angle test and whose solve put vertices kilometres away at a
// cost of about 0 (the demo's p9c, when the sums were still kept
// incrementally in world coordinates). Such a direction is left to the next
// term (finally the triangle-shape term), as an exactly zero one is.
constexpr double kLtRelativeTolerance = 1e-8;

// Up to three linear constraints a_i . v = b_i on the new vertex, each
// accepted only when its normal is at least the angle alpha away from the
// span of the accepted ones (Lindstrom & Turk's compatibility test) and
// longer than kLtRelativeTolerance * sqrt(scale2).
class LtConstraints {
 public:
  // The constraints' scale does not matter (the angle test is relative and
  // each equation may be scaled), so nothing is normalized; `scale2` is the
  // squared norm a would have if its terms did not cancel.
  void Add(const Vec3d& a, double b, double scale2) {
    if (n_ == 3) return;
    const double a2 = a.squaredNorm();
    if (!(a2 > kLtRelativeTolerance * kLtRelativeTolerance * scale2) || !std::isfinite(a2)) return;
    if (n_ == 1) {
      const Vec3d cross = a.cross(a_[0]);
      if (cross.squaredNorm() <= kLtSin2Alpha * a2 * a_[0].squaredNorm()) return;
      normal_ = -cross;  // a_[0] x a_[1]
    } else if (n_ == 2) {
      const double dot = a.dot(normal_);
      if (dot * dot <= kLtSin2Alpha * a2 * normal_.squaredNorm()) return;
    }
    a_[n_] = a;
    b_[n_] = b;
    ++n_;
  }
  // Two directions spanning the plane normal to a_[0] (the free directions
  // after one constraint): a_[0] x e with e the axis least aligned with it,
  // and a_[0] x that.
  std::pair<Vec3d, Vec3d> FreePlane() const {
    const Vec3d& n = a_[0];
    const Vec3d e = n.x() * n.x() < 0.36 * n.squaredNorm() ? Vec3d::UnitX() : Vec3d::UnitY();
    const Vec3d q1 = e.cross(n);
    return {q1, n.cross(q1)};
  }
  // The rows q^T H v = q^T g of a quadratic objective v^T H v - 2 g^T v
  // along the free directions q (the axes, the free plane or the last free
  // normal); `times(q)` is H q (H symmetric) and `scale2` bounds |H q|^2 /
  // |q|^2.
  template <typename Times>
  void AddQuadraticObjective(const Times& times, double scale2, const Vec3d& g) {
    if (n_ == 0) {
      for (int i = 0; i < 3; ++i) Add(times(Vec3d::Unit(i)), g[i], scale2);
    } else if (n_ == 1) {
      const auto [q1, q2] = FreePlane();
      Add(times(q1), q1.dot(g), scale2 * q1.squaredNorm());
      Add(times(q2), q2.dot(g), scale2 * q2.squaredNorm());
    } else if (n_ == 2) {
      const Vec3d r = normal_;
      Add(times(r), r.dot(g), scale2 * r.squaredNorm());
    }
  }
  // The minimum of x^T h x - 2 g^T x on the subspace of the constraints so
  // far: its gradient vanishes along every free direction q, q^T h v = q^T g.
  void AddObjective(const Eigen::Matrix3d& h, const Vec3d& g) {
    // |h q| <= |h|_F |q|: the scale of each row.
    AddQuadraticObjective([&](const Vec3d& q) { return Vec3d(h * q); }, h.squaredNorm(), g);
  }
  // The identity objective scaled by s: s |v|^2 - 2 g^T v.
  void AddScaledIdentityObjective(double s, const Vec3d& g) {
    AddQuadraticObjective([&](const Vec3d& q) { return Vec3d(s * q); }, s * s, g);
  }
  // Whether three constraints fix v.
  bool complete() const { return n_ == 3; }
  // Cramer's rule: v = (b0 a1 x a2 + b1 a2 x a0 + b2 a0 x a1) / det.
  bool Solve(Vec3d* v) const {
    if (n_ < 3) return false;
    const Vec3d c0 = a_[1].cross(a_[2]), c1 = a_[2].cross(a_[0]);
    const double det = a_[0].dot(c0);
    if (!(std::abs(det) > 0)) return false;
    *v = (b_[0] * c0 + b_[1] * c1 + b_[2] * normal_) / det;
    return v->allFinite();
  }

 private:
  Vec3d a_[3];
  Vec3d normal_ = Vec3d::Zero();  // a_[0] x a_[1] once there are two
  double b_[3] = {0, 0, 0};
  int n_ = 0;
};

// A symmetric 4x4 plane quadric: A (3x3), b (3), c, as in Garland & Heckbert:
// Q(x) = x^T A x + 2 b^T x + c. `area` sums the face-plane weights so that
// Q / area is a mean squared distance.
struct Quadric {
  double a00 = 0, a01 = 0, a02 = 0, a11 = 0, a12 = 0, a22 = 0;
  double b0 = 0, b1 = 0, b2 = 0, c = 0;
  double area = 0;

  void AddPlane(const Vec3d& n, double d, double weight) {
    a00 += weight * n.x() * n.x();
    a01 += weight * n.x() * n.y();
    a02 += weight * n.x() * n.z();
    a11 += weight * n.y() * n.y();
    a12 += weight * n.y() * n.z();
    a22 += weight * n.z() * n.z();
    b0 += weight * d * n.x();
    b1 += weight * d * n.y();
    b2 += weight * d * n.z();
    c += weight * d * d;
  }
  void Add(const Quadric& o) {
    a00 += o.a00;
    a01 += o.a01;
    a02 += o.a02;
    a11 += o.a11;
    a12 += o.a12;
    a22 += o.a22;
    b0 += o.b0;
    b1 += o.b1;
    b2 += o.b2;
    c += o.c;
    area += o.area;
  }
  Vec3d Ax(const Vec3d& x) const {
    return {a00 * x.x() + a01 * x.y() + a02 * x.z(),
            a01 * x.x() + a11 * x.y() + a12 * x.z(),
            a02 * x.x() + a12 * x.y() + a22 * x.z()};
  }
  double Eval(const Vec3d& x) const { return x.dot(Ax(x)) + 2.0 * (b0 * x.x() + b1 * x.y() + b2 * x.z()) + c; }
};

// Sums over the faces t of an edge's star, for the Lindstrom-Turk cost: with
// n_t = (p1 - p0) x (p2 - p0) and d_t = n_t . p0, sum n n^T (6 entries),
// sum d n, sum d^2, sum n and sum d.
struct StarSums {
  double h[6] = {0, 0, 0, 0, 0, 0};
  Vec3d g = Vec3d::Zero();
  double k = 0;
  Vec3d n = Vec3d::Zero();
  double d = 0;

  void AddFace(const Vec3d& p0, const Vec3d& p1, const Vec3d& p2) {
    const Vec3d nt = (p1 - p0).cross(p2 - p0);
    const double dt = nt.dot(p0);
    h[0] += nt.x() * nt.x();
    h[1] += nt.x() * nt.y();
    h[2] += nt.x() * nt.z();
    h[3] += nt.y() * nt.y();
    h[4] += nt.y() * nt.z();
    h[5] += nt.z() * nt.z();
    g += dt * nt;
    k += dt * dt;
    n += nt;
    d += dt;
  }
};

// A candidate collapse in the queue: keep `a`, remove `b`. `key` packs the
// cost's float bits above `a`; the queue orders by the cost bits (both
// evaluations clamp the cost with std::max(0.0, cost), which also turns NaN
// into +0, and the bits of floats >= +0, +inf included, order as their values
// do), and EntryGreater compares whole entries (cost, a, b).
// `stamp` is the sum of both vertex versions when it was pushed (mod 2^16);
// versions only grow, so an equal sum means neither vertex changed since
// (lazy invalidation; a wrap-around match would only reorder, since a popped
// entry's placement is computed afresh). `touch` is the same for the touch
// counts (a neighbour's collapse changed the vertex's faces): such an entry's
// memoryless cost is re-evaluated when it is popped. 16 bytes.
struct Entry {
  uint64_t key;
  uint32_t b;
  uint16_t stamp, touch;

  static uint64_t Key(float cost, uint32_t a) { return (uint64_t{std::bit_cast<uint32_t>(cost)} << 32) | a; }
  uint32_t a() const { return static_cast<uint32_t>(key); }
};
struct EntryGreater {
  bool operator()(const Entry& x, const Entry& y) const { return x.key > y.key || (x.key == y.key && x.b > y.b); }
};

// Allocations of 2 MiB or more go on 2 MiB boundaries with the advice to use
// transparent huge pages: the engine's per-vertex arrays are tens of
// megabytes touched at random, and with 4 KiB pages their first-touch page
// faults and TLB misses cost several per cent of the run. Smaller ones (small
// meshes) are plain cache-line-aligned allocations.
template <typename T>
struct HugePageAllocator {
  using value_type = T;
  static constexpr size_t kHuge = size_t{2} << 20;
  HugePageAllocator() = default;
  template <typename U>
  explicit HugePageAllocator(const HugePageAllocator<U>& /*other*/) {}
  T* allocate(size_t n) {
    const size_t bytes = n * sizeof(T);
    if (bytes < kHuge) return static_cast<T*>(::operator new (bytes, std::align_val_t{64}));
    const size_t rounded = (bytes + kHuge - 1) / kHuge * kHuge;
    void* p = ::operator new (rounded, std::align_val_t{kHuge});
    madvise(p, rounded, MADV_HUGEPAGE);  // advice only: ignored where unsupported
    return static_cast<T*>(p);
  }
  // std::allocator_traits passes the n given to allocate().
  void deallocate(T* p, size_t n) {
    ::operator delete (p, std::align_val_t{n * sizeof(T) < kHuge ? size_t{64} : kHuge});
  }
  bool operator==(const HugePageAllocator& /*other*/) const { return true; }
};
template <typename T>
using BigVector = std::vector<T, HugePageAllocator<T>>;

// A monotone radix queue (Ahuja, Mehlhorn, Orlin & Tarjan 1990) on the
// cost's float bits, the upper half of Entry::key: bucket 0 holds the
// entries at the last popped cost, bucket i the ones whose cost bits first
// differ from it in bit i - 1. A pop takes from bucket 0, refilling it when
// empty from the first non-empty bucket (whose entries all move to lower
// buckets), so the work is sequential scans instead of a heap's sift-downs,
// and stale entries cost little. Pops never decrease: an entry pushed below
// the last popped cost is queued at that cost, i.e. it comes next, as it
// would from a heap. Entries of equal cost come out last in, first out.
class EntryQueue {
 public:
  bool empty() const { return size_ == 0; }
  void clear() {
    for (auto& b : buckets_) b.clear();
    size_ = 0;
    last_ = 0;
  }
  void Push(Entry e) {
    const uint32_t cost = std::max(Cost(e), last_);
    e.key = (uint64_t{cost} << 32) | e.a();
    buckets_[Bucket(cost)].push_back(e);
    ++size_;
  }
  // The next entry; !empty().
  const Entry& Top() {
    if (buckets_[0].empty()) Refill();
    return buckets_[0].back();
  }
  Entry Pop() {
    if (buckets_[0].empty()) Refill();
    const Entry e = buckets_[0].back();
    buckets_[0].pop_back();
    --size_;
    return e;
  }

 private:
  static uint32_t Cost(const Entry& e) { return static_cast<uint32_t>(e.key >> 32); }
  size_t Bucket(uint32_t cost) const { return cost == last_ ? 0 : 32 - std::countl_zero(cost ^ last_); }
  void Refill() {
    size_t i = 1;
    while (buckets_[i].empty()) ++i;
    std::vector<Entry>& from = buckets_[i];
    uint32_t least = Cost(from[0]);
    for (const Entry& e : from) least = std::min(least, Cost(e));
    last_ = least;
    for (const Entry& e : from) buckets_[Bucket(Cost(e))].push_back(e);
    from.clear();
  }

  std::vector<Entry> buckets_[33];
  size_t size_ = 0;
  uint32_t last_ = 0;
};

struct Candidate {
  Vec3d position;
  double cost = 0;
};

// Per-thread scratch: vertex marks with a generation stamp, so neighbour sets
// cost no clearing.
struct Scratch {
  std::vector<uint32_t> mark;
  uint32_t stamp = 0;
  std::vector<uint32_t> neighbors;
  EntryQueue queue;  // reused across regions: its buckets keep their capacity

  uint32_t Next(size_t num_vertices) {
    if (mark.size() < num_vertices || stamp >= kNone - 4) {
      mark.assign(num_vertices, 0);
      stamp = 0;
    }
    stamp += 2;
    return stamp;
  }
};

enum VertexFlag : uint8_t { kRemoved = 1, kBoundary = 2, kLocked = 4 };

// Valid()'s answer: the collapse is allowed, or the rule that forbids it.
enum Verdict : uint8_t { kValid = 0, kRejectLink, kRejectBoundary, kRejectNormal, kRejectQuality, kNumVerdicts };

uint32_t SpreadBits(uint32_t x) {
  x &= 0x3ff;
  x = (x | (x << 16)) & 0x030000ff;
  x = (x | (x << 8)) & 0x0300f00f;
  x = (x | (x << 4)) & 0x030c30c3;
  x = (x | (x << 2)) & 0x09249249;
  return x;
}
// Morton code of a point in a 1024^3 grid (10 bits an axis).
uint32_t Morton(uint32_t x, uint32_t y, uint32_t z) {
  return SpreadBits(x) | (SpreadBits(y) << 1) | (SpreadBits(z) << 2);
}

// Morton codes of `positions` over their bounding box, 10 bits an axis.
template <typename Positions>
std::vector<uint32_t> MortonCodes(const Positions& positions) {
  Vec3d lo = Vec3d::Constant(std::numeric_limits<double>::infinity());
  Vec3d hi = -lo;
  for (const auto& q : positions) {
    const Vec3d p = q.template cast<double>();
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Vec3d extent = (hi - lo).cwiseMax(Vec3d::Constant(1e-30));
  std::vector<uint32_t> codes(positions.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, positions.size(), 8192), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t v = r.begin(); v != r.end(); ++v) {
      const Vec3d u =
          ((positions[v].template cast<double>() - lo).cwiseQuotient(extent) * 1023.0).cwiseMax(0.0).cwiseMin(1023.0);
      codes[v] = Morton(static_cast<uint32_t>(u.x()), static_cast<uint32_t>(u.y()), static_cast<uint32_t>(u.z()));
    }
  });
  return codes;
}

// Where each input vertex and face sits in the engine's numbering, and back.
struct Renumbering {
  std::vector<uint32_t> vertex_new, face_new, vertex_old, face_old;
};

// The engine's numbering of `input`: vertices in Morton order (ties in input
// order), faces ordered by their first corner's new index (ties in input
// order), so that the vertices and faces of one spatial cell are contiguous
// in memory: a collapse reads the data of its 2-ring, which then shares cache
// lines and pages. The engine reads the input through it (no renumbered copy
// of the mesh is made); the results depend only on the mesh, never on the
// thread count; Output() restores the input order.
Renumbering MortonRenumbering(const Mesh& input) {
  const size_t nv = input.NumVertices(), nf = input.NumFaces();
  Renumbering r;
  {
    const std::vector<uint32_t> codes = MortonCodes(input.positions);
    std::vector<uint64_t> keys(nv);
    for (size_t v = 0; v < nv; ++v) keys[v] = (uint64_t{codes[v]} << 32) | v;
    tbb::parallel_sort(keys.begin(), keys.end());
    r.vertex_old.resize(nv);
    r.vertex_new.resize(nv);
    for (size_t i = 0; i < nv; ++i) {
      r.vertex_old[i] = static_cast<uint32_t>(keys[i]);
      r.vertex_new[r.vertex_old[i]] = static_cast<uint32_t>(i);
    }
  }
  // Faces: a counting sort by the new index of the first corner.
  std::vector<uint32_t> start(nv + 1, 0);
  for (const Face& t : input.faces) ++start[r.vertex_new[t[0]] + 1];
  for (size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  r.face_new.resize(nf);
  r.face_old.resize(nf);
  for (size_t f = 0; f < nf; ++f) {
    const uint32_t slot = start[r.vertex_new[input.faces[f][0]]]++;
    r.face_new[f] = slot;
    r.face_old[slot] = static_cast<uint32_t>(f);
  }
  return r;
}

// The working mesh. Vertex v's faces live in "slots": slot s is the span
// adj[begin[s], begin[s] + count[s]) of the vertex->face CSR built from the
// input, and next_slot chains the slots of every vertex collapsed into v.
// Collapses only remove faces, so the merged slots always have room for the
// surviving faces and the structure never allocates; dead faces are skipped
// lazily and compacted away whenever a vertex is rewritten.
class Engine {
 public:
  // `input` in the numbering `renumbering`.
  Engine(const Mesh& input, const Renumbering& renumbering, const SimplifyOptions& options)
      : options_(options), input_(input), renumbering_(renumbering) {
    const size_t nv = input.NumVertices();
    pos_.resize(nv);
    for (size_t i = 0; i < nv; ++i) pos_[i] = input.positions[renumbering.vertex_old[i]].cast<double>();
    faces_.resize(input.NumFaces());
    for (size_t j = 0; j < faces_.size(); ++j) {
      const Face& t = input.faces[renumbering.face_old[j]];
      faces_[j] = {renumbering.vertex_new[t[0]], renumbering.vertex_new[t[1]], renumbering.vertex_new[t[2]]};
    }
    face_dead_.assign(faces_.size(), 0);
    live_faces_ = 0;
    for (size_t f = 0; f < faces_.size(); ++f) {
      const Face& t = faces_[f];
      if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
        face_dead_[f] = 1;  // degenerate input face: dropped
      } else {
        ++live_faces_;
      }
    }
    BuildAdjacency();
    flags_.assign(nv, 0);
    version_.assign(nv, 0);
    touch_.assign(nv, 0);
    next_slot_.assign(nv, kNone);
    parent_.assign(nv, kNone);
    // The quadrics order the Garland-Heckbert collapses and measure
    // max_error; the Lindstrom-Turk cost without an error stop needs none.
    use_quadrics_ = options.cost == SimplifyCost::kGarlandHeckbert || options.max_error > 0;
    if (use_quadrics_) quadrics_.resize(nv);
    SetUpAttributes();
    cos_max_normal_change_ = std::cos(options.max_normal_change_deg * std::numbers::pi / 180.0);
    min_quality_ = options.min_triangle_quality;
    boundary_weight_ = options.preserve_boundary ? options.preserve_boundary_weight : options.boundary_weight;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, nv, 4096), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t v = r.begin(); v != r.end(); ++v) InitVertex(static_cast<uint32_t>(v));
    });
    lindstrom_turk_ = options.cost == SimplifyCost::kLindstromTurk;
  }

  int64_t live_faces() const { return live_faces_; }
  int64_t locked_vertices() const {
    return std::count_if(flags_.begin(), flags_.end(), [](uint8_t f) { return (f & kLocked) && !(f & kRemoved); });
  }

  // Phase 1: cells in parallel, borders locked; then cells 8 times larger
  // (whose interiors now hold the previous borders), while there are two or
  // more. Counts go to the report.
  void ParallelPhase(int64_t target, SimplifyReport* report, const ProgressCallback& progress, int64_t to_remove) {
    const size_t nv = pos_.size();
    const int64_t base_cells = std::max<int64_t>(1, static_cast<int64_t>(nv) / kVerticesPerCell);
    report->num_cells = static_cast<int>(base_cells);
    if (base_cells < 2) return;
    std::atomic<int64_t> removed_total{0};
    for (int64_t num_cells = base_cells; num_cells >= 2 && live_faces_ > target; num_cells /= 8) {
      RunLevel(num_cells, target, report, progress, to_remove, &removed_total);
    }
    region_.clear();
  }

  // The engine's vertices are in Morton order (MortonRenumbering), so a cell
  // is a run of consecutive indices.
  void RunLevel(int64_t num_cells,
                int64_t target,
                SimplifyReport* report,
                const ProgressCallback& progress,
                int64_t to_remove,
                std::atomic<int64_t>* removed_total) {
    const size_t nv = pos_.size();
    std::vector<uint32_t> cell_of(nv);
    for (size_t v = 0; v < nv; ++v) {
      cell_of[v] = static_cast<uint32_t>(static_cast<int64_t>(v) * num_cells / static_cast<int64_t>(nv));
    }
    // Border vertices (a neighbour in another cell) get no region.
    region_.assign(nv, kNone);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, nv, 8192), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t v = r.begin(); v != r.end(); ++v) {
        if (flags_[v] & (kLocked | kRemoved)) continue;
        bool interior = true;
        ForFaces(static_cast<uint32_t>(v), [&](uint32_t f) {
          for (uint32_t w : faces_[f]) interior = interior && cell_of[w] == cell_of[v];
        });
        if (interior) region_[v] = cell_of[v];
      }
    });
    std::vector<std::vector<uint32_t>> cell_vertices(num_cells);
    std::vector<int64_t> cell_faces(num_cells, 0);
    for (uint32_t v = 0; v < nv; ++v) {
      if (region_[v] != kNone) cell_vertices[region_[v]].push_back(v);
    }
    for (size_t f = 0; f < faces_.size(); ++f) {
      if (face_dead_[f]) continue;
      const uint32_t c = cell_of[faces_[f][0]];
      if (c == cell_of[faces_[f][1]] && c == cell_of[faces_[f][2]]) ++cell_faces[c];
    }
    const double remove_share = kParallelShare * static_cast<double>(live_faces_ - target) /
                                static_cast<double>(std::max<int64_t>(1, live_faces_));
    std::vector<CellResult> results(num_cells);
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, num_cells, 1), [&](const tbb::blocked_range<int64_t>& r) {
      for (int64_t c = r.begin(); c != r.end(); ++c) {
        const auto budget = static_cast<int64_t>(std::floor(static_cast<double>(cell_faces[c]) * remove_share));
        results[c] = RunRegion(static_cast<uint32_t>(c), cell_vertices[c], budget, false);
        const int64_t done = removed_total->fetch_add(results[c].faces_removed) + results[c].faces_removed;
        if (progress) progress(static_cast<uint64_t>(done), static_cast<uint64_t>(to_remove));
      }
    });
    for (const CellResult& result : results) {
      live_faces_ -= result.faces_removed;
      report->collapses += result.collapses;
      report->parallel_collapses += result.collapses;
      AddRejections(result, report);
      report->stopped_by_error = report->stopped_by_error || result.stopped_by_error;
    }
  }

  // Phase 2: the whole mesh in global cost order down to the exact target.
  void SerialPhase(int64_t target, SimplifyReport* report, const ProgressCallback& progress, int64_t to_remove) {
    std::vector<uint32_t> all;
    all.reserve(pos_.size());
    for (size_t v = 0; v < pos_.size(); ++v) {
      if (!(flags_[v] & kRemoved)) all.push_back(static_cast<uint32_t>(v));
    }
    const int64_t removed_before = to_remove - (live_faces_ - target);
    const CellResult result = RunRegion(kNone, all, live_faces_ - target, true, [&](int64_t removed) {
      if (progress) progress(static_cast<uint64_t>(removed_before + removed), static_cast<uint64_t>(to_remove));
    });
    live_faces_ -= result.faces_removed;
    report->collapses += result.collapses;
    AddRejections(result, report);
    report->stopped_by_error = report->stopped_by_error || result.stopped_by_error;
    report->relaxed_quality_rule = result.relaxed_quality_rule;
  }

  // Phase 3: moves the output vertices onto the input surface. The input
  // vertices, each weighted by a third of its faces' area, sample that
  // surface; each is assigned the nearest output face (searched around the
  // vertex it was collapsed into, then walking to neighbouring faces while
  // its nearest point lies on an edge or corner), and each output vertex in
  // turn (Gauss-Seidel, fixed order) takes the step that minimizes the
  // squared point-to-plane distances of the samples on its faces, in which it
  // moves with the sample's barycentric weight. Collapse placements minimize
  // the distance to the planes of merged input faces; this minimizes the
  // distance of the input surface to the output's actual triangles. A move
  // that would turn a face by more than kFitMaxTurnDeg, or make a face
  // thinner than min_quality_ and thinner than before, is halved, then
  // dropped. Boundary and locked vertices stay. Serial sweeps; the
  // projections run in parallel, each sample on its own, so the result does
  // not depend on the thread count.
  void FitToInput(int passes, SimplifyReport* report) {
    // Input vertex s (engine numbering) and its position.
    const size_t n_in = input_.NumVertices();
    auto input_position = [&](uint32_t s) -> Vec3d {
      return input_.positions[renumbering_.vertex_old[s]].cast<double>();
    };
    std::vector<double> weight(n_in, 0.0);
    for (const uint32_t f : renumbering_.face_old) {  // in the engine's order, as every sum
      const Face& t = input_.faces[f];
      const Vec3d p0 = input_.positions[t[0]].cast<double>();
      const double area =
          0.5 * (input_.positions[t[1]].cast<double>() - p0).cross(input_.positions[t[2]].cast<double>() - p0).norm();
      for (uint32_t v : t) weight[renumbering_.vertex_new[v]] += area / 3.0;
    }
    // The output vertex each input vertex was collapsed into (path compression).
    std::vector<uint32_t> root(n_in);
    for (size_t v = 0; v < n_in; ++v) {
      uint32_t r = static_cast<uint32_t>(v);
      while (parent_[r] != kNone) r = parent_[r];
      for (uint32_t x = static_cast<uint32_t>(v); parent_[x] != kNone;) {
        const uint32_t next = parent_[x];
        parent_[x] = r;
        x = next;
      }
      root[v] = r;
    }
    std::vector<uint32_t> face_of(n_in, kNone);
    std::vector<Eigen::Vector3f> bary(n_in);
    std::vector<uint32_t> sample_begin(faces_.size() + 1), samples(n_in);
    for (int pass = 0; pass < passes; ++pass) {
      tbb::parallel_for(tbb::blocked_range<size_t>(0, n_in, 4096), [&](const tbb::blocked_range<size_t>& range) {
        for (size_t s = range.begin(); s != range.end(); ++s) {
          if (weight[s] <= 0 || (flags_[root[s]] & kRemoved)) continue;
          const Vec3d p = input_position(static_cast<uint32_t>(s));
          uint32_t face = kNone;
          Vec3d l = Vec3d::Zero();
          double d2 = std::numeric_limits<double>::infinity();
          auto test = [&](uint32_t f) {
            const Face& t = faces_[f];
            Vec3d lf;
            const double df = NearestOnTriangle(p, pos_[t[0]], pos_[t[1]], pos_[t[2]], &lf);
            if (df < d2 || (df == d2 && f < face)) {
              d2 = df;
              face = f;
              l = lf;
            }
          };
          if (pass == 0) {
            ForFaces(root[s], test);
          } else if (face_of[s] != kNone) {
            test(face_of[s]);
          }
          for (int step = 0; step < 4 && face != kNone; ++step) {
            if (l.minCoeff() > 0) break;  // inside the face: no neighbour is nearer locally
            const uint32_t before = face;
            const Face t = faces_[face];
            const Vec3d lt = l;
            for (int k = 0; k < 3; ++k) {
              if (lt[k] > 0) ForFaces(t[k], test);
            }
            if (face == before) break;
          }
          face_of[s] = face;
          if (face != kNone) bary[s] = l.cast<float>();
        }
      });
      std::fill(sample_begin.begin(), sample_begin.end(), 0);
      for (size_t s = 0; s < n_in; ++s) {
        if (face_of[s] != kNone) ++sample_begin[face_of[s] + 1];
      }
      for (size_t f = 0; f < faces_.size(); ++f) sample_begin[f + 1] += sample_begin[f];
      {
        std::vector<uint32_t> fill(sample_begin.begin(), sample_begin.end() - 1);
        for (size_t s = 0; s < n_in; ++s) {
          if (face_of[s] != kNone) samples[fill[face_of[s]]++] = static_cast<uint32_t>(s);
        }
      }
      for (uint32_t v = 0; v < pos_.size(); ++v) {
        if (flags_[v] & (kRemoved | kLocked | kBoundary)) continue;
        Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
        Vec3d g = Vec3d::Zero();
        ForFaces(v, [&](uint32_t f) {
          const Face& t = faces_[f];
          const int k = t[0] == v ? 0 : (t[1] == v ? 1 : 2);
          Vec3d n = (pos_[t[1]] - pos_[t[0]]).cross(pos_[t[2]] - pos_[t[0]]);
          const double len = n.norm();
          if (len == 0) return;
          n /= len;
          double s2 = 0, s1 = 0;
          for (uint32_t i = sample_begin[f]; i < sample_begin[f + 1]; ++i) {
            const uint32_t s = samples[i];
            const Eigen::Vector3f& l = bary[s];
            const Vec3d q = l[0] * pos_[t[0]] + l[1] * pos_[t[1]] + l[2] * pos_[t[2]];
            const double r = n.dot(q - input_position(s));
            s2 += weight[s] * l[k] * l[k];
            s1 += weight[s] * l[k] * r;
          }
          m += s2 * n * n.transpose();
          g += s1 * n;
        });
        const double trace = m.trace();
        if (!(trace > 0)) continue;
        m.diagonal().array() += kFitRegularization * trace / 3.0;
        const Vec3d step = -m.ldlt().solve(g);
        if (!step.allFinite()) continue;
        for (double scale : {1.0, 0.5}) {
          const Vec3d p = pos_[v] + scale * step;
          if (FitMoveOk(v, p)) {
            pos_[v] = p;
            ++report->fit_moves;
            break;
          }
        }
      }
    }
  }

  // Whether moving v to p keeps every face around it within kFitMaxTurnDeg
  // of its normal, non-degenerate, and not thinner than min_quality_ unless
  // it was already.
  bool FitMoveOk(uint32_t v, const Vec3d& p) const {
    static const double cos_max_turn = std::cos(kFitMaxTurnDeg * std::numbers::pi / 180.0);
    constexpr double k = 2.0 * 1.7320508075688772;  // quality = 2 sqrt(3) |n| / sum of squared edges
    bool ok = true;
    ForFaces(v, [&](uint32_t f) {
      if (!ok) return;
      const Face& t = faces_[f];
      const Vec3d& p0 = pos_[t[0]];
      const Vec3d& p1 = pos_[t[1]];
      const Vec3d& p2 = pos_[t[2]];
      const Vec3d q0 = t[0] == v ? p : p0;
      const Vec3d q1 = t[1] == v ? p : p1;
      const Vec3d q2 = t[2] == v ? p : p2;
      const Vec3d n_old = (p1 - p0).cross(p2 - p0);
      const Vec3d n_new = (q1 - q0).cross(q2 - q0);
      const double len_old = n_old.norm(), len_new = n_new.norm();
      if (len_new == 0 || n_new.dot(n_old) < cos_max_turn * len_old * len_new) {
        ok = false;
        return;
      }
      if (min_quality_ > 0) {
        const double e_new = (q1 - q0).squaredNorm() + (q2 - q1).squaredNorm() + (q0 - q2).squaredNorm();
        const double e_old = (p1 - p0).squaredNorm() + (p2 - p1).squaredNorm() + (p0 - p2).squaredNorm();
        const double quality_new = k * len_new / e_new;
        if (quality_new < min_quality_ && quality_new < k * len_old / e_old) ok = false;
      }
    });
    return ok;
  }

  // The result in the order of the original input (`renumbering` maps it to
  // the engine's input).
  Mesh Output(SimplifyReport* report) const;

 private:
  struct CellResult {
    int64_t faces_removed = 0;
    int64_t collapses = 0;
    int64_t rejected[kNumVerdicts] = {};  // by Verdict
    bool stopped_by_error = false;
    bool relaxed_quality_rule = false;
  };

  static void AddRejections(const CellResult& result, SimplifyReport* report) {
    report->rejected_link += result.rejected[kRejectLink];
    report->rejected_boundary += result.rejected[kRejectBoundary];
    report->rejected_normal += result.rejected[kRejectNormal];
    report->rejected_quality += result.rejected[kRejectQuality];
    report->rejected_collapses =
        report->rejected_link + report->rejected_boundary + report->rejected_normal + report->rejected_quality;
  }

  void BuildAdjacency() {
    const size_t nv = pos_.size();
    begin_.assign(nv + 1, 0);
    for (size_t f = 0; f < faces_.size(); ++f) {
      if (face_dead_[f]) continue;
      for (uint32_t v : faces_[f]) ++begin_[v + 1];
    }
    for (size_t v = 0; v < nv; ++v) begin_[v + 1] += begin_[v];
    count_.assign(nv, 0);
    adj_.resize(begin_[nv]);
    for (size_t f = 0; f < faces_.size(); ++f) {
      if (face_dead_[f]) continue;
      for (uint32_t v : faces_[f]) adj_[begin_[v] + count_[v]++] = static_cast<uint32_t>(f);
    }
  }

  void SetUpAttributes() {
    num_attrs_ = (input_.HasColors() ? 3 : 0) + input_.vertex_scalars.size();
    attrs_.resize(num_attrs_ * pos_.size());
    for (size_t v = 0; v < pos_.size(); ++v) {
      float* out = &attrs_[v * num_attrs_];
      const uint32_t old = renumbering_.vertex_old[v];
      if (input_.HasColors()) {
        for (int k = 0; k < 3; ++k) *out++ = input_.colors[old][k];
      }
      for (const NamedScalar& s : input_.vertex_scalars) *out++ = s.values[old];
    }
  }

  // Calls fn(face) for every live face around v.
  template <typename Fn>
  void ForFaces(uint32_t v, Fn&& fn) const {
    for (uint32_t s = v; s != kNone; s = next_slot_[s]) {
      const uint32_t* p = &adj_[begin_[s]];
      for (uint32_t i = 0; i < count_[s]; ++i) {
        if (!face_dead_[p[i]]) fn(p[i]);
      }
    }
  }

  // Quadric, boundary status and manifoldness of input vertex v, from its
  // own faces only (so vertices initialize in parallel).
  void InitVertex(uint32_t v) {
    Quadric q;
    // (neighbour, faces with edge v-neighbour, the last such face) for the
    // boundary and manifold tests; a vertex has few neighbours.
    struct Edge {
      uint32_t w, count, face;
    };
    Edge edges[64];
    int num_edges = 0;
    bool overflow = false;
    ForFaces(v, [&](uint32_t f) {
      const Face& t = faces_[f];
      const Vec3d& p0 = pos_[t[0]];
      const Vec3d n = (pos_[t[1]] - p0).cross(pos_[t[2]] - p0);
      const double len = use_quadrics_ ? n.norm() : 0.0;
      if (len > 0) {
        const Vec3d u = n / len;
        const double area = 0.5 * len;
        q.AddPlane(u, -u.dot(p0), area);
        q.area += area;
      }
      for (uint32_t w : t) {
        if (w == v) continue;
        int i = 0;
        while (i < num_edges && edges[i].w != w) ++i;
        if (i == num_edges) {
          if (num_edges == 64) {
            overflow = true;
            continue;
          }
          edges[num_edges++] = {w, 0, f};
        }
        ++edges[i].count;
        edges[i].face = f;
      }
    });
    uint8_t flags = 0;
    if (overflow) flags |= kLocked;
    for (int i = 0; i < num_edges; ++i) {
      if (edges[i].count > 2) flags |= kLocked;  // non-manifold edge: leave it alone
      if (edges[i].count != 1) continue;
      flags |= kBoundary;
      const Face& t = faces_[edges[i].face];
      const Vec3d fn = (pos_[t[1]] - pos_[t[0]]).cross(pos_[t[2]] - pos_[t[0]]);
      const Vec3d e = pos_[edges[i].w] - pos_[v];
      Vec3d n = e.cross(fn);
      const double len = n.norm();
      if (len == 0 || boundary_weight_ == 0 || !use_quadrics_) continue;
      n /= len;
      q.AddPlane(n, -n.dot(pos_[v]), boundary_weight_ * e.squaredNorm());
    }
    if (count_[v] == 0) flags |= kRemoved;  // isolated vertex: not in the output
    flags_[v] = flags;
    if (use_quadrics_) quadrics_[v] = q;
  }

  bool Collapsible(uint32_t v, uint32_t region) const {
    if (flags_[v] & (kRemoved | kLocked)) return false;
    return region == kNone || region_[v] == region;
  }

  Candidate Evaluate(uint32_t a, uint32_t b) const {
    return lindstrom_turk_ ? EvaluateLindstromTurk(a, b, VertexStar(a)) : EvaluateQuadric(a, b);
  }
  // The same for several edges a-b in a row: `star_a` is VertexStar(a)
  // (unused by the quadric cost).
  Candidate Evaluate(uint32_t a, uint32_t b, const StarSums& star_a) const {
    return lindstrom_turk_ ? EvaluateLindstromTurk(a, b, star_a) : EvaluateQuadric(a, b);
  }

  // The sums over a's current faces in coordinates relative to a, each face
  // with its two corners other than a as link corners: the part of every
  // a-b edge's star that does not depend on b, computed once for all of a's
  // edges.
  StarSums VertexStar(uint32_t a) const {
    StarSums sums;
    if (!lindstrom_turk_) return sums;
    const Vec3d o = pos_[a];
    ForFaces(a, [&](uint32_t f) {
      const Face& t = faces_[f];
      const Vec3d p0 = pos_[t[0]] - o, p1 = pos_[t[1]] - o, p2 = pos_[t[2]] - o;
      sums.AddFace(p0, p1, p2);
    });
    return sums;
  }

  // Lindstrom & Turk's memoryless collapse (Vis 1998, TVCG 1999), evaluated
  // on the current faces of the edge's star (those of a and of b): the new
  // vertex v satisfies, in this order and each only where it is independent
  // of the ones before (kLtAlpha), (1) volume preservation: the signed
  // volumes of the tetrahedra between v and the star's faces sum to zero;
  // (2) volume and boundary optimization: the least sum of their squares
  // plus, scaled by the squared edge length, of the squared areas swept by
  // the boundary edges incident to a or b; (3) triangle shape: the least sum
  // of squared lengths of v's new edges. The cost is the objective of (2).
  Candidate EvaluateLindstromTurk(uint32_t a, uint32_t b, const StarSums& star_a) const {
    // The sums over the edge's star (the faces of a and of b, those around
    // the edge once), in coordinates relative to a: summed afresh from the
    // current faces, so nothing is kept per vertex or updated by collapses,
    // and the terms of nearby faces do not cancel at world-coordinate scale.
    const Vec3d o = pos_[a];
    const Vec3d ob = pos_[b] - o;
    StarSums sums = star_a;
    ForFaces(b, [&](uint32_t f) {
      const Face& t = faces_[f];
      if (t[0] == a || t[1] == a || t[2] == a) return;
      sums.AddFace(pos_[t[0]] - o, pos_[t[1]] - o, pos_[t[2]] - o);
    });
    // Objective x^T h x - 2 g^T x + k (h symmetric, 6 entries); the volume of
    // tetrahedron (v, t) is (n_t . v - d_t) / 6.
    constexpr double w = kLtVolumeWeight / 36.0;
    double h[6];
    for (int i = 0; i < 6; ++i) h[i] = w * sums.h[i];
    Vec3d g = w * sums.g;
    double k = w * sums.k;
    if ((flags_[a] | flags_[b]) & kBoundary) {
      // Boundary edges x-u (x = a or b, in one face): the area swept when x
      // moves to v is |(p_x - v) x (p_u - v)| / 2 = |e x v + p_x x p_u| / 2
      // with e = p_u - p_x.
      const double scale = kLtBoundaryWeight * boundary_weight_ * ob.squaredNorm() / 4.0;
      auto boundary_edges = [&](uint32_t x) {
        if (!(flags_[x] & kBoundary)) return;
        struct Edge {
          uint32_t u, count;
        };
        Edge edges[64];
        int num = 0;
        ForFaces(x, [&](uint32_t f) {
          for (uint32_t u : faces_[f]) {
            if (u == x) continue;
            int i = 0;
            while (i < num && edges[i].u != u) ++i;
            if (i == num) {
              if (num == 64) continue;
              edges[num++] = {u, 0};
            }
            ++edges[i].count;
          }
        });
        for (int i = 0; i < num; ++i) {
          if (edges[i].count != 1) continue;
          const Vec3d px = pos_[x] - o;
          const Vec3d pu = pos_[edges[i].u] - o;
          const Vec3d e = pu - px;
          const Vec3d m = px.cross(pu);
          // |e x v + m|^2 = v^T (|e|^2 I - e e^T) v + 2 v . (m x e) + |m|^2.
          const double e2 = e.squaredNorm();
          h[0] += scale * (e2 - e.x() * e.x());
          h[1] -= scale * e.x() * e.y();
          h[2] -= scale * e.x() * e.z();
          h[3] += scale * (e2 - e.y() * e.y());
          h[4] -= scale * e.y() * e.z();
          h[5] += scale * (e2 - e.z() * e.z());
          g -= scale * m.cross(e);
          k += scale * m.squaredNorm();
        }
      };
      boundary_edges(a);
      boundary_edges(b);
    }
    const Eigen::Matrix3d hm = (Eigen::Matrix3d() << h[0], h[1], h[2], h[1], h[3], h[4], h[2], h[4], h[5]).finished();
    LtConstraints c;
    // Volume preservation; its scale is sum |n_t|^2 (the trace of sum n n^T),
    // as a closed star's normals cancel.
    c.Add(sums.n, sums.d, sums.h[0] + sums.h[3] + sums.h[5]);
    c.AddObjective(hm, g);
    if (!c.complete()) {
      // Triangle shape, needed only where the volumes leave v free (flat
      // stars): the link corners are the corners other than a and b, once
      // per face (a shared face's third corner once).
      Vec3d link = Vec3d::Zero();
      double num_link = 0;
      ForFaces(a, [&](uint32_t f) {
        const Face& t = faces_[f];
        const Vec3d others = (pos_[t[0]] - o) + (pos_[t[1]] - o) + (pos_[t[2]] - o);  // a is at the origin
        const bool shared = t[0] == b || t[1] == b || t[2] == b;
        link += shared ? Vec3d(others - ob) : others;
        num_link += shared ? 1 : 2;
      });
      ForFaces(b, [&](uint32_t f) {
        const Face& t = faces_[f];
        if (t[0] == a || t[1] == a || t[2] == a) return;
        link += (pos_[t[0]] - o) + (pos_[t[1]] - o) + (pos_[t[2]] - o) - ob;
        num_link += 2;
      });
      if (num_link > 0.5) c.AddScaledIdentityObjective(num_link, link);
    }
    Candidate best;
    Vec3d v;
    if (!c.Solve(&v)) v = 0.5 * ob;
    best.position = o + v;
    best.cost = std::max(0.0, v.dot(hm * v) - 2.0 * g.dot(v) + k);
    return best;
  }

  Candidate EvaluateQuadric(uint32_t a, uint32_t b) const {
    Quadric q = quadrics_[a];
    q.Add(quadrics_[b]);
    const Vec3d& pa = pos_[a];
    const Vec3d& pb = pos_[b];
    const Vec3d mid = 0.5 * (pa + pb);
    // Regularized minimizer: (A + delta I) x = delta m - b.
    const double delta = kPlacementRegularization * (q.a00 + q.a11 + q.a22) / 3.0 + 1e-300;
    const double m00 = q.a00 + delta, m11 = q.a11 + delta, m22 = q.a22 + delta;
    const double c00 = m11 * m22 - q.a12 * q.a12;
    const double c01 = q.a02 * q.a12 - q.a01 * m22;
    const double c02 = q.a01 * q.a12 - q.a02 * m11;
    const double c11 = m00 * m22 - q.a02 * q.a02;
    const double c12 = q.a01 * q.a02 - m00 * q.a12;
    const double c22 = m00 * m11 - q.a01 * q.a01;
    const double det = m00 * c00 + q.a01 * c01 + q.a02 * c02;
    Candidate best;
    best.cost = std::numeric_limits<double>::infinity();
    if (std::isfinite(det) && det > 0) {
      const Vec3d r = delta * mid - Vec3d(q.b0, q.b1, q.b2);
      const Vec3d x(c00 * r.x() + c01 * r.y() + c02 * r.z(),
                    c01 * r.x() + c11 * r.y() + c12 * r.z(),
                    c02 * r.x() + c12 * r.y() + c22 * r.z());
      const Vec3d p = x / det;
      if (p.allFinite()) best = {p, q.Eval(p)};
    }
    // The best point of the edge itself: Q(pa + t d) is a parabola in t.
    const Vec3d d = pb - pa;
    const double dad = d.dot(q.Ax(d));
    double t = 0.5;
    if (dad > 0) t = std::clamp(-(d.dot(q.Ax(pa)) + q.b0 * d.x() + q.b1 * d.y() + q.b2 * d.z()) / dad, 0.0, 1.0);
    const Vec3d ps = pa + t * d;
    const double cs = q.Eval(ps);
    if (!(best.cost <= cs)) best = {ps, cs};
    best.cost = std::max(0.0, best.cost);
    return best;
  }

  // The RMS distance of p from the planes of the input faces merged into a
  // and b (their quadrics), whichever cost orders the collapses.
  double NormalizedError(uint32_t a, uint32_t b, const Vec3d& p) const {
    Quadric q = quadrics_[a];
    q.Add(quadrics_[b]);
    return q.area > 0 ? std::sqrt(std::max(0.0, q.Eval(p)) / q.area) : 0.0;
  }

  // Link condition, boundary rules, normal and triangle-quality tests for
  // collapsing a-b to p. Sets *shared to the faces the collapse removes.
  Verdict Valid(uint32_t a, uint32_t b, const Vec3d& p, Scratch* scratch, int* shared) const {
    const uint32_t stamp = scratch->Next(pos_.size());
    uint32_t* mark = scratch->mark.data();
    int faces_a = 0, faces_b = 0;
    ForFaces(a, [&](uint32_t f) {
      ++faces_a;
      for (uint32_t w : faces_[f]) mark[w] = stamp;
    });
    int common = 0;
    *shared = 0;
    ForFaces(b, [&](uint32_t f) {
      ++faces_b;
      const Face& t = faces_[f];
      if (t[0] == a || t[1] == a || t[2] == a) ++*shared;
      for (uint32_t w : t) {
        if (w == a || w == b || mark[w] != stamp) continue;
        mark[w] = stamp + 1;
        ++common;
      }
    });
    if (*shared == 0 || *shared > 2 || common != *shared) return kRejectLink;
    const bool boundary_a = flags_[a] & kBoundary, boundary_b = flags_[b] & kBoundary;
    if (boundary_a && boundary_b && *shared == 2) return kRejectBoundary;  // would pinch two boundary loops
    const int merged = faces_a + faces_b - 2 * *shared;
    if (merged < ((boundary_a || boundary_b) ? 1 : 3)) return kRejectLink;
    Verdict ok = kValid;
    // Thinnest face of the two stars after and (only when needed) before,
    // removed faces included: a collapse may leave a face thinner than min_quality_ only when
    // the thinnest face around it was thinner still, so collapses that remove
    // or widen slivers stay allowed (a rule on each face alone stalls on
    // meshes full of slivers, such as marching-cubes output).
    double min_old = std::numeric_limits<double>::infinity(), min_new = min_old;
    constexpr double k = 2.0 * 1.7320508075688772;  // 4 sqrt(3) area = 2 sqrt(3) |n|
    auto quality = [](double len, double edges2) { return edges2 > 0 ? k * len / edges2 : 0.0; };
    auto check = [&](uint32_t moved, uint32_t other) {
      ForFaces(moved, [&](uint32_t f) {
        if (ok != kValid) return;
        const Face& t = faces_[f];
        if (t[0] == other || t[1] == other || t[2] == other) return;  // removed by the collapse
        const Vec3d& p0 = pos_[t[0]];
        const Vec3d& p1 = pos_[t[1]];
        const Vec3d& p2 = pos_[t[2]];
        const Vec3d n_old = (p1 - p0).cross(p2 - p0);
        const double len_old = n_old.norm();
        const Vec3d q0 = t[0] == moved ? p : p0;
        const Vec3d q1 = t[1] == moved ? p : p1;
        const Vec3d q2 = t[2] == moved ? p : p2;
        const Vec3d n_new = (q1 - q0).cross(q2 - q0);
        const double len_new = n_new.norm();
        if (len_new == 0 || n_new.dot(n_old) < cos_max_normal_change_ * len_old * len_new) {
          ok = kRejectNormal;
          return;
        }
        if (min_quality_ > 0) {
          min_new = std::min(
              min_new, quality(len_new, (q1 - q0).squaredNorm() + (q2 - q1).squaredNorm() + (q0 - q2).squaredNorm()));
        }
      });
    };
    check(a, b);
    if (ok == kValid) check(b, a);
    if (ok == kValid && min_new < min_quality_) {
      // Rarely needed, so only now: the thinnest face before (the faces the
      // collapse removes included; shared faces are seen twice, harmlessly).
      auto old_quality = [&](uint32_t f) {
        const Face& t = faces_[f];
        const Vec3d& p0 = pos_[t[0]];
        const Vec3d& p1 = pos_[t[1]];
        const Vec3d& p2 = pos_[t[2]];
        min_old = std::min(min_old,
                           quality((p1 - p0).cross(p2 - p0).norm(),
                                   (p1 - p0).squaredNorm() + (p2 - p1).squaredNorm() + (p0 - p2).squaredNorm()));
      };
      ForFaces(a, old_quality);
      ForFaces(b, old_quality);
      if (min_new < min_old) ok = kRejectQuality;
    }
    return ok;
  }

  // Collapses b into a at p (Valid() said yes). Returns faces removed.
  int Apply(uint32_t a, uint32_t b, const Vec3d& p) {
    // Attributes at p: barycentric in the face of the edge's star nearest to
    // p (before the collapse), so linear fields stay linear wherever the
    // placement puts p.
    Face attr_face{a, b, a};
    Vec3d attr_bary(0.5, 0.5, 0.0);
    if (num_attrs_ > 0) {
      double best = std::numeric_limits<double>::infinity();
      auto nearest = [&](uint32_t f) {
        const Face& t = faces_[f];
        Vec3d l;
        const double d2 = NearestOnTriangle(p, pos_[t[0]], pos_[t[1]], pos_[t[2]], &l);
        if (d2 < best) {
          best = d2;
          attr_face = t;
          attr_bary = l;
        }
      };
      ForFaces(a, nearest);
      ForFaces(b, nearest);
    }
    int removed = 0;
    ForFaces(b, [&](uint32_t f) {
      Face& t = faces_[f];
      if (t[0] == a || t[1] == a || t[2] == a) {
        face_dead_[f] = 1;
        ++removed;
      } else {
        for (uint32_t& w : t) {
          if (w == b) w = a;
        }
      }
    });
    // Chain b's slots after a's, then pack the live faces into the first slots.
    uint32_t tail = a;
    while (next_slot_[tail] != kNone) tail = next_slot_[tail];
    next_slot_[tail] = b;
    uint32_t write_slot = a, write_index = 0;
    for (uint32_t s = a; s != kNone; s = next_slot_[s]) {
      for (uint32_t i = 0; i < count_[s]; ++i) {
        const uint32_t f = adj_[begin_[s] + i];
        if (face_dead_[f]) continue;
        while (write_index == begin_[write_slot + 1] - begin_[write_slot]) {
          count_[write_slot] = write_index;
          write_slot = next_slot_[write_slot];
          write_index = 0;
        }
        // Writing never overtakes reading: slots are visited in the same order.
        adj_[begin_[write_slot] + write_index++] = f;
      }
    }
    count_[write_slot] = write_index;
    for (uint32_t s = next_slot_[write_slot]; s != kNone; s = next_slot_[s]) count_[s] = 0;
    next_slot_[write_slot] = kNone;
    if (num_attrs_ > 0) {
      // Per attribute, all corners are read before a's value is written.
      const float* x0 = &attrs_[attr_face[0] * num_attrs_];
      const float* x1 = &attrs_[attr_face[1] * num_attrs_];
      const float* x2 = &attrs_[attr_face[2] * num_attrs_];
      float* xa = &attrs_[a * num_attrs_];
      const auto l = attr_bary.cast<float>();
      for (size_t k = 0; k < num_attrs_; ++k) xa[k] = l[0] * x0[k] + l[1] * x1[k] + l[2] * x2[k];
    }
    pos_[a] = p;
    if (use_quadrics_) quadrics_[a].Add(quadrics_[b]);
    flags_[a] |= flags_[b] & kBoundary;
    flags_[b] |= kRemoved;
    parent_[b] = a;
    ++version_[a];
    ++version_[b];
    return removed;
  }

  // Distinct live neighbours of v.
  void Neighbors(uint32_t v, Scratch* scratch) const {
    const uint32_t stamp = scratch->Next(pos_.size());
    scratch->neighbors.clear();
    ForFaces(v, [&](uint32_t f) {
      for (uint32_t w : faces_[f]) {
        if (w == v || scratch->mark[w] == stamp) continue;
        scratch->mark[w] = stamp;
        scratch->neighbors.push_back(w);
      }
    });
  }

  uint16_t Stamp(uint32_t a, uint32_t b) const { return static_cast<uint16_t>(version_[a] + version_[b]); }
  uint16_t Touch(uint32_t a, uint32_t b) const { return static_cast<uint16_t>(touch_[a] + touch_[b]); }
  Entry MakeEntry(uint32_t a, uint32_t b, const Candidate& c) const {
    return Entry{Entry::Key(static_cast<float>(c.cost), a), b, Stamp(a, b), Touch(a, b)};
  }
  Entry MakeEntry(uint32_t a, uint32_t b, const StarSums& star_a) const {
    return MakeEntry(a, b, Evaluate(a, b, star_a));
  }

  // Greedy collapses among `vertices` (all in `region`, or any when region is
  // kNone) until `budget` faces are removed or no valid collapse remains.
  CellResult RunRegion(uint32_t region,
                       const std::vector<uint32_t>& vertices,
                       int64_t budget,
                       bool allow_overshoot,
                       const std::function<void(int64_t)>& on_progress = nullptr) {
    CellResult result;
    if (budget <= 0) return result;
    Scratch& scratch = scratch_.local();
    EntryQueue& queue = scratch.queue;  // the candidate collapses
    Entry overshoot{0, 0, 0, 0};
    bool has_overshoot = false;
    int64_t collapses_in_round = 1;
    while (result.faces_removed < budget && collapses_in_round > 0) {
      // (Re)fill: every collapsible edge once. A refill after the queue ran dry
      // retries edges rejected earlier whose neighbourhood has changed since.
      collapses_in_round = 0;
      queue.clear();
      for (uint32_t v : vertices) {
        if (!Collapsible(v, region)) continue;
        Neighbors(v, &scratch);
        StarSums star_v;
        bool have_star = false;
        for (uint32_t w : scratch.neighbors) {
          if (w < v || !Collapsible(w, region)) continue;
          if (!have_star) {
            star_v = VertexStar(v);
            have_star = true;
          }
          queue.Push(MakeEntry(v, w, star_v));
        }
      }
      while (!queue.empty() && result.faces_removed < budget) {
        Entry e = queue.Pop();
        if (e.stamp != Stamp(e.a(), e.b)) continue;
        if (!Collapsible(e.a(), region) || !Collapsible(e.b, region)) continue;
        const Candidate c = Evaluate(e.a(), e.b);
        if (e.touch != Touch(e.a(), e.b)) {
          // Stale memoryless cost: handle it now if it still comes first,
          // else queue it with the new cost.
          e = MakeEntry(e.a(), e.b, c);
          if (!queue.empty() && EntryGreater()(e, queue.Top())) {
            queue.Push(e);
            continue;
          }
        }
        if (options_.max_error > 0 && NormalizedError(e.a(), e.b, c.position) > options_.max_error) {
          result.stopped_by_error = true;
          continue;
        }
        int shared = 0;
        const Verdict verdict = Valid(e.a(), e.b, c.position, &scratch, &shared);
        if (verdict != kValid) {
          ++result.rejected[verdict];
          continue;
        }
        if (result.faces_removed + shared > budget) {
          // Exact stop: only a 1-face (boundary) collapse fits; remember the
          // cheapest 2-face one for a closed mesh that has none.
          if (allow_overshoot && !has_overshoot) {
            overshoot = e;
            has_overshoot = true;
          }
          continue;
        }
        result.faces_removed += Apply(e.a(), e.b, c.position);
        ++result.collapses;
        ++collapses_in_round;
        if (on_progress && (result.collapses & 0x3fff) == 0) on_progress(result.faces_removed);
        Neighbors(e.a(), &scratch);
        if (lindstrom_turk_) {
          // The neighbours' faces moved: their other edges' memoryless costs
          // are stale, re-evaluated when popped.
          for (uint32_t w : scratch.neighbors) ++touch_[w];
        }
        const StarSums star_a = VertexStar(e.a());
        for (uint32_t w : scratch.neighbors) {
          if (Collapsible(w, region)) queue.Push(MakeEntry(e.a(), w, star_a));
        }
      }
      if (result.faces_removed < budget && has_overshoot && overshoot.stamp == Stamp(overshoot.a(), overshoot.b)) {
        // No 1-face collapse left for the last face: end one below the target.
        const Candidate c = Evaluate(overshoot.a(), overshoot.b);
        int shared = 0;
        if (Valid(overshoot.a(), overshoot.b, c.position, &scratch, &shared) == kValid) {
          result.faces_removed += Apply(overshoot.a(), overshoot.b, c.position);
          ++result.collapses;
          break;
        }
      }
      has_overshoot = false;
      if (collapses_in_round == 0 && allow_overshoot && min_quality_ > 0 && result.faces_removed < budget) {
        // Last resort for the exact count: the serial pass stalled above the
        // target, so it goes on without the quality rule (manifoldness and
        // the normal limit still hold). Never needed on the tested meshes.
        min_quality_ = 0;
        result.relaxed_quality_rule = true;
        collapses_in_round = 1;
      }
    }
    return result;
  }

  const SimplifyOptions& options_;
  const Mesh& input_;               // in its own numbering
  const Renumbering& renumbering_;  // input_ <-> the engine's numbering
  BigVector<Vec3d> pos_;
  BigVector<Face> faces_;
  std::vector<uint8_t> face_dead_;
  int64_t live_faces_ = 0;
  BigVector<uint32_t> begin_, count_, adj_, next_slot_;
  std::vector<uint32_t> parent_;  // the vertex a removed vertex was collapsed into
  std::vector<uint8_t> flags_;
  std::vector<uint32_t> version_;
  std::vector<uint32_t> touch_;  // Lindstrom-Turk: changes of a vertex's faces by its neighbours' collapses
  std::vector<Quadric> quadrics_;
  std::vector<uint32_t> region_;
  size_t num_attrs_ = 0;
  std::vector<float> attrs_;
  double cos_max_normal_change_ = 0;
  double min_quality_ = 0;
  double boundary_weight_ = 0;
  bool lindstrom_turk_ = false;
  bool use_quadrics_ = false;
  tbb::enumerable_thread_specific<Scratch> scratch_;
};

Mesh Engine::Output(SimplifyReport* report) const {
  const Renumbering& renumbering = renumbering_;
  Mesh out;
  std::vector<uint32_t> remap(pos_.size(), kNone);
  for (uint32_t v : renumbering.vertex_new) {
    if (flags_[v] & kRemoved) continue;
    remap[v] = static_cast<uint32_t>(out.positions.size());
    out.positions.push_back(pos_[v].cast<float>());
  }
  const size_t nv = out.positions.size();
  if (input_.HasColors()) out.colors.resize(nv);
  out.vertex_scalars.resize(input_.vertex_scalars.size());
  for (size_t k = 0; k < out.vertex_scalars.size(); ++k) {
    out.vertex_scalars[k].name = input_.vertex_scalars[k].name;
    out.vertex_scalars[k].values.resize(nv);
  }
  for (size_t v = 0; v < pos_.size(); ++v) {
    if (remap[v] == kNone) continue;
    const float* x = &attrs_[v * num_attrs_];
    if (input_.HasColors()) {
      for (int k = 0; k < 3; ++k) {
        out.colors[remap[v]][k] = static_cast<uint8_t>(std::lround(std::clamp(*x++, 0.0f, 255.0f)));
      }
    }
    for (auto& s : out.vertex_scalars) s.values[remap[v]] = *x++;
  }
  out.face_scalars.resize(input_.face_scalars.size());
  for (size_t k = 0; k < out.face_scalars.size(); ++k) out.face_scalars[k].name = input_.face_scalars[k].name;
  for (size_t old = 0; old < renumbering.face_new.size(); ++old) {
    const uint32_t f = renumbering.face_new[old];
    if (face_dead_[f]) continue;
    const Face& t = faces_[f];
    out.faces.push_back({remap[t[0]], remap[t[1]], remap[t[2]]});
    for (size_t k = 0; k < out.face_scalars.size(); ++k) {
      out.face_scalars[k].values.push_back(input_.face_scalars[k].values[old]);
    }
  }
  if (input_.HasNormals()) {
    out.normals.assign(nv, Vec3f::Zero());
    for (const Face& t : out.faces) {
      const Vec3f n = (out.positions[t[1]] - out.positions[t[0]]).cross(out.positions[t[2]] - out.positions[t[0]]);
      for (uint32_t v : t) out.normals[v] += n;
    }
    for (Vec3f& n : out.normals) {
      const float len = n.norm();
      n = len > 0 ? Vec3f(n / len) : Vec3f(0, 0, 1);
    }
  }
  report->dropped_wedge_uvs = input_.HasWedgeUvs();
  return out;
}

}  // namespace

std::string SimplifyCostName(SimplifyCost cost) {
  return cost == SimplifyCost::kLindstromTurk ? "lindstrom_turk" : "garland_heckbert";
}

SimplifyCost ParseSimplifyCost(const std::string& name) {
  if (name == "lindstrom_turk") return SimplifyCost::kLindstromTurk;
  if (name == "garland_heckbert") return SimplifyCost::kGarlandHeckbert;
  throw Error({"", -1, "cost"}, "unknown cost '" + name + "' (lindstrom_turk or garland_heckbert)");
}

void SimplifyOptions::Check() const {
  const ErrorLocation where{"", -1, "SimplifyOptions"};
  ThrowUnless(target_faces >= 0, where, "target_faces must be >= 0, got " + std::to_string(target_faces));
  ThrowUnless(target_faces > 0 || (ratio > 0 && ratio <= 1),
              where,
              "give target_faces > 0 or ratio in (0, 1], got ratio " + std::to_string(ratio));
  ThrowUnless(target_faces == 0 || ratio == 0, where, "give target_faces or ratio, not both");
  ThrowUnless(std::isfinite(max_error) && max_error >= 0, where, "max_error must be >= 0");
  ThrowUnless(std::isfinite(boundary_weight) && boundary_weight >= 0, where, "boundary_weight must be >= 0");
  ThrowUnless(std::isfinite(preserve_boundary_weight) && preserve_boundary_weight >= 0,
              where,
              "preserve_boundary_weight must be >= 0");
  ThrowUnless(max_normal_change_deg > 0 && max_normal_change_deg <= 180,
              where,
              "max_normal_change_deg must be in (0, 180], got " + std::to_string(max_normal_change_deg));
  ThrowUnless(min_triangle_quality >= 0 && min_triangle_quality < 1,
              where,
              "min_triangle_quality must be in [0, 1), got " + std::to_string(min_triangle_quality));
  ThrowUnless(num_threads >= 0, where, "num_threads must be >= 0");
  ThrowUnless(
      fit_passes >= 0 && fit_passes <= 100, where, "fit_passes must be in [0, 100], got " + std::to_string(fit_passes));
}

Json SimplifyReport::ToJson() const {
  return Json{{"cost", cost},
              {"input_vertices", input_vertices},
              {"input_faces", input_faces},
              {"target_faces", target_faces},
              {"output_vertices", output_vertices},
              {"output_faces", output_faces},
              {"collapses", collapses},
              {"rejected_collapses", rejected_collapses},
              {"rejected_link", rejected_link},
              {"rejected_boundary", rejected_boundary},
              {"rejected_normal", rejected_normal},
              {"rejected_quality", rejected_quality},
              {"locked_vertices", locked_vertices},
              {"relaxed_quality_rule", relaxed_quality_rule},
              {"stopped_by_error", stopped_by_error},
              {"num_cells", num_cells},
              {"parallel_collapses", parallel_collapses},
              {"dropped_wedge_uvs", dropped_wedge_uvs},
              {"seconds", seconds},
              {"parallel_seconds", parallel_seconds},
              {"serial_seconds", serial_seconds},
              {"fit_moves", fit_moves},
              {"fit_seconds", fit_seconds}};
}

std::string SimplifyReport::ToString() const {
  return "SimplifyReport(faces " + std::to_string(input_faces) + " -> " + std::to_string(output_faces) + ", target " +
         std::to_string(target_faces) + ", " + std::to_string(collapses) + " collapses, " + std::to_string(seconds) +
         " s)";
}

int64_t ResolveTargetFaces(int64_t input_faces, const SimplifyOptions& options) {
  options.Check();
  const int64_t target = options.target_faces > 0
                             ? options.target_faces
                             : static_cast<int64_t>(std::llround(options.ratio * static_cast<double>(input_faces)));
  ThrowUnless(target >= 1 && target <= input_faces,
              {"", -1, "target_faces"},
              "target of " + std::to_string(target) + " faces is not in [1, " + std::to_string(input_faces) +
                  "] (the input's face count)");
  return target;
}

Mesh SimplifyMesh(const Mesh& input,
                  const SimplifyOptions& options,
                  SimplifyReport* report,
                  const std::string& source,
                  const ProgressCallback& progress) {
  const auto start = std::chrono::steady_clock::now();
  input.Validate(source);
  SimplifyReport local;
  SimplifyReport& r = report != nullptr ? *report : local;
  r = SimplifyReport();
  r.input_vertices = static_cast<int64_t>(input.NumVertices());
  r.input_faces = static_cast<int64_t>(input.NumFaces());
  int64_t target = 0;
  try {
    target = ResolveTargetFaces(r.input_faces, options);
  } catch (const Error& e) {
    throw Error({source, -1, e.where().element}, e.message());
  }
  ThrowUnless(input.NumVertices() < kNone, {source, -1, ""}, "too many vertices for 32-bit indices");
  r.target_faces = target;
  r.cost = SimplifyCostName(options.cost);
  auto seconds_since = [](std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  };
  tbb::task_arena arena(options.num_threads > 0 ? options.num_threads : tbb::task_arena::automatic);
  Mesh out;
  arena.execute([&] {
    const Renumbering renumbering = MortonRenumbering(input);
    Engine engine(input, renumbering, options);
    const int64_t to_remove = engine.live_faces() - target;
    r.locked_vertices = engine.locked_vertices();
    if (to_remove > 0) {
      const auto t0 = std::chrono::steady_clock::now();
      engine.ParallelPhase(target, &r, progress, to_remove);
      r.parallel_seconds = seconds_since(t0);
      const auto t1 = std::chrono::steady_clock::now();
      if (engine.live_faces() > target) engine.SerialPhase(target, &r, progress, to_remove);
      r.serial_seconds = seconds_since(t1);
      if (options.fit_passes > 0) {  // its set-up alone is 1 % of a run
        const auto t2 = std::chrono::steady_clock::now();
        engine.FitToInput(options.fit_passes, &r);
        r.fit_seconds = seconds_since(t2);
      }
    }
    if (progress)
      progress(static_cast<uint64_t>(std::max<int64_t>(0, to_remove)),
               static_cast<uint64_t>(std::max<int64_t>(0, to_remove)));
    out = engine.Output(&r);
  });
  r.output_vertices = static_cast<int64_t>(out.NumVertices());
  r.output_faces = static_cast<int64_t>(out.NumFaces());
  r.seconds = seconds_since(start);
  return out;
}

}  // namespace meshloc::mesh
