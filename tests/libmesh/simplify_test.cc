#include "libmesh/simplify.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <map>
#include <set>
#include <utility>

#include "libmesh/mesh_distance.h"
#include "tests/libmesh/simplify_test_shapes.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using ::testing::HasSubstr;
using testing::MakeGrid;
using testing::MakeIcosphere;

// Every undirected edge in at most two faces, every directed edge at most
// once (consistent orientation), no repeated corner; returns the number of
// boundary edges (in one face).
int64_t ExpectManifold(const Mesh& m) {
  std::map<std::pair<uint32_t, uint32_t>, int> directed;
  for (const Face& f : m.faces) {
    EXPECT_TRUE(f[0] != f[1] && f[1] != f[2] && f[0] != f[2]);
    for (int k = 0; k < 3; ++k) ++directed[{f[k], f[(k + 1) % 3]}];
  }
  int64_t boundary = 0;
  for (const auto& [edge, count] : directed) {
    EXPECT_EQ(count, 1) << "directed edge " << edge.first << "-" << edge.second;
    if (directed.find({edge.second, edge.first}) == directed.end()) ++boundary;
  }
  return boundary;
}

Vec3f FaceNormal(const Mesh& m, const Face& f) {
  return (m.positions[f[1]] - m.positions[f[0]]).cross(m.positions[f[2]] - m.positions[f[0]]).normalized();
}

TEST(Simplify, ReachesExactFaceCountOnClosedMesh) {
  const Mesh sphere = MakeIcosphere(5);  // 20480 faces
  SimplifyOptions options;
  options.target_faces = 2048;
  SimplifyReport report;
  const Mesh out = SimplifyMesh(sphere, options, &report);
  EXPECT_EQ(out.NumFaces(), 2048u);
  EXPECT_EQ(report.output_faces, 2048);
  EXPECT_EQ(report.input_faces, 20480);
  // A closed genus-0 manifold keeps V - E + F = 2: V = F / 2 + 2.
  EXPECT_EQ(out.NumVertices(), 1026u);
  EXPECT_EQ(ExpectManifold(out), 0);
}

TEST(Simplify, ReachesExactOddFaceCountOnOpenMesh) {
  const Mesh grid = MakeGrid(40);  // 3200 faces
  SimplifyOptions options;
  options.target_faces = 333;
  const Mesh out = SimplifyMesh(grid, options);
  EXPECT_EQ(out.NumFaces(), 333u);
  ExpectManifold(out);
}

// A bumpy sphere extracted by marching tetrahedra from its signed distance
// sampled on an n^3 lattice over [-1.3, 1.3]^3 (each cube split into six
// tetrahedra around its main diagonal): every vertex lies on a lattice edge,
// so, like the marching-cubes output of range scans (the Stanford dragon),
// the mesh is full of slivers and caps.
Mesh MakeMarchingTetrahedraSphere(int n) {
  const auto sdf = [](const Vec3f& p) {
    return p.norm() - 1.0f - 0.1f * std::sin(5.0f * p.x()) * std::sin(4.0f * p.y()) * std::sin(3.0f * p.z());
  };
  const float step = 2.6f / static_cast<float>(n);
  const auto corner = [&](int i, int j, int k) {
    return Vec3f(-1.3f + step * static_cast<float>(i),
                 -1.3f + step * static_cast<float>(j),
                 -1.3f + step * static_cast<float>(k));
  };
  const auto lattice_id = [n](int i, int j, int k) { return static_cast<int64_t>((k * (n + 1) + j) * (n + 1) + i); };
  Mesh m;
  std::map<std::pair<int64_t, int64_t>, uint32_t> crossing;
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (int k = 0; k < n; ++k) {
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) {
        for (const auto& perm : perms) {
          int c[4][3] = {{i, j, k}, {i, j, k}, {i, j, k}, {i + 1, j + 1, k + 1}};
          c[1][perm[0]] += 1;
          c[2][perm[0]] += 1;
          c[2][perm[1]] += 1;
          Vec3f pos[4];
          float value[4];
          int64_t ids[4];
          std::vector<int> inside, outside;
          for (int t = 0; t < 4; ++t) {
            pos[t] = corner(c[t][0], c[t][1], c[t][2]);
            value[t] = sdf(pos[t]);
            ids[t] = lattice_id(c[t][0], c[t][1], c[t][2]);
            (value[t] < 0 ? inside : outside).push_back(t);
          }
          if (inside.empty() || outside.empty()) continue;
          const auto cross = [&](int s, int t) {
            const auto key = std::minmax(ids[s], ids[t]);
            const auto it = crossing.find(key);
            if (it != crossing.end()) return it->second;
            const float u = value[s] / (value[s] - value[t]);
            const auto index = static_cast<uint32_t>(m.positions.size());
            m.positions.push_back(pos[s] + u * (pos[t] - pos[s]));
            crossing.emplace(key, index);
            return index;
          };
          Vec3f in_mean = Vec3f::Zero(), out_mean = Vec3f::Zero();
          for (int t : inside) in_mean += pos[t] / static_cast<float>(inside.size());
          for (int t : outside) out_mean += pos[t] / static_cast<float>(outside.size());
          const auto emit = [&](uint32_t x, uint32_t y, uint32_t z) {
            const Vec3f normal = (m.positions[y] - m.positions[x]).cross(m.positions[z] - m.positions[x]);
            if (normal.dot(out_mean - in_mean) < 0) std::swap(y, z);
            m.faces.push_back({x, y, z});
          };
          if (inside.size() == 1 || outside.size() == 1) {
            const bool one_in = inside.size() == 1;
            const int apex = one_in ? inside[0] : outside[0];
            const std::vector<int>& rest = one_in ? outside : inside;
            emit(cross(apex, rest[0]), cross(apex, rest[1]), cross(apex, rest[2]));
          } else {
            const uint32_t p00 = cross(inside[0], outside[0]), p01 = cross(inside[0], outside[1]);
            const uint32_t p11 = cross(inside[1], outside[1]), p10 = cross(inside[1], outside[0]);
            emit(p00, p01, p11);
            emit(p00, p11, p10);
          }
        }
      }
    }
  }
  return m;
}

// The dragon-at-1 % stall (22,522 faces for a target of 8,714): marching-cubes
// slivers. A quality rule on each face alone rejects every collapse that
// makes any sliver thinner, and with slivers everywhere that blocks the run;
// this sphere stalled at 158 faces for a target of 100 with that rule. The
// rule on the thinnest face of the star reaches the target.
TEST(Simplify, ReachesTargetOnMarchingTetrahedraSlivers) {
  const Mesh sphere = MakeMarchingTetrahedraSphere(24);
  ASSERT_EQ(sphere.NumFaces(), 9976u);
  EXPECT_EQ(ExpectManifold(sphere), 0);
  SimplifyOptions options;
  options.ratio = 0.01;
  SimplifyReport report;
  const Mesh out = SimplifyMesh(sphere, options, &report);
  EXPECT_EQ(out.NumFaces(), 100u);
  EXPECT_FALSE(report.relaxed_quality_rule);
  EXPECT_GT(report.rejected_quality, 0);  // the rule was exercised, not bypassed
  EXPECT_EQ(ExpectManifold(out), 0);
  // Star-shaped around the origin at this resolution: every face faces out.
  for (const Face& f : out.faces) {
    const Vec3f c = (out.positions[f[0]] + out.positions[f[1]] + out.positions[f[2]]) / 3.0f;
    EXPECT_GT(FaceNormal(out, f).dot(c.normalized()), 0.0f);
  }
}

TEST(Simplify, OddTargetOnClosedMeshGivesOneFewer) {
  SimplifyOptions options;
  options.target_faces = 1001;
  EXPECT_EQ(SimplifyMesh(MakeIcosphere(4), options).NumFaces(), 1000u);
}

TEST(Simplify, RatioGivesRoundedTarget) {
  SimplifyOptions options;
  options.ratio = 0.1;
  SimplifyReport report;
  const Mesh out = SimplifyMesh(MakeIcosphere(4), options, &report);  // 5120 faces
  EXPECT_EQ(report.target_faces, 512);
  EXPECT_EQ(out.NumFaces(), 512u);
}

// 818 faces on the unit sphere have edges of about 0.17; a chord of that
// length sags 0.17^2 / 8 = 0.004 below the sphere. The quadric placement puts
// vertices slightly outside to balance it (measured: at most 0.0050 off the
// sphere, RMS 0.00261, max 0.00753); Lindstrom-Turk's placement preserves the
// volume, so vertices sit further out (0.0096), and its memoryless cost
// spreads the error better (RMS 0.00157, max 0.00915). Bounds: measured + 15-20 %.
TEST(Simplify, SphereAtOnePercentStaysNearTheSphere) {
  const Mesh sphere = MakeIcosphere(6);  // 81920 faces, 40962 vertices: several cells
  double rms[2] = {0, 0};
  for (SimplifyCost cost : {SimplifyCost::kLindstromTurk, SimplifyCost::kGarlandHeckbert}) {
    const bool lt = cost == SimplifyCost::kLindstromTurk;
    SCOPED_TRACE(SimplifyCostName(cost));
    SimplifyOptions options;
    options.cost = cost;
    options.ratio = 0.01;
    SimplifyReport report;
    const Mesh out = SimplifyMesh(sphere, options, &report);
    EXPECT_EQ(report.cost, SimplifyCostName(cost));
    // The target rounds to 819, odd: a closed mesh ends one below it.
    EXPECT_EQ(report.target_faces, 819);
    EXPECT_EQ(out.NumFaces(), 818u);
    EXPECT_GT(report.num_cells, 1);
    EXPECT_EQ(ExpectManifold(out), 0);
    double max_offset = 0;
    for (const Vec3f& p : out.positions) max_offset = std::max(max_offset, std::abs(p.norm() - 1.0));
    MeshDistanceOptions distance_options;
    distance_options.num_samples = 100000;
    const MeshDistance d = MeasureMeshDistance(sphere, out, distance_options);
    EXPECT_LT(max_offset, lt ? 0.011 : 0.006);
    EXPECT_LT(d.rms, lt ? 0.0019 : 0.003);
    EXPECT_LT(d.max, lt ? 0.0105 : 0.0088);
    rms[lt ? 0 : 1] = d.rms;
  }
  // The quality claim on a smooth surface: Lindstrom-Turk's RMS is 0.60 of
  // the quadric one here.
  EXPECT_LT(rms[0], 0.7 * rms[1]);
}

TEST(Simplify, NoNormalFlipsOnBumpySphere) {
  // A star-shaped surface with strong bumps: every face normal must stay on
  // the outer side of the input surface near it.
  Mesh bumpy = MakeIcosphere(5);
  for (Vec3f& p : bumpy.positions) {
    const float bump = 0.15f * std::sin(6.0f * p.x()) * std::sin(6.0f * p.y()) * std::sin(6.0f * p.z());
    p *= 1.0f + bump;
  }
  struct Run {
    double ratio;
    SimplifyCost cost;
    int fit_passes;
  };
  for (const Run& run : {Run{0.1, SimplifyCost::kLindstromTurk, 0},
                         Run{0.02, SimplifyCost::kLindstromTurk, 0},
                         Run{0.02, SimplifyCost::kGarlandHeckbert, 0},
                         Run{0.02, SimplifyCost::kLindstromTurk, 3}}) {
    const double ratio = run.ratio;
    SCOPED_TRACE(SimplifyCostName(run.cost) + " fit " + std::to_string(run.fit_passes));
    SimplifyOptions options;
    options.ratio = ratio;
    options.cost = run.cost;
    options.fit_passes = run.fit_passes;
    const Mesh out = SimplifyMesh(bumpy, options);
    ExpectManifold(out);
    // Input face nearest to each output face centroid (brute force), and the
    // angle between the two normals.
    int flipped = 0;
    for (const Face& f : out.faces) {
      const Vec3f c = (out.positions[f[0]] + out.positions[f[1]] + out.positions[f[2]]) / 3.0f;
      float best = std::numeric_limits<float>::infinity();
      Vec3f best_normal = Vec3f::Zero();
      for (const Face& g : bumpy.faces) {
        const Vec3f cg = (bumpy.positions[g[0]] + bumpy.positions[g[1]] + bumpy.positions[g[2]]) / 3.0f;
        const float d = (cg - c).squaredNorm();
        if (d < best) {
          best = d;
          best_normal = FaceNormal(bumpy, g);
        }
      }
      if (FaceNormal(out, f).dot(best_normal) <= 0) ++flipped;
    }
    EXPECT_EQ(flipped, 0) << "ratio " << ratio;
  }
}

// A flat patch in world coordinates whose boundary has zero-length edges (a
// coincident copy of a boundary vertex and a zero-area face, as Poisson
// trimming leaves where it splits a triangle at a corner): there the
// Lindstrom-Turk objective is flat in the plane and the boundary term is
// scaled by a zero edge length, so only rounding noise of the incrementally
// kept star sums is left to constrain the new vertex. Before the relative
// tolerance on LT constraints, a collapse placed a vertex 22.8 m off this 7 m
// patch at a cost of about 0 (the demo's p9c had 18 vertices up to 7.3 km
// off the scene, whose faces hid the true surface in the database depth
// maps). Every output vertex must stay within one cell of the input's
// bounding box.
TEST(Simplify, LindstromTurkKeepsZeroLengthBoundaryEdgesInPlace) {
  constexpr int kN = 60;          // vertices per side
  constexpr double kCell = 0.12;  // metres
  const Eigen::Vector3d origin(-18.59, -41.76, 21.96);
  const Eigen::Vector3d u(std::cos(0.3), std::sin(0.3), 0.2);
  const Eigen::Vector3d w(-std::sin(0.3), std::cos(0.3), 0.35);
  Mesh patch;
  for (int j = 0; j < kN; ++j) {
    for (int i = 0; i < kN; ++i) patch.positions.push_back((origin + kCell * (i * u + j * w)).cast<float>());
  }
  const auto id = [](int i, int j) { return static_cast<uint32_t>(j * kN + i); };
  for (int j = 0; j + 1 < kN; ++j) {
    for (int i = 0; i + 1 < kN; ++i) {
      patch.faces.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      patch.faces.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  }
  const auto key = [](uint32_t a, uint32_t b) { return std::make_pair(std::min(a, b), std::max(a, b)); };
  std::map<std::pair<uint32_t, uint32_t>, int> uses;
  for (const Face& f : patch.faces) {
    for (int k = 0; k < 3; ++k) ++uses[key(f[k], f[(k + 1) % 3])];
  }
  // Split every boundary edge p-q of face (p, q, r) at a copy c of p: faces
  // (p, c, r) (zero area) and (c, q, r).
  for (const auto& [edge, count] : uses) {
    if (count != 1) continue;
    for (size_t fi = 0; fi < patch.faces.size(); ++fi) {
      const Face f = patch.faces[fi];
      int k = 0;
      while (k < 3 && key(f[k], f[(k + 1) % 3]) != edge) ++k;
      if (k == 3) continue;
      const uint32_t p = f[k], q = f[(k + 1) % 3], r = f[(k + 2) % 3];
      const uint32_t c = static_cast<uint32_t>(patch.positions.size());
      patch.positions.push_back(patch.positions[p]);
      patch.faces[fi] = {p, c, r};
      patch.faces.push_back({c, q, r});
      break;
    }
  }
  Vec3f lo = patch.positions[0], hi = lo;
  for (const Vec3f& p : patch.positions) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  SimplifyOptions options;
  options.ratio = 0.1;
  options.preserve_boundary = true;
  options.num_threads = 1;
  const Mesh out = SimplifyMesh(patch, options);
  const Vec3f margin = Vec3f::Constant(static_cast<float>(kCell));
  for (const Vec3f& p : out.positions) {
    EXPECT_TRUE((p.array() >= (lo - margin).array()).all() && (p.array() <= (hi + margin).array()).all())
        << p.transpose();
  }
}

TEST(Simplify, PreserveBoundaryKeepsTheSquare) {
  const Mesh grid = MakeGrid(50);
  SimplifyOptions options;
  options.ratio = 0.02;
  options.preserve_boundary = true;
  const Mesh out = SimplifyMesh(grid, options);
  EXPECT_EQ(out.NumFaces(), 100u);
  ExpectManifold(out);
  // Boundary edges lie on the square's sides and sum to its perimeter; the
  // area stays 1. 1e-5 is float rounding of coordinates in [0, 1].
  std::set<std::pair<uint32_t, uint32_t>> directed;
  for (const Face& f : out.faces) {
    for (int k = 0; k < 3; ++k) directed.insert({f[k], f[(k + 1) % 3]});
  }
  double perimeter = 0, area = 0;
  for (const auto& [a, b] : directed) {
    if (directed.count({b, a})) continue;
    const Vec3f& p = out.positions[a];
    const Vec3f& q = out.positions[b];
    const bool on_side =
        (std::abs(p.x() - q.x()) < 1e-5f && (std::abs(p.x()) < 1e-5f || std::abs(p.x() - 1) < 1e-5f)) ||
        (std::abs(p.y() - q.y()) < 1e-5f && (std::abs(p.y()) < 1e-5f || std::abs(p.y() - 1) < 1e-5f));
    EXPECT_TRUE(on_side) << p.transpose() << " - " << q.transpose();
    perimeter += (p - q).norm();
  }
  for (const Face& f : out.faces) {
    area += 0.5 * (out.positions[f[1]] - out.positions[f[0]]).cross(out.positions[f[2]] - out.positions[f[0]]).z();
  }
  EXPECT_NEAR(perimeter, 4.0, 1e-4);
  EXPECT_NEAR(area, 1.0, 1e-4);
  for (const Vec3f& p : out.positions) EXPECT_FLOAT_EQ(p.z(), 0.0f);
}

TEST(Simplify, InterpolatesColorsAndScalarsLinearly) {
  // Linear fields on a flat square stay linear: every new vertex lies on the
  // plane, and attributes are interpolated along the collapsed edge.
  Mesh grid = MakeGrid(40);
  grid.colors.resize(grid.NumVertices());
  std::vector<float>& s = grid.AddVertexScalar("quality");
  for (size_t v = 0; v < grid.NumVertices(); ++v) {
    const Vec3f& p = grid.positions[v];
    grid.colors[v] = {
        static_cast<uint8_t>(std::lround(200 * p.x())), static_cast<uint8_t>(std::lround(100 * p.y())), 7};
    s[v] = 2 * p.x() - 3 * p.y() + 1;
  }
  SimplifyOptions options;
  options.ratio = 0.1;
  options.preserve_boundary = true;
  const Mesh out = SimplifyMesh(grid, options);
  ASSERT_EQ(out.colors.size(), out.NumVertices());
  const std::vector<float>* q = out.FindVertexScalar("quality");
  ASSERT_NE(q, nullptr);
  for (size_t v = 0; v < out.NumVertices(); ++v) {
    const Vec3f& p = out.positions[v];
    // Colors: input rounding (0.5) plus output rounding (0.5).
    EXPECT_NEAR(out.colors[v][0], 200 * p.x(), 1.0) << v;
    EXPECT_NEAR(out.colors[v][1], 100 * p.y(), 1.0) << v;
    EXPECT_EQ(out.colors[v][2], 7);
    EXPECT_NEAR((*q)[v], 2 * p.x() - 3 * p.y() + 1, 1e-4) << v;
  }
}

TEST(Simplify, MaxErrorStopsEarly) {
  Mesh bumpy = MakeIcosphere(5);
  for (Vec3f& p : bumpy.positions) p *= 1.0f + 0.1f * std::sin(5.0f * p.x());
  SimplifyOptions options;
  options.target_faces = 100;
  options.max_error = 2e-3;
  SimplifyReport report;
  const Mesh out = SimplifyMesh(bumpy, options, &report);
  EXPECT_TRUE(report.stopped_by_error);
  EXPECT_GT(out.NumFaces(), 100u);
  MeshDistanceOptions distance_options;
  distance_options.num_samples = 100000;
  const MeshDistance d = MeasureMeshDistance(bumpy, out, distance_options);
  // max_error bounds each vertex's RMS distance to its merged input planes;
  // the measured surface RMS stays below it.
  EXPECT_LT(d.rms, options.max_error);
  // Without the error stop the same run reaches the target.
  options.max_error = 0;
  EXPECT_EQ(SimplifyMesh(bumpy, options).NumFaces(), 100u);
}

TEST(Simplify, SameResultForOneAndTwoThreads) {
  Mesh sphere = MakeIcosphere(6);
  for (Vec3f& p : sphere.positions) p *= 1.0f + 0.05f * std::sin(7.0f * p.x()) * std::cos(3.0f * p.y());
  sphere.colors.resize(sphere.NumVertices());
  for (size_t v = 0; v < sphere.NumVertices(); ++v) {
    const Vec3f& p = sphere.positions[v];
    sphere.colors[v] = {static_cast<uint8_t>(std::lround(100 + 90 * p.x())), static_cast<uint8_t>(v % 251), 30};
  }
  // Both costs; the final fit's projections also run in parallel.
  for (const auto& [cost, fit_passes] : {std::pair{SimplifyCost::kLindstromTurk, 0},
                                         std::pair{SimplifyCost::kGarlandHeckbert, 0},
                                         std::pair{SimplifyCost::kLindstromTurk, 2}}) {
    SCOPED_TRACE(SimplifyCostName(cost) + " fit " + std::to_string(fit_passes));
    SimplifyOptions options;
    options.cost = cost;
    options.fit_passes = fit_passes;
    options.ratio = 0.05;
    options.num_threads = 1;
    SimplifyReport report1, report2;
    const Mesh one = SimplifyMesh(sphere, options, &report1);
    options.num_threads = 2;
    const Mesh two = SimplifyMesh(sphere, options, &report2);
    EXPECT_GT(report1.num_cells, 1);
    EXPECT_GT(report1.parallel_collapses, 0);
    EXPECT_EQ(report1.fit_moves > 0, fit_passes > 0);
    EXPECT_EQ(one.positions, two.positions);
    EXPECT_EQ(one.faces, two.faces);
    EXPECT_EQ(one.colors, two.colors);
  }
}

// The final fit moves vertices onto the input surface: on a bumpy sphere at
// 2 % it lowers the RMS distance with either cost (2 * 10^4 samples: the
// one-sided RMS values converge to a few per cent).
TEST(Simplify, FitLowersTheErrorAtTwoPercent) {
  Mesh bumpy = MakeIcosphere(5);
  for (Vec3f& p : bumpy.positions) p *= 1.0f + 0.08f * std::sin(5.0f * p.x()) * std::sin(4.0f * p.y());
  MeshDistanceOptions distance_options;
  distance_options.num_samples = 20000;
  for (SimplifyCost cost : {SimplifyCost::kLindstromTurk, SimplifyCost::kGarlandHeckbert}) {
    SCOPED_TRACE(SimplifyCostName(cost));
    SimplifyOptions options;
    options.cost = cost;
    options.ratio = 0.02;
    const double without = MeasureMeshDistance(bumpy, SimplifyMesh(bumpy, options), distance_options).rms;
    options.fit_passes = 2;
    SimplifyReport report;
    const Mesh fitted = SimplifyMesh(bumpy, options, &report);
    const double with = MeasureMeshDistance(bumpy, fitted, distance_options).rms;
    EXPECT_GT(report.fit_moves, 0);
    EXPECT_EQ(fitted.NumFaces(), 410u);
    // Measured: 0.86 of the RMS without the fit (Lindstrom-Turk), 0.60
    // (quadrics).
    EXPECT_LT(with, 0.95 * without);
  }
}

TEST(Simplify, KeepsNormalsFaceScalarsAndReportsDroppedUvs) {
  Mesh sphere = MakeIcosphere(3);
  sphere.normals = sphere.positions;
  sphere.AddFaceScalar("label", 4.0f);
  sphere.wedge_uvs.assign(3 * sphere.NumFaces(), Vec2f(0.5f, 0.5f));
  SimplifyOptions options;
  options.ratio = 0.25;
  SimplifyReport report;
  const Mesh out = SimplifyMesh(sphere, options, &report);
  ASSERT_EQ(out.normals.size(), out.NumVertices());
  for (size_t v = 0; v < out.NumVertices(); ++v) EXPECT_GT(out.normals[v].dot(out.positions[v].normalized()), 0.95f);
  ASSERT_NE(out.FindFaceScalar("label"), nullptr);
  EXPECT_EQ(out.FindFaceScalar("label")->size(), out.NumFaces());
  EXPECT_TRUE(report.dropped_wedge_uvs);
  EXPECT_TRUE(out.wedge_uvs.empty());
  out.Validate("out");
  EXPECT_EQ(report.ToJson()["output_faces"], static_cast<int64_t>(out.NumFaces()));
}

// The engine works on a copy of the input renumbered in Morton order (for
// memory locality); the output still lists the surviving vertices and faces
// in input order, each face with its own scalars. The icosphere's vertices
// are in subdivision order, far from Morton order, so an engine-order output
// fails every check below.
TEST(Simplify, KeepsTheInputOrderOfVerticesAndFaces) {
  Mesh sphere = MakeIcosphere(4);  // 5120 faces, 2562 vertices
  std::vector<float>& face_id = sphere.AddFaceScalar("face_id");
  for (size_t f = 0; f < sphere.NumFaces(); ++f) face_id[f] = static_cast<float>(f);
  SimplifyOptions options;
  options.ratio = 0.9;  // 256 collapses: most vertices never move
  const Mesh out = SimplifyMesh(sphere, options);
  ASSERT_EQ(out.NumFaces(), 4608u);
  const std::vector<float>& ids = *out.FindFaceScalar("face_id");
  ASSERT_EQ(ids.size(), out.NumFaces());
  for (size_t f = 1; f < ids.size(); ++f) EXPECT_LT(ids[f - 1], ids[f]) << f;
  // A vertex that never moved keeps its input position exactly (the
  // Lindstrom-Turk placement of a collapse is off the input vertices).
  std::map<std::array<float, 3>, uint32_t> input_index;
  for (uint32_t v = 0; v < sphere.NumVertices(); ++v) {
    const Vec3f& p = sphere.positions[v];
    input_index[{p.x(), p.y(), p.z()}] = v;
  }
  std::vector<int64_t> original(out.NumVertices(), -1);
  int64_t previous = -1, unmoved = 0;
  for (size_t v = 0; v < out.NumVertices(); ++v) {
    const Vec3f& p = out.positions[v];
    const auto it = input_index.find({p.x(), p.y(), p.z()});
    if (it == input_index.end()) continue;
    original[v] = it->second;
    ++unmoved;
    EXPECT_GT(original[v], previous) << v;
    previous = original[v];
  }
  EXPECT_GT(unmoved, 1500);
  // A surviving face with three unmoved corners is its input face, corners
  // in the same order.
  int64_t checked = 0;
  for (size_t f = 0; f < out.NumFaces(); ++f) {
    const Face& t = out.faces[f];
    if (original[t[0]] < 0 || original[t[1]] < 0 || original[t[2]] < 0) continue;
    const Face& in = sphere.faces[static_cast<size_t>(ids[f])];
    for (int k = 0; k < 3; ++k) EXPECT_EQ(original[t[k]], in[k]) << f;
    ++checked;
  }
  EXPECT_GT(checked, 3000);
}

TEST(Simplify, BadOptionsNameTheField) {
  const Mesh sphere = MakeIcosphere(1);  // 80 faces
  SimplifyOptions options;
  EXPECT_THAT(testing::ErrorOf([&] { SimplifyMesh(sphere, options, nullptr, "in.ply"); }),
              HasSubstr("give target_faces > 0 or ratio"));
  options.target_faces = 81;
  const std::string above = testing::ErrorOf([&] { SimplifyMesh(sphere, options, nullptr, "in.ply"); });
  EXPECT_THAT(above, HasSubstr("in.ply"));
  EXPECT_THAT(above, HasSubstr("not in [1, 80]"));
  options.ratio = 0.5;
  EXPECT_THAT(testing::ErrorOf([&] { options.Check(); }), HasSubstr("not both"));
  options = {};
  options.ratio = 1.5;
  EXPECT_THAT(testing::ErrorOf([&] { options.Check(); }), HasSubstr("ratio"));
  options.ratio = 0.5;
  options.max_normal_change_deg = 0;
  EXPECT_THAT(testing::ErrorOf([&] { options.Check(); }), HasSubstr("max_normal_change_deg"));
  options.max_normal_change_deg = 60;
  options.max_error = -1;
  EXPECT_THAT(testing::ErrorOf([&] { options.Check(); }), HasSubstr("max_error"));
  options.max_error = 0;
  options.fit_passes = -1;
  EXPECT_THAT(testing::ErrorOf([&] { options.Check(); }), HasSubstr("fit_passes"));
  EXPECT_THAT(testing::ErrorOf([&] { ParseSimplifyCost("lindstrom"); }), HasSubstr("unknown cost 'lindstrom'"));
  EXPECT_EQ(ParseSimplifyCost("garland_heckbert"), SimplifyCost::kGarlandHeckbert);
  EXPECT_EQ(ParseSimplifyCost(SimplifyCostName(SimplifyCost::kLindstromTurk)), SimplifyCost::kLindstromTurk);
}

TEST(Simplify, RejectsInvalidInputNamingTheSource) {
  Mesh broken = MakeIcosphere(1);
  broken.faces[3][1] = 999;
  SimplifyOptions options;
  options.ratio = 0.5;
  EXPECT_THAT(testing::ErrorOf([&] { SimplifyMesh(broken, options, nullptr, "broken.ply"); }), HasSubstr("broken.ply"));
}

}  // namespace
}  // namespace meshloc::mesh
