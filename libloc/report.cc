#include "libloc/report.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <map>
#include <utility>

#include "libmesh/error.h"
#include "libmesh/mesh_io.h"
#include "libmesh/ply_io.h"

namespace meshloc::loc {
namespace {

size_t IndexOf(std::vector<std::string>* labels, const std::string& label) {
  const auto it = std::find(labels->begin(), labels->end(), label);
  if (it != labels->end()) return static_cast<size_t>(it - labels->begin());
  labels->push_back(label);
  return labels->size() - 1;
}

std::string FormatThreshold(const Json& threshold) {
  char buf[64];
  std::snprintf(buf,
                sizeof(buf),
                "%gm,%gdeg",
                threshold.at("position").get<double>(),
                threshold.at("rotation_deg").get<double>());
  return buf;
}

const Json* FindSummary(const Json& summaries, const std::string& condition) {
  for (const Json& s : summaries) {
    if (s.at("condition").get<std::string>() == condition) return &s;
  }
  return nullptr;
}

std::string FormatRecalls(const Json& summary) {
  std::string out;
  for (const Json& r : summary.at("recall_percent")) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%.1f", r.get<double>());
    if (!out.empty()) out += " / ";
    out += buf;
  }
  return out;
}

// Splits "a|b|c" at every '|'.
std::vector<std::string> SplitBars(const std::string& spec) {
  std::vector<std::string> fields;
  size_t start = 0;
  while (true) {
    const size_t bar = spec.find('|', start);
    fields.push_back(spec.substr(start, bar == std::string::npos ? std::string::npos : bar - start));
    if (bar == std::string::npos) break;
    start = bar + 1;
  }
  return fields;
}

// Vertex and face counts: from the header of a PLY (the mesh can be large),
// else by reading the mesh.
void CountMesh(const std::string& path, MeshStats* stats) {
  namespace fs = std::filesystem;
  std::string extension = fs::path(path).extension().string();
  std::transform(
      extension.begin(), extension.end(), extension.begin(), [](unsigned char c) { return std::tolower(c); });
  if (extension == ".ply") {
    const mesh::PlyHeader header = mesh::ReadPlyHeader(path);
    for (const mesh::PlyElement& element : header.elements) {
      if (element.name == "vertex") stats->vertices = element.count;
      if (element.name == "face") stats->faces = element.count;
    }
    return;
  }
  const mesh::Mesh m = mesh::ReadMesh(path);
  stats->vertices = m.NumVertices();
  stats->faces = m.NumFaces();
}

// The mesh file, its .mtl and ml-texture's atlases "<stem>_atlas<i>.png".
uint64_t MeshBytes(const std::string& path) {
  namespace fs = std::filesystem;
  const fs::path mesh_path(path);
  uint64_t bytes = fs::file_size(mesh_path);
  const std::string stem = mesh_path.stem().string();
  const fs::path dir = mesh_path.has_parent_path() ? mesh_path.parent_path() : fs::path(".");
  for (const fs::directory_entry& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    const bool atlas = name.rfind(stem + "_atlas", 0) == 0 && entry.path().extension() == ".png";
    const bool mtl = name == stem + ".mtl";
    if (entry.is_regular_file() && (atlas || mtl)) bytes += entry.file_size();
  }
  return bytes;
}

// A build tool's wall time: "seconds" as a number (ml-simplify, ml-texture)
// or as an object of phases with "total" (ml-poisson).
double BuildSeconds(const std::string& report_path) {
  const Json report = ReadJsonFile(report_path);
  if (report.contains("seconds")) {
    const Json& seconds = report["seconds"];
    if (seconds.is_number()) return seconds.get<double>();
    if (seconds.is_object() && seconds.contains("total") && seconds["total"].is_number()) {
      return seconds["total"].get<double>();
    }
  }
  throw Error(ErrorLocation{report_path, -1, "seconds"},
              "no build time: expected \"seconds\" as a number or an object with \"total\"");
}

std::string FormatFixed(double value, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, value);
  return buf;
}

}  // namespace

ReportMesh ParseReportMesh(const std::string& spec) {
  const std::vector<std::string> fields = SplitBars(spec);
  if (fields.size() != 3 || fields[0].empty() || fields[1].empty()) {
    throw Error(ErrorLocation{"", -1, "mesh '" + spec + "'"},
                "expected 'name|mesh_path|report.json' (report may be empty)");
  }
  return ReportMesh{fields[0], fields[1], fields[2]};
}

ReportRender ParseReportRender(const std::string& spec) {
  const std::vector<std::string> fields = SplitBars(spec);
  if (fields.size() != 3 || fields[0].empty() || fields[1].empty() || fields[2].empty()) {
    throw Error(ErrorLocation{"", -1, "render '" + spec + "'"}, "expected 'mesh|style|render_dir'");
  }
  return ReportRender{fields[0], fields[1], fields[2]};
}

MeshStatsTable BuildMeshStatsTable(const std::string& title,
                                   const std::vector<ReportMesh>& meshes,
                                   const std::vector<ReportRender>& renders) {
  namespace fs = std::filesystem;
  MeshStatsTable table;
  table.title = title;
  for (const ReportMesh& input : meshes) {
    ThrowUnless(table.Find(input.name) == nullptr, {input.mesh_path, -1, "mesh " + input.name}, "listed twice");
    MeshStats stats;
    stats.name = input.name;
    ThrowUnless(fs::is_regular_file(input.mesh_path), {input.mesh_path, -1, "mesh " + input.name}, "no such file");
    CountMesh(input.mesh_path, &stats);
    stats.bytes = MeshBytes(input.mesh_path);
    if (!input.report_path.empty()) stats.build_seconds = BuildSeconds(input.report_path);
    table.meshes.push_back(stats);
  }
  for (const ReportRender& input : renders) {
    const std::string report_path = (fs::path(input.render_dir) / "report.json").string();
    ThrowUnless(table.Find(input.mesh) != nullptr,
                {report_path, -1, "render " + input.mesh + "|" + input.style},
                "mesh '" + input.mesh + "' is not among the meshes");
    const Json report = ReadJsonFile(report_path);
    RenderTime time;
    time.mesh = input.mesh;
    time.style = input.style;
    if (!report.contains("images_rendered") || !report.contains("render_seconds")) {
      throw Error(ErrorLocation{report_path, -1, "images_rendered"},
                  "not an ml-render report: 'images_rendered' or 'render_seconds' missing");
    }
    time.images = report["images_rendered"].get<uint64_t>();
    if (time.images > 0) {
      time.ms_per_image = 1000.0 * report["render_seconds"].get<double>() / static_cast<double>(time.images);
    }
    // The thread count is in the run's options sidecar (absent: unknown).
    const std::string sidecar_path = report_path + ".options.json";
    if (fs::is_regular_file(sidecar_path)) {
      const Json sidecar = ReadJsonFile(sidecar_path);
      if (sidecar.contains("options") && sidecar["options"].contains("threads") &&
          sidecar["options"]["threads"].is_number_integer()) {
        time.threads = sidecar["options"]["threads"].get<int>();
      }
    }
    table.renders.push_back(time);
  }
  return table;
}

const MeshStats* MeshStatsTable::Find(const std::string& name) const {
  for (const MeshStats& m : meshes) {
    if (m.name == name) return &m;
  }
  return nullptr;
}

namespace {

// Calls row(mesh, style, render time) once per rendered style of each mesh,
// in table order; a mesh without renders gets one row with `no_style` and no
// render time.
template <typename Row>
void ForEachMeshRow(const std::vector<MeshStats>& meshes,
                    const std::vector<RenderTime>& renders,
                    const std::string& no_style,
                    const Row& row) {
  for (const MeshStats& m : meshes) {
    bool any = false;
    for (const RenderTime& time : renders) {
      if (time.mesh != m.name) continue;
      row(m, time.style, &time);
      any = true;
    }
    if (!any) row(m, no_style, nullptr);
  }
}

}  // namespace

std::string MeshStatsTable::ToMarkdown() const {
  std::string out = "### " + title +
                    "\n\n| mesh | style | size (MB) | vertices | triangles | build (s) | render (ms / image) |\n"
                    "|---|---|---|---|---|---|---|\n";
  auto row = [&](const MeshStats& m, const std::string& style, const RenderTime* time) {
    std::string render = "–";
    if (time && time->ms_per_image >= 0) {
      render = FormatFixed(time->ms_per_image, 1);
      if (time->threads > 0) render += " (" + std::to_string(time->threads) + " threads)";
    }
    out += "| " + m.name + " | " + style + " | " + FormatFixed(static_cast<double>(m.bytes) / 1e6, 2) + " | " +
           std::to_string(m.vertices) + " | " + std::to_string(m.faces) + " | " +
           (m.build_seconds >= 0 ? FormatFixed(m.build_seconds, 1) : std::string("–")) + " | " + render + " |\n";
  };
  ForEachMeshRow(meshes, renders, "–", row);
  return out;
}

std::string MeshStatsTable::ToCsv() const {
  std::string out = "mesh,style,size_mb,vertices,faces,build_seconds,render_ms_per_image,images\n";
  auto row = [&](const MeshStats& m, const std::string& style, const RenderTime* time) {
    out += m.name + "," + style + "," + FormatFixed(static_cast<double>(m.bytes) / 1e6, 3) + "," +
           std::to_string(m.vertices) + "," + std::to_string(m.faces) + "," +
           (m.build_seconds >= 0 ? FormatFixed(m.build_seconds, 3) : std::string()) + "," +
           (time && time->ms_per_image >= 0 ? FormatFixed(time->ms_per_image, 3) : std::string()) + "," +
           (time ? std::to_string(time->images) : std::string()) + "\n";
  };
  ForEachMeshRow(meshes, renders, "", row);
  return out;
}

ReportCell ParseReportCell(const std::string& spec) {
  const std::vector<std::string> fields = SplitBars(spec);
  if (fields.size() != 3 || fields[0].empty() || fields[1].empty() || fields[2].empty()) {
    throw Error(ErrorLocation{"", -1, "cell '" + spec + "'"}, "expected 'row|column|evaluation.json'");
  }
  return ReportCell{fields[0], fields[1], fields[2]};
}

RecallTable BuildRecallTable(const std::string& title, const std::vector<ReportCell>& cells) {
  RecallTable table;
  table.title = title;
  std::map<std::pair<size_t, size_t>, Json> summaries;
  std::string thresholds_source;
  for (const ReportCell& cell : cells) {
    const Json evaluation = ReadJsonFile(cell.evaluation_path);
    if (!evaluation.contains("summaries") || !evaluation.contains("thresholds") ||
        !evaluation["summaries"].is_array() || !evaluation["thresholds"].is_array()) {
      throw Error(ErrorLocation{cell.evaluation_path, -1, "summaries"},
                  "not an evaluation (ml-eval's PREFIX.json): 'summaries' or 'thresholds' missing");
    }
    std::vector<std::string> thresholds;
    for (const Json& t : evaluation["thresholds"]) thresholds.push_back(FormatThreshold(t));
    if (thresholds_source.empty()) {
      table.thresholds = thresholds;
      thresholds_source = cell.evaluation_path;
      for (const Json& s : evaluation["summaries"]) {
        const std::string condition = s.at("condition").get<std::string>();
        // "all" is shown only when there is nothing finer.
        if (condition != "all" || evaluation["summaries"].size() == 1) table.conditions.push_back(condition);
      }
    } else if (thresholds != table.thresholds) {
      throw Error(ErrorLocation{cell.evaluation_path, -1, "thresholds"},
                  "thresholds differ from those of " + thresholds_source + "; a table compares like with like");
    }
    const size_t row = IndexOf(&table.rows, cell.row);
    const size_t column = IndexOf(&table.columns, cell.column);
    if (!summaries.emplace(std::make_pair(row, column), evaluation["summaries"]).second) {
      throw Error(ErrorLocation{cell.evaluation_path, -1, "cell " + cell.row + "|" + cell.column},
                  "two evaluations for the same row and column");
    }
  }
  table.values.assign(table.rows.size(), std::vector<Json>(table.columns.size()));
  for (auto& [key, value] : summaries) table.values[key.first][key.second] = std::move(value);
  return table;
}

std::string RecallTable::ToMarkdown() const {
  std::string thresholds_text;
  for (const std::string& t : thresholds) thresholds_text += (thresholds_text.empty() ? "" : " / ") + t;
  std::string out = "### " + title + "\n\nRecall (%) at " + thresholds_text + "\n\n|  |";
  std::string rule = "|---|";
  for (const std::string& column : columns) {
    for (const std::string& condition : conditions) {
      out += " " + column + (condition == "all" ? "" : " " + condition) + " |";
      rule += "---|";
    }
  }
  out += "\n" + rule + "\n";
  for (size_t r = 0; r < rows.size(); ++r) {
    out += "| " + rows[r] + " |";
    for (size_t c = 0; c < columns.size(); ++c) {
      for (const std::string& condition : conditions) {
        const Json* summary = values[r][c].is_null() ? nullptr : FindSummary(values[r][c], condition);
        out += " " + (summary ? FormatRecalls(*summary) : std::string("–")) + " |";
      }
    }
    out += "\n";
  }
  return out;
}

std::string RecallTable::ToCsv() const {
  std::string out = "row,column,condition,queries";
  for (std::string t : thresholds) {
    std::replace(t.begin(), t.end(), ',', '_');  // "0.25m,2deg" would split the column
    out += ",recall_" + t;
  }
  out += "\n";
  for (size_t r = 0; r < rows.size(); ++r) {
    for (size_t c = 0; c < columns.size(); ++c) {
      if (values[r][c].is_null()) continue;
      for (const std::string& condition : conditions) {
        const Json* summary = FindSummary(values[r][c], condition);
        if (!summary) continue;
        out += rows[r] + "," + columns[c] + "," + condition + "," +
               std::to_string(summary->at("num_queries").get<size_t>());
        for (const Json& recall : summary->at("recall_percent")) {
          char buf[32];
          std::snprintf(buf, sizeof(buf), ",%.4g", recall.get<double>());
          out += buf;
        }
        out += "\n";
      }
    }
  }
  return out;
}

}  // namespace meshloc::loc
