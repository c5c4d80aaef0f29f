// Checks a dataset folder against its manifest (dataset_manifest.h) and
// lists, item by item, what is missing or wrong, with a hint on how to get
// or fix each part. What each item kind's check opens and parses:
//
//  - images: every file matching `pattern` under the folder (recursively,
//    through symlinks) is counted, and its header is read (ReadImageSize) —
//    all of them, or an evenly spaced sample with `quick`; a dangling
//    symlink is "missing", a header that does not parse is "unreadable";
//  - colmap_model: ReadColmapModel (and so ColmapModel::Validate); camera
//    models must be among the allowed ones; every image name must exist
//    under images/; images whose header was read must match the camera's
//    size ("bad_camera");
//  - query_list: every line parsed as "name MODEL W H params..."; a name
//    alone is "missing_intrinsics", a malformed camera "bad_format", a
//    disallowed model "bad_camera"; the images of the items it `covers`
//    must all have a line ("missing_intrinsics" naming the image);
//  - poses: ReadPoses; pairs: every line "a b" must name two existing
//    images ("dangling_pair" with file and line);
//  - point_cloud, mesh: the PLY header (vertex count, required
//    properties); other extensions are read whole; visibility: its point
//    count must equal the point cloud's, and (unless `quick`) its records
//    must fill the file exactly;
//  - json: parses; and every item's `count`, when set, must match.
//
// Names in models, query lists, poses and pairs are relative to images/.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "libmesh/dataset_manifest.h"
#include "libmesh/json_io.h"

namespace meshloc::mesh {

enum class DatasetProblemKind {
  kMissing,            // a file, folder or image that should be there is not
  kWrongCount,         // the number of entries differs from the manifest
  kUnreadable,         // the file exists but cannot be opened or decoded
  kBadFormat,          // the file opens but does not parse as its format
  kBadCamera,          // a camera model not allowed, or a size mismatch
  kDanglingPair,       // a pair names an image that does not exist
  kMissingIntrinsics,  // a query without a camera in the query list
};

// "missing", "wrong_count", "unreadable", "bad_format", "bad_camera",
// "dangling_pair", "missing_intrinsics"; FromString throws meshloc::Error.
std::string DatasetProblemKindToString(DatasetProblemKind kind);
DatasetProblemKind DatasetProblemKindFromString(const std::string& name);

struct DatasetProblem {
  DatasetProblemKind kind = DatasetProblemKind::kMissing;
  std::string item_id;  // the manifest item it belongs to
  // Relative to the dataset root; "queries.txt:12" where a line is known.
  std::string path;
  std::string message;
  std::string fix_hint;  // from the manifest item (may be empty)
};

// What was found for one manifest item.
struct DatasetItemStatus {
  std::string id;
  std::string path;
  bool required = true;
  bool present = false;
  int64_t found = -1;     // entries found; -1 when not counted
  int64_t expected = -1;  // -1 when the manifest sets no count
  size_t num_problems = 0;
  size_t num_problems_not_listed = 0;  // beyond max_problems_per_item
  std::string fix_hint;
};

struct DatasetVerifyOptions {
  // Read the headers of an evenly spaced sample of `quick_sample_images`
  // images per images item instead of all, and skip the visibility file's
  // record walk. Counts, models and lists are always checked in full.
  bool quick = false;
  size_t quick_sample_images = 32;  // >= 1
  // Scene of a multi-scene manifest; empty = the "scene" field of the
  // root's dataset.json (written by `ml-data import`).
  std::string scene;
  // Problems listed per item; the rest are counted only (a dataset whose
  // images are all gone would otherwise print thousands of lines). >= 1.
  size_t max_problems_per_item = 20;

  // Throws meshloc::Error naming the bad field.
  void Check() const;
};

struct DatasetVerifyReport {
  std::string manifest;  // name
  std::string manifest_path;
  std::string root;
  std::string scene;
  std::vector<DatasetProblem> problems;  // in manifest item order
  std::vector<DatasetItemStatus> items;
  size_t num_images_found = 0;
  size_t num_image_headers_read = 0;
  double seconds = 0.0;

  bool ok() const { return problems.empty() && NumProblemsNotListed() == 0; }
  size_t NumProblems() const { return problems.size() + NumProblemsNotListed(); }
  size_t NumProblemsNotListed() const;

  // An itemized, human-readable list; with `fix_hints` each problem (and
  // each absent optional item) is followed by how to get or fix it.
  std::string ToString(bool fix_hints) const;
  Json ToJson() const;
};

// Never throws for problems of the dataset (they are the report); throws
// meshloc::Error only for invalid options or an unknown / unresolvable
// scene of a multi-scene manifest.
DatasetVerifyReport VerifyDataset(const DatasetManifest& manifest,
                                  const std::string& root,
                                  const DatasetVerifyOptions& options = {});

}  // namespace meshloc::mesh
