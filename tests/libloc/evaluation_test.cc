#include "libloc/evaluation.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "libloc/error_plot.h"
#include "libmesh/atomic_file.h"
#include "libmesh/error.h"
#include "libmesh/json_io.h"
#include "tests/support/test_support.h"

namespace meshloc::loc {
namespace {

using ::testing::HasSubstr;

mesh::PoseEntry Entry(const std::string& name, const Eigen::Vector3d& center, double angle_deg) {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(angle_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()));
  return {name, PoseFromCenter(q, center)};
}

TEST(Evaluation, HandComputedAachenPercentagesWithMissingQuery) {
  const std::vector<mesh::PoseEntry> gt = {
      Entry("a", {0, 0, 0}, 0), Entry("b", {0, 0, 0}, 0), Entry("c", {0, 0, 0}, 0), Entry("d", {0, 0, 0}, 0)};
  // a: 0.1 m / 1 deg (all three); b: 0.4 m / 3 deg (2nd, 3rd); c: 3 m / 20 deg
  // (none); d: missing (a failure).
  const std::vector<mesh::PoseEntry> results = {
      Entry("a", {0.1, 0, 0}, 1), Entry("b", {0, 0.4, 0}, 3), Entry("c", {0, 0, 3}, 20)};
  const PoseEvaluation eval = EvaluatePoses(results, gt, ParseThresholds("aachen"));
  ASSERT_EQ(eval.summaries.size(), 1u);
  const RecallSummary& s = eval.summaries[0];
  EXPECT_EQ(s.num_queries, 4u);
  EXPECT_EQ(s.num_missing, 1u);
  ASSERT_EQ(s.recall_percent.size(), 3u);
  EXPECT_DOUBLE_EQ(s.recall_percent[0], 25.0);
  EXPECT_DOUBLE_EQ(s.recall_percent[1], 50.0);
  EXPECT_DOUBLE_EQ(s.recall_percent[2], 50.0);
  // Sorted position errors 0.1, 0.4, 3, inf: the median is (0.4 + 3) / 2.
  EXPECT_NEAR(s.median_position_error, 1.7, 1e-9);
  EXPECT_NEAR(s.median_rotation_error_deg, 11.5, 1e-9);
  EXPECT_NEAR(eval.queries[0].rotation_error_deg, 1.0, 1e-9);
  EXPECT_FALSE(eval.queries[3].localized);
  EXPECT_THAT(eval.ToCsv(), HasSubstr("d,,0,inf,inf,inf"));
  EXPECT_TRUE(eval.ToJson()["queries"][3]["position_error"].is_null());
  EXPECT_THAT(eval.ToTable(), HasSubstr("25.0%"));
}

TEST(Evaluation, TwelveScenesMaxCmDegAndConditions) {
  const std::vector<mesh::PoseEntry> gt = {Entry("x", {0, 0, 0}, 0), Entry("y", {0, 0, 0}, 0)};
  const std::vector<mesh::PoseEntry> results = {Entry("x", {0.03, 0, 0}, 4), Entry("y", {0.06, 0, 0}, 1)};
  const PoseEvaluation eval = EvaluatePoses(results, gt, ParseThresholds("12scenes"), {{"x", "day"}, {"y", "night"}});
  // x: 3 cm / 4 deg -> max 4; y: 6 cm / 1 deg -> max 6.
  EXPECT_NEAR(eval.queries[0].max_cm_deg, 4.0, 1e-9);
  EXPECT_NEAR(eval.queries[1].max_cm_deg, 6.0, 1e-9);
  ASSERT_EQ(eval.summaries.size(), 3u);
  EXPECT_EQ(eval.summaries[0].condition, "all");
  EXPECT_DOUBLE_EQ(eval.summaries[0].recall_percent[0], 50.0);  // 5 cm, 5 deg
  EXPECT_DOUBLE_EQ(eval.summaries[0].recall_percent[1], 100.0);
  EXPECT_EQ(eval.summaries[1].condition, "day");
  EXPECT_DOUBLE_EQ(eval.summaries[1].recall_percent[0], 100.0);
  EXPECT_DOUBLE_EQ(eval.summaries[2].recall_percent[0], 0.0);
}

TEST(Evaluation, DuplicateAndUnknownNamesAreClearErrors) {
  const std::vector<mesh::PoseEntry> gt = {Entry("a", {0, 0, 0}, 0)};
  try {
    EvaluatePoses({Entry("a", {0, 0, 0}, 0), Entry("a", {0, 0, 0}, 0)}, gt, ParseThresholds("aachen"), {}, "res.txt");
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("res.txt"));
    EXPECT_THAT(e.what(), HasSubstr("query 'a'"));
    EXPECT_THAT(e.what(), HasSubstr("duplicate"));
  }
  try {
    EvaluatePoses({Entry("zz", {0, 0, 0}, 0)}, gt, ParseThresholds("aachen"), {}, "res.txt", "gt.txt");
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("query 'zz'"));
    EXPECT_THAT(e.what(), HasSubstr("gt.txt"));
  }
  EXPECT_THROW(EvaluatePoses({}, {gt[0], gt[0]}, ParseThresholds("aachen")), Error);
}

TEST(Evaluation, ThresholdSpecs) {
  const auto t = ParseThresholds("0.25,2; 0.5,5");
  ASSERT_EQ(t.size(), 2u);
  EXPECT_DOUBLE_EQ(t[1].position, 0.5);
  EXPECT_DOUBLE_EQ(t[1].rotation_deg, 5.0);
  EXPECT_EQ(ParseThresholds("12scenes")[0].position, 0.05);
  try {
    ParseThresholds("0.25;x,2");
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("threshold '0.25'"));
  }
  EXPECT_THROW(ParseThresholds("1,-2"), Error);
}

TEST(Evaluation, ConditionFileErrorsNameFileAndLine) {
  meshloc::testing::ScratchDir dir;
  meshloc::testing::WriteTextFile(dir.File("c.txt"), "# header\na day\nb\n");
  try {
    ReadConditions(dir.File("c.txt"));
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr(dir.File("c.txt") + ":3"));
  }
}

TEST(ErrorPlot, CurvesRiseLeftToRight) {
  const std::vector<mesh::PoseEntry> gt = {Entry("a", {0, 0, 0}, 0), Entry("b", {0, 0, 0}, 0)};
  const PoseEvaluation eval =
      EvaluatePoses({Entry("a", {0.1, 0, 0}, 1), Entry("b", {1, 0, 0}, 6)}, gt, ParseThresholds("aachen"));
  const mesh::ImageU8 img = RenderCumulativeErrorPlot(eval, 400, 200);
  EXPECT_EQ(img.width, 400);
  EXPECT_EQ(img.channels, 3);
  // Some black curve / axis pixels and a mostly white background.
  size_t dark = 0;
  for (uint8_t v : img.pixels) dark += v < 50;
  EXPECT_GT(dark, 300u);
  EXPECT_LT(dark, img.pixels.size() / 4);
  EXPECT_THROW(RenderCumulativeErrorPlot(eval, 10, 10), Error);
}

TEST(Evaluation, CsvAndJsonFilesRoundTrip) {
  const std::vector<mesh::PoseEntry> gt = {Entry("a", {0, 0, 0}, 0), Entry("b", {0, 0, 0}, 0)};
  const PoseEvaluation eval =
      EvaluatePoses({Entry("a", {0.125, 0, 0}, 1.5)}, gt, ParseThresholds("aachen"), {{"a", "day"}, {"b", "night"}});
  meshloc::testing::ScratchDir dir;
  WriteJsonFile(eval.ToJson(), dir.File("e.json"));
  WriteFileAtomic(dir.File("e.csv"), eval.ToCsv());
  const Json back = ReadJsonFile(dir.File("e.json"));
  EXPECT_EQ(back, eval.ToJson());
  EXPECT_EQ(back["summaries"].size(), 3u);
  EXPECT_EQ(back["queries"][0]["condition"], "day");
  // 0.125 is exact in binary and the JSON writer keeps all digits.
  EXPECT_EQ(back["queries"][0]["position_error"].get<double>(), 0.125);
  EXPECT_TRUE(back["queries"][1]["rotation_error_deg"].is_null());
  const std::string csv = meshloc::testing::ReadTextFile(dir.File("e.csv"));
  EXPECT_EQ(csv, eval.ToCsv());
  EXPECT_THAT(csv, HasSubstr("\na,day,1,0.125,"));
  EXPECT_THAT(csv, HasSubstr("\nb,night,0,inf,inf,inf\n"));
}

TEST(ErrorPlot, PngOnDiskMatchesTheRenderedImage) {
  const std::vector<mesh::PoseEntry> gt = {Entry("a", {0, 0, 0}, 0), Entry("b", {0, 0, 0}, 0)};
  const PoseEvaluation eval =
      EvaluatePoses({Entry("a", {0.1, 0, 0}, 1), Entry("b", {1, 0, 0}, 6)}, gt, ParseThresholds("aachen"));
  meshloc::testing::ScratchDir dir;
  WriteCumulativeErrorPlot(eval, dir.File("plot.png"));
  const mesh::ImageU8 back = mesh::ReadImageU8(dir.File("plot.png"));
  const mesh::ImageU8 rendered = RenderCumulativeErrorPlot(eval);
  EXPECT_EQ(back.width, 960);
  EXPECT_EQ(back.height, 400);
  EXPECT_EQ(back.channels, 3);
  EXPECT_EQ(back.pixels, rendered.pixels);  // PNG is lossless
}

}  // namespace
}  // namespace meshloc::loc
