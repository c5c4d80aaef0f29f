// The synthetic dataset: everything `ml-synth` writes, in the canonical
// layout of DESIGN.md, from one seed.
//
//   <out>/images/db/XXXX.jpg                database photos (PINHOLE, day)
//   <out>/images/query/{day,night}/XXXX.jpg query photos (SIMPLE_RADIAL)
//   <out>/sparse/{cameras,images,points3D}.txt  COLMAP text model of the
//                                           database (points3D empty)
//   <out>/dense/fused.ply (+ fused.ply.vis) MVS-like point cloud
//   <out>/queries.txt, queries_gt.txt       hloc query list, ground truth
//   <out>/pairs/gt_top{K}.txt               queries -> database by overlap
//   <out>/pairs/db_covis.txt                database -> database by overlap
//   <out>/gt/scene.ply + gt/textures/       the ground-truth textured mesh
//   <out>/dataset.json                      seed, options, counts, units,
//                                           timings
//
// Phases: scene (BuildCityScene), BVH, database placement, database photos
// (+ their depth for visibility and cloud candidates), database overlap,
// query placement (each query must overlap the database), query photos,
// pairs, point cloud, writing.
//
// Atomicity: everything is written into a hidden staging folder beside
// <out> (".<name>.tmp-<pid>") that is renamed to <out> only when complete; a
// failure removes it, so <out> is either the previous content or a complete
// dataset. An existing <out> is replaced only when it is empty or holds a
// dataset.json (a previous dataset); anything else is an error before any
// work is done.
//
// Determinism: the same options give byte-identical files whatever
// num_threads is, except the "timings" object of dataset.json (wall times).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "libmesh/image_io.h"
#include "libmesh/json_io.h"
#include "libmesh/mesh.h"
#include "libsynth/camera_placement.h"
#include "libsynth/city_scene.h"
#include "libsynth/photo_model.h"
#include "libsynth/point_cloud_synth.h"
#include "libsynth/view_overlap.h"

namespace meshloc::synth {

struct SynthDatasetOptions {
  // Seed and threads of every phase: they override the sub-options' own
  // random_seed and num_threads.
  uint64_t random_seed = 1;
  int num_threads = 0;  // 0 = all cores

  CitySceneOptions scene;
  CameraPlacementOptions cameras;
  PhotoModelOptions photo;
  PointCloudSynthOptions cloud;
  VisibilityOptions visibility;

  // The sun of the database photos (one afternoon); day queries were taken
  // at other times: azimuth +- query_sun_jitter_deg, elevation -10..+5 deg.
  double sun_azimuth_deg = 140.0;  // counter-clockwise from world +x
  double sun_elevation_deg = 38.0;
  double query_sun_jitter_deg = 35.0;

  int jpeg_quality = 92;                 // 1..100
  std::vector<int> pairs_top_k{20, 50};  // one pairs/gt_top{K}.txt each
  int db_covis_top_k = 20;               // pairs/db_covis.txt; 0 = not written
  int overlap_stride_px = 12;            // sample grid of the overlap scores
  int query_probe_grid = 16;             // pixels a side of the query placement overlap grid

  // Throws meshloc::Error naming the bad field (sub-options prefixed, e.g.
  // "cameras.num_db").
  void Check() const;
  Json ToJson() const;
  // "tiny" (tests: a few seconds) or "default" (`make demo`); throws
  // meshloc::Error naming an unknown preset.
  static SynthDatasetOptions Preset(const std::string& name);
};

// Called from the generating thread and workers: (phase, done, total).
using PhaseProgressFn = std::function<void(const std::string& phase, uint64_t done, uint64_t total)>;

struct SynthDatasetReport {
  int num_db = 0;
  int num_queries_day = 0;
  int num_queries_night = 0;
  uint64_t cloud_points = 0;
  uint64_t scene_faces = 0;
  std::vector<std::pair<std::string, double>> phase_seconds;  // in phase order
  double total_seconds = 0.0;
  Json dataset_json;  // what dataset.json holds

  std::string Summary() const;
};

// The ground truth a dataset is made from: a CityScene, or a small
// hand-built scene in tests.
struct SynthWorld {
  const mesh::Mesh* mesh = nullptr;                      // metric, z up, textured (wedge UVs)
  const std::vector<mesh::ImageU8>* textures = nullptr;  // parallel to mesh->textures
  std::vector<Eigen::Vector3f> lamp_positions;
  WalkableArea area;
  // Writes the ground-truth mesh into the given folder (created by the
  // caller); empty: no gt/ folder.
  std::function<void(const std::string& dir)> write_ground_truth;
  Json stats;                  // recorded in dataset.json under "scene"
  double build_seconds = 0.0;  // time spent building the world, reported as phase "scene"
  // Further wall times of building the world, copied into the timings.
  std::vector<std::pair<std::string, double>> stage_seconds;
};

// Generates the dataset of `world` into `out_dir` (see the file comment).
// Throws meshloc::Error for bad options, a world the cameras cannot be placed
// in, or a path that cannot be written; <out_dir> is then left as it was.
SynthDatasetReport GenerateSynthDataset(const SynthWorld& world,
                                        const SynthDatasetOptions& options,
                                        const std::string& out_dir,
                                        const PhaseProgressFn& progress = {});

// Builds the city scene of options.scene and generates its dataset.
SynthDatasetReport WriteSynthDataset(const SynthDatasetOptions& options,
                                     const std::string& out_dir,
                                     const PhaseProgressFn& progress = {});

}  // namespace meshloc::synth
