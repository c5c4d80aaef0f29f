// The screened Poisson octree's compact tables (keys stored per sibling
// group, the first child as a rank over one bit per node, 4- or 8-byte
// corner keys) against their definitions, on a tree deep enough to use both
// corner key widths.
#include "libmesh/poisson_octree.h"

#include <gtest/gtest.h>

#include <algorithm>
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

}  // namespace
}  // namespace meshloc::mesh
