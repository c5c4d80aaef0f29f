#include "libloc/report_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <utility>

#include "libmesh/atomic_file.h"
#include "libmesh/error.h"
#include "libmesh/json_io.h"
#include "libmesh/subprocess.h"

namespace meshloc::loc {
namespace {

std::string Num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return buf;
}

// A gnuplot single-quoted string: a quote inside is doubled.
std::string Quote(const std::string& text) {
  std::string out = "'";
  for (char c : text) {
    out += c;
    if (c == '\'') out += '\'';
  }
  return out + "'";
}

// A gnuplot double-quoted string for a data column (labels).
std::string DataLabel(const std::string& text) {
  std::string out = "\"";
  for (char c : text) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

std::string Header(const std::string& comment, int width, int height, int rows, int columns, const std::string& title) {
  return "# " + comment +
         " (meshloc ml-report). Redraw: gnuplot -c THIS_FILE OUTPUT.png\n"
         "set terminal pngcairo size " +
         std::to_string(width) + "," + std::to_string(height) +
         " noenhanced font 'sans,10'\n"
         "set output ARG1\n"
         "set multiplot layout " +
         std::to_string(rows) + "," + std::to_string(columns) + " title " + Quote(title) + "\n";
}

// The line style of curve i: eight colours, then the next dash pattern.
std::string LineStyle(size_t i) {
  return "lt " + std::to_string(i % 8 + 1) + " dt " + std::to_string(i / 8 + 1) + " lw 2";
}

// The query conditions of an evaluation's summaries as RecallTable shows
// them: "all" only when there is nothing finer.
std::vector<std::string> Conditions(const Json& summaries) {
  std::vector<std::string> out;
  for (const Json& s : summaries) {
    const std::string condition = s.at("condition").get<std::string>();
    if (condition != "all" || summaries.size() == 1) out.push_back(condition);
  }
  return out;
}

// One cumulative curve as a gnuplot data block: (x, % of queries with error
// <= x) from `x_min` to `x_max`; errors below x_min are drawn at x_min.
std::string CurveBlock(
    const std::string& name, std::vector<double> errors, size_t num_queries, double x_min, double x_max) {
  std::sort(errors.begin(), errors.end());
  std::string out = "$" + name + " << EOD\n" + Num(x_min) + " 0\n";
  double percent = 0;
  for (size_t i = 0; i < errors.size() && errors[i] <= x_max; ++i) {
    percent = 100.0 * static_cast<double>(i + 1) / static_cast<double>(num_queries);
    out += Num(std::max(errors[i], x_min)) + " " + Num(percent) + "\n";
  }
  out += Num(x_max) + " " + Num(percent) + "\nEOD\n";
  return out;
}

const Json* FindSummary(const Json& summaries, const std::string& condition) {
  for (const Json& s : summaries) {
    if (s.at("condition").get<std::string>() == condition) return &s;
  }
  return nullptr;
}

}  // namespace

void PlotOptions::Check() const {
  ThrowUnless(width_px >= 200, {"", -1, "width_px"}, "must be >= 200");
  ThrowUnless(row_height_px >= 100, {"", -1, "row_height_px"}, "must be >= 100");
  ThrowUnless(!gnuplot.empty(), {"", -1, "gnuplot"}, "must name the gnuplot executable");
}

std::string CumulativeErrorCurvesScript(const std::string& title,
                                        const std::vector<ReportCell>& cells,
                                        const PlotOptions& options) {
  options.Check();
  ThrowUnless(!cells.empty(), {"", -1, "cells"}, "nothing to plot");
  struct Curve {
    std::string label;
    Json evaluation;
  };
  std::vector<Curve> curves;
  for (const ReportCell& cell : cells) {
    Json evaluation = ReadJsonFile(cell.evaluation_path);
    if (!evaluation.contains("queries") || !evaluation["queries"].is_array() || !evaluation.contains("thresholds") ||
        !evaluation.contains("summaries")) {
      throw Error(ErrorLocation{cell.evaluation_path, -1, "queries"},
                  "not an evaluation with per-query errors (ml-eval's PREFIX.json)");
    }
    curves.push_back({cell.row + " " + cell.column, std::move(evaluation)});
  }
  // The axes: thresholds of the first evaluation (BuildRecallTable checks
  // that all agree).
  constexpr double kInf = std::numeric_limits<double>::infinity();
  double position_min = kInf, position_max = 0, rotation_min = kInf, rotation_max = 0;
  std::vector<std::pair<double, double>> thresholds;
  for (const Json& t : curves[0].evaluation["thresholds"]) {
    const double position = t.at("position").get<double>(), rotation = t.at("rotation_deg").get<double>();
    thresholds.emplace_back(position, rotation);
    position_min = std::min(position_min, position);
    position_max = std::max(position_max, position);
    rotation_min = std::min(rotation_min, rotation);
    rotation_max = std::max(rotation_max, rotation);
  }
  ThrowUnless(!thresholds.empty(), {cells[0].evaluation_path, -1, "thresholds"}, "no thresholds");
  position_min /= 50;
  rotation_min /= 50;
  const std::vector<std::string> conditions = Conditions(curves[0].evaluation["summaries"]);

  std::string script = Header("cumulative error curves",
                              options.width_px,
                              options.row_height_px * static_cast<int>(conditions.size()),
                              static_cast<int>(conditions.size()),
                              2,
                              title);
  for (size_t k = 0; k < conditions.size(); ++k) {
    for (size_t i = 0; i < curves.size(); ++i) {
      std::vector<double> position, rotation;
      size_t num_queries = 0;
      for (const Json& q : curves[i].evaluation["queries"]) {
        if (conditions[k] != "all" && q.at("condition").get<std::string>() != conditions[k]) continue;
        ++num_queries;
        if (!q.at("localized").get<bool>() || q.at("position_error").is_null() ||
            q.at("rotation_error_deg").is_null()) {
          continue;
        }
        position.push_back(q["position_error"].get<double>());
        rotation.push_back(q["rotation_error_deg"].get<double>());
      }
      if (num_queries == 0) continue;
      const std::string suffix = std::to_string(k) + "_" + std::to_string(i);
      script += CurveBlock("p" + suffix, position, num_queries, position_min, position_max);
      script += CurveBlock("r" + suffix, rotation, num_queries, rotation_min, rotation_max);
    }
  }
  script += "set logscale x\nset yrange [0:100]\nset ytics 10\nset grid ytics lc rgb '#dddddd'\n";
  for (size_t k = 0; k < conditions.size(); ++k) {
    for (int panel = 0; panel < 2; ++panel) {
      const char prefix = panel == 0 ? 'p' : 'r';
      script += "unset arrow\n";
      for (const auto& [position, rotation] : thresholds) {
        const std::string x = Num(panel == 0 ? position : rotation);
        script += "set arrow from " + x + ", graph 0 to " + x + ", graph 1 nohead lc rgb '#aaaaaa'\n";
      }
      script += panel == 0 ? "set xrange [" + Num(position_min) + ":" + Num(position_max) +
                                 "]\nset xlabel 'position error (m)'\nunset key\n"
                           : "set xrange [" + Num(rotation_min) + ":" + Num(rotation_max) +
                                 "]\nset xlabel 'rotation error (deg)'\nset key outside right top\n";
      script += "set ylabel " + Quote("% of queries" + (conditions[k] == "all" ? "" : " (" + conditions[k] + ")")) +
                "\nplot ";
      bool first = true;
      for (size_t i = 0; i < curves.size(); ++i) {
        const std::string block = "$" + std::string(1, prefix) + std::to_string(k) + "_" + std::to_string(i);
        if (script.find(block + " << EOD") == std::string::npos) continue;
        script += std::string(first ? "" : ", \\\n  ") + block + " using 1:2 with steps " + LineStyle(i) + " title " +
                  Quote(curves[i].label);
        first = false;
      }
      script += first ? "NaN notitle\n" : "\n";
    }
  }
  return script + "unset multiplot\n";
}

std::string RecallVersusSizeScript(const RecallTable& table, const MeshStatsTable& meshes, const PlotOptions& options) {
  options.Check();
  std::vector<std::pair<uint64_t, size_t>> columns;  // (faces, column index), by faces
  for (size_t c = 0; c < table.columns.size(); ++c) {
    const MeshStats* mesh = meshes.Find(table.columns[c]);
    ThrowUnless(mesh != nullptr,
                {"", -1, "column " + table.columns[c]},
                "recall versus mesh size: the column is not one of the meshes given");
    columns.emplace_back(mesh->faces, c);
  }
  std::sort(columns.begin(), columns.end());
  std::string script = Header("recall versus mesh size",
                              options.width_px,
                              options.row_height_px,
                              1,
                              static_cast<int>(std::max<size_t>(table.conditions.size(), 1)),
                              table.title);
  script +=
      "set logscale x\nset yrange [0:105]\nset ytics 10\nset grid lc rgb '#dddddd'\n"
      "set xlabel 'triangles'\nset key below\nset offsets graph 0.05, graph 0.05, 0, 0\n";
  for (size_t k = 0; k < table.conditions.size(); ++k) {
    std::string plot = "set ylabel " +
                       Quote("recall (%)" + (table.conditions[k] == "all" ? "" : " (" + table.conditions[k] + ")")) +
                       "\nplot ";
    size_t curve = 0;
    for (size_t r = 0; r < table.rows.size(); ++r) {
      for (size_t t = 0; t < table.thresholds.size(); ++t) {
        const std::string block = "$s" + std::to_string(k) + "_" + std::to_string(r) + "_" + std::to_string(t);
        std::string data = block + " << EOD\n";
        for (const auto& [faces, c] : columns) {
          const Json* summary =
              table.values[r][c].is_null() ? nullptr : FindSummary(table.values[r][c], table.conditions[k]);
          if (!summary) continue;
          data += std::to_string(faces) + " " + Num(summary->at("recall_percent").at(t).get<double>()) + " " +
                  DataLabel(table.columns[c]) + "\n";
        }
        script += data + "EOD\n";
        plot += std::string(curve == 0 ? "" : ", \\\n  ") + block + " using 1:2 with linespoints " + LineStyle(curve) +
                " pt 7 title " + Quote(table.rows[r] + " " + table.thresholds[t]);
        // Label each point once, with the first threshold's curve.
        if (t == 0) plot += ", \\\n  " + block + " using 1:2:3 with labels offset 0,1 notitle";
        ++curve;
      }
    }
    script += plot + "\n";
  }
  return script + "unset multiplot\n";
}

void DrawPlot(const std::string& script, const std::string& png_path, const PlotOptions& options) {
  options.Check();
  const std::string script_path = png_path + ".gp";
  WriteFileAtomic(script_path, script);
  WriteFileAtomicWith(png_path, [&](const std::filesystem::path& temp_path) {
    RunProcessOrThrow({options.gnuplot, "-c", script_path, temp_path.string()}, "gnuplot (" + png_path + ")");
    ThrowUnless(std::filesystem::is_regular_file(temp_path), {png_path, -1, "gnuplot"}, "gnuplot wrote no image");
  });
}

}  // namespace meshloc::loc
