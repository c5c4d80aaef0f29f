// ml-eval: scores estimated poses against ground truth (libloc/evaluation.h):
// the recall table on stdout and, with --output PREFIX, PREFIX.json (summary
// and per-query errors), PREFIX.csv (per-query errors), PREFIX.png (the
// cumulative error plot, libloc/error_plot.h) and PREFIX.json.options.json
// (the effective options). Every file is written atomically.
#include <cstdio>
#include <map>
#include <string>

#include "libloc/error_plot.h"
#include "libloc/evaluation.h"
#include "libmesh/atomic_file.h"
#include "libmesh/cli.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/image_io.h"
#include "libmesh/json_io.h"

int main(int argc, char** argv) {
  meshloc::ToolCli cli("ml-eval",
                       "Scores poses (visuallocalization.net format, cam_from_world) against ground truth: rotation "
                       "error (deg), camera-centre error (world units), recall within each (position, degrees) "
                       "threshold pair, with missing queries counted as failures, and median errors. Prints the "
                       "recall table; with --output PREFIX also writes PREFIX.json, PREFIX.csv, PREFIX.png (cumulative "
                       "error plot) and PREFIX.json.options.json.");
  std::string results_path, ground_truth_path, thresholds_spec = "aachen", conditions_path, output_prefix;
  int plot_width = 960, plot_height = 400;
  auto& app = cli.app();
  app.add_option("--results", results_path, "estimated poses: 'name qw qx qy qz tx ty tz' per line")->required();
  app.add_option("--ground_truth", ground_truth_path, "ground-truth poses, same format; defines the query set")
      ->required();
  app.add_option("--thresholds",
                 thresholds_spec,
                 "'aachen' (0.25m,2deg; 0.5m,5deg; 5m,10deg), '12scenes' (5cm,5deg; 7cm,7deg; 10cm,10deg) or "
                 "'pos,deg;pos,deg;...' (position in world units)")
      ->capture_default_str();
  app.add_option("--by", conditions_path, "condition file: 'name condition' per line (e.g. day / night)");
  app.add_option("--output", output_prefix, "prefix of the .json, .csv and .png outputs (none: table only)");
  app.add_option("--plot_width", plot_width, "width of the error plot, pixels")
      ->check(CLI::Range(200, 8192))
      ->capture_default_str();
  app.add_option("--plot_height", plot_height, "height of the error plot, pixels")
      ->check(CLI::Range(100, 8192))
      ->capture_default_str();
  cli.MarkInputs({"results", "ground_truth", "by"});
  if (auto exit_code = cli.Parse(argc, argv)) return *exit_code;
  return meshloc::RunTool(cli, [&] {
    namespace loc = meshloc::loc;
    const std::vector<loc::PoseErrorThreshold> thresholds = loc::ParseThresholds(thresholds_spec);
    const std::vector<meshloc::mesh::PoseEntry> results = meshloc::mesh::ReadPoses(results_path);
    const std::vector<meshloc::mesh::PoseEntry> ground_truth = meshloc::mesh::ReadPoses(ground_truth_path);
    std::map<std::string, std::string> conditions;
    if (!conditions_path.empty()) conditions = loc::ReadConditions(conditions_path);
    const loc::PoseEvaluation evaluation =
        loc::EvaluatePoses(results, ground_truth, thresholds, conditions, results_path, ground_truth_path);
    if (!output_prefix.empty()) {
      // Render before writing anything so that a bad plot size leaves no
      // partial set of outputs; the JSON (the stage's "done" file for make)
      // is committed last.
      const meshloc::mesh::ImageU8 plot = loc::RenderCumulativeErrorPlot(evaluation, plot_width, plot_height);
      meshloc::WriteFileAtomic(output_prefix + ".csv", evaluation.ToCsv());
      meshloc::mesh::WriteImage(plot, output_prefix + ".png");
      meshloc::WriteOptionsSidecar(cli, output_prefix + ".json");
      meshloc::WriteJsonFile(evaluation.ToJson(), output_prefix + ".json");
    }
    // The table is the tool's stdout (no log lines mixed in), so that it can
    // be redirected into a report as it is.
    std::fputs(evaluation.ToTable().c_str(), stdout);
  });
}
