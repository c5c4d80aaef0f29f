#include "libloc/retrieval.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <filesystem>
#include <random>

#include "libloc/feature_io.h"
#include "tests/support/test_support.h"

namespace meshloc::loc {
namespace {

using meshloc::testing::ErrorOf;
using meshloc::testing::ScratchDir;
using ::testing::DoubleEq;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr int kDim = 32;

Eigen::VectorXf RandomUnitPositive(std::mt19937& rng) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  Eigen::VectorXf v(kDim);
  for (int k = 0; k < kDim; ++k) v[k] = u(rng) * u(rng) * u(rng);  // sparse-ish, like RootSIFT
  return v.normalized();
}

// A toy world: a pool of 48 "visual words"; each place shows 10 of them. An
// image of a place holds 60 descriptors, each a word of the place plus noise.
struct World {
  std::vector<Eigen::VectorXf> words;
  std::vector<std::vector<int>> place_words;
  explicit World(int num_places, uint32_t seed) {
    std::mt19937 rng(seed);
    for (int w = 0; w < 48; ++w) words.push_back(RandomUnitPositive(rng));
    std::uniform_int_distribution<int> pick(0, 47);
    for (int p = 0; p < num_places; ++p) {
      place_words.emplace_back();
      for (int i = 0; i < 10; ++i) place_words.back().push_back(pick(rng));
    }
  }
  ImageFeatures Image(int place, uint32_t seed) const {
    std::mt19937 rng(seed);
    std::normal_distribution<float> noise(0.0f, 0.04f);
    std::uniform_int_distribution<size_t> pick(0, place_words[place].size() - 1);
    ImageFeatures f;
    f.descriptor_dim = kDim;
    for (int i = 0; i < 60; ++i) {
      Eigen::VectorXf d = words[place_words[place][pick(rng)]];
      for (int k = 0; k < kDim; ++k) d[k] = std::max(0.0f, d[k] + noise(rng));
      d.normalize();
      f.keypoints.emplace_back(float(i), float(i));
      f.descriptors.insert(f.descriptors.end(), d.data(), d.data() + kDim);
    }
    return f;
  }
};

std::vector<float> AllDescriptors(const std::vector<ImageFeatures>& images) {
  std::vector<float> all;
  for (const ImageFeatures& f : images) all.insert(all.end(), f.descriptors.begin(), f.descriptors.end());
  return all;
}

TEST(Retrieval, QueryRetrievesItsOwnPlaceFirst) {
  const World world(6, 42);
  GlobalDescriptors db, queries;
  VocabularyOptions vo;
  vo.num_clusters = 16;
  std::vector<ImageFeatures> db_images;
  for (int p = 0; p < 6; ++p) {
    for (int v = 0; v < 3; ++v) db_images.push_back(world.Image(p, 100 * p + v));
  }
  const Vocabulary vocabulary = TrainVocabulary(AllDescriptors(db_images), kDim, vo);
  db.dim = queries.dim = vocabulary.num_clusters * kDim;
  for (size_t i = 0; i < db_images.size(); ++i) {
    db.names.push_back("db/p" + std::to_string(i / 3) + "_" + std::to_string(i % 3));
    const std::vector<float> vlad = ComputeVlad(db_images[i], vocabulary);
    EXPECT_NEAR(Eigen::Map<const Eigen::VectorXf>(vlad.data(), vlad.size()).norm(), 1.0f, 1e-5f);
    db.values.insert(db.values.end(), vlad.begin(), vlad.end());
  }
  for (int p = 0; p < 6; ++p) {
    queries.names.push_back("q/p" + std::to_string(p));
    const std::vector<float> vlad = ComputeVlad(world.Image(p, 9000 + p), vocabulary);
    queries.values.insert(queries.values.end(), vlad.begin(), vlad.end());
  }
  const std::vector<mesh::ImagePair> pairs = RetrieveTopK(queries, db, 3);
  ASSERT_EQ(pairs.size(), 18u);
  for (int p = 0; p < 6; ++p) {
    // All three images of the query's place rank first.
    for (int r = 0; r < 3; ++r) {
      EXPECT_EQ(pairs[3 * p + r].first, "q/p" + std::to_string(p));
      EXPECT_THAT(pairs[3 * p + r].second, ::testing::StartsWith("db/p" + std::to_string(p) + "_")) << p << " " << r;
    }
  }
}

TEST(Retrieval, KMeansRecoversSeparatedClusters) {
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.0f, 0.01f);
  const std::vector<Eigen::Vector2f> centres = {{0, 0}, {1, 0}, {0, 1}};
  std::vector<float> points;
  for (int i = 0; i < 600; ++i) {
    const Eigen::Vector2f& c = centres[i % 3];
    points.push_back(c.x() + noise(rng));
    points.push_back(c.y() + noise(rng));
  }
  VocabularyOptions o;
  o.num_clusters = 3;
  o.max_training_descriptors = 600;
  const Vocabulary v = TrainVocabulary(points, 2, o);
  ASSERT_EQ(v.centers.size(), 6u);
  for (const Eigen::Vector2f& c : centres) {
    double best = 1e9;
    for (int k = 0; k < 3; ++k)
      best = std::min(best, double((Eigen::Vector2f(v.centers[2 * k], v.centers[2 * k + 1]) - c).norm()));
    // The mean of 200 points with sigma 0.01: within 0.01 (about 7 standard errors).
    EXPECT_LT(best, 0.01);
  }
}

TEST(Retrieval, VocabularyIdenticalForAnyThreadCount) {
  const World world(10, 7);
  std::vector<ImageFeatures> images;
  for (int i = 0; i < 200; ++i) images.push_back(world.Image(i % 10, i));  // 12000 descriptors, 3 chunks
  const std::vector<float> all = AllDescriptors(images);
  VocabularyOptions o;
  o.num_clusters = 24;
  o.max_training_descriptors = 20000;
  o.num_threads = 1;
  const Vocabulary one = TrainVocabulary(all, kDim, o);
  o.num_threads = 2;
  const Vocabulary two = TrainVocabulary(all, kDim, o);
  EXPECT_EQ(one.centers, two.centers);
  o.random_seed = 1;
  EXPECT_NE(TrainVocabulary(all, kDim, o).centers, one.centers);
}

TEST(Retrieval, VocabularyFileRoundTripAndBadFiles) {
  ScratchDir dir;
  Vocabulary v;
  v.num_clusters = 2;
  v.dim = 3;
  v.centers = {1, 2, 3, 4.5f, -5, 6};
  const std::string path = dir.File("vocabulary.bin");
  WriteVocabulary(v, path);
  const Vocabulary back = ReadVocabulary(path);
  EXPECT_EQ(back.num_clusters, 2);
  EXPECT_EQ(back.dim, 3);
  EXPECT_EQ(back.centers, v.centers);

  const std::string text = testing::ReadTextFile(path);
  const std::string truncated = dir.File("truncated.bin");
  testing::WriteTextFile(truncated, text.substr(0, text.size() - 4));
  EXPECT_THAT(ErrorOf([&] { ReadVocabulary(truncated); }),
              HasSubstr(truncated + ": file holds 36 bytes, expected 40 for 2 x 3 centres"));
  const std::string wrong = dir.File("wrong.bin");
  testing::WriteTextFile(wrong, "not a vocabulary at all");
  EXPECT_THAT(ErrorOf([&] { ReadVocabulary(wrong); }), HasSubstr(wrong + ": not a meshloc VLAD vocabulary"));
  std::string nan_text = text;
  const float nan = NAN;
  nan_text.replace(16 + 4 * 4, 4, reinterpret_cast<const char*>(&nan), 4);
  const std::string nan_file = dir.File("nan.bin");
  testing::WriteTextFile(nan_file, nan_text);
  EXPECT_THAT(ErrorOf([&] { ReadVocabulary(nan_file); }), HasSubstr("centre 1: non-finite value"));

  v.centers.pop_back();
  const std::string bad_out = dir.File("bad.bin");
  EXPECT_THAT(ErrorOf([&] { WriteVocabulary(v, bad_out); }), HasSubstr("not num_clusters x dim"));
  EXPECT_FALSE(std::filesystem::exists(bad_out));
}

TEST(Retrieval, ComputeVladChecksDimension) {
  Vocabulary v;
  v.num_clusters = 1;
  v.dim = 2;
  v.centers = {0, 0};
  ImageFeatures f;
  f.descriptor_dim = 3;
  f.keypoints.emplace_back(0, 0);
  f.descriptors = {1, 2, 3};
  EXPECT_THAT(ErrorOf([&] { ComputeVlad(f, v); }), HasSubstr("dimension 3 differs from the vocabulary's 2"));
  EXPECT_THAT(ComputeVlad(ImageFeatures(), v), ElementsAre(0.0f, 0.0f));
}

TEST(Retrieval, HandComputedRecall) {
  // q1's positive at rank 2, q2's at rank 1, q3 retrieved nothing relevant,
  // q4 not retrieved at all.
  const std::vector<mesh::ImagePair> retrieved = {
      {"q1", "a"}, {"q1", "b"}, {"q2", "c"}, {"q2", "a"}, {"q3", "a"}, {"q3", "b"}};
  const std::vector<mesh::ImagePair> gt = {{"q1", "b"}, {"q2", "c"}, {"q2", "d"}, {"q3", "z"}, {"q4", "a"}};
  const RetrievalRecall r = EvaluateRetrieval(retrieved, gt, {1, 2});
  EXPECT_EQ(r.num_queries, 4u);
  EXPECT_THAT(r.recall, ElementsAre(DoubleEq(0.25), DoubleEq(0.5)));
  EXPECT_EQ(r.ToTable(), "queries\trecall@1\trecall@2\n4\t25.0%\t50.0%\n");
}

TEST(Retrieval, FromFeatureFilesWritesThenReusesTheVocabulary) {
  ScratchDir dir;
  const World world(4, 9);
  std::vector<std::pair<std::string, ImageFeatures>> db, q;
  for (int p = 0; p < 4; ++p) {
    for (int v = 0; v < 2; ++v)
      db.emplace_back("db/" + std::to_string(p) + "_" + std::to_string(v), world.Image(p, 10 * p + v));
    q.emplace_back("query/" + std::to_string(p), world.Image(p, 500 + p));
  }
  WriteFeatureFile(db, dir.File("db.h5"));
  WriteFeatureFile(q, dir.File("q.h5"));
  const FeatureFile db_file(dir.File("db.h5")), q_file(dir.File("q.h5"));
  RetrievalOptions options;
  options.num_retrieved = 2;
  options.vocabulary.num_clusters = 8;
  const std::string vocabulary = dir.File("vocabulary.bin");
  RetrievalReport report;
  const auto pairs = RetrieveFromFeatureFiles(q_file, db_file, options, vocabulary, &report);
  EXPECT_TRUE(report.vocabulary_trained);
  EXPECT_EQ(report.num_queries, 4u);
  EXPECT_EQ(report.num_database, 8u);
  ASSERT_TRUE(std::filesystem::exists(vocabulary));
  ASSERT_EQ(pairs.size(), 8u);
  for (const auto& [query, image] : pairs) EXPECT_EQ(query.substr(6), image.substr(3, 1)) << query << " " << image;
  const auto again = RetrieveFromFeatureFiles(q_file, db_file, options, vocabulary, &report);
  EXPECT_FALSE(report.vocabulary_trained);
  EXPECT_EQ(again, pairs);
  // The database retrieved against itself skips each image's own name.
  const auto self = RetrieveFromFeatureFiles(db_file, db_file, options, vocabulary, &report);
  for (const auto& [a, b] : self) EXPECT_NE(a, b);
  EXPECT_EQ(self[0], mesh::ImagePair("db/0_0", "db/0_1"));
}

}  // namespace
}  // namespace meshloc::loc
