// The report's plots, drawn by gnuplot (its pngcairo terminal) from scripts
// that carry their data inline: each plot PATH.png has its script beside it,
// PATH.png.gp, which redraws it with `gnuplot -c PATH.png.gp PATH.png`.
//
//  - Cumulative error curves: for every cell of a recall table, the
//    percentage of queries (missing ones count as failures) whose position
//    error (left panel, world units) and rotation error (right panel,
//    degrees) is <= x, on a log x axis from 1/50 of the smallest threshold to
//    the largest one, with a grey line at every threshold; one row of panels
//    per query condition.
//  - Recall versus mesh size: for a table whose columns are mesh variants
//    (Table 3), the recall at every threshold against the mesh's triangle
//    count (log x axis), one line per (row, threshold), each point labelled
//    with its mesh; one panel per query condition.
#pragma once

#include <string>
#include <vector>

#include "libloc/report.h"

namespace meshloc::loc {

struct PlotOptions {
  int width_px = 1200;              // image width, pixels (>= 200)
  int row_height_px = 450;          // height of one row of panels, pixels (>= 100)
  std::string gnuplot = "gnuplot";  // the executable (searched in PATH without a '/')

  // Throws meshloc::Error naming the bad field.
  void Check() const;
};

// The gnuplot script of the cumulative error curves of `cells` (each read
// from its evaluation, labelled "row column"). The PNG path is the script's
// first argument (ARG1). Throws meshloc::Error naming the file of an
// evaluation without per-query errors.
std::string CumulativeErrorCurvesScript(const std::string& title,
                                        const std::vector<ReportCell>& cells,
                                        const PlotOptions& options);

// The gnuplot script of recall versus mesh size for `table`, whose columns
// name meshes of `meshes`. Throws meshloc::Error naming a column that is not
// a mesh there.
std::string RecallVersusSizeScript(const RecallTable& table, const MeshStatsTable& meshes, const PlotOptions& options);

// Writes `script` to png_path + ".gp" and runs gnuplot on it, so that
// png_path appears atomically. Throws meshloc::Error with gnuplot's output
// when gnuplot cannot be run or fails.
void DrawPlot(const std::string& script, const std::string& png_path, const PlotOptions& options);

}  // namespace meshloc::loc
