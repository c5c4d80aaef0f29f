// The screened Poisson octree's compact tables (keys stored per sibling
// group, the first child as a rank over one bit per node, 4- or 8-byte
// corner keys) against their definitions, on a tree deep enough to use both
// corner key widths.
#include "libmesh/poisson_octree.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace meshloc::mesh {
namespace {

namespace pr = poisson;

// Three clusters of samples inserted at depths 3 to 10 (corner keys are 4
// bytes up to depth 9, 8 bytes deeper), so the tree has leaves at many
// depths next to each other.
pr::Octree MakeTree(std::vector<pr::Vec3d>* points, std::vector<int>* depths) {
  std::mt19937 rng(5);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_int_distribution<int> depth(3, 10);
  const pr::Vec3d centres[3] = {{0.3, 0.3, 0.4}, {0.7, 0.6, 0.5}, {0.5, 0.8, 0.2}};
  for (int i = 0; i < 3000; ++i) {
    pr::Vec3d p = centres[i % 3] + 0.05 * pr::Vec3d(gauss(rng), gauss(rng), gauss(rng));
    p = p.cwiseMax(0.0).cwiseMin(1.0);
    points->push_back(p);
    depths->push_back(depth(rng));
  }
  return pr::BuildOctree(*points, *depths, 10, 2);
}

TEST(PoissonOctreeTest, CompactTablesMatchTheirDefinitions) {
  std::vector<pr::Vec3d> points;
  std::vector<int> depths;
  const pr::Octree tree = MakeTree(&points, &depths);
  ASSERT_EQ(tree.max_depth, 10);
  ASSERT_EQ(tree.levels.size(), 11u);
  EXPECT_EQ(tree.levels[0].keys.size(), 1u);
  EXPECT_EQ(tree.levels[0].keys[0], 0u);
  size_t leaves = 0;
  for (int d = 0; d <= tree.max_depth; ++d) {
    const auto& level = tree.levels[d];
    const size_t n = level.keys.size();
    ASSERT_GT(n, 0u) << "depth " << d;
    if (d > 0) {
      ASSERT_EQ(n % 8, 0u) << "depth " << d;
    }
    std::vector<uint64_t> keys(n);
    for (size_t i = 0; i < n; ++i) {
      keys[i] = level.keys[i];
      ASSERT_EQ(keys[i] & 7, i & 7) << "depth " << d << " node " << i;
      if (i > 0) {
        ASSERT_LT(keys[i - 1], keys[i]) << "depth " << d << " node " << i;
      }
      ASSERT_EQ(level.FindNode(keys[i]), static_cast<int32_t>(i)) << "depth " << d;
    }
    // Keys that are not nodes: the gaps of the sorted key array.
    for (size_t i = 1; i < n; ++i) {
      if (keys[i] > keys[i - 1] + 1) {
        ASSERT_EQ(level.FindNode(keys[i - 1] + 1), -1) << "depth " << d;
      }
    }
    EXPECT_EQ(level.FindNode(uint64_t{1} << (3 * d)), -1) << "outside the grid, depth " << d;
    // First children: by key, and the 8 children consecutive.
    for (size_t i = 0; i < n; ++i) {
      const int32_t child = level.first_child[i];
      if (d == tree.max_depth) {
        ASSERT_EQ(child, -1);
      } else {
        ASSERT_EQ(child, tree.levels[d + 1].FindNode(keys[i] << 3)) << "depth " << d << " node " << i;
        for (int c = 0; child >= 0 && c < 8; ++c) {
          ASSERT_EQ(tree.levels[d + 1].keys[child + c], (keys[i] << 3) | static_cast<uint64_t>(c));
        }
      }
      leaves += child < 0;
    }
    // Corners: sorted, found, and the node -> corner table by coordinates.
    const size_t nc = level.corner_keys.size();
    for (size_t k = 0; k < nc; ++k) {
      if (k > 0) {
        ASSERT_LT(level.corner_keys[k - 1], level.corner_keys[k]) << "depth " << d;
      }
      ASSERT_EQ(level.FindCorner(level.corner_keys[k]), static_cast<int32_t>(k)) << "depth " << d;
    }
    for (size_t i = 0; i < n; ++i) {
      uint32_t x, y, z;
      pr::MortonDecode(keys[i], &x, &y, &z);
      for (int c = 0; c < 8; ++c) {
        const int32_t k = level.NodeCorner(i, c);
        ASSERT_GE(k, 0) << "depth " << d << " node " << i;
        ASSERT_EQ(level.corner_keys[k], pr::MortonEncode(x + (c & 1), y + ((c >> 1) & 1), z + (c >> 2)));
      }
    }
    EXPECT_EQ(level.FindCorner(pr::MortonEncode(0, 0, (uint32_t{1} << d) + 1)), -1) << "depth " << d;
  }
  EXPECT_GT(leaves, 1000u);
  // Every sample's cell at its depth is a node, and descending from the root
  // ends in a leaf containing the sample at that depth or deeper.
  std::array<int32_t, pr::kMaxDepth + 1> path;
  for (size_t i = 0; i < points.size(); ++i) {
    const auto c = pr::CellOf(points[i], depths[i]);
    ASSERT_GE(tree.levels[depths[i]].FindNode(pr::MortonEncode(c[0], c[1], c[2])), 0) << "sample " << i;
    const int leaf = tree.Descend(points[i], &path);
    ASSERT_GE(leaf, depths[i]) << "sample " << i;
    ASSERT_EQ(tree.levels[leaf].first_child[path[leaf]], -1) << "sample " << i;
    const auto lc = pr::CellOf(points[i], leaf);
    ASSERT_EQ(tree.levels[leaf].keys[path[leaf]], pr::MortonEncode(lc[0], lc[1], lc[2])) << "sample " << i;
  }
}

// In Morton order of their depth-16 cells, as ReconstructPoisson passes
// the samples.
void SortInMortonOrder(std::vector<pr::Vec3d>* points) {
  std::sort(points->begin(), points->end(), [](const pr::Vec3d& a, const pr::Vec3d& b) {
    const auto ca = pr::CellOf(a, 16), cb = pr::CellOf(b, 16);
    return pr::MortonEncode(ca[0], ca[1], ca[2]) < pr::MortonEncode(cb[0], cb[1], cb[2]);
  });
}

// A plane sampled on a regular grid of spacing 1/512 (rho = 512^2 samples
// per unit area), at the centres of the depth-8 cells (on the borders of
// the depth-9 ones), in Morton order as ReconstructPoisson passes them.
std::vector<pr::Vec3d> SampledPlane(double* rho) {
  std::vector<pr::Vec3d> points;
  for (int i = 0; i <= 256; ++i) {
    for (int j = 0; j <= 256; ++j) points.emplace_back(0.25 + i / 512.0, 0.25 + j / 512.0, 0.5 + 0.5 / 256.0);
  }
  SortInMortonOrder(&points);
  *rho = 512.0 * 512.0;
  return points;
}

// The splat depth is where a cell of the surface holds samples_per_node
// samples: log4(rho / 1.5) = 8.71 on the plane. A depth-8 cell holds 4
// samples, so the 27 cells around one hold 36 (fewer than 36 x 1.5); at
// depth 7 they hold 9 x 16 = 144, so the kernel is evaluated at depth 7,
// where the plane lies a quarter cell above the cells' borders: W_7 = 16 x
// 0.553 / (19/32) = 14.9, D = 7 + log4(14.9 / 1.5) = 8.66. Each sample
// stands for about 1 / rho of the surface.
TEST(PoissonOctreeTest, SplatDepthFollowsTheSampleDensity) {
  double rho = 0.0;
  const std::vector<pr::Vec3d> points = SampledPlane(&rho);
  std::vector<int> depths;
  std::vector<double> areas;
  pr::EstimateSplatDepths(points, 11, 1.5, &depths, &areas);
  ASSERT_EQ(depths.size(), points.size());
  ASSERT_EQ(areas.size(), points.size());
  size_t interior = 0;
  for (size_t s = 0; s < points.size(); ++s) {
    // Away from the patch's rim (where the density falls off).
    if (std::abs(points[s].x() - 0.5) > 0.2 || std::abs(points[s].y() - 0.5) > 0.2) continue;
    ++interior;
    const double depth = -std::log(areas[s] * 1.5) / std::log(4.0);
    EXPECT_NEAR(depth, 8.66, 0.02) << "sample " << s;
    EXPECT_EQ(depths[s], 9) << "sample " << s;
    EXPECT_NEAR(areas[s] * rho, 1.07, 0.02) << "sample " << s;
  }
  EXPECT_GT(interior, 40000u);
  // Rim samples have fewer neighbours: never deeper than the interior.
  for (size_t s = 0; s < points.size(); ++s) EXPECT_LE(depths[s], 9) << "sample " << s;
}

// Evenly spread samples get one depth wherever the surface crosses the
// cells. 100 k samples on a sphere of radius 0.4: rho = 49.7 k per unit
// area, D = log4(rho / 1.5) = 7.51 at depth 8 (kernel depth 6, about 12
// samples per cell of the surface). A surface that clips only a corner of a
// cell leaves few samples in it: when the level was the finest whose own
// cell held 4 samples_per_node, 8.8 % of these samples got a depth other
// than 8, the lowest D 5.0 (areas up to 31 times the median). Now all get
// depth 8 and D 7.13 to 7.76: what is left is the kernel's own aliasing
// (where the sphere crosses the cells).
TEST(PoissonOctreeTest, SplatDepthIsEvenOnAnEvenlySampledSphere) {
  std::mt19937 rng(11);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::vector<pr::Vec3d> points;
  for (int i = 0; i < 100000; ++i) {
    const pr::Vec3d v(gauss(rng), gauss(rng), gauss(rng));
    points.push_back(pr::Vec3d(0.5, 0.5, 0.5) + 0.4 * v.normalized());
  }
  SortInMortonOrder(&points);
  std::vector<int> depths;
  std::vector<double> areas;
  pr::EstimateSplatDepths(points, 8, 1.5, &depths, &areas);
  const double expected = std::log(100000.0 / (4.0 * M_PI * 0.16) / 1.5) / std::log(4.0);
  double lowest = 1e9, highest = -1e9;
  for (size_t s = 0; s < points.size(); ++s) {
    const double depth = -std::log(areas[s] * 1.5) / std::log(4.0);
    lowest = std::min(lowest, depth);
    highest = std::max(highest, depth);
    EXPECT_EQ(depths[s], 8) << "sample " << s;
  }
  EXPECT_GT(lowest, expected - 0.5);
  EXPECT_LT(highest, expected + 0.5);
}

// The density at arbitrary positions is the samples' own estimate: at the
// samples themselves (queried in reverse order) it is their D exactly, and
// on the plane between the samples it is the plane's 8.66 (the derivation
// above). Off the plane the kernel is read where the query's cell holds
// samples: one depth-7 cell off, its depth-7 cell holds none, so the
// kernel depth is 6 and D at most 6 + 2; two cells off, at most 5 + 2;
// beside the patch, at (0.9, 0.9), its depth-2 cell holds one sample (the
// patch's corner, (0.75, 0.75)) and its depth-3 cell none: at most 2 + 2.
TEST(PoissonOctreeTest, DensityAtAnyPointIsTheSamplesEstimate) {
  double rho = 0.0;
  const std::vector<pr::Vec3d> points = SampledPlane(&rho);
  std::vector<int> depths;
  std::vector<double> areas;
  pr::EstimateSplatDepths(points, 11, 1.5, &depths, &areas);
  const std::vector<pr::Vec3d> reversed(points.rbegin(), points.rend());
  const std::vector<double> at_samples = pr::EstimateDensityDepths(points, 11, 1.5, reversed);
  ASSERT_EQ(at_samples.size(), points.size());
  for (size_t s = 0; s < points.size(); ++s) {
    const double depth = -std::log(areas[s] * 1.5) / std::log(4.0);
    EXPECT_NEAR(at_samples[points.size() - 1 - s], depth, 1e-12) << "sample " << s;
  }
  const double z = 0.5 + 0.5 / 256.0;
  const std::vector<pr::Vec3d> queries = {{0.5 + 0.3 / 512.0, 0.5 + 0.7 / 512.0, z},
                                          {0.5, 0.5, z + 1.0 / 128.0},
                                          {0.5, 0.5, z + 2.0 / 128.0},
                                          {0.9, 0.9, z}};
  const std::vector<double> d = pr::EstimateDensityDepths(points, 11, 1.5, queries);
  EXPECT_NEAR(d[0], 8.66, 0.02);
  EXPECT_LE(d[1], 8.0 + 1e-12);
  EXPECT_GT(d[1], 7.0);
  EXPECT_LE(d[2], 7.0 + 1e-12);
  EXPECT_GT(d[2], 6.0);
  EXPECT_LE(d[3], 4.0 + 1e-12);
}

// Where the samples are sparser than the kernel depth's cells, their depth
// does not depend on the requested depth, so a deeper --depth does not
// refine a sparse scan further. Where they are denser, the depth is
// extrapolated from the kernel depth and clamped to max_depth, the area
// unchanged. An outlier far from the plane gets a shallow depth although
// its depth-1 cell holds the whole plane.
TEST(PoissonOctreeTest, SplatDepthOfSparseSamplesIgnoresTheRequestedDepth) {
  double rho = 0.0;
  std::vector<pr::Vec3d> points = SampledPlane(&rho);
  points.emplace_back(0.5, 0.5, 0.8);  // last in Morton order too (largest z)
  std::vector<int> depths11, depths14, depths7;
  std::vector<double> areas11, areas14, areas7;
  pr::EstimateSplatDepths(points, 11, 1.5, &depths11, &areas11);
  pr::EstimateSplatDepths(points, 14, 1.5, &depths14, &areas14);
  pr::EstimateSplatDepths(points, 7, 1.5, &depths7, &areas7);
  for (size_t s = 0; s + 1 < points.size(); ++s) {
    EXPECT_EQ(depths11[s], depths14[s]) << "sample " << s;
    EXPECT_DOUBLE_EQ(areas11[s], areas14[s]) << "sample " << s;
    const bool interior = std::abs(points[s].x() - 0.5) <= 0.2 && std::abs(points[s].y() - 0.5) <= 0.2;
    if (interior) {
      EXPECT_EQ(depths7[s], 7) << "sample " << s;
    }
  }
  // Depth 7: the kernel depth 5 holds 4^3 x 4 = 256 samples per cell; the
  // plane lies 1/16 of a depth-5 cell above a cell border, where the normal
  // axis's sum of squared B-splines is 0.505 instead of 19/32, so W_5 =
  // 217.8 and D = 5 + log4(217.8 / 1.5) = 8.59.
  const size_t centre =
      std::min_element(points.begin(),
                       points.end() - 1,
                       [](const auto& a, const auto& b) {
                         return (a - pr::Vec3d(0.5, 0.5, 0.5)).norm() < (b - pr::Vec3d(0.5, 0.5, 0.5)).norm();
                       }) -
      points.begin();
  EXPECT_NEAR(-std::log(areas7[centre] * 1.5) / std::log(4.0), 8.59, 0.01);
  const size_t outlier = points.size() - 1;
  EXPECT_LE(depths11[outlier], 4);
  EXPECT_EQ(depths11[outlier], depths14[outlier]);
}

}  // namespace
}  // namespace meshloc::mesh
