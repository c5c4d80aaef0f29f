// Nearest-neighbour matching of local descriptors, as hloc's
// `nearest_neighbor` matcher (its NN-ratio / NN-mutual configurations):
//
//  - distances are Euclidean between descriptors, d^2 = |a|^2 + |b|^2 - 2 a.b
//    (= 2 - 2 a.b for unit descriptors such as (Root)SIFT), all of them from
//    one matrix product per block of image0's descriptors (Eigen GEMM);
//  - for each keypoint i of image0 its nearest neighbour j in image1 is kept
//    if d1 <= ratio_test * d2 (Lowe's ratio, d2 the second-nearest distance;
//    an exact tie of the two nearest fails it) and d1 <= max_distance;
//  - the same test is run from image1 to image0, and with `mutual_check` a
//    match i -> j survives only if j -> i survived too;
//  - the score of a match is 1 - d1^2 / 4, which for unit descriptors is
//    hloc's (cosine similarity + 1) / 2.
// Ties between equal distances go to the lower index, so results are
// deterministic and independent of blocking and threads.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "libloc/feature_io.h"
#include "libloc/features.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/json_io.h"
#include "libmesh/progress.h"

namespace meshloc::loc {

// How the distances are computed. kAuto: a fused AVX2 + FMA GEMM and scan
// when the CPU has them (chosen at run time), else kPortable: Eigen's GEMM at
// the build's baseline instruction set, then a scalar scan. The two sum the
// dot products in different orders, so a near-tie (distances equal to float
// rounding) can resolve differently between them; integer-valued descriptors
// give identical matches. On one machine the result never depends on
// threads or blocking.
enum class MatchKernel { kAuto, kPortable };

struct MatchOptions {
  // Lowe's ratio on (unsquared) distances, in (0, 1]; 1 disables it. hloc's
  // NN-ratio uses 0.8 for SIFT.
  double ratio_test = 0.8;
  // Largest accepted descriptor distance (>= 0); 0 disables the threshold.
  // For unit descriptors distances lie in [0, 2].
  double max_distance = 0.0;
  bool mutual_check = true;
  MatchKernel kernel = MatchKernel::kAuto;

  // Throws meshloc::Error naming the bad field.
  void Check() const;
  Json ToJson() const;
};

// Matches of image a's keypoints to image b's (PairMatches over a's
// keypoints). Both need descriptors of the same dimension; an image without
// keypoints gives no matches. Throws meshloc::Error when the dimensions
// differ or descriptors are missing. Single-threaded; callers parallelize
// over pairs.
PairMatches MatchFeatures(const ImageFeatures& a, const ImageFeatures& b, const MatchOptions& options);

struct MatchPairsReport {
  size_t num_pairs = 0;
  size_t num_matches = 0;  // over all pairs
  double seconds = 0.0;
  Json ToJson() const;
};

// Matches every pair (name0, name1) of `pairs`, name0's features from
// `features0` and name1's from `features1` (the same file for db-db pairs),
// `num_threads` pairs at a time, and writes matches.h5 to `output_path`
// atomically (pairs in file order; a repeated pair, in either order, is
// matched once). Before matching anything, throws meshloc::Error naming
// `pairs_path` and the 1-based pair index when an image of a pair has no
// features. `pairs_path` is only used in messages.
MatchPairsReport MatchPairsToFile(const std::vector<mesh::ImagePair>& pairs,
                                  const std::string& pairs_path,
                                  const FeatureFile& features0,
                                  const FeatureFile& features1,
                                  const MatchOptions& options,
                                  int num_threads,
                                  const std::string& output_path,
                                  const ProgressCallback& progress = {});

}  // namespace meshloc::loc
