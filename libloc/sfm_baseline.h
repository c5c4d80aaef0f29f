// The SfM-based scene representation MeshLoc is compared with (the paper's
// "SfM" rows): a COLMAP point cloud triangulated from the database images'
// own features with the database poses held fixed, as hloc's
// `triangulation.py` builds it for Aachen.
//
//  1. Pairs between database images from their known poses (hloc's
//     pairs_from_poses): for each image, the `pairs_per_image` images with the
//     nearest camera centres among those whose viewing directions differ by at
//     most `max_rotation_deg`.
//  2. Matching of each pair with libloc/matching.h (the same matcher the
//     localizer uses).
//  3. A COLMAP database (created by the packaged `colmap database_creator`,
//     so its schema is the installed COLMAP's) holding the model's cameras,
//     its images under their model ids, and every image's keypoints in
//     COLMAP pixel coordinates, in feature-file order; the raw matches are
//     imported and geometrically verified by `colmap matches_importer
//     --match_type raw`.
//  4. `colmap point_triangulator` on the model with the poses fixed and the
//     intrinsics not refined. Because keypoints keep their feature-file
//     order, point2D index i of a database image in the result is keypoint i
//     of that image's features, which is what lifting from SfM points
//     (libloc/lifting.h) relies on.
//
// Everything is built in a temporary folder beside `output_dir` and renamed
// into place when complete: `output_dir/model/` (COLMAP binary model with
// points3D), `output_dir/database.db`, `output_dir/pairs.txt`.
#pragma once

#include <string>
#include <vector>

#include "libloc/feature_io.h"
#include "libloc/matching.h"
#include "libmesh/colmap_model.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/json_io.h"
#include "libmesh/progress.h"

namespace meshloc::loc {

struct SfmBaselineOptions {
  int pairs_per_image = 20;        // hloc pairs_from_poses' num_matched
  double max_rotation_deg = 30.0;  // hloc's rotation_threshold, degrees, in (0, 180]
  MatchOptions match;
  std::string colmap_binary = "colmap";  // the COLMAP executable (PATH lookup without '/')
  std::string image_dir;                 // database photos, for point colors; "" = none (points gray)
  int num_threads = 0;                   // 0 = all cores

  // Throws meshloc::Error naming the bad field.
  void Check() const;
  Json ToJson() const;
};

struct SfmBaselineReport {
  size_t num_images = 0;
  size_t num_pairs = 0;
  size_t num_raw_matches = 0;
  size_t num_points3D = 0;
  size_t num_observations = 0;
  double mean_track_length = 0.0;
  uint64_t model_bytes = 0;  // size of the model files (the representation's storage)
  double seconds_pairs = 0.0;
  double seconds_matching = 0.0;
  double seconds_database = 0.0;
  double seconds_verification = 0.0;
  double seconds_triangulation = 0.0;
  double seconds_total = 0.0;

  Json ToJson() const;
};

// Pairs (name_i, name_j), i's neighbours in order of centre distance, each
// unordered pair once (where it first appears). Images sorted by name.
std::vector<mesh::ImagePair> PairsFromPoses(const mesh::ColmapModel& model,
                                            int pairs_per_image,
                                            double max_rotation_deg);

// Builds the representation. Throws meshloc::Error naming the image when one
// of the model's images has no features in `features` (or no descriptors),
// and naming the COLMAP step, its command line and output when COLMAP fails;
// nothing is left under `output_dir` then.
SfmBaselineReport BuildSfmBaseline(const mesh::ColmapModel& model,
                                   const FeatureFile& features,
                                   const std::string& output_dir,
                                   const SfmBaselineOptions& options,
                                   const ProgressCallback& progress = {});

}  // namespace meshloc::loc
