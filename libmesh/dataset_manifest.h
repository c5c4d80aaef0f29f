// Dataset manifests (data_manifests/<name>.json): what a dataset in the
// canonical layout (DESIGN.md) must hold — files and folders, their formats
// and counts — plus where the dataset comes from, its license, the
// benchmark's evaluation thresholds and the MeshLoc paper's settings for it.
// docs/DATASETS.md describes the schema field by field;
// data_manifests/schema.json is the same schema as a JSON Schema.
//
// The reader is strict: an unknown key (other than keys starting with '$',
// kept for "$schema" and "$comment"), a value of the wrong type or a
// reference to an undefined scene count or item is an error naming the
// manifest file and the JSON pointer of the field ("/items/3/count/equals").
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "libmesh/camera.h"
#include "libmesh/json_io.h"

namespace meshloc::mesh {

// What an item of the layout is, which decides how `ml-data verify` checks
// it (see dataset_verify.h for what each check opens and parses).
enum class DatasetItemKind {
  kFile,         // any file; only its presence is checked
  kFolder,       // a folder; only its presence is checked
  kImages,       // a folder of images (recursive), `pattern` on file names
  kColmapModel,  // a folder with cameras/images/points3D .bin or .txt
  kQueryList,    // hloc query list with intrinsics
  kPoses,        // poses in the results format (cam_from_world)
  kPairs,        // a pairs file, or a folder of them (`pattern`)
  kPointCloud,   // point cloud (PLY header checked, vertex count)
  kVisibility,   // COLMAP fused.ply.vis beside a point cloud
  kMesh,         // triangle mesh (PLY header checked, vertex count)
  kJson,         // a JSON file that must parse
};

// "file", "folder", "images", "colmap_model", "query_list", "poses",
// "pairs", "point_cloud", "visibility", "mesh", "json"; FromString throws
// meshloc::Error listing the names for anything else.
std::string DatasetItemKindToString(DatasetItemKind kind);
DatasetItemKind DatasetItemKindFromString(const std::string& name);

// A number stored in a JSON file of the dataset, e.g. the counts that
// ml-synth or an importer writes into dataset.json.
struct DatasetJsonValue {
  std::string file;     // relative to the dataset root
  std::string pointer;  // RFC 6901 JSON pointer, e.g. "/counts/db_images"
};

// The expected number of entries of an item (what "entries" are depends on
// the kind: image files, model images, query lines, pose lines, pair lines,
// points or mesh vertices). Exactly one source is set when IsSet():
//  - `equals`: a fixed number (Aachen: 6,697 database images);
//  - `scene_count`: the named count of the selected scene (12 Scenes);
//  - `from_json`: a number read from a file of the dataset (synthetic).
// `minus_json`, when set, is subtracted: 12 Scenes frames whose pose file
// holds INF are skipped on import and their number recorded there.
struct DatasetCount {
  std::optional<int64_t> equals;
  std::string scene_count;
  std::optional<DatasetJsonValue> from_json;
  std::optional<DatasetJsonValue> minus_json;
  // False when the number could not be checked against the published
  // source; `note` says what is known.
  bool verified = true;
  std::string note;

  bool IsSet() const { return equals.has_value() || !scene_count.empty() || from_json.has_value(); }
};

struct DatasetItem {
  std::string id;  // unique within the manifest, e.g. "db_images"
  DatasetItemKind kind = DatasetItemKind::kFile;
  std::string path;     // relative to the dataset root, '/'-separated
  std::string pattern;  // kImages / folder kPairs: file-name glob ("*.jpg")
  bool required = true;
  std::string format;       // the file format in words
  std::string description;  // what the item is for
  DatasetCount count;
  // kColmapModel / kQueryList: the camera models allowed; empty = any.
  std::vector<CameraModelId> camera_models;
  // kQueryList: ids of kImages items each of whose images must have a line
  // (intrinsics) in this list.
  std::vector<std::string> covers;
  // kPointCloud: vertex properties that must be present (e.g. nx, ny, nz:
  // Poisson reconstruction needs normals).
  std::vector<std::string> required_properties;
  // How to get or make the item when it is missing or broken.
  std::string fix_hint;
};

// One scene of a multi-scene dataset (12 Scenes): its name and counts.
struct DatasetScene {
  std::string name;                            // "apt1/kitchen"
  std::map<std::string, int64_t> counts;       // "test_frames" -> 357, ...
  std::vector<std::string> unverified_counts;  // names whose number is not checked against a source
  std::string note;
};

struct DatasetSource {
  std::string name;                // what it is ("database and query images")
  std::string url;                 // as text only; nothing downloads it
  std::vector<std::string> files;  // archive or file names at that URL
  std::string note;
};

// A published checksum of a source file. Manifests hold only checksums the
// dataset's publisher states; unknown ones are left out, never guessed.
struct DatasetChecksum {
  std::string file;
  std::string algorithm;  // "md5", "sha256"
  std::string value;      // lower-case hex
  std::string source;     // where it is published
};

struct DatasetThreshold {
  double position_m = 0.0;
  double rotation_deg = 0.0;
};

// The MeshLoc paper's settings for the dataset (its Sec. 4 and the
// supplementary's implementation details).
struct DatasetPaperSettings {
  int retrieval_top_k = 0;
  std::string retrieval;  // "NetVLAD", "DenseVLAD"
  // RANSAC inlier threshold in pixels per feature ("superglue" -> 6).
  std::map<std::string, double> ransac_threshold_px;
  int ransac_min_iterations = 0;
  int ransac_max_iterations = 0;
  // Position averaging: half the side of the cube sampled around the pose
  // (d_vol) and the grid step (d_step), metres.
  double pa_d_vol_m = 0.0;
  double pa_d_step_m = 0.0;
  std::vector<int> image_max_side_px;  // resolutions evaluated (0 = original)
  std::string note;
};

struct DatasetManifest {
  int schema_version = 1;
  std::string name;  // "aachen_v1.1"; equals the file's stem
  std::string title;
  std::string description;
  std::string license;
  std::string units;  // "metres"
  std::vector<std::string> citations;
  std::vector<DatasetSource> sources;
  std::vector<DatasetChecksum> checksums;
  std::vector<DatasetThreshold> thresholds;
  std::vector<std::string> conditions;  // query conditions ("day", "night")
  std::string evaluation_note;
  std::optional<DatasetPaperSettings> paper_settings;
  std::vector<DatasetItem> items;
  std::vector<DatasetScene> scenes;  // empty for single-scene datasets
  std::string import_command;        // the ml-data command that writes the layout

  std::string source_path;  // the manifest file (for messages)

  const DatasetItem* FindItem(const std::string& id) const;
  const DatasetScene* FindScene(const std::string& name) const;

  // Consistency beyond the types: unique item ids and scene names, relative
  // paths without "..", scene counts named by items defined in every scene,
  // `covers` naming images items, non-negative counts. Throws
  // meshloc::Error naming source_path and the JSON pointer.
  void Validate() const;
};

DatasetManifest ParseDatasetManifest(const Json& json, const std::string& source_path);
// Reads and parses `path`; the result passes Validate().
DatasetManifest ReadDatasetManifest(const std::string& path);

}  // namespace meshloc::mesh
