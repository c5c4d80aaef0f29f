// Paper-style recall tables from many evaluations (ml-eval's PREFIX.json).
//
// A table is a grid: each cell names a row label, a column label and one
// evaluation. For every column the table shows one sub-column per query
// condition ("all" when the evaluation has no conditions, else e.g. "day",
// "night"), and each entry is the recall at the evaluation's thresholds,
// "r1 / r2 / r3" in percent, as in the MeshLoc paper's Tables 2 and 4.
// Rows and columns keep the order in which they first appear in the cells.
#pragma once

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

}  // namespace meshloc::loc
