#include "libloc/matching.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "libloc/feature_io.h"
#include "libloc/sift.h"
#include "tests/libloc/synthetic_images.h"
#include "tests/support/test_support.h"

namespace meshloc::loc {
namespace {

using meshloc::testing::ErrorOf;
using meshloc::testing::ScratchDir;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

ImageFeatures FromRows(const std::vector<std::vector<float>>& rows) {
  ImageFeatures f;
  f.descriptor_dim = rows.empty() ? 0 : static_cast<int>(rows[0].size());
  for (size_t i = 0; i < rows.size(); ++i) {
    f.keypoints.emplace_back(static_cast<float>(i), 0.0f);
    f.descriptors.insert(f.descriptors.end(), rows[i].begin(), rows[i].end());
  }
  return f;
}

MatchOptions Options(double ratio, double max_distance, bool mutual) {
  MatchOptions o;
  o.ratio_test = ratio;
  o.max_distance = max_distance;
  o.mutual_check = mutual;
  return o;
}

// a0 = (1, 0) has b0 at distance 0.1 and b1 at 0.11: ambiguous, fails the
// ratio 0.8 (0.1 > 0.8 * 0.11) but passes with the ratio off. a1 = (0, 1) has
// b2 at 0 and nothing else near: passes.
TEST(Matching, RatioTestOnHandMadeDescriptors) {
  const ImageFeatures a = FromRows({{1, 0}, {0, 1}});
  const ImageFeatures b = FromRows({{1.1f, 0}, {0.89f, 0}, {0, 1}});
  EXPECT_THAT(MatchFeatures(a, b, Options(0.8, 0, false)).matches0, ElementsAre(-1, 2));
  EXPECT_THAT(MatchFeatures(a, b, Options(1.0, 0, false)).matches0, ElementsAre(0, 2));
  // Scores: 1 - d^2 / 4, d^2 = 0.01 (float arithmetic: 1e-6).
  const PairMatches m = MatchFeatures(a, b, Options(1.0, 0, false));
  EXPECT_NEAR(m.scores0[0], 1.0f - 0.01f / 4.0f, 1e-6f);
  EXPECT_FLOAT_EQ(m.scores0[1], 1.0f);
  EXPECT_EQ(m.scores0.size(), 2u);
}

TEST(Matching, ExactTieFailsTheRatioTest) {
  const ImageFeatures a = FromRows({{1, 0}});
  const ImageFeatures b = FromRows({{1, 0.5f}, {1, -0.5f}});
  EXPECT_THAT(MatchFeatures(a, b, Options(0.99, 0, false)).matches0, ElementsAre(-1));
  // Without the ratio test the tie goes to the lower index.
  EXPECT_THAT(MatchFeatures(a, b, Options(1.0, 0, false)).matches0, ElementsAre(0));
}

// a0 and a1 both have b0 as nearest; b0's nearest is a1. The mutual check
// keeps only a1 -> b0.
TEST(Matching, MutualCheck) {
  const ImageFeatures a = FromRows({{0, 0.5f}, {0, 0.1f}});
  const ImageFeatures b = FromRows({{0, 0}, {5, 5}});
  EXPECT_THAT(MatchFeatures(a, b, Options(1.0, 0, false)).matches0, ElementsAre(0, 0));
  EXPECT_THAT(MatchFeatures(a, b, Options(1.0, 0, true)).matches0, ElementsAre(-1, 0));
}

// hloc applies the ratio test in both directions before the mutual check: b0
// is a1's clear nearest, but from b0, a0 and a1 are nearly tied.
TEST(Matching, MutualCheckAppliesTheRatioTestBothWays) {
  const ImageFeatures a = FromRows({{0, 1.0f}, {0, -1.05f}});
  const ImageFeatures b = FromRows({{0, 0}, {0, 3}});
  // a0 -> b0 (d 1 vs 2) and a1 -> b0 (d 1.05 vs 4.05) pass; b0 -> a0 (d 1 vs
  // 1.05) fails 0.8, so with the mutual check neither survives (a check
  // without the reverse ratio test would keep a0 -> b0).
  EXPECT_THAT(MatchFeatures(a, b, Options(0.8, 0, false)).matches0, ElementsAre(0, 0));
  EXPECT_THAT(MatchFeatures(a, b, Options(0.8, 0, true)).matches0, ElementsAre(-1, -1));
}

TEST(Matching, MaxDistance) {
  const ImageFeatures a = FromRows({{0, 0}, {10, 0}});
  const ImageFeatures b = FromRows({{0.5f, 0}, {10, 2}});
  EXPECT_THAT(MatchFeatures(a, b, Options(1.0, 1.0, true)).matches0, ElementsAre(0, -1));
  EXPECT_THAT(MatchFeatures(a, b, Options(1.0, 2.0, true)).matches0, ElementsAre(0, 1));  // d = 2 <= 2
  EXPECT_THAT(MatchFeatures(a, b, Options(1.0, 0.0, true)).matches0, ElementsAre(0, 1));  // off
}

// The same rules written as plain loops in double precision. With integer
// descriptors every dot product and norm is exact in float, so the GEMM
// path must give identical results, ties included.
PairMatches BruteForce(const ImageFeatures& a, const ImageFeatures& b, const MatchOptions& o) {
  const size_t na = a.NumKeypoints(), nb = b.NumKeypoints(), d = a.descriptor_dim;
  auto dist2 = [&](size_t i, size_t j) {
    double s = 0;
    for (size_t k = 0; k < d; ++k) {
      const double diff = double(a.Descriptor(i)[k]) - double(b.Descriptor(j)[k]);
      s += diff * diff;
    }
    return s;
  };
  struct Nn {
    long index = -1;
    double first = INFINITY, second = INFINITY;
  };
  std::vector<Nn> nn_a(na), nn_b(nb);
  for (size_t i = 0; i < na; ++i) {
    for (size_t j = 0; j < nb; ++j) {
      const double v = dist2(i, j);
      for (auto [nn, index] : {std::pair{&nn_a[i], long(j)}, std::pair{&nn_b[j], long(i)}}) {
        if (v < nn->first) {
          nn->second = nn->first;
          nn->first = v;
          nn->index = index;
        } else if (v < nn->second) {
          nn->second = v;
        }
      }
    }
  }
  auto ok = [&](const Nn& nn) {
    if (nn.index < 0) return false;
    if (o.ratio_test < 1 && !(nn.first <= o.ratio_test * o.ratio_test * nn.second)) return false;
    return o.max_distance <= 0 || nn.first <= o.max_distance * o.max_distance;
  };
  PairMatches m;
  m.matches0.assign(na, -1);
  for (size_t i = 0; i < na; ++i) {
    if (!ok(nn_a[i])) continue;
    if (o.mutual_check && (!ok(nn_b[nn_a[i].index]) || nn_b[nn_a[i].index].index != long(i))) continue;
    m.matches0[i] = static_cast<int32_t>(nn_a[i].index);
  }
  return m;
}

ImageFeatures RandomIntegerFeatures(size_t n, int d, int levels, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> u(0, levels - 1);
  ImageFeatures f;
  f.descriptor_dim = d;
  for (size_t i = 0; i < n; ++i) {
    f.keypoints.emplace_back(float(i), 0.0f);
    for (int k = 0; k < d; ++k) f.descriptors.push_back(static_cast<float>(u(rng)));
  }
  return f;
}

TEST(Matching, IdenticalToBruteForceReference) {
  // Both kernels (kAuto is the AVX2 one on a CPU that has it). 1500 rows > the
  // portable kernel's 1024-row GEMM block and the AVX2 kernel's 240-row cache
  // block; 4 levels in 8-D gives many ties; 37 x 53 in 5-D leaves partial
  // 6-row tiles, a padded 16-column panel and a dimension that is no multiple
  // of the vector width.
  const std::vector<std::tuple<size_t, size_t, int, int>> cases = {
      {300, 250, 16, 8}, {1500, 200, 8, 4}, {37, 53, 5, 3}, {1, 1, 4, 3}, {2, 1, 4, 3}};
  for (const auto& [na, nb, d, levels] : cases) {
    const ImageFeatures a = RandomIntegerFeatures(na, d, levels, 1), b = RandomIntegerFeatures(nb, d, levels, 2);
    for (MatchOptions o :
         {Options(0.8, 0, true), Options(0.9, 0, false), Options(1.0, 3.0, true), Options(1.0, 0, false)}) {
      const PairMatches reference = BruteForce(a, b, o);
      for (const MatchKernel kernel : {MatchKernel::kAuto, MatchKernel::kPortable}) {
        o.kernel = kernel;
        const PairMatches fast = MatchFeatures(a, b, o);
        EXPECT_EQ(fast.matches0, reference.matches0)
            << na << "x" << nb << " ratio " << o.ratio_test << " mutual " << o.mutual_check << " portable "
            << (kernel != MatchKernel::kAuto);
      }
    }
  }
}

TEST(Matching, KernelsAgreeOnFloatDescriptors) {
  // Float descriptors: the kernels round the distances differently
  // (about 1e-7 relative), so only a ratio or nearest-neighbour decision
  // within that of its threshold could differ; among ~1000 matches of random
  // 32-D descriptors none is expected that close, and a broken kernel would
  // differ in most.
  std::mt19937 rng(7);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  auto random_unit = [&](size_t n) {
    ImageFeatures f;
    f.descriptor_dim = 32;
    for (size_t i = 0; i < n; ++i) {
      f.keypoints.emplace_back(float(i), 0.0f);
      std::vector<float> v(32);
      float norm = 0;
      for (float& x : v) {
        x = normal(rng);
        norm += x * x;
      }
      for (float x : v) f.descriptors.push_back(x / std::sqrt(norm));
    }
    return f;
  };
  const ImageFeatures a = random_unit(1000);
  ImageFeatures b = random_unit(700);
  // Noisy copies of a's first 600 in b, so that there is something to match.
  for (size_t i = 0; i < 600; ++i) {
    for (int k = 0; k < 32; ++k) b.descriptors[i * 32 + k] = a.descriptors[i * 32 + k] + 0.05f * normal(rng);
  }
  MatchOptions o = Options(0.8, 0, true);
  const PairMatches fast = MatchFeatures(a, b, o);
  o.kernel = MatchKernel::kPortable;
  const PairMatches portable = MatchFeatures(a, b, o);
  EXPECT_GT(portable.NumMatches(), 500u);
  EXPECT_EQ(fast.matches0, portable.matches0);
  ASSERT_EQ(fast.scores0.size(), portable.scores0.size());
  for (size_t i = 0; i < fast.scores0.size(); ++i) EXPECT_NEAR(fast.scores0[i], portable.scores0[i], 1e-5f) << i;
}

TEST(Matching, EmptyImagesAndBadInput) {
  const ImageFeatures a = FromRows({{1, 0}});
  ImageFeatures empty;
  EXPECT_THAT(MatchFeatures(a, empty, MatchOptions()).matches0, ElementsAre(-1));
  EXPECT_TRUE(MatchFeatures(empty, a, MatchOptions()).matches0.empty());
  EXPECT_THAT(ErrorOf([&] {
                MatchFeatures(a, FromRows({{1, 0, 0}}), MatchOptions());
              }),
              HasSubstr("dimensions differ: 2 and 3"));
  ImageFeatures no_descriptors;
  no_descriptors.keypoints.emplace_back(1.0f, 1.0f);
  EXPECT_THAT(ErrorOf([&] { MatchFeatures(a, no_descriptors, MatchOptions()); }),
              HasSubstr("image 1: the features have no descriptors"));
  EXPECT_THAT(ErrorOf([&] { MatchFeatures(a, a, Options(1.5, 0, true)); }), HasSubstr("MatchOptions.ratio_test"));
  EXPECT_THAT(ErrorOf([&] { MatchFeatures(a, a, Options(0.8, -1, true)); }), HasSubstr("MatchOptions.max_distance"));
}

// SIFT on a texture and on the same texture rotated by 30 degrees, scaled by
// 0.8 and shifted: matches must follow the known similarity. 2 px: SIFT's
// localization on resampled images (measured median about 0.3 px).
TEST(Matching, SiftMatchesFollowTheKnownWarp) {
  const testing::DiscTexture texture(400, 300, 300, 5);
  const double angle = 30.0 * M_PI / 180.0, scale = 0.8;
  const Eigen::Vector2d t(120.0, -40.0);
  const mesh::ImageU8 image0 = texture.Render(400, 300, 0.0, 1.0, {0, 0});
  const mesh::ImageU8 image1 = texture.Render(400, 300, angle, scale, t);
  SiftOptions sift;
  sift.root_sift = true;
  const ImageFeatures f0 = ExtractSift(image0, sift), f1 = ExtractSift(image1, sift);
  const PairMatches m = MatchFeatures(f0, f1, MatchOptions());
  Eigen::Matrix2d r;
  r << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  size_t matched = 0, correct = 0;
  for (size_t i = 0; i < m.matches0.size(); ++i) {
    if (m.matches0[i] < 0) continue;
    ++matched;
    const Eigen::Vector2d expected = scale * r * f0.keypoints[i].cast<double>() + t;
    if ((f1.keypoints[m.matches0[i]].cast<double>() - expected).norm() < 2.0) ++correct;
  }
  EXPECT_GT(matched, 50u);
  EXPECT_GT(static_cast<double>(correct) / matched, 0.9) << correct << " / " << matched;
}

struct PairsCase {
  ScratchDir dir;
  std::string features = dir.File("features.h5");
  ImageFeatures q = RandomIntegerFeatures(120, 16, 6, 3), a = RandomIntegerFeatures(100, 16, 6, 4),
                b = RandomIntegerFeatures(90, 16, 6, 5);
  PairsCase() { WriteFeatureFile({{"q/1.jpg", q}, {"db/a.jpg", a}, {"db/b.jpg", b}}, features); }
};

TEST(MatchPairs, WritesEveryPairOnceIdenticalForAnyThreadCount) {
  PairsCase c;
  const FeatureFile file(c.features);
  const std::vector<mesh::ImagePair> pairs = {
      {"q/1.jpg", "db/a.jpg"}, {"q/1.jpg", "db/b.jpg"}, {"db/a.jpg", "q/1.jpg"}, {"db/a.jpg", "db/b.jpg"}};
  for (const int threads : {1, 2}) {
    const std::string out = c.dir.File("matches" + std::to_string(threads) + ".h5");
    const MatchPairsReport report = MatchPairsToFile(pairs, "pairs.txt", file, file, MatchOptions(), threads, out);
    EXPECT_EQ(report.num_pairs, 3u);  // the reversed repeat is matched once
    const MatchFile matches(out);
    const PairMatches qa = matches.Read("q/1.jpg", "db/a.jpg", 120, 100);
    EXPECT_EQ(qa.matches0, MatchFeatures(c.q, c.a, MatchOptions()).matches0);
    EXPECT_EQ(matches.Read("db/a.jpg", "db/b.jpg", 100, 90).matches0, MatchFeatures(c.a, c.b, MatchOptions()).matches0);
    // The repeat reads back reversed (mutual matches invert exactly).
    const PairMatches aq = matches.Read("db/a.jpg", "q/1.jpg", 100, 120);
    EXPECT_EQ(aq.NumMatches(), qa.NumMatches());
    EXPECT_EQ(report.num_matches,
              qa.NumMatches() + matches.Read("q/1.jpg", "db/b.jpg", 120, 90).NumMatches() +
                  matches.Read("db/a.jpg", "db/b.jpg", 100, 90).NumMatches());
  }
}

TEST(MatchPairs, MissingImageNamesPairsFileAndPairBeforeWriting) {
  PairsCase c;
  const FeatureFile file(c.features);
  const std::string out = c.dir.File("matches.h5");
  const std::string message = ErrorOf([&] {
    MatchPairsToFile(
        {{"q/1.jpg", "db/a.jpg"}, {"q/1.jpg", "db/zzz.jpg"}}, "pairs.txt", file, file, MatchOptions(), 1, out);
  });
  EXPECT_THAT(message, HasSubstr("pairs.txt: pair 2 ('q/1.jpg', 'db/zzz.jpg')"));
  EXPECT_THAT(message, HasSubstr("no features for 'db/zzz.jpg' in " + c.features));
  EXPECT_FALSE(std::filesystem::exists(out));
  size_t entries = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(c.dir.path())) ++entries;
  EXPECT_EQ(entries, 1u);  // the features file only
}

TEST(MatchPairs, DimensionMismatchNamesThePair) {
  PairsCase c;
  const std::string other = c.dir.File("other.h5");
  WriteFeatureFile({{"db/x.jpg", RandomIntegerFeatures(10, 8, 6, 9)}}, other);
  const FeatureFile file0(c.features), file1(other);
  const std::string out = c.dir.File("matches.h5");
  const std::string message = ErrorOf([&] {
    MatchPairsToFile({{"q/1.jpg", "db/x.jpg"}}, "pairs.txt", file0, file1, MatchOptions(), 1, out);
  });
  EXPECT_THAT(message, HasSubstr("pairs.txt: pair ('q/1.jpg', 'db/x.jpg'): descriptors: dimensions differ: 16 and 8"));
  EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace
}  // namespace meshloc::loc
