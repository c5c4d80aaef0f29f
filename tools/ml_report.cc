// ml-report: one paper-style recall table (libloc/report.h) from many
// ml-eval evaluations, as Markdown (stdout and PREFIX.md) and CSV
// (PREFIX.csv), each file written atomically.
#include <cstdio>
#include <string>
#include <vector>

#include "libloc/report.h"
#include "libmesh/atomic_file.h"
#include "libmesh/cli.h"
#include "libmesh/hash.h"
#include "libmesh/json_io.h"

int main(int argc, char** argv) {
  meshloc::ToolCli cli("ml-report",
                       "Builds a recall table from ml-eval evaluations: one cell per 'row|column|eval.json', one "
                       "sub-column per query condition, recall at each threshold. Prints Markdown; with --output "
                       "PREFIX also writes PREFIX.md and PREFIX.csv.");
  std::string title = "Recall", output_prefix;
  std::vector<std::string> cell_specs;
  auto& app = cli.app();
  app.add_option("--title", title, "table title")->capture_default_str();
  app.add_option("--cell", cell_specs, "'row|column|path/to/eval.json' (repeat; rows and columns keep first order)")
      ->required();
  app.add_option("--output", output_prefix, "prefix of the .md and .csv outputs (none: stdout only)");
  if (auto exit_code = cli.Parse(argc, argv)) return *exit_code;
  return meshloc::RunTool(cli, [&] {
    std::vector<meshloc::loc::ReportCell> cells;
    for (const std::string& spec : cell_specs) cells.push_back(meshloc::loc::ParseReportCell(spec));
    const meshloc::loc::RecallTable table = meshloc::loc::BuildRecallTable(title, cells);
    const std::string markdown = table.ToMarkdown();
    if (!output_prefix.empty()) {
      meshloc::WriteFileAtomic(output_prefix + ".csv", table.ToCsv());
      // The cells are not plain paths, so their evaluations are hashed here.
      meshloc::Json sidecar = cli.EffectiveOptions();
      for (const auto& cell : cells) {
        sidecar["inputs"]["cell"].push_back(
            {{"path", cell.evaluation_path}, {"hash", meshloc::HashFile(cell.evaluation_path)}});
      }
      meshloc::WriteJsonFile(sidecar, output_prefix + ".md.options.json");
      meshloc::WriteFileAtomic(output_prefix + ".md", markdown);
    }
    std::fputs(markdown.c_str(), stdout);
  });
}
