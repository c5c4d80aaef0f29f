// Paper-style recall tables from many evaluations (ml-eval's PREFIX.json).
//
// A table is a grid: each cell names a row label, a column label and one
// evaluation. For every column the table shows one sub-column per query
// condition ("all" when the evaluation has no conditions, else e.g. "day",
// "night"), and each entry is the recall at the evaluation's thresholds,
// "r1 / r2 / r3" in percent, as in the MeshLoc paper's Tables 2 and 4.
// Rows and columns keep the order in which they first appear in the cells.
//
// The mesh statistics table (Table 1) lists, per mesh variant and render
// style, the mesh's size, vertex and face counts, build time and the render
// time per image, from the files and the tools' JSON reports.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "libmesh/json_io.h"

namespace meshloc::loc {

struct ReportCell {
  std::string row;
  std::string column;
  std::string evaluation_path;  // ml-eval's PREFIX.json
};

// "row|column|path"; throws meshloc::Error naming the spec when it does not
// have exactly three non-empty fields.
ReportCell ParseReportCell(const std::string& spec);

struct RecallTable {
  std::string title;
  std::vector<std::string> rows;
  std::vector<std::string> columns;
  std::vector<std::string> conditions;    // sub-columns, in the order of the first evaluation
  std::vector<std::string> thresholds;    // "0.25m,2deg", ... (identical in every evaluation)
  std::vector<std::vector<Json>> values;  // [row][column]: the evaluation's summaries, or null when absent

  std::string ToMarkdown() const;
  // One line per (row, column, condition): row,column,condition,queries,recall_1,...,recall_n.
  std::string ToCsv() const;
};

// Reads every evaluation. Throws meshloc::Error naming the file for one that
// cannot be read or lacks "summaries"/"thresholds", for evaluations whose
// thresholds differ, and for two cells with the same row and column.
RecallTable BuildRecallTable(const std::string& title, const std::vector<ReportCell>& cells);

// ---- mesh statistics and render times (the paper's Table 1) ----

// One mesh variant: its file and the JSON report of the tool that built it.
struct ReportMesh {
  std::string name;         // the variant's name in the grid ("p9", "gt", ...)
  std::string mesh_path;    // .ply (counts from the header) or any format mesh::ReadMesh reads
  std::string report_path;  // ml-poisson / ml-simplify / ml-texture report; "" for a mesh the dataset ships
};

// One render folder of a mesh: ml-render's output folder (its report.json).
struct ReportRender {
  std::string mesh;  // a ReportMesh name
  std::string style;
  std::string render_dir;
};

// "name|mesh_path|report_path" (report_path may be empty, "gt|scene.ply|")
// and "mesh|style|render_dir"; throw meshloc::Error naming the spec.
ReportMesh ParseReportMesh(const std::string& spec);
ReportRender ParseReportRender(const std::string& spec);

struct MeshStats {
  std::string name;
  uint64_t vertices = 0;
  uint64_t faces = 0;
  // The mesh file plus the texture files beside it that belong to it (the
  // .mtl and ml-texture's "<stem>_atlas<i>.png"), bytes.
  uint64_t bytes = 0;
  double build_seconds = -1;  // wall time of the building tool; < 0: not built here
};

struct RenderTime {
  std::string mesh;
  std::string style;
  uint64_t images = 0;       // images rendered by the run that made the folder
  double ms_per_image = -1;  // ray casting + shading wall time per image, ms; < 0 when none was rendered
  int threads = 0;           // threads of that run (0: unknown)
};

struct MeshStatsTable {
  std::string title;
  std::vector<MeshStats> meshes;
  std::vector<RenderTime> renders;  // in the order given

  const MeshStats* Find(const std::string& name) const;
  // One row per (mesh, style) in render order; a mesh without renders gets
  // one row with style "–".
  std::string ToMarkdown() const;
  // mesh,style,size_mb,vertices,faces,build_seconds,render_ms_per_image,images (empty fields when unknown).
  std::string ToCsv() const;
};

// Reads the meshes' headers and reports and the render folders' reports.
// Throws meshloc::Error naming the file for a mesh or report that cannot be
// read, a report without a build time ("seconds", a number or an object with
// "total"), and a render whose mesh is not among `meshes`.
MeshStatsTable BuildMeshStatsTable(const std::string& title,
                                   const std::vector<ReportMesh>& meshes,
                                   const std::vector<ReportRender>& renders);

}  // namespace meshloc::loc
