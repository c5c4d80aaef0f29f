// ml-report: one paper-style table of the experiment report.
//
//  - With --cell: a recall table (libloc/report.h) from ml-eval evaluations
//    (Tables 2-4), optionally with its cumulative error curves (--curves) and,
//    when its columns are mesh variants given with --mesh, recall versus mesh
//    size (--size_plot); plots through gnuplot (libloc/report_plot.h).
//  - Without --cell: the mesh statistics table (Table 1) of the --mesh
//    variants and the --render folders.
// Markdown goes to stdout and, with --output PREFIX, to PREFIX.md; CSV to
// PREFIX.csv; the options and input hashes to PREFIX.md.options.json. Every
// file is written atomically, PREFIX.md last (the make target).
#include <cstdio>
#include <string>
#include <vector>

#include "libloc/report.h"
#include "libloc/report_plot.h"
#include "libmesh/atomic_file.h"
#include "libmesh/cli.h"
#include "libmesh/error.h"
#include "libmesh/hash.h"
#include "libmesh/json_io.h"

namespace {

meshloc::Json HashedInput(const std::string& path) {
  return {{"path", path}, {"hash", meshloc::HashFile(path)}};
}

}  // namespace

int main(int argc, char** argv) {
  meshloc::ToolCli cli("ml-report",
                       "Builds one report table. With --cell: a recall table from ml-eval evaluations, one cell per "
                       "'row|column|eval.json', one sub-column per query condition, recall at each threshold; "
                       "--curves and --size_plot draw its plots with gnuplot. Without --cell: the mesh statistics "
                       "table of the --mesh variants and --render folders. Prints Markdown; with --output PREFIX also "
                       "writes PREFIX.md and PREFIX.csv.");
  std::string title = "Recall", output_prefix, curves_path, size_plot_path;
  std::vector<std::string> cell_specs, mesh_specs, render_specs;
  meshloc::loc::PlotOptions plot;
  auto& app = cli.app();
  app.add_option("--title", title, "table title")->capture_default_str();
  app.add_option("--cell", cell_specs, "'row|column|path/to/eval.json' (repeat; rows and columns keep first order)");
  app.add_option("--mesh",
                 mesh_specs,
                 "'name|mesh.ply|build_report.json' (repeat; the report may be empty for a mesh the dataset ships)");
  app.add_option("--render", render_specs, "'mesh|style|render_dir' (repeat): render times for the mesh table");
  app.add_option("--curves", curves_path, "PNG of the cells' cumulative error curves (with --cell)");
  app.add_option(
      "--size_plot", size_plot_path, "PNG of recall versus mesh size (with --cell; columns are --mesh names)");
  app.add_option("--plot_width", plot.width_px, "plot width, pixels")->capture_default_str();
  app.add_option("--plot_row_height", plot.row_height_px, "height of one row of plot panels, pixels")
      ->capture_default_str();
  app.add_option("--gnuplot", plot.gnuplot, "the gnuplot executable")->capture_default_str();
  app.add_option("--output", output_prefix, "prefix of the .md and .csv outputs (none: stdout only)");
  if (auto exit_code = cli.Parse(argc, argv)) return *exit_code;
  return meshloc::RunTool(cli, [&] {
    namespace loc = meshloc::loc;
    std::vector<loc::ReportCell> cells;
    std::vector<loc::ReportMesh> meshes;
    std::vector<loc::ReportRender> renders;
    for (const std::string& spec : cell_specs) cells.push_back(loc::ParseReportCell(spec));
    for (const std::string& spec : mesh_specs) meshes.push_back(loc::ParseReportMesh(spec));
    for (const std::string& spec : render_specs) renders.push_back(loc::ParseReportRender(spec));
    meshloc::ThrowUnless(!cells.empty() || !meshes.empty(), {"", -1, "--cell"}, "give --cell (recall) or --mesh");
    meshloc::ThrowUnless(cells.empty() || renders.empty(), {"", -1, "--render"}, "render times go without --cell");
    meshloc::ThrowUnless(!cells.empty() || (curves_path.empty() && size_plot_path.empty()),
                         {"", -1, "--curves"},
                         "the plots need --cell");
    meshloc::ThrowUnless(size_plot_path.empty() || !meshes.empty(), {"", -1, "--size_plot"}, "needs --mesh");

    std::string markdown, csv;
    const loc::MeshStatsTable mesh_table = loc::BuildMeshStatsTable(title, meshes, renders);
    if (!cells.empty()) {
      const loc::RecallTable table = loc::BuildRecallTable(title, cells);
      if (!curves_path.empty()) loc::DrawPlot(loc::CumulativeErrorCurvesScript(title, cells, plot), curves_path, plot);
      if (!size_plot_path.empty()) {
        loc::DrawPlot(loc::RecallVersusSizeScript(table, mesh_table, plot), size_plot_path, plot);
      }
      markdown = table.ToMarkdown();
      csv = table.ToCsv();
    } else {
      markdown = mesh_table.ToMarkdown();
      csv = mesh_table.ToCsv();
    }
    if (!output_prefix.empty()) {
      meshloc::WriteFileAtomic(output_prefix + ".csv", csv);
      // The specs are not plain paths, so their files are hashed here.
      meshloc::Json sidecar = cli.EffectiveOptions();
      for (const auto& cell : cells) sidecar["inputs"]["cell"].push_back(HashedInput(cell.evaluation_path));
      for (const auto& mesh : meshes) {
        sidecar["inputs"]["mesh"].push_back(HashedInput(mesh.mesh_path));
        if (!mesh.report_path.empty()) sidecar["inputs"]["mesh_report"].push_back(HashedInput(mesh.report_path));
      }
      for (const auto& render : renders) {
        sidecar["inputs"]["render"].push_back(HashedInput(render.render_dir + "/report.json"));
      }
      meshloc::WriteJsonFile(sidecar, output_prefix + ".md.options.json");
      meshloc::WriteFileAtomic(output_prefix + ".md", markdown);
    }
    std::fputs(markdown.c_str(), stdout);
  });
}
