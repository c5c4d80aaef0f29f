// Image retrieval with a VLAD global descriptor over local descriptors, as
// DenseVLAD (Torii et al., "24/7 place recognition by view synthesis", CVPR
// 2015) does over RootSIFT. Here the local descriptors are those of the
// feature files (detected SIFT keypoints, RootSIFT recommended), not a dense
// grid, so retrieval reuses ml-features' output.
//
//  - Vocabulary: k-means (k-means++ seeding, Arthur & Vassilvitskii 2007;
//    Lloyd iterations) on descriptors sampled from the database images.
//  - VLAD (Jegou et al., "Aggregating local descriptors into a compact image
//    representation", CVPR 2010): per cluster the sum of the residuals
//    x - c_k of the descriptors assigned to it (nearest centre), then
//    intra-normalization (each cluster's block to unit L2, Arandjelovic &
//    Zisserman, "All about VLAD", CVPR 2013), power-law normalization (signed
//    square root) and a global L2 normalization. No PCA whitening.
//  - Similarity: the dot product of two VLADs; the top k database images per
//    query, best first.
//
// Determinism: the sample and the seeding depend only on random_seed; sums
// run over fixed chunks in a fixed order, so the vocabulary (and everything
// after it) is identical for any num_threads.
//
// Vocabulary file (binary, little-endian):
//   8 bytes  magic "MLVLAD01"
//   uint32   number of clusters k
//   uint32   descriptor dimension D
//   k * D    float32 centres, row-major (centre 0 first)
// written atomically; the reader checks magic, sizes and finiteness.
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

struct VocabularyOptions {
  // Number of k-means clusters (>= 1); the VLAD has num_clusters * D values.
  int num_clusters = 64;
  // Lloyd iterations at most (>= 1); stops early when no assignment changes.
  int max_iterations = 30;
  // Training descriptors sampled from the database (>= num_clusters), spread
  // evenly over the images.
  int max_training_descriptors = 200000;
  uint64_t random_seed = 0;
  int num_threads = 1;  // >= 1; does not change the result

  void Check() const;
  Json ToJson() const;
};

struct Vocabulary {
  int num_clusters = 0;
  int dim = 0;
  std::vector<float> centers;  // num_clusters * dim, row-major
};

// k-means over `descriptors` (n * dim, row-major, n >= num_clusters).
Vocabulary TrainVocabulary(const std::vector<float>& descriptors, int dim, const VocabularyOptions& options);

void WriteVocabulary(const Vocabulary& vocabulary, const std::string& path);
// Throws meshloc::Error naming the file for a bad magic, a truncated file or
// non-finite values.
Vocabulary ReadVocabulary(const std::string& path);

// The normalized VLAD of one image (num_clusters * dim values, unit L2; all
// zero for an image without descriptors). Throws meshloc::Error when the
// descriptor dimension differs from the vocabulary's.
std::vector<float> ComputeVlad(const ImageFeatures& features, const Vocabulary& vocabulary);

// Global descriptors of a set of images, one row each.
struct GlobalDescriptors {
  std::vector<std::string> names;
  int dim = 0;
  std::vector<float> values;  // names.size() * dim, row-major
};

// The `num` most similar database images of each query, best first (ties by
// database order), as hloc pairs "query db". With `exclude_same_name` a
// database image named like the query is skipped (query and database drawn
// from one set).
std::vector<mesh::ImagePair> RetrieveTopK(const GlobalDescriptors& queries,
                                          const GlobalDescriptors& database,
                                          int num,
                                          bool exclude_same_name = true);

struct RetrievalOptions {
  int num_retrieved = 20;  // pairs per query (>= 1)
  bool exclude_same_name = true;
  VocabularyOptions vocabulary;

  void Check() const;
  Json ToJson() const;
};

struct RetrievalReport {
  size_t num_queries = 0;
  size_t num_database = 0;
  bool vocabulary_trained = false;  // false: read from the vocabulary file
  double seconds_vocabulary = 0.0;
  double seconds_vlad = 0.0;
  Json ToJson() const;
};

// The whole stage: the vocabulary read from `vocabulary_path` when that file
// exists, else trained on `database`'s descriptors (and written there when
// the path is not empty); VLADs of every image of both files; top-k pairs.
std::vector<mesh::ImagePair> RetrieveFromFeatureFiles(const FeatureFile& queries,
                                                      const FeatureFile& database,
                                                      const RetrievalOptions& options,
                                                      const std::string& vocabulary_path,
                                                      RetrievalReport* report,
                                                      const ProgressCallback& progress = {});

// recall@k against ground-truth pairs: the share of the ground truth's
// queries with at least one of their ground-truth database images among the
// first k retrieved, for each k of `ks`.
struct RetrievalRecall {
  std::vector<int> ks;
  std::vector<double> recall;  // in [0, 1], one per k
  size_t num_queries = 0;      // queries of the ground truth
  std::string ToTable() const;
  Json ToJson() const;
};
RetrievalRecall EvaluateRetrieval(const std::vector<mesh::ImagePair>& retrieved,
                                  const std::vector<mesh::ImagePair>& ground_truth,
                                  const std::vector<int>& ks);

}  // namespace meshloc::loc
