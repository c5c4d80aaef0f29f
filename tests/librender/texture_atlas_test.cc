#include "librender/texture_atlas.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <random>

#include "tests/support/test_support.h"

namespace meshloc::render {
namespace {

using ::testing::HasSubstr;

// Every texel of every atlas is covered at most once, and every rectangle
// lies inside its atlas.
void ExpectDisjointInside(const PackingResult& packing) {
  std::vector<std::vector<uint8_t>> used;
  for (const auto& [w, h] : packing.atlas_sizes) used.emplace_back(size_t(w) * h, 0);
  for (size_t i = 0; i < packing.rects.size(); ++i) {
    const PackedRect& r = packing.rects[i];
    ASSERT_GE(r.atlas, 0) << "rect " << i;
    ASSERT_LT(r.atlas, static_cast<int>(packing.atlas_sizes.size()));
    const auto [w, h] = packing.atlas_sizes[r.atlas];
    ASSERT_GE(r.x, 0);
    ASSERT_GE(r.y, 0);
    ASSERT_LE(r.x + r.width, w) << "rect " << i;
    ASSERT_LE(r.y + r.height, h) << "rect " << i;
    for (int y = r.y; y < r.y + r.height; ++y) {
      for (int x = r.x; x < r.x + r.width; ++x) {
        uint8_t& texel = used[r.atlas][size_t(y) * w + x];
        ASSERT_EQ(texel, 0) << "rect " << i << " overlaps at " << x << "," << y;
        texel = 1;
      }
    }
  }
}

std::vector<std::pair<int, int>> RandomSizes(int n, int max_side, uint32_t seed) {
  std::mt19937 rng(seed);
  // Chart-like: many small, a few large, aspect up to 4.
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<std::pair<int, int>> sizes;
  for (int i = 0; i < n; ++i) {
    const int a = 4 + static_cast<int>(std::pow(unit(rng), 3) * max_side);
    const int b = std::max(4, static_cast<int>(a * (0.25 + 0.75 * unit(rng))));
    sizes.push_back(unit(rng) < 0.5 ? std::pair{a, b} : std::pair{b, a});
  }
  return sizes;
}

TEST(PackRects, ChartsAreDisjointInsideOneAtlasWithLittleWaste) {
  const auto sizes = RandomSizes(500, 120, 7);
  const PackingResult packing = PackRects(sizes, 4096);
  ExpectDisjointInside(packing);
  ASSERT_EQ(packing.atlas_sizes.size(), 1u);
  // Skyline bottom-left on sorted chart-like rectangles: measured 0.86 here;
  // 0.8 leaves room for heuristic changes but catches a broken packer.
  EXPECT_GT(packing.fill_ratio, 0.8);
}

TEST(PackRects, OverflowingRectanglesOpenMoreAtlases) {
  const auto sizes = RandomSizes(400, 100, 11);
  const PackingResult packing = PackRects(sizes, 256);
  ExpectDisjointInside(packing);
  EXPECT_GT(packing.atlas_sizes.size(), 1u);
  for (const auto& [w, h] : packing.atlas_sizes) {
    EXPECT_LE(w, 256);
    EXPECT_LE(h, 256);
  }
  EXPECT_GT(packing.fill_ratio, 0.7);
}

TEST(PackRects, TooLargeRectangleIsAnError) {
  EXPECT_THAT(testing::ErrorOf([] {
                PackRects({{10, 10}, {300, 20}}, 256);
              }),
              HasSubstr("chart 1: rectangle 300x20 does not fit an atlas of 256"));
}

TEST(SampleBilinear, PixelCentresAreExactAndBetweenIsLinear) {
  mesh::ImageU8 image(2, 1, 3, 0);
  image.at(1, 0, 0) = 200;
  EXPECT_FLOAT_EQ(SampleBilinear(image, {0.5f, 0.5f})[0], 0.0f);
  EXPECT_FLOAT_EQ(SampleBilinear(image, {1.5f, 0.5f})[0], 200.0f);
  EXPECT_FLOAT_EQ(SampleBilinear(image, {1.0f, 0.5f})[0], 100.0f);
  EXPECT_FLOAT_EQ(SampleBilinear(image, {-3.0f, 0.5f})[0], 0.0f);  // clamped
}

}  // namespace
}  // namespace meshloc::render
