// The MeshLoc localization stage (Panek, Kukelova & Sattler, ECCV 2022,
// Sec. 3): per query, the top-k retrieved database images, the 2D-2D matches
// against each, lifting of the matched database keypoints to 3D (lifting.h),
// one of the strategies I / M / T (match_strategies.h), LO-RANSAC with
// refinement (absolute_pose.h), optionally per covisibility component
// (covisibility.h), and optionally position averaging
// (position_averaging.h).
//
// Keypoints: query keypoints are scaled from their feature file's image size
// to the query camera of the query list; database keypoints to the database
// camera of the COLMAP model (and, for depth lifting, to the depth map's
// size), as lifting.h describes.
//
// Errors. Inconsistent inputs as a whole are meshloc::Error before anything
// runs: a pair naming a query that is not in the query list or a database
// image that is not in the model (naming the pairs file, the pair's index and
// the image). Problems of one query's inputs (features or matches missing for
// an image, a non-finite keypoint, a missing depth map or one whose size or
// pose does not match its camera) mark that query failed with the error's
// message and count as an input error (QueryLog::input_error); with
// `fail_on_input_error` the first one (in query order) is thrown instead. A
// query that simply does not localize (too few matches or inliers) is a
// failure, logged and counted, and is left out of the results (the
// benchmarks count a missing query as not localized).
//
// Determinism: query i uses the seed SplitMix64(random_seed, i) for all its
// RANSAC runs, and queries run independently, so the result does not depend
// on num_threads.
#pragma once

#include <cstdint>
#include <filesystem>
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

#include "libloc/absolute_pose.h"
#include "libloc/covisibility.h"
#include "libloc/features.h"
#include "libloc/lifting.h"
#include "libloc/match_strategies.h"
#include "libloc/position_averaging.h"
#include "libmesh/colmap_model.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/json_io.h"
#include "libmesh/progress.h"
#include "librender/scene.h"

namespace meshloc::loc {

struct LocalizerOptions {
  // Database images per query, the first top_k distinct ones of its pairs (>= 1).
  int top_k = 20;
  // I / M / T and their parameters.
  MatchStrategyOptions matching;
  // C: pose per covisibility component, most inliers wins.
  bool covisibility = false;
  // PA; its max_error_px is overwritten with pose.max_error_px (the paper
  // counts inliers as RANSAC does).
  bool position_averaging = false;
  PositionAveragingOptions averaging;
  // Where database keypoints get their 3D points (unused by T).
  LiftingSource lifting = LiftingSource::kDepth;
  // SfM lifting: largest distance of a keypoint from its points2D, pixels (> 0).
  double sfm_max_keypoint_offset_px = 1.0;
  // Merge query keypoints within this radius, pixels (0 = off; for dense
  // matchers, match_strategies.h).
  double cluster_keypoints_px = 0.0;
  // The paper's RANSAC: at least 10k, at most 100k iterations; 12 px (its
  // threshold for Patch2Pix+SuperGlue and for most renderings).
  AbsolutePoseOptions pose = DefaultPoseOptions();
  // Threads over queries (>= 1); results do not depend on it.
  int num_threads = 1;
  uint64_t random_seed = 0;
  // Throw the first per-query input error instead of logging it.
  bool fail_on_input_error = false;

  static AbsolutePoseOptions DefaultPoseOptions();
  // Throws meshloc::Error naming the bad field.
  void Check() const;
  Json ToJson() const;
};

// Read access to features and matches; implementations must be thread-safe.
// Each call throws meshloc::Error naming the file and the image or pair when
// the item is missing or malformed.
class LocalizationSource {
 public:
  virtual ~LocalizationSource() = default;
  virtual ImageFeatures QueryFeatures(const std::string& query) const = 0;
  virtual ImageFeatures DbFeatures(const std::string& db_image) const = 0;
  // matches0 of the query's keypoints into the database image's.
  virtual PairMatches Matches(const std::string& query,
                              const std::string& db_image,
                              size_t num_query_keypoints,
                              size_t num_db_keypoints) const = 0;
};

// hloc's features.h5 / matches.h5 (feature_io.h); the query and database
// features may be one file (pass the same path).
class H5LocalizationSource : public LocalizationSource {
 public:
  H5LocalizationSource(const std::string& query_features_path,
                       const std::string& db_features_path,
                       const std::string& matches_path);
  ~H5LocalizationSource() override;
  ImageFeatures QueryFeatures(const std::string& query) const override;
  ImageFeatures DbFeatures(const std::string& db_image) const override;
  PairMatches Matches(const std::string& query,
                      const std::string& db_image,
                      size_t num_query_keypoints,
                      size_t num_db_keypoints) const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Lifts a database image's keypoints; implementations must be thread-safe.
class KeypointLifter {
 public:
  virtual ~KeypointLifter() = default;
  // Keypoints `indices` of `features` (detected on an image of the features'
  // size) of database image `image`, whose full-size camera is `camera`.
  virtual LiftedKeypoints Lift(const mesh::ColmapImage& image,
                               const Camera& camera,
                               const ImageFeatures& features,
                               const std::vector<uint32_t>& indices) const = 0;
};

// (a) `<depth_dir>/<name>.depth.exr` (render_cache.h's ProductPath). Throws
// meshloc::Error naming the file when it is missing or unreadable, when its
// size is not a rescaling of the model camera, or when its pose differs from
// the model's (by more than 1e-3 deg or 1e-4 (1 + |c|) world units: a depth
// map of another model).
//
// The last `cache_size` maps read are kept (least recently used dropped):
// queries retrieve overlapping database images, and decoding an EXR costs
// more than lifting its keypoints. An entry is used only while the file's
// modification time is the one it was read with. Memory: cache_size maps of
// 4 bytes a pixel (64 maps of 800 x 600: 123 MB).
class DepthMapLifter : public KeypointLifter {
 public:
  explicit DepthMapLifter(std::string depth_dir, size_t cache_size = 64);
  LiftedKeypoints Lift(const mesh::ColmapImage& image,
                       const Camera& camera,
                       const ImageFeatures& features,
                       const std::vector<uint32_t>& indices) const override;

  // Maps read from disk so far (cache misses).
  size_t num_reads() const;

 private:
  std::shared_ptr<const mesh::DepthMap> Load(const std::string& path) const;

  std::string depth_dir_;
  size_t cache_size_;
  mutable std::mutex mutex_;
  mutable std::list<std::string> lru_;  // most recent first
  struct CacheEntry {
    std::shared_ptr<const mesh::DepthMap> depth;
    std::filesystem::file_time_type mtime;
    std::list<std::string>::iterator lru_position;
  };
  mutable std::unordered_map<std::string, CacheEntry> cache_;
  mutable size_t num_reads_ = 0;
};

// (b) Ray casts into `scene` (which must outlive the lifter) with the model
// camera and pose.
class RaycastLifter : public KeypointLifter {
 public:
  explicit RaycastLifter(const render::Scene& scene) : scene_(scene) {}
  LiftedKeypoints Lift(const mesh::ColmapImage& image,
                       const Camera& camera,
                       const ImageFeatures& features,
                       const std::vector<uint32_t>& indices) const override;

 private:
  const render::Scene& scene_;
};

// (c) points3D of `model` (which must outlive the lifter) through the
// image's points2D (LiftFromSfmModel); `image` is looked up in `model` by name.
class SfmLifter : public KeypointLifter {
 public:
  SfmLifter(const mesh::ColmapModel& model, double max_keypoint_offset_px, std::string source);
  LiftedKeypoints Lift(const mesh::ColmapImage& image,
                       const Camera& camera,
                       const ImageFeatures& features,
                       const std::vector<uint32_t>& indices) const override;

 private:
  const mesh::ColmapModel& model_;
  double max_keypoint_offset_px_;
  std::string source_;
};

struct QueryTimings {
  double read_s = 0;      // features and matches
  double lift_s = 0;      // lifting (depth maps read, rays cast)
  double strategy_s = 0;  // I / M / T (and clustering)
  double pose_s = 0;      // RANSAC + refinement (per component with C)
  double averaging_s = 0;
  double total_s = 0;

  Json ToJson() const;
};

struct QueryLog {
  std::string name;
  bool success = false;
  bool input_error = false;
  std::string failure_reason;          // empty on success
  Rigid3 cam_from_world;               // valid when success
  std::vector<std::string> db_images;  // the top-k used
  std::vector<size_t> db_num_matches;  // 2D-2D matches per db image
  size_t num_query_keypoints = 0;      // in the features file
  size_t num_query_clusters = 0;       // after clustering (= keypoints without)
  size_t num_matches = 0;              // 2D-2D, all db images
  size_t num_lifted = 0;               // of which with a 3D point
  MatchStrategyReport strategy;
  size_t num_correspondences = 0;
  size_t num_inliers = 0;
  RansacReport ransac;
  CovisibilityReport covisibility;    // with C
  PositionAveragingReport averaging;  // with PA, on success
  QueryTimings timings;

  Json ToJson() const;
};

struct LocalizationSummary {
  size_t num_queries = 0;
  size_t num_localized = 0;
  size_t num_failed = 0;  // including input errors
  size_t num_input_errors = 0;
  double seconds = 0;
  double queries_per_second = 0;
  QueryTimings mean_timings;  // per query, over all queries

  Json ToJson() const;
  std::string ToString() const;
};

struct LocalizationRun {
  std::vector<QueryLog> queries;  // in query-list order
  LocalizationSummary summary;

  // The localized queries, in query-list order (the results file).
  std::vector<mesh::PoseEntry> Poses() const;
  // {"options", "summary", "queries": [...]}.
  Json ToJson(const LocalizerOptions& options) const;
};

class Localizer {
 public:
  // `db_model`, `source` and `lifter` must outlive the localizer; `lifter`
  // may be null for strategy T. Throws for invalid options or a missing
  // lifter.
  Localizer(const mesh::ColmapModel& db_model,
            const LocalizationSource& source,
            const KeypointLifter* lifter,
            const LocalizerOptions& options);

  // Localizes one query against `db_images` (the first top_k distinct ones
  // are used; names the model lacks are an input error). Never throws for
  // bad per-query input: it is reported in the log.
  QueryLog LocalizeQuery(const mesh::QueryEntry& query, const std::vector<std::string>& db_images, uint64_t seed) const;

  const LocalizerOptions& options() const { return options_; }
  const mesh::ColmapModel& db_model() const { return model_; }
  // Whether the model has a database image of this name (hashed, O(1)).
  bool HasDbImage(const std::string& name) const { return image_ids_.count(name) != 0; }

 private:
  void Run(const mesh::QueryEntry& query,
           const std::vector<std::string>& db_images,
           uint64_t seed,
           QueryLog* log) const;

  const mesh::ColmapModel& model_;
  const LocalizationSource& source_;
  const KeypointLifter* lifter_;
  LocalizerOptions options_;
  std::unordered_map<std::string, uint32_t> image_ids_;
};

// SplitMix64 of (seed, index): the seed of query `index`.
uint64_t QuerySeed(uint64_t seed, uint64_t index);

// Localizes every query of `queries` with its pairs (in file order) in
// parallel. Throws meshloc::Error naming `pairs_source`, the pair's index
// (0-based among the file's pairs) and the image for a pair whose query is
// not in `queries` or whose database image is not in the model; with
// fail_on_input_error, rethrows the first query's input error. `progress`
// gets (queries done, queries).
LocalizationRun LocalizeAll(const std::vector<mesh::QueryEntry>& queries,
                            const std::vector<mesh::ImagePair>& pairs,
                            const Localizer& localizer,
                            const std::string& pairs_source = "pairs",
                            const ProgressCallback& progress = nullptr);

// "results/x.txt" -> "results/x.log.json"; a path without ".txt" gets
// ".log.json" appended.
std::string LocalizationLogPath(const std::string& output_path);

// The ml-localize job: reads the inputs and localizes (RunLocalizeJob);
// WriteLocalizationRun then writes the log (LocalizationLogPath) and the
// results (visuallocalization.net format), both atomically, results last
// (the stage's "done" file).
struct LocalizeJobOptions {
  std::string queries_path;
  std::string pairs_path;
  std::string query_features_path;
  std::string db_features_path;
  std::string matches_path;
  std::string model_path;  // COLMAP model of the database images (poses, cameras; SfM points for lifting sfm)
  std::string depth_dir;   // lifting depth
  std::string mesh_path;   // lifting raycast
  std::string output_path;
  LocalizerOptions localizer;

  // Throws meshloc::Error naming the missing or bad field.
  void Check() const;
};

LocalizationRun RunLocalizeJob(const LocalizeJobOptions& options, const ProgressCallback& progress = nullptr);
void WriteLocalizationRun(const LocalizationRun& run, const LocalizerOptions& options, const std::string& output_path);

}  // namespace meshloc::loc
