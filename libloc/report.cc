#include "libloc/report.h"

#include <algorithm>
#include <cstdio>
#include <map>
#include <utility>

#include "libmesh/error.h"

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

}  // namespace

ReportCell ParseReportCell(const std::string& spec) {
  std::vector<std::string> fields;
  size_t start = 0;
  while (true) {
    const size_t bar = spec.find('|', start);
    fields.push_back(spec.substr(start, bar == std::string::npos ? std::string::npos : bar - start));
    if (bar == std::string::npos) break;
    start = bar + 1;
  }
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
