#include "libloc/localizer.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "libmesh/depth_map_io.h"
#include "librender/render.h"
#include "librender/render_cache.h"
#include "tests/libloc/synthetic_scene.h"
#include "tests/support/test_support.h"

namespace meshloc::loc {
namespace {

using meshloc::testing::ErrorOf;
using meshloc::testing::ScratchDir;
using ::testing::AllOf;
using ::testing::HasSubstr;

// Features and matches of a SyntheticScene, from memory.
class MemorySource : public LocalizationSource {
 public:
  explicit MemorySource(const testing::SyntheticScene& s) : s_(s) {}
  ImageFeatures QueryFeatures(const std::string& name) const override {
    for (const auto& q : s_.queries) {
      if (q.name == name) return q.features;
    }
    throw Error({"q.h5", -1, "image '" + name + "'"}, "no such image");
  }
  ImageFeatures DbFeatures(const std::string& name) const override {
    for (const auto& d : s_.db) {
      if (d.name == name) return d.features;
    }
    throw Error({"db.h5", -1, "image '" + name + "'"}, "no such image");
  }
  PairMatches Matches(const std::string& q, const std::string& d, size_t, size_t) const override {
    const auto it = s_.matches.find({q, d});
    if (it == s_.matches.end()) throw Error({"m.h5", -1, "pair '" + q + "' '" + d + "'"}, "no such pair");
    return it->second;
  }

 private:
  const testing::SyntheticScene& s_;
};

class LocalizerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    room_ = testing::MakeRoom();
    scene_ = std::make_unique<render::Scene>(room_);
    testing::SyntheticSceneOptions so;
    so.num_queries = 2;
    so.db_feature_max_side = 400;  // db keypoints as if detected on 400-px renderings
    s_ = testing::MakeSyntheticScene(so, *scene_);
    model_ = s_.Model();
  }

  LocalizerOptions Options() const {
    LocalizerOptions o;
    o.pose.min_iterations = 500;  // the paper's 10k is not needed for 20 % outliers
    o.pose.max_error_px = 4.0;
    o.top_k = 5;
    o.averaging.half_extent = 0.25;
    o.averaging.step = 0.05;
    return o;
  }

  void ExpectAccurate(const LocalizationRun& run) {
    ASSERT_EQ(run.queries.size(), s_.queries.size());
    for (size_t i = 0; i < s_.queries.size(); ++i) {
      const QueryLog& q = run.queries[i];
      ASSERT_TRUE(q.success) << q.name << ": " << q.failure_reason;
      // The bar (0.25 m / 2 deg).
      EXPECT_LT(PositionError(q.cam_from_world, s_.queries[i].cam_from_world), 0.25) << q.name;
      EXPECT_LT(RotationErrorDeg(q.cam_from_world, s_.queries[i].cam_from_world), 2.0) << q.name;
    }
    EXPECT_EQ(run.summary.num_localized, s_.queries.size());
    EXPECT_EQ(run.summary.num_failed, 0u);
  }

  mesh::Mesh room_;
  std::unique_ptr<render::Scene> scene_;
  testing::SyntheticScene s_;
  mesh::ColmapModel model_;
};

TEST_F(LocalizerTest, EveryStrategyAndOptionLocalizesWithRaycastLifting) {
  const MemorySource source(s_);
  const RaycastLifter lifter(*scene_);
  for (const MatchStrategy strategy :
       {MatchStrategy::kIndividual, MatchStrategy::kMerged, MatchStrategy::kTriangulated}) {
    for (const bool covisibility : {false, true}) {
      for (const bool averaging : {false, true}) {
        SCOPED_TRACE(MatchStrategyToString(strategy) + (covisibility ? "+C" : "") + (averaging ? "+PA" : ""));
        LocalizerOptions o = Options();
        o.matching.strategy = strategy;
        o.covisibility = covisibility;
        o.position_averaging = averaging;
        const Localizer localizer(model_, source, &lifter, o);
        const LocalizationRun run = LocalizeAll(s_.QueryList(), s_.pairs, localizer);
        ExpectAccurate(run);
        const QueryLog& q = run.queries[0];
        EXPECT_EQ(q.db_images.size(), 5u);
        EXPECT_GT(q.num_matches, 500u);
        if (strategy == MatchStrategy::kTriangulated) {
          EXPECT_EQ(q.num_lifted, 0u);
        } else {
          EXPECT_GT(q.num_lifted, q.num_matches * 9 / 10);
        }
        EXPECT_EQ(q.strategy.num_merged > 0, strategy == MatchStrategy::kMerged);
        EXPECT_EQ(q.covisibility.num_components, covisibility ? 1 : 0);
        EXPECT_EQ(q.averaging.num_positions, averaging ? 11 * 11 * 11 : 0);
        EXPECT_GT(q.num_inliers, q.num_correspondences / 2);
      }
    }
  }
}

TEST_F(LocalizerTest, DepthLiftingFromTheRenderCacheAgreesWithRaycasting) {
  ScratchDir dir;
  render::Renderer renderer(*scene_);
  render::RenderOptions ro;
  ro.max_side = 320;  // the maps are smaller than both photos and renderings
  for (const auto& d : s_.db) {
    const auto out = renderer.Render(d.camera, d.cam_from_world, {render::RenderStyle::kDepth}, ro);
    const std::filesystem::path path = dir.path() / render::ProductPath(d.name, render::RenderStyle::kDepth);
    std::filesystem::create_directories(path.parent_path());
    mesh::WriteDepthMap(render::ToDepthMap(out, "room", "{}"), path.string());
  }
  const MemorySource source(s_);
  const DepthMapLifter depth(dir.path().string());
  const RaycastLifter raycast(*scene_);
  const LocalizerOptions o = Options();
  const LocalizationRun a = LocalizeAll(s_.QueryList(), s_.pairs, Localizer(model_, source, &depth, o));
  const LocalizationRun b = LocalizeAll(s_.QueryList(), s_.pairs, Localizer(model_, source, &raycast, o));
  ExpectAccurate(a);
  ExpectAccurate(b);
  for (size_t i = 0; i < a.queries.size(); ++i) {
    // Depth maps lose the keypoints whose 2x2 block touches a crease or
    // background (none here: closed room) only rarely.
    EXPECT_GT(a.queries[i].num_lifted, b.queries[i].num_lifted * 95 / 100);
    EXPECT_LT(PositionError(a.queries[i].cam_from_world, b.queries[i].cam_from_world), 0.05);
  }
}

TEST_F(LocalizerTest, SameSeedSameResultForAnyThreadCount) {
  const MemorySource source(s_);
  const RaycastLifter lifter(*scene_);
  LocalizerOptions o = Options();
  o.matching.strategy = MatchStrategy::kMerged;
  o.covisibility = true;
  o.num_threads = 1;
  const LocalizationRun one = LocalizeAll(s_.QueryList(), s_.pairs, Localizer(model_, source, &lifter, o));
  o.num_threads = 2;
  const LocalizationRun two = LocalizeAll(s_.QueryList(), s_.pairs, Localizer(model_, source, &lifter, o));
  for (size_t i = 0; i < one.queries.size(); ++i) {
    EXPECT_EQ(one.queries[i].cam_from_world.ToString(), two.queries[i].cam_from_world.ToString());
    EXPECT_EQ(one.queries[i].num_inliers, two.queries[i].num_inliers);
  }
  EXPECT_NE(QuerySeed(0, 0), QuerySeed(0, 1));
  EXPECT_NE(QuerySeed(0, 0), QuerySeed(1, 0));
}

TEST_F(LocalizerTest, TopKLimitsTheDatabaseImages) {
  const MemorySource source(s_);
  const RaycastLifter lifter(*scene_);
  LocalizerOptions o = Options();
  o.top_k = 2;
  const LocalizationRun run = LocalizeAll(s_.QueryList(), s_.pairs, Localizer(model_, source, &lifter, o));
  EXPECT_EQ(run.queries[0].db_images, (std::vector<std::string>{s_.db[0].name, s_.db[1].name}));
}

TEST_F(LocalizerTest, PerQueryProblemsAreLoggedAndCounted) {
  const MemorySource source(s_);
  const RaycastLifter lifter(*scene_);
  std::vector<mesh::QueryEntry> queries = s_.QueryList();
  // A query without pairs: a failure to localize, not an input error.
  queries.push_back({"query/lonely.jpg", queries[0].camera});
  // A query with pairs but no features.
  queries.push_back({"query/nofeatures.jpg", queries[0].camera});
  std::vector<mesh::ImagePair> pairs = s_.pairs;
  pairs.emplace_back("query/nofeatures.jpg", s_.db[0].name);
  const LocalizerOptions o = Options();
  const LocalizationRun run = LocalizeAll(queries, pairs, Localizer(model_, source, &lifter, o));
  EXPECT_EQ(run.summary.num_queries, 4u);
  EXPECT_EQ(run.summary.num_localized, 2u);
  EXPECT_EQ(run.summary.num_failed, 2u);
  EXPECT_EQ(run.summary.num_input_errors, 1u);
  EXPECT_FALSE(run.queries[2].input_error);
  EXPECT_EQ(run.queries[2].failure_reason, "no retrieved database images");
  EXPECT_TRUE(run.queries[3].input_error);
  EXPECT_THAT(run.queries[3].failure_reason, HasSubstr("q.h5: image 'query/nofeatures.jpg'"));
  EXPECT_EQ(run.Poses().size(), 2u);
  const Json log = run.ToJson(o);
  EXPECT_EQ(log["summary"]["num_input_errors"], 1);
  EXPECT_EQ(log["queries"][3]["input_error"], true);
  EXPECT_TRUE(log["queries"][0].contains("cam_from_world"));
  EXPECT_TRUE(log["queries"][0]["timings"].contains("pose_s"));
  // Strict mode throws the first input error, naming the query.
  LocalizerOptions strict = o;
  strict.fail_on_input_error = true;
  EXPECT_THAT(ErrorOf([&] { LocalizeAll(queries, pairs, Localizer(model_, source, &lifter, strict)); }),
              AllOf(HasSubstr("query 'query/nofeatures.jpg'"), HasSubstr("q.h5")));
}

TEST_F(LocalizerTest, TooFewMatchesIsAFailureNotACrash) {
  testing::SyntheticScene sparse = s_;
  // Two matches per query, in its first pair only: fewer than P3P needs.
  for (auto& [key, m] : sparse.matches) {
    int kept = key.second == s_.db[0].name ? 0 : 2;
    for (auto& x : m.matches0) {
      if (x >= 0 && ++kept > 2) x = -1;
    }
  }
  const MemorySource source(sparse);
  const RaycastLifter lifter(*scene_);
  for (const bool covisibility : {false, true}) {
    LocalizerOptions o = Options();
    o.covisibility = covisibility;
    const LocalizationRun run = LocalizeAll(sparse.QueryList(), sparse.pairs, Localizer(model_, source, &lifter, o));
    EXPECT_EQ(run.summary.num_localized, 0u);
    EXPECT_EQ(run.summary.num_input_errors, 0u);
    EXPECT_FALSE(run.queries[0].failure_reason.empty());
  }
}

TEST_F(LocalizerTest, InconsistentPairsAreErrors) {
  const MemorySource source(s_);
  const RaycastLifter lifter(*scene_);
  const Localizer localizer(model_, source, &lifter, Options());
  std::vector<mesh::ImagePair> pairs = s_.pairs;
  pairs.emplace_back(s_.queries[0].name, "db/missing.jpg");
  EXPECT_THAT(ErrorOf([&] { LocalizeAll(s_.QueryList(), pairs, localizer, "pairs.txt"); }),
              AllOf(HasSubstr("pairs.txt: pair 10"), HasSubstr("'db/missing.jpg' is not in the database model")));
  pairs = s_.pairs;
  pairs.emplace_back("query/unknown.jpg", s_.db[0].name);
  EXPECT_THAT(ErrorOf([&] { LocalizeAll(s_.QueryList(), pairs, localizer, "pairs.txt"); }),
              AllOf(HasSubstr("pairs.txt: pair 10"), HasSubstr("query 'query/unknown.jpg' is not in the query list")));
}

TEST(LocalizerOptions, CheckNamesTheField) {
  LocalizerOptions o;
  o.top_k = 0;
  EXPECT_THAT(ErrorOf([&] { o.Check(); }), HasSubstr("top_k"));
  o = LocalizerOptions();
  o.position_averaging = true;
  o.averaging.step = 0;
  EXPECT_THAT(ErrorOf([&] { o.Check(); }), HasSubstr("step"));
  EXPECT_EQ(LocalizerOptions().pose.min_iterations, 10000);  // the paper's RANSAC
  EXPECT_EQ(LocalizationLogPath("results/x.txt"), "results/x.log.json");
  EXPECT_EQ(LocalizationLogPath("results/x"), "results/x.log.json");
}

}  // namespace
}  // namespace meshloc::loc
