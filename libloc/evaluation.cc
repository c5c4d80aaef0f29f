#include "libloc/evaluation.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>
#include <unordered_map>

#include "libmesh/error.h"

namespace meshloc::loc {
namespace {

double Median(std::vector<double> values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  const double upper = values[mid];
  if (values.size() % 2 == 1) return upper;
  const double lower = *std::max_element(values.begin(), values.begin() + mid);
  if (std::isinf(upper)) return upper;
  return 0.5 * (lower + upper);
}

double ParseNumber(const std::string& text, const std::string& spec, const std::string& item) {
  size_t used = 0;
  double value = 0;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  ThrowUnless(used == text.size() && used > 0 && std::isfinite(value) && value > 0,
              ErrorLocation{"", -1, "threshold '" + item + "'"},
              "expected a positive number, got '" + text + "' in '" + spec + "'");
  return value;
}

std::string Trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t");
  if (a == std::string::npos) return "";
  const size_t b = s.find_last_not_of(" \t");
  return s.substr(a, b - a + 1);
}

// A JSON-safe number: +inf (a missing query) becomes null.
Json Number(double v) {
  return std::isfinite(v) ? Json(v) : Json(nullptr);
}

std::string FormatNumber(double v) {
  if (std::isinf(v)) return "inf";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}

}  // namespace

std::vector<PoseErrorThreshold> ParseThresholds(const std::string& spec) {
  if (spec == "aachen") return {{0.25, 2.0}, {0.5, 5.0}, {5.0, 10.0}};
  if (spec == "12scenes") return {{0.05, 5.0}, {0.07, 7.0}, {0.10, 10.0}};
  std::vector<PoseErrorThreshold> out;
  std::stringstream ss(spec);
  std::string item;
  while (std::getline(ss, item, ';')) {
    item = Trim(item);
    const size_t comma = item.find(',');
    ThrowUnless(comma != std::string::npos,
                ErrorLocation{"", -1, "threshold '" + item + "'"},
                "expected 'position,degrees' (or 'aachen', '12scenes') in '" + spec + "'");
    out.push_back(
        {ParseNumber(Trim(item.substr(0, comma)), spec, item), ParseNumber(Trim(item.substr(comma + 1)), spec, item)});
  }
  ThrowUnless(!out.empty(), ErrorLocation{"", -1, "thresholds"}, "no thresholds in '" + spec + "'");
  return out;
}

std::map<std::string, std::string> ReadConditions(const std::string& path) {
  std::ifstream in(path);
  ThrowUnless(bool(in), ErrorLocation{path, -1, ""}, "cannot open condition file");
  std::map<std::string, std::string> out;
  std::string line;
  int64_t number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string trimmed = Trim(line);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    std::istringstream ls(trimmed);
    std::string name, condition, extra;
    ls >> name >> condition;
    ThrowUnless(!condition.empty() && !(ls >> extra),
                ErrorLocation{path, number, ""},
                "expected 'name condition', got '" + trimmed + "'");
    ThrowUnless(out.emplace(name, condition).second,
                ErrorLocation{path, number, "query '" + name + "'"},
                "duplicate query name");
  }
  ThrowUnless(!in.bad(), ErrorLocation{path, -1, ""}, "read error");
  return out;
}

PoseEvaluation EvaluatePoses(const std::vector<mesh::PoseEntry>& results,
                             const std::vector<mesh::PoseEntry>& ground_truth,
                             const std::vector<PoseErrorThreshold>& thresholds,
                             const std::map<std::string, std::string>& conditions,
                             const std::string& results_source,
                             const std::string& ground_truth_source) {
  ThrowUnless(!thresholds.empty(), ErrorLocation{"", -1, "thresholds"}, "no thresholds given");
  std::unordered_map<std::string, size_t> gt_index;
  for (size_t i = 0; i < ground_truth.size(); ++i) {
    ThrowUnless(gt_index.emplace(ground_truth[i].name, i).second,
                ErrorLocation{ground_truth_source, -1, "query '" + ground_truth[i].name + "'"},
                "duplicate query name");
  }
  PoseEvaluation eval;
  eval.thresholds = thresholds;
  eval.queries.resize(ground_truth.size());
  for (size_t i = 0; i < ground_truth.size(); ++i) {
    eval.queries[i].name = ground_truth[i].name;
    if (!conditions.empty()) {
      const auto it = conditions.find(ground_truth[i].name);
      ThrowUnless(it != conditions.end(),
                  ErrorLocation{"", -1, "query '" + ground_truth[i].name + "'"},
                  "ground-truth query has no condition in the condition file");
      eval.queries[i].condition = it->second;
    }
  }
  std::set<std::string> seen;
  for (const mesh::PoseEntry& r : results) {
    ThrowUnless(seen.insert(r.name).second,
                ErrorLocation{results_source, -1, "query '" + r.name + "'"},
                "duplicate query name");
    const auto it = gt_index.find(r.name);
    ThrowUnless(it != gt_index.end(),
                ErrorLocation{results_source, -1, "query '" + r.name + "'"},
                "not in the ground truth (" + ground_truth_source + ")");
    QueryPoseError& q = eval.queries[it->second];
    q.localized = true;
    q.rotation_error_deg = RotationErrorDeg(r.cam_from_world, ground_truth[it->second].cam_from_world);
    q.position_error = PositionError(r.cam_from_world, ground_truth[it->second].cam_from_world);
    q.max_cm_deg = std::max(100.0 * q.position_error, q.rotation_error_deg);
    if (!std::isfinite(q.rotation_error_deg) || !std::isfinite(q.position_error)) {
      throw Error(ErrorLocation{results_source, -1, "query '" + r.name + "'"}, "non-finite pose");
    }
  }

  std::vector<std::string> groups = {"all"};
  std::set<std::string> condition_names;
  for (const auto& q : eval.queries) {
    if (!q.condition.empty()) condition_names.insert(q.condition);
  }
  groups.insert(groups.end(), condition_names.begin(), condition_names.end());
  for (const std::string& group : groups) {
    RecallSummary s;
    s.condition = group;
    std::vector<size_t> hits(thresholds.size(), 0);
    std::vector<double> pos, rot, mcd;
    for (const auto& q : eval.queries) {
      if (group != "all" && q.condition != group) continue;
      ++s.num_queries;
      if (!q.localized) ++s.num_missing;
      pos.push_back(q.position_error);
      rot.push_back(q.rotation_error_deg);
      mcd.push_back(q.max_cm_deg);
      for (size_t t = 0; t < thresholds.size(); ++t) {
        if (q.localized && q.position_error <= thresholds[t].position &&
            q.rotation_error_deg <= thresholds[t].rotation_deg) {
          ++hits[t];
        }
      }
    }
    for (size_t t = 0; t < thresholds.size(); ++t) {
      s.recall_percent.push_back(s.num_queries ? 100.0 * double(hits[t]) / double(s.num_queries) : 0.0);
    }
    s.median_position_error = Median(pos);
    s.median_rotation_error_deg = Median(rot);
    s.median_max_cm_deg = Median(mcd);
    eval.summaries.push_back(s);
  }
  return eval;
}

Json PoseEvaluation::ToJson() const {
  Json j;
  j["thresholds"] = Json::array();
  for (const auto& t : thresholds)
    j["thresholds"].push_back({{"position", t.position}, {"rotation_deg", t.rotation_deg}});
  j["summaries"] = Json::array();
  for (const auto& s : summaries) {
    j["summaries"].push_back({{"condition", s.condition},
                              {"num_queries", s.num_queries},
                              {"num_missing", s.num_missing},
                              {"recall_percent", s.recall_percent},
                              {"median_position_error", Number(s.median_position_error)},
                              {"median_rotation_error_deg", Number(s.median_rotation_error_deg)},
                              {"median_max_cm_deg", Number(s.median_max_cm_deg)}});
  }
  j["queries"] = Json::array();
  for (const auto& q : queries) {
    j["queries"].push_back({{"name", q.name},
                            {"condition", q.condition},
                            {"localized", q.localized},
                            {"position_error", Number(q.position_error)},
                            {"rotation_error_deg", Number(q.rotation_error_deg)},
                            {"max_cm_deg", Number(q.max_cm_deg)}});
  }
  return j;
}

std::string PoseEvaluation::ToCsv() const {
  std::string out = "name,condition,localized,position_error,rotation_error_deg,max_cm_deg\n";
  for (const auto& q : queries) {
    out += q.name + "," + q.condition + "," + (q.localized ? "1" : "0") + "," + FormatNumber(q.position_error) + "," +
           FormatNumber(q.rotation_error_deg) + "," + FormatNumber(q.max_cm_deg) + "\n";
  }
  return out;
}

std::string PoseEvaluation::ToTable() const {
  std::string out;
  char buf[128];
  std::snprintf(buf, sizeof(buf), "%-12s %7s %7s", "condition", "queries", "missing");
  out += buf;
  for (const auto& t : thresholds) {
    std::snprintf(buf, sizeof(buf), " %14s", (FormatNumber(t.position) + "/" + FormatNumber(t.rotation_deg)).c_str());
    out += buf;
  }
  out += "   median pos / rot / max(cm,deg)\n";
  for (const auto& s : summaries) {
    std::snprintf(buf, sizeof(buf), "%-12s %7zu %7zu", s.condition.c_str(), s.num_queries, s.num_missing);
    out += buf;
    for (double r : s.recall_percent) {
      std::snprintf(buf, sizeof(buf), " %13.1f%%", r);
      out += buf;
    }
    out += "   " + FormatNumber(s.median_position_error) + " / " + FormatNumber(s.median_rotation_error_deg) + " / " +
           FormatNumber(s.median_max_cm_deg) + "\n";
  }
  return out;
}

}  // namespace meshloc::loc
