#include "libloc/report.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "libloc/evaluation.h"
#include "libloc/report_plot.h"
#include "libmesh/error.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/image_io.h"
#include "libmesh/json_io.h"
#include "libmesh/mesh_io.h"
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

// A 4-vertex, 2-face mesh written as binary PLY.
std::string WriteSquare(const testing::ScratchDir& dir, const std::string& name) {
  mesh::Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  m.faces = {{0, 1, 2}, {0, 2, 3}};
  const std::string path = dir.File(name + ".ply");
  mesh::WriteMesh(m, path);
  return path;
}

// An ml-render output folder whose report says `images` took `seconds`.
std::string WriteRenderDir(const testing::ScratchDir& dir, const std::string& name, int images, double seconds) {
  std::filesystem::create_directories(dir.path() / name);
  WriteJsonFile(Json{{"images_rendered", images}, {"render_seconds", seconds}, {"seconds", seconds + 1}},
                dir.File(name + "/report.json"));
  WriteJsonFile(Json{{"tool", "ml-render"}, {"options", {{"threads", 2}}}},
                dir.File(name + "/report.json.options.json"));
  return dir.File(name);
}

TEST(MeshStatsTable, CountsSizesBuildAndRenderTimes) {
  testing::ScratchDir dir;
  const std::string poisson = WriteSquare(dir, "p9");
  WriteJsonFile(Json{{"seconds", {{"octree", 1.0}, {"total", 2.5}}}}, dir.File("p9.json"));
  const std::string textured = WriteSquare(dir, "p9ct");
  WriteJsonFile(Json{{"seconds", 7.25}}, dir.File("p9ct.json"));
  testing::WriteTextFile(dir.File("p9ct_atlas0.png"), std::string(1000, 'x'));  // counted with its mesh
  testing::WriteTextFile(dir.File("p9_other.png"), std::string(5000, 'x'));     // not a texture of p9
  const MeshStatsTable table =
      BuildMeshStatsTable("Table 1",
                          {ParseReportMesh("p9|" + poisson + "|" + dir.File("p9.json")),
                           ParseReportMesh("p9ct|" + textured + "|" + dir.File("p9ct.json")),
                           ParseReportMesh("gt|" + poisson + "|")},
                          {ParseReportRender("p9|colored|" + WriteRenderDir(dir, "colored", 4, 0.2)),
                           ParseReportRender("p9|tricolor|" + WriteRenderDir(dir, "tricolor", 0, 0.0))});
  const uint64_t ply_bytes = std::filesystem::file_size(poisson);
  ASSERT_EQ(table.meshes.size(), 3u);
  EXPECT_EQ(table.meshes[0].vertices, 4u);
  EXPECT_EQ(table.meshes[0].faces, 2u);
  EXPECT_EQ(table.meshes[0].bytes, ply_bytes);
  EXPECT_DOUBLE_EQ(table.meshes[0].build_seconds, 2.5);
  EXPECT_EQ(table.meshes[1].bytes, ply_bytes + 1000);
  EXPECT_DOUBLE_EQ(table.meshes[1].build_seconds, 7.25);
  EXPECT_LT(table.meshes[2].build_seconds, 0);  // shipped with the dataset
  ASSERT_EQ(table.renders.size(), 2u);
  EXPECT_DOUBLE_EQ(table.renders[0].ms_per_image, 50.0);  // 0.2 s / 4 images
  EXPECT_EQ(table.renders[0].threads, 2);
  EXPECT_LT(table.renders[1].ms_per_image, 0);  // nothing rendered: unknown, not 0
  const std::string md = table.ToMarkdown();
  EXPECT_THAT(md, HasSubstr("| p9 | colored | "));
  EXPECT_THAT(md, HasSubstr(" | 4 | 2 | 2.5 | 50.0 (2 threads) |\n| p9 | tricolor | "));
  EXPECT_THAT(md, HasSubstr("| p9ct | – | "));
  EXPECT_THAT(md, HasSubstr(" | 4 | 2 | – | – |\n"));  // gt: no build time, no renders
  const std::string csv = table.ToCsv();
  EXPECT_THAT(csv, HasSubstr("mesh,style,size_mb,vertices,faces,build_seconds,render_ms_per_image,images\n"));
  EXPECT_THAT(csv, HasSubstr(",4,2,2.500,50.000,4\n"));
  EXPECT_THAT(csv, HasSubstr("p9,tricolor,"));
  EXPECT_THAT(csv, HasSubstr(",4,2,2.500,,0\n"));
}

TEST(MeshStatsTable, RejectsBadSpecsAndFiles) {
  testing::ScratchDir dir;
  const std::string mesh = WriteSquare(dir, "m");
  EXPECT_THAT(testing::ErrorOf([] { ParseReportMesh("p9|x.ply"); }), HasSubstr("mesh 'p9|x.ply'"));
  EXPECT_THAT(testing::ErrorOf([] { ParseReportRender("p9||dir"); }), HasSubstr("mesh|style|render_dir"));
  testing::WriteTextFile(dir.File("bad.json"), "{\"faces\": 3}");
  EXPECT_THAT(testing::ErrorOf([&] {
                BuildMeshStatsTable("t", {{"m", mesh, dir.File("bad.json")}}, {});
              }),
              HasSubstr("bad.json"));
  EXPECT_THAT(testing::ErrorOf([&] {
                BuildMeshStatsTable("t", {{"m", dir.File("none.ply"), ""}}, {});
              }),
              HasSubstr("none.ply"));
  const std::string render = WriteRenderDir(dir, "r", 1, 1.0);
  EXPECT_THAT(testing::ErrorOf([&] {
                BuildMeshStatsTable("t", {{"m", mesh, ""}}, {{"other", "colored", render}});
              }),
              HasSubstr("mesh 'other' is not among the meshes"));
}

TEST(ReportPlot, CumulativeCurvesHoldEveryCellAndCondition) {
  testing::ScratchDir dir;
  const std::vector<ReportCell> cells = {{"I", "photo", WriteEvaluation(dir, "a", 4)},
                                         {"I+PA", "photo's", WriteEvaluation(dir, "b", 1)}};
  const std::string script = CumulativeErrorCurvesScript("Table 2", cells, PlotOptions());
  // Two conditions (day, night) x two cells, a position and a rotation curve each.
  for (const char* block : {"$p0_0 << EOD", "$r0_1 << EOD", "$p1_0 << EOD", "$r1_1 << EOD"}) {
    EXPECT_THAT(script, HasSubstr(block));
  }
  EXPECT_THAT(script, HasSubstr("set multiplot layout 2,2"));
  // Exact poses: both day queries are at the left end (1/50 of 0.25 m), 100 %.
  EXPECT_THAT(script, HasSubstr("$p0_0 << EOD\n0.005 0\n0.005 50\n0.005 100\n5 100\nEOD"));
  // "I+PA" has one good pose, a day one: night curve stays at 0 %.
  EXPECT_THAT(script, HasSubstr("$p1_1 << EOD\n0.005 0\n5 0\nEOD"));
  EXPECT_THAT(script, HasSubstr("title 'I+PA photo''s'"));  // quotes doubled
  testing::WriteTextFile(dir.File("summary_only.json"), "{\"thresholds\": [], \"summaries\": []}");
  EXPECT_THAT(testing::ErrorOf([&] {
                CumulativeErrorCurvesScript("t", {{"I", "p", dir.File("summary_only.json")}}, PlotOptions());
              }),
              HasSubstr("summary_only.json"));
}

TEST(ReportPlot, RecallVersusSizeSortsMeshesByFaces) {
  testing::ScratchDir dir;
  mesh::Mesh big;
  for (int i = 0; i < 10; ++i) {
    big.positions.push_back({static_cast<float>(i), 0, 0});
    big.positions.push_back({static_cast<float>(i), 1, 0});
    big.positions.push_back({static_cast<float>(i), 0, 1});
    big.faces.push_back({3u * i, 3u * i + 1, 3u * i + 2});
  }
  mesh::WriteMesh(big, dir.File("big.ply"));
  const MeshStatsTable meshes =
      BuildMeshStatsTable("t", {{"big", dir.File("big.ply"), ""}, {"small", WriteSquare(dir, "small"), ""}}, {});
  const RecallTable table = BuildRecallTable(
      "Table 3", {{"sift", "big", WriteEvaluation(dir, "a", 4)}, {"sift", "small", WriteEvaluation(dir, "b", 2)}});
  const std::string script = RecallVersusSizeScript(table, meshes, PlotOptions());
  // The small mesh (2 faces) first; day recall 100 % with both.
  EXPECT_THAT(script, HasSubstr("$s0_0_0 << EOD\n2 100 \"small\"\n10 100 \"big\"\nEOD"));
  // Night: 0 % with the small mesh's evaluation (2 good poses are the day ones).
  EXPECT_THAT(script, HasSubstr("$s1_0_2 << EOD\n2 0 \"small\"\n10 100 \"big\"\nEOD"));
  EXPECT_THAT(script, HasSubstr("title 'sift 0.25m,2deg'"));
  const RecallTable other = BuildRecallTable("t", {{"sift", "p10", WriteEvaluation(dir, "c", 1)}});
  EXPECT_THAT(testing::ErrorOf([&] { RecallVersusSizeScript(other, meshes, PlotOptions()); }), HasSubstr("column p10"));
}

TEST(ReportPlot, GnuplotDrawsThePngOfTheScript) {
  testing::ScratchDir dir;
  PlotOptions options;
  options.width_px = 640;
  options.row_height_px = 300;
  const std::string script = CumulativeErrorCurvesScript(
      "t", {{"I", "photo", WriteEvaluation(dir, "a", 3)}, {"M", "photo", WriteEvaluation(dir, "b", 1)}}, options);
  DrawPlot(script, dir.File("curves.png"), options);
  int width = 0, height = 0, channels = 0;
  mesh::ReadImageSize(dir.File("curves.png"), &width, &height, &channels);
  EXPECT_EQ(width, 640);
  EXPECT_EQ(height, 600);  // two condition rows
  EXPECT_EQ(testing::ReadTextFile(dir.File("curves.png.gp")), script);
  // Only the PNG and its script: gnuplot wrote to a temporary name.
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path()), std::filesystem::directory_iterator()), 4);
  options.gnuplot = dir.File("no-such-gnuplot");
  EXPECT_THAT(testing::ErrorOf([&] { DrawPlot(script, dir.File("x.png"), options); }), HasSubstr("no-such-gnuplot"));
  EXPECT_FALSE(std::filesystem::exists(dir.File("x.png")));
}

}  // namespace
}  // namespace meshloc::loc
