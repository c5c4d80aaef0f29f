#include "libloc/report.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "libloc/evaluation.h"
#include "libmesh/error.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/json_io.h"
#include "tests/support/test_support.h"

namespace meshloc::loc {
namespace {

using ::testing::HasSubstr;

// An evaluation of `num_good` exact poses out of 4 queries, two "day" and two
// "night", written as ml-eval writes it.
std::string WriteEvaluation(const testing::ScratchDir& dir, const std::string& name, int num_good) {
  std::vector<mesh::PoseEntry> truth, results;
  const char* names[] = {"q/day/a.jpg", "q/day/b.jpg", "q/night/c.jpg", "q/night/d.jpg"};
  std::map<std::string, std::string> conditions;
  for (int i = 0; i < 4; ++i) {
    Rigid3 pose;
    pose.translation = Eigen::Vector3d(i, 0, 0);
    truth.push_back({names[i], pose});
    conditions[names[i]] = i < 2 ? "day" : "night";
    if (i < num_good) results.push_back({names[i], pose});
  }
  const PoseEvaluation evaluation = EvaluatePoses(results, truth, ParseThresholds("aachen"), conditions);
  const std::string path = dir.File(name + ".json");
  WriteJsonFile(evaluation.ToJson(), path);
  return path;
}

TEST(RecallTable, GridOfRowsColumnsAndConditions) {
  testing::ScratchDir dir;
  const std::vector<ReportCell> cells = {
      {"I", "photo", WriteEvaluation(dir, "a", 4)},
      {"I", "tricolor", WriteEvaluation(dir, "b", 3)},
      {"I+PA", "photo", WriteEvaluation(dir, "c", 1)},
  };
  const RecallTable table = BuildRecallTable("Table 2", cells);
  EXPECT_THAT(table.rows, ::testing::ElementsAre("I", "I+PA"));
  EXPECT_THAT(table.columns, ::testing::ElementsAre("photo", "tricolor"));
  EXPECT_THAT(table.conditions, ::testing::ElementsAre("day", "night"));
  const std::string md = table.ToMarkdown();
  EXPECT_THAT(md, HasSubstr("| photo day | photo night | tricolor day | tricolor night |"));
  // 3 of 4 good: both day queries, one of the two night ones.
  EXPECT_THAT(md,
              HasSubstr("| I | 100.0 / 100.0 / 100.0 | 100.0 / 100.0 / 100.0 | 100.0 / 100.0 / 100.0 | "
                        "50.0 / 50.0 / 50.0 |"));
  // The missing cell (I+PA, tricolor) is shown as a dash.
  EXPECT_THAT(md, HasSubstr("| I+PA | 50.0 / 50.0 / 50.0 | 0.0 / 0.0 / 0.0 | – | – |"));
  const std::string csv = table.ToCsv();
  EXPECT_THAT(csv, HasSubstr("row,column,condition,queries,recall_0.25m_2deg,recall_0.5m_5deg,recall_5m_10deg\n"));
  EXPECT_THAT(csv, HasSubstr("I,tricolor,night,2,50,50,50\n"));
}

TEST(RecallTable, RejectsBadCellsAndFiles) {
  testing::ScratchDir dir;
  EXPECT_THAT(testing::ErrorOf([] { ParseReportCell("I|photo"); }), HasSubstr("cell 'I|photo'"));
  EXPECT_THAT(testing::ErrorOf([] { ParseReportCell("I||x.json"); }), HasSubstr("row|column|evaluation.json"));
  const std::string good = WriteEvaluation(dir, "a", 2);
  EXPECT_THAT(testing::ErrorOf([&] {
                BuildRecallTable("t", {{"I", "p", good}, {"I", "p", good}});
              }),
              HasSubstr("same row and column"));
  testing::WriteTextFile(dir.File("other.json"), "{\"x\": 1}");
  EXPECT_THAT(testing::ErrorOf([&] {
                BuildRecallTable("t", {{"I", "p", dir.File("other.json")}});
              }),
              HasSubstr("other.json"));
}

}  // namespace
}  // namespace meshloc::loc
