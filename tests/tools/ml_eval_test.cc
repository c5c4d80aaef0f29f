#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <ostream>
#include <string>
#include <vector>

#include "libmesh/hloc_lists.h"
#include "libmesh/image_io.h"
#include "libmesh/json_io.h"
#include "libmesh/rigid3.h"
#include "tests/support/test_support.h"

namespace meshloc {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using testing::RunCommand;
using testing::ScratchDir;
using ::testing::StartsWith;

std::string Quoted(const std::string& path) {
  return "'" + path + "'";
}

std::string Eval(const std::string& args) {
  return testing::ToolPath("ml-eval") + " " + args;
}

// Runs ml-eval keeping only its stdout / only its stderr.
testing::CommandResult RunForStdout(const std::string& args) {
  return RunCommand("{ " + Eval(args) + " 2>/dev/null; }");
}
testing::CommandResult RunForStderr(const std::string& args) {
  return RunCommand("{ " + Eval(args) + " 2>&1 1>/dev/null; }");
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  size_t start = 0;
  while (start < text.size()) {
    const size_t end = text.find('\n', start);
    lines.push_back(text.substr(start, end == std::string::npos ? std::string::npos : end - start));
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return lines;
}

// A pose whose camera centre is `center` and whose rotation is `angle_deg`
// about the z axis: against an identity ground truth at the origin, its
// position error is |center| and its rotation error is angle_deg.
mesh::PoseEntry Entry(const std::string& name, const Eigen::Vector3d& center, double angle_deg) {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(angle_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()));
  return {name, PoseFromCenter(q, center)};
}

size_t CountEntries(const std::filesystem::path& dir) {
  size_t n = 0;
  for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator(dir)) ++n;
  return n;
}

// Ground truth a, b, c, d at the origin; results a: 0.1 m / 1 deg (within all
// three Aachen pairs), b: 0.4 m / 3 deg (within the 2nd and 3rd), c: 3 m /
// 20 deg (none), d missing (a failure). Recall = 1/4, 2/4, 2/4.
struct AachenCase {
  ScratchDir dir;
  std::string results = dir.File("poses.txt");
  std::string gt = dir.File("gt.txt");
  AachenCase() {
    mesh::WritePoses(
        {Entry("a", {0, 0, 0}, 0), Entry("b", {0, 0, 0}, 0), Entry("c", {0, 0, 0}, 0), Entry("d", {0, 0, 0}, 0)}, gt);
    mesh::WritePoses({Entry("a", {0.1, 0, 0}, 1), Entry("b", {0, 0.4, 0}, 3), Entry("c", {0, 0, 3}, 20)}, results);
  }
};

TEST(MlEval, HandComputedAachenPercentagesAndAllOutputs) {
  AachenCase c;
  const std::string prefix = c.dir.File("eval/run1");
  std::filesystem::create_directories(c.dir.File("eval"));
  const auto result =
      RunForStdout("--results " + Quoted(c.results) + " --ground_truth " + Quoted(c.gt) +
                   " --thresholds aachen --output " + Quoted(prefix) + " --plot_width 500 --plot_height 240");
  ASSERT_EQ(result.exit_code, 0) << result.output;
  // stdout is the table alone: a header and the "all" row.
  const std::vector<std::string> table = Lines(result.output);
  ASSERT_EQ(table.size(), 2u) << result.output;
  EXPECT_THAT(table[0], HasSubstr("0.25/2"));
  EXPECT_THAT(table[0], HasSubstr("5/10"));
  EXPECT_THAT(table[1], StartsWith("all"));
  EXPECT_THAT(table[1], HasSubstr("25.0%"));
  EXPECT_THAT(table[1], HasSubstr("50.0%"));

  // JSON: the same percentages; missing d counted as a failure, its errors
  // null (+inf). Median position of 0.1, 0.4, 3, inf = (0.4 + 3) / 2.
  const Json json = ReadJsonFile(prefix + ".json");
  ASSERT_EQ(json["summaries"].size(), 1u);
  const Json& all = json["summaries"][0];
  EXPECT_EQ(all["condition"], "all");
  EXPECT_EQ(all["num_queries"], 4);
  EXPECT_EQ(all["num_missing"], 1);
  EXPECT_THAT(all["recall_percent"].get<std::vector<double>>(), ElementsAre(25.0, 50.0, 50.0));
  EXPECT_NEAR(all["median_position_error"].get<double>(), 1.7, 1e-9);
  ASSERT_EQ(json["queries"].size(), 4u);
  EXPECT_EQ(json["queries"][3]["name"], "d");
  EXPECT_FALSE(json["queries"][3]["localized"].get<bool>());
  EXPECT_TRUE(json["queries"][3]["position_error"].is_null());
  // 1e-9: the pose file round-trips doubles exactly; the error is only the
  // rounding of the angle and the centre.
  EXPECT_NEAR(json["queries"][1]["rotation_error_deg"].get<double>(), 3.0, 1e-9);
  EXPECT_NEAR(json["queries"][2]["position_error"].get<double>(), 3.0, 1e-9);

  // CSV: header + one row per ground-truth query, in ground-truth order.
  const std::vector<std::string> csv = Lines(testing::ReadTextFile(prefix + ".csv"));
  ASSERT_EQ(csv.size(), 5u);
  EXPECT_EQ(csv[0], "name,condition,localized,position_error,rotation_error_deg,max_cm_deg");
  EXPECT_THAT(csv[1], StartsWith("a,,1,0.1"));
  EXPECT_EQ(csv[4], "d,,0,inf,inf,inf");

  // PNG: opens and has the requested size.
  const mesh::ImageU8 plot = mesh::ReadImageU8(prefix + ".png");
  EXPECT_EQ(plot.width, 500);
  EXPECT_EQ(plot.height, 240);
  EXPECT_EQ(plot.channels, 3);

  // The effective options beside the JSON.
  const Json sidecar = ReadJsonFile(prefix + ".json.options.json");
  EXPECT_EQ(sidecar["tool"], "ml-eval");
  EXPECT_EQ(sidecar["options"]["thresholds"], "aachen");
  EXPECT_EQ(sidecar["options"]["results"], c.results);

  // Exactly these four files, no temporaries left behind.
  EXPECT_EQ(CountEntries(c.dir.File("eval")), 4u);
}

TEST(MlEval, ExplicitThresholdsAndConditions) {
  AachenCase c;
  const std::string conditions = c.dir.File("conditions.txt");
  testing::WriteTextFile(conditions, "# name condition\na day\nb day\nc night\nd night\n");
  const std::string prefix = c.dir.File("out");
  const auto result =
      RunForStdout("--results " + Quoted(c.results) + " --ground_truth " + Quoted(c.gt) +
                   " --thresholds '0.5,5;5,30' --by " + Quoted(conditions) + " --output " + Quoted(prefix));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const Json json = ReadJsonFile(prefix + ".json");
  ASSERT_EQ(json["summaries"].size(), 3u);
  // (0.5, 5): a, b. (5, 30): a, b, c. d is missing.
  EXPECT_THAT(json["summaries"][0]["recall_percent"].get<std::vector<double>>(), ElementsAre(50.0, 75.0));
  EXPECT_EQ(json["summaries"][1]["condition"], "day");
  EXPECT_THAT(json["summaries"][1]["recall_percent"].get<std::vector<double>>(), ElementsAre(100.0, 100.0));
  EXPECT_EQ(json["summaries"][2]["condition"], "night");
  EXPECT_EQ(json["summaries"][2]["num_missing"], 1);
  EXPECT_THAT(json["summaries"][2]["recall_percent"].get<std::vector<double>>(), ElementsAre(0.0, 50.0));
  EXPECT_EQ(Lines(result.output).size(), 4u) << result.output;  // header, all, day, night
  EXPECT_EQ(mesh::ReadImageU8(prefix + ".png").width, 960);     // the default size
}

TEST(MlEval, TwelveScenesMaxCmDeg) {
  ScratchDir dir;
  mesh::WritePoses({Entry("x", {0, 0, 0}, 0), Entry("y", {0, 0, 0}, 0)}, dir.File("gt.txt"));
  // x: 3 cm / 4 deg -> max(cm, deg) = 4 (within 5/5); y: 6 cm / 1 deg -> 6
  // (within 7/7 only).
  mesh::WritePoses({Entry("x", {0.03, 0, 0}, 4), Entry("y", {0.06, 0, 0}, 1)}, dir.File("res.txt"));
  const auto result =
      RunForStdout("--results " + Quoted(dir.File("res.txt")) + " --ground_truth " + Quoted(dir.File("gt.txt")) +
                   " --thresholds 12scenes --output " + Quoted(dir.File("e")));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const Json json = ReadJsonFile(dir.File("e.json"));
  EXPECT_THAT(json["summaries"][0]["recall_percent"].get<std::vector<double>>(), ElementsAre(50.0, 100.0, 100.0));
  EXPECT_NEAR(json["queries"][0]["max_cm_deg"].get<double>(), 4.0, 1e-9);
  EXPECT_NEAR(json["queries"][1]["max_cm_deg"].get<double>(), 6.0, 1e-9);
  EXPECT_NEAR(json["summaries"][0]["median_max_cm_deg"].get<double>(), 5.0, 1e-9);
}

TEST(MlEval, TableOnlyWithoutOutput) {
  AachenCase c;
  const auto result = RunForStdout("--results " + Quoted(c.results) + " --ground_truth " + Quoted(c.gt));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  EXPECT_THAT(result.output, HasSubstr("25.0%"));  // aachen is the default
  EXPECT_EQ(CountEntries(c.dir.path()), 2u);       // only the two inputs
}

TEST(MlEval, ConditionFileErrorsExitOne) {
  AachenCase c;
  const std::string base = "--results " + Quoted(c.results) + " --ground_truth " + Quoted(c.gt) + " --output " +
                           Quoted(c.dir.File("out")) + " --by ";
  auto result = RunForStderr(base + Quoted(c.dir.File("absent.txt")));
  EXPECT_EQ(result.exit_code, 1);
  ASSERT_EQ(Lines(result.output).size(), 1u) << result.output;
  EXPECT_THAT(result.output, HasSubstr(c.dir.File("absent.txt")));
  // d has no condition: an error naming it, not a silently smaller group.
  testing::WriteTextFile(c.dir.File("conditions.txt"), "a day\nb day\nc night\n");
  result = RunForStderr(base + Quoted(c.dir.File("conditions.txt")));
  EXPECT_EQ(result.exit_code, 1);
  ASSERT_EQ(Lines(result.output).size(), 1u) << result.output;
  EXPECT_THAT(result.output, HasSubstr("query 'd'"));
  EXPECT_EQ(CountEntries(c.dir.path()), 3u);  // the inputs only
}

TEST(MlEval, HelpExitsZero) {
  const auto help = RunCommand(Eval("--help"));
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_THAT(help.output, HasSubstr("--results"));
  EXPECT_THAT(help.output, HasSubstr("--thresholds"));
  EXPECT_THAT(help.output, HasSubstr("--by"));
}

struct BadRun {
  const char* name;
  const char* results;       // contents of res.txt; null: the file is absent
  const char* ground_truth;  // contents of gt.txt
  const char* thresholds;
  const char* file;     // the file the error names: "res.txt" or "gt.txt" ("" for none)
  const char* message;  // also in the error line
};

// Names the case in CTest's listing instead of GoogleTest's byte dump.
void PrintTo(const BadRun& run, std::ostream* out) {
  *out << run.name;
}

class MlEvalBadInput : public ::testing::TestWithParam<BadRun> {};

TEST_P(MlEvalBadInput, OneErrorLineExitOneNoOutput) {
  ScratchDir dir;
  if (GetParam().results != nullptr) testing::WriteTextFile(dir.File("res.txt"), GetParam().results);
  testing::WriteTextFile(dir.File("gt.txt"), GetParam().ground_truth);
  const auto result =
      RunForStderr("--results " + Quoted(dir.File("res.txt")) + " --ground_truth " + Quoted(dir.File("gt.txt")) +
                   " --thresholds '" + GetParam().thresholds + "' --output " + Quoted(dir.File("out")));
  EXPECT_EQ(result.exit_code, 1) << result.output;
  const std::vector<std::string> lines = Lines(result.output);
  ASSERT_EQ(lines.size(), 1u) << result.output;
  EXPECT_THAT(lines[0], StartsWith("ml-eval: error: "));
  if (*GetParam().file != '\0') {
    EXPECT_THAT(lines[0], HasSubstr(dir.File(GetParam().file)));
  }
  EXPECT_THAT(lines[0], HasSubstr(GetParam().message));
  // Nothing but the inputs is left: no outputs, no temporary files.
  EXPECT_EQ(CountEntries(dir.path()), GetParam().results != nullptr ? 2u : 1u);
}

constexpr const char* kGt = "a 1 0 0 0 0 0 0\nb 1 0 0 0 0 0 0\n";

INSTANTIATE_TEST_SUITE_P(
    Cases,
    MlEvalBadInput,
    ::testing::Values(
        BadRun{
            "duplicate_result", "a 1 0 0 0 0 0 0\na 1 0 0 0 1 0 0\n", kGt, "aachen", "res.txt", "duplicate name 'a'"},
        BadRun{"duplicate_ground_truth",
               "a 1 0 0 0 0 0 0\n",
               "b 1 0 0 0 0 0 0\nb 1 0 0 0 0 0 0\n",
               "aachen",
               "gt.txt",
               "duplicate name 'b'"},
        BadRun{"missing_results", nullptr, kGt, "aachen", "res.txt", "file does not exist"},
        BadRun{"unknown_query", "zz 1 0 0 0 0 0 0\n", kGt, "aachen", "res.txt", "query 'zz'"},
        BadRun{"malformed_pose", "a 1 0 0 0 0 0\n", kGt, "aachen", "res.txt", ":1"},
        BadRun{"bad_thresholds", "a 1 0 0 0 0 0 0\n", kGt, "0.25;1,2", "", "threshold '0.25'"}),
    [](const auto& info) { return std::string(info.param.name); });

}  // namespace
}  // namespace meshloc
