// Adapters from published dataset layouts to the canonical layout of
// DESIGN.md (images/, sparse/, dense/, queries.txt, queries_gt.txt,
// pairs/, dataset.json), which data_manifests/<name>.json describes and
// `ml-data verify` checks.
//
// Images are symlinked (absolute targets), never copied; models and lists
// are read, validated and rewritten. The new layout is built in a hidden
// folder beside `out` (".<name>.import-<pid>") and renamed to `out` only
// when complete, so an interrupted import leaves no half-written dataset
// under the destination name. A non-empty `out` is refused unless `force`,
// which replaces it (the old folder is removed after the rename; symlinks
// in it are removed, never their targets).
//
// Every importer writes dataset.json: {"dataset", "scene", "source",
// "counts": {"db_images", "query_images", "queries"}, ...} which the
// manifests read for counts that depend on the import (12 Scenes frames
// with invalid poses) and `ml-data verify` reads for the scene.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "libmesh/camera.h"
#include "libmesh/colmap_model.h"
#include "libmesh/json_io.h"
#include "libmesh/rigid3.h"

namespace meshloc::mesh {

struct DatasetImportOptions {
  std::string source;  // the dataset as published (see each importer)
  std::string out;     // the canonical layout to write
  bool force = false;  // replace a non-empty `out`
  // 12 Scenes: "apt1/kitchen" ... "office2/5b" (`source` is then the
  // folder holding apt1/, apt2/, ...; or the scene folder itself).
  std::string scene;
  // Pairs files ("query db" per line) to validate and copy into pairs/.
  std::vector<std::string> pairs;
  // Aachen / COLMAP: an MVS point cloud (fused.ply, with fused.ply.vis
  // beside it if present) to link as dense/fused.ply; COLMAP: default
  // <source>/fused.ply.
  std::string fused;
  // 12 Scenes: the scene's mesh; default: the single .ply in the scene
  // folder. Linked as meshes/provided.ply.
  std::string mesh;
  // COLMAP: an hloc query list whose images are under <source>/images/.
  std::string queries;
  ColmapModelFormat model_format = ColmapModelFormat::kBinary;  // of sparse/

  // Throws meshloc::Error naming the bad field (empty source / out).
  void Check() const;
};

struct DatasetImportReport {
  std::string dataset;  // "aachen_v1.1", "12scenes", "colmap_workspace"
  std::string scene;
  std::string source;
  std::string out;
  size_t num_db_images = 0;
  size_t num_query_images = 0;
  size_t num_symlinks = 0;
  size_t num_pairs_files = 0;
  // 12 Scenes: frames skipped because their pose file holds INF / NaN.
  size_t num_skipped_train = 0;
  size_t num_skipped_test = 0;
  std::vector<std::string> skipped_frames;
  bool undistorted = true;  // COLMAP: whether the workspace is undistorted
  double seconds = 0.0;

  std::string ToString() const;
  Json ToJson() const;  // what dataset.json holds
};

// Aachen Day-Night v1.1 from the hloc layout:
//   <source>/images/images_upright/{db,query}/...  (or <source>/images_upright)
//   <source>/queries/*_time_queries_with_intrinsics.txt  (day and night)
//   <source>/3D-models/aachen_v_1_1/{cameras,images,points3D}.{bin,txt}
//     (or the model directly in <source>/3D-models)
// Names are kept exactly ("db/1000.jpg", "query/night/nexus5x/IMG_....jpg"),
// as the benchmark expects them in results files; conditions.txt lists
// "name day|night" per query (from the list it came from) for ml-eval --by.
// Throws meshloc::Error naming the first missing or malformed source file.
DatasetImportReport ImportAachen(const DatasetImportOptions& options);

// One 12 Scenes scene from the original download:
//   <scene>/info.txt   m_colorWidth, m_colorHeight, m_calibrationColorIntrinsic
//                      (4x4 row-major K), m_frames.size
//   <scene>/split.txt  first line "sequence0 [frames=N] ...": frames 0..N-1
//                      are the test (query) frames, the rest train (database)
//   <scene>/data/frame-XXXXXX.color.jpg, frame-XXXXXX.pose.txt (4x4
//                      camera-to-world, row-major)
//   <scene>/*.ply      the provided colored mesh
// Poses become cam_from_world = world_from_cam^-1; frames whose pose holds
// INF / NaN are skipped and counted (as the DSAC* setup scripts do).
// Database images go to images/db/, queries to images/query/ (file names
// kept); one PINHOLE camera for all frames (the color images are
// undistorted); the model has no points3D.
DatasetImportReport Import12Scenes(const DatasetImportOptions& options);

// A COLMAP workspace: <source>/images/, a model in <source>/sparse/
// (undistorted workspace: image_undistorter output, with stereo/) or in
// <source>/sparse/0/ (a reconstruction, possibly distorted), and
// <source>/fused.ply (+ .vis) when present.
DatasetImportReport ImportColmapWorkspace(const DatasetImportOptions& options);

// 12 Scenes file readers, exposed for tests and other tools.

// A frame-XXXXXX.pose.txt: 4 rows of 4 numbers, camera-to-world. Returns
// cam_from_world, or nullopt when any entry is INF / NaN (the dataset marks
// frames where tracking failed so). Throws meshloc::Error naming the file
// and line for anything else malformed: wrong token counts, a last row that
// is not 0 0 0 1, a rotation block that is not orthonormal within 1e-4.
std::optional<Rigid3> ReadTwelveScenesPose(const std::string& path);
// info.txt -> the PINHOLE camera of the color images; `num_frames` (if
// not null) gets m_frames.size (-1 when absent).
Camera ReadTwelveScenesInfo(const std::string& path, int64_t* num_frames = nullptr);
// split.txt -> the number of test frames N (frames 0..N-1).
int64_t ReadTwelveScenesSplit(const std::string& path);

}  // namespace meshloc::mesh
