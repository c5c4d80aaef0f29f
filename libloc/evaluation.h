// Scoring estimated poses against ground truth, as the localization
// benchmarks do (visuallocalization.net for Aachen; Brachmann et al.'s toolkit
// for 12 Scenes):
//  - rotation error: angle of R_est R_gt^T, degrees;
//  - position error: distance of the camera centres, world units;
//  - recall: the percentage of ground-truth queries within each (position,
//    rotation) threshold pair, a missing query counting as a failure;
//  - the 12 Scenes "max(cm, deg)" error max(100 * position, rotation) of a
//    metric dataset (x cm and x deg at once iff it is <= x);
//  - median errors over all ground-truth queries (missing ones are +inf).
#pragma once

#include <limits>
#include <map>
#include <string>
#include <vector>

#include "libmesh/hloc_lists.h"
#include "libmesh/json_io.h"

namespace meshloc::loc {

struct PoseErrorThreshold {
  double position = 0;      // world units (metres)
  double rotation_deg = 0;  // degrees
};

// "aachen" -> (0.25 m, 2 deg), (0.5 m, 5 deg), (5 m, 10 deg);
// "12scenes" -> (5 cm, 5 deg), (7 cm, 7 deg), (10 cm, 10 deg) (the
// supplementary's tables); or an explicit "pos,deg;pos,deg;...". Throws
// meshloc::Error naming the bad item.
std::vector<PoseErrorThreshold> ParseThresholds(const std::string& spec);

struct QueryPoseError {
  std::string name;
  std::string condition;   // from the condition file, "" without one
  bool localized = false;  // a result exists
  double position_error = std::numeric_limits<double>::infinity();
  double rotation_error_deg = std::numeric_limits<double>::infinity();
  double max_cm_deg = std::numeric_limits<double>::infinity();
};

struct RecallSummary {
  std::string condition;               // "all" for every query
  size_t num_queries = 0;              // ground-truth queries in the group
  size_t num_missing = 0;              // of which without a result
  std::vector<double> recall_percent;  // one per threshold
  double median_position_error = 0;
  double median_rotation_error_deg = 0;
  double median_max_cm_deg = 0;
};

struct PoseEvaluation {
  std::vector<PoseErrorThreshold> thresholds;
  std::vector<QueryPoseError> queries;   // in ground-truth order
  std::vector<RecallSummary> summaries;  // "all" first, then conditions sorted

  Json ToJson() const;
  // Per-query CSV: name,condition,localized,position_error,rotation_error_deg,max_cm_deg.
  std::string ToCsv() const;
  // The recall table, one row per group: "condition  N  missing  t1 t2 ... med".
  std::string ToTable() const;
};

// `results_source` / `ground_truth_source` name the inputs in error messages.
// Throws meshloc::Error for a duplicate name in either list, a result whose
// name is not in the ground truth, or (with conditions) a ground-truth query
// without a condition. `conditions` maps query names to a group ("day",
// "night"); empty for none.
PoseEvaluation EvaluatePoses(const std::vector<mesh::PoseEntry>& results,
                             const std::vector<mesh::PoseEntry>& ground_truth,
                             const std::vector<PoseErrorThreshold>& thresholds,
                             const std::map<std::string, std::string>& conditions = {},
                             const std::string& results_source = "results",
                             const std::string& ground_truth_source = "ground truth");

// Reads "name condition" lines (blank lines and '#' comments skipped); throws
// meshloc::Error with file and line on a malformed or duplicate line.
std::map<std::string, std::string> ReadConditions(const std::string& path);

}  // namespace meshloc::loc
