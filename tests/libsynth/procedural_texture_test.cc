#include "libsynth/procedural_texture.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "tests/support/test_support.h"

namespace meshloc::synth {
namespace {

using ::testing::HasSubstr;

// 100,000 draws of U[0, 1): the mean's standard deviation is
// 0.289 / sqrt(1e5) = 0.0009, so 0.005 is more than 5 sigma.
TEST(Hash, UnitValuesAreUniform) {
  double sum = 0.0;
  int low = 0;
  for (int i = 0; i < 100000; ++i) {
    const float u = HashToUnit(Hash(42, i, -i));
    ASSERT_GE(u, 0.0f);
    ASSERT_LT(u, 1.0f);
    sum += u;
    low += u < 0.1f;
  }
  EXPECT_NEAR(sum / 100000.0, 0.5, 0.005);
  EXPECT_NEAR(low / 100000.0, 0.1, 0.005);
}

TEST(Hash, DependsOnEveryArgument) {
  const uint64_t h = Hash(1, 2, 3, 4);
  EXPECT_EQ(h, Hash(1, 2, 3, 4));
  EXPECT_NE(h, Hash(2, 2, 3, 4));
  EXPECT_NE(h, Hash(1, 3, 3, 4));
  EXPECT_NE(h, Hash(1, 2, 4, 4));
  EXPECT_NE(h, Hash(1, 2, 3, 5));
  EXPECT_NE(Hash(1, 2, 3), Hash(1, 3, 2));
}

TEST(SceneRng, StreamsAreReproducibleAndIndependent) {
  SceneRng a(7, 1), b(7, 1), c(7, 2), d(8, 1);
  int same_c = 0, same_d = 0;
  for (int i = 0; i < 1000; ++i) {
    const float va = a.Uniform();
    EXPECT_EQ(va, b.Uniform());
    same_c += va == c.Uniform();
    same_d += va == d.Uniform();
  }
  EXPECT_LT(same_c, 5);
  EXPECT_LT(same_d, 5);
  SceneRng r(3, 3);
  for (int i = 0; i < 1000; ++i) {
    const int k = r.Int(2, 5);
    EXPECT_GE(k, 2);
    EXPECT_LE(k, 5);
  }
}

// Noise is bounded, continuous (quintic fade: the gradient is at most a few
// units per lattice cell, so a step of 1e-3 changes it by < 0.01) and not
// constant.
TEST(Noise, BoundedContinuousAndVaried) {
  double sum = 0.0, sum_sq = 0.0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    const float x = 0.137f * static_cast<float>(i) - 500.0f;
    const float y = 0.071f * static_cast<float>(i % 313) + 3.0f;
    const float g = GradientNoise(5, x, y);
    const float v = ValueNoise(5, x, y);
    ASSERT_LE(std::abs(g), 1.0f);
    ASSERT_LE(std::abs(v), 1.0f);
    EXPECT_LT(std::abs(GradientNoise(5, x + 1e-3f, y) - g), 0.01f);
    EXPECT_LT(std::abs(ValueNoise(5, x, y + 1e-3f) - v), 0.01f);
    const float f = Fbm(9, x, y, 5);
    sum += f;
    sum_sq += static_cast<double>(f) * f;
  }
  const double mean = sum / n;
  const double stddev = std::sqrt(sum_sq / n - mean * mean);
  EXPECT_LT(std::abs(mean), 0.05);
  EXPECT_GT(stddev, 0.15);
  EXPECT_NE(GradientNoise(1, 0.5f, 0.5f), GradientNoise(2, 0.5f, 0.5f));
}

// Mean absolute difference between horizontally and vertically adjacent
// samples, in 8-bit levels: a measure of the fine detail that local
// features respond to.
double GradientEnergy(const Material& m, float x0, float y0, float step, int n) {
  double sum = 0.0;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const float x = x0 + step * static_cast<float>(i), y = y0 + step * static_cast<float>(j);
      const Rgb c = m.Eval(x, y);
      sum += ((c - m.Eval(x + step, y)).cwiseAbs().sum() + (c - m.Eval(x, y + step)).cwiseAbs().sum()) * 255.0 / 6.0;
    }
  }
  return sum / (n * n);
}

// Every material has visible detail at 1 cm / texel (a mean neighbour
// difference of at least 1.5 levels, where a flat colour gives 0; glass,
// water and painted metal are smooth by nature and only need 0.3) and
// values inside [0, 1.2] before clamping.
TEST(Material, EveryKindHasDetail) {
  for (MaterialKind kind : {MaterialKind::kBrick,
                            MaterialKind::kPlaster,
                            MaterialKind::kAshlar,
                            MaterialKind::kPaving,
                            MaterialKind::kRoofTiles,
                            MaterialKind::kSlate,
                            MaterialKind::kGlass,
                            MaterialKind::kWood,
                            MaterialKind::kStone,
                            MaterialKind::kBark,
                            MaterialKind::kLeaves,
                            MaterialKind::kWater,
                            MaterialKind::kMetal,
                            MaterialKind::kGrass}) {
    Material m;
    m.kind = kind;
    m.seed = 17;
    const double energy = GradientEnergy(m, 3.0f, 1.0f, 0.01f, 64);
    const bool smooth = kind == MaterialKind::kGlass || kind == MaterialKind::kWater || kind == MaterialKind::kMetal;
    EXPECT_GT(energy, smooth ? 0.3 : 1.5) << MaterialKindToString(kind);
    const Rgb c = m.Eval(1.234f, 5.678f);
    EXPECT_GE(c.minCoeff(), 0.0f) << MaterialKindToString(kind);
    EXPECT_LE(c.maxCoeff(), 1.2f) << MaterialKindToString(kind);
  }
}

// Non-repetitive: two 0.64 m patches of brick wall 10 m apart differ
// (mean absolute difference > 5 levels), while the same patch evaluated
// twice is identical.
TEST(Material, BrickDoesNotRepeat) {
  Material m;
  m.kind = MaterialKind::kBrick;
  m.color_a = Rgb(0.6f, 0.3f, 0.2f);
  m.seed = 3;
  double diff = 0.0, self = 0.0;
  for (int j = 0; j < 64; ++j) {
    for (int i = 0; i < 64; ++i) {
      const float x = 0.01f * static_cast<float>(i), y = 0.01f * static_cast<float>(j);
      diff += (m.Eval(x, y) - m.Eval(x + 10.0f * 0.235f * 4.0f, y + 20.0f * 0.075f)).cwiseAbs().sum() * 255.0 / 3.0;
      self += (m.Eval(x, y) - m.Eval(x, y)).cwiseAbs().sum();
    }
  }
  EXPECT_GT(diff / 4096.0, 5.0);
  EXPECT_EQ(self, 0.0);
}

// Paints the surface coordinates themselves, to check the atlas mapping.
class CoordinatePainter : public SurfacePainter {
 public:
  Rgb Paint(float x, float y) const override { return Rgb(x / 10.0f, y / 10.0f, 0.5f); }
};

TEST(TextureAtlas, PacksChartsWithoutOverlapAndMapsTexelCentres) {
  TextureAtlas atlas;
  const int t0 = atlas.AddTexture();
  const int t1 = atlas.AddTexture();
  auto painter = std::make_shared<CoordinatePainter>();
  std::vector<int> charts;
  for (int i = 0; i < 12; ++i) {
    charts.push_back(atlas.AddChart(i % 3 == 0 ? t1 : t0,
                                    Eigen::Vector2f(0.5f * i, 1.0f),
                                    Eigen::Vector2f(0.3f + 0.4f * i, 2.0f - 0.1f * i),
                                    0.05f,
                                    painter));
  }
  atlas.Pack();
  for (int a = 0; a < 12; ++a) {
    const Chart& ca = atlas.chart(charts[a]);
    const Eigen::Vector2i size = atlas.texture_size(ca.texture);
    const int pw = ca.width + 2 * kChartPaddingTexels, ph = ca.height + 2 * kChartPaddingTexels;
    EXPECT_GE(ca.x, 0);
    EXPECT_GE(ca.y, 0);
    EXPECT_LE(ca.x + pw, size.x());
    EXPECT_LE(ca.y + ph, size.y());
    for (int b = a + 1; b < 12; ++b) {
      const Chart& cb = atlas.chart(charts[b]);
      if (cb.texture != ca.texture) continue;
      const bool apart = ca.x + pw <= cb.x || cb.x + cb.width + 2 * kChartPaddingTexels <= ca.x || ca.y + ph <= cb.y ||
                         cb.y + cb.height + 2 * kChartPaddingTexels <= ca.y;
      EXPECT_TRUE(apart) << "charts " << a << " and " << b << " overlap";
    }
  }
  const std::vector<mesh::ImageU8> one = atlas.Render(1);
  const std::vector<mesh::ImageU8> two = atlas.Render(2);
  ASSERT_EQ(one.size(), 2u);
  for (size_t t = 0; t < one.size(); ++t) EXPECT_EQ(one[t].pixels, two[t].pixels);
  // The texel under Uv(p) shows the painter's colour at p (to within the
  // half-texel rounding of the texel centre: 0.025 m -> 0.65 levels, and
  // 8-bit rounding: 1 level).
  for (int i = 0; i < 12; ++i) {
    const Chart& c = atlas.chart(charts[i]);
    const Eigen::Vector2f p = c.origin_m + 0.37f * c.size_m;
    const Eigen::Vector2f uv = atlas.Uv(charts[i], p);
    const Eigen::Vector2i size = atlas.texture_size(c.texture);
    const int col = static_cast<int>(std::floor(uv.x() * static_cast<float>(size.x())));
    const int row = static_cast<int>(std::floor((1.0f - uv.y()) * static_cast<float>(size.y())));
    const mesh::ImageU8& image = one[c.texture];
    EXPECT_NEAR(image.at(col, row, 0), p.x() / 10.0f * 255.0f, 2.0) << "chart " << i;
    EXPECT_NEAR(image.at(col, row, 1), p.y() / 10.0f * 255.0f, 2.0) << "chart " << i;
  }
}

TEST(TextureAtlas, RejectsBadCharts) {
  TextureAtlas atlas;
  auto painter = std::make_shared<CoordinatePainter>();
  EXPECT_THAT(testing::ErrorOf([&] { atlas.AddChart(3, {0, 0}, {1, 1}, 0.1f, painter); }), HasSubstr("texture 3"));
  atlas.AddTexture();
  EXPECT_THAT(testing::ErrorOf([&] { atlas.AddChart(0, {0, 0}, {0, 1}, 0.1f, painter); }), HasSubstr("chart 0"));
  EXPECT_THAT(testing::ErrorOf([&] { atlas.AddChart(0, {0, 0}, {1, 1}, 0.1f, nullptr); }), HasSubstr("painter"));
  EXPECT_THAT(testing::ErrorOf([&] { atlas.Render(1); }), HasSubstr("before Pack"));
}

}  // namespace
}  // namespace meshloc::synth
