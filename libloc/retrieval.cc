#include "libloc/retrieval.h"

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <Eigen/Core>
#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <numeric>
#include <set>

#include "libmesh/atomic_file.h"
#include "libmesh/error.h"

namespace meshloc::loc {
namespace {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Points per chunk in k-means: sums are formed per chunk and added in chunk
// order, which makes them independent of the thread count.
constexpr size_t kChunk = 4096;

constexpr char kVocabularyMagic[8] = {'M', 'L', 'V', 'L', 'A', 'D', '0', '1'};

// splitmix64 (Steele, Lea & Flood 2014): a generator whose sequence is the
// same on every platform, unlike std::uniform_*_distribution.
struct SplitMix64 {
  uint64_t state;
  uint64_t Next() {
    uint64_t z = (state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }  // [0, 1)
};

// Nearest centre (index, squared distance) of each row of `points`, ties to
// the lower centre index. `center_norms` = |c_k|^2.
void AssignNearest(const Eigen::Ref<const RowMatrix>& points,
                   const RowMatrix& centers,
                   const Eigen::VectorXf& center_norms,
                   int32_t* assignment,
                   float* distance2) {
  const Eigen::MatrixXf dots = centers * points.transpose();  // k x n, column per point
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const float norm = points.row(i).squaredNorm();
    float best = std::numeric_limits<float>::infinity();
    int32_t best_k = 0;
    for (Eigen::Index k = 0; k < centers.rows(); ++k) {
      const float d2 = center_norms[k] - 2.0f * dots(k, i);
      if (d2 < best) {
        best = d2;
        best_k = static_cast<int32_t>(k);
      }
    }
    assignment[i] = best_k;
    if (distance2) distance2[i] = std::max(best + norm, 0.0f);
  }
}

size_t NumChunks(size_t n) {
  return (n + kChunk - 1) / kChunk;
}

}  // namespace

void VocabularyOptions::Check() const {
  auto where = [](const char* field) { return ErrorLocation{"", -1, std::string("VocabularyOptions.") + field}; };
  ThrowUnless(num_clusters >= 1, where("num_clusters"), "must be >= 1");
  ThrowUnless(max_iterations >= 1, where("max_iterations"), "must be >= 1");
  ThrowUnless(max_training_descriptors >= num_clusters, where("max_training_descriptors"), "must be >= num_clusters");
  ThrowUnless(num_threads >= 1, where("num_threads"), "must be >= 1");
}

Json VocabularyOptions::ToJson() const {
  return Json{{"num_clusters", num_clusters},
              {"max_iterations", max_iterations},
              {"max_training_descriptors", max_training_descriptors},
              {"random_seed", random_seed},
              {"num_threads", num_threads}};
}

void RetrievalOptions::Check() const {
  ThrowUnless(num_retrieved >= 1, {"", -1, "RetrievalOptions.num_retrieved"}, "must be >= 1");
  vocabulary.Check();
}

Json RetrievalOptions::ToJson() const {
  return Json{
      {"num_retrieved", num_retrieved}, {"exclude_same_name", exclude_same_name}, {"vocabulary", vocabulary.ToJson()}};
}

Json RetrievalReport::ToJson() const {
  return Json{{"num_queries", num_queries},
              {"num_database", num_database},
              {"vocabulary_trained", vocabulary_trained},
              {"seconds_vocabulary", seconds_vocabulary},
              {"seconds_vlad", seconds_vlad}};
}

Vocabulary TrainVocabulary(const std::vector<float>& descriptors, int dim, const VocabularyOptions& options) {
  options.Check();
  const ErrorLocation where{"", -1, "vocabulary training"};
  ThrowUnless(dim > 0 && descriptors.size() % dim == 0, where, "descriptor array is not n x dim");
  const size_t n = descriptors.size() / dim;
  const int k = options.num_clusters;
  ThrowUnless(n >= static_cast<size_t>(k),
              where,
              std::to_string(n) + " descriptors are fewer than the " + std::to_string(k) + " clusters");
  const tbb::global_control threads(tbb::global_control::max_allowed_parallelism, options.num_threads);
  const Eigen::Map<const RowMatrix> x(descriptors.data(), static_cast<Eigen::Index>(n), dim);
  const size_t chunks = NumChunks(n);
  auto chunk_rows = [&](size_t c) {
    const size_t begin = c * kChunk;
    return std::pair<size_t, size_t>(begin, std::min(n, begin + kChunk) - begin);
  };

  // k-means++ seeding: each further centre drawn with probability
  // proportional to the squared distance to the nearest centre so far.
  RowMatrix centers(k, dim);
  SplitMix64 rng{options.random_seed};
  centers.row(0) = x.row(static_cast<Eigen::Index>(rng.Next() % n));
  std::vector<float> min_d2(n, std::numeric_limits<float>::infinity());
  for (int c = 1; c <= k; ++c) {
    const Eigen::RowVectorXf latest = centers.row(c - 1);
    tbb::parallel_for(size_t{0}, n, [&](size_t i) {
      min_d2[i] = std::min(min_d2[i], (x.row(static_cast<Eigen::Index>(i)) - latest).squaredNorm());
    });
    if (c == k) break;
    double total = 0.0;
    for (const float d : min_d2) total += d;
    size_t chosen = static_cast<size_t>(rng.Next() % n);
    if (total > 0.0) {
      const double target = rng.Uniform() * total;
      double cumulative = 0.0;
      for (size_t i = 0; i < n; ++i) {
        cumulative += min_d2[i];
        if (cumulative > target && min_d2[i] > 0.0f) {
          chosen = i;
          break;
        }
      }
    }
    centers.row(c) = x.row(static_cast<Eigen::Index>(chosen));
  }

  // Lloyd iterations.
  std::vector<int32_t> assignment(n, -1), previous(n, -2);
  std::vector<float> d2(n);
  for (int iteration = 0; iteration < options.max_iterations; ++iteration) {
    const Eigen::VectorXf center_norms = centers.rowwise().squaredNorm();
    tbb::parallel_for(size_t{0}, chunks, [&](size_t c) {
      const auto [begin, rows] = chunk_rows(c);
      AssignNearest(x.middleRows(static_cast<Eigen::Index>(begin), static_cast<Eigen::Index>(rows)),
                    centers,
                    center_norms,
                    assignment.data() + begin,
                    d2.data() + begin);
    });
    if (assignment == previous) break;
    previous = assignment;
    std::vector<Eigen::MatrixXd> sums(chunks, Eigen::MatrixXd::Zero(k, dim));
    std::vector<std::vector<int64_t>> counts(chunks, std::vector<int64_t>(k, 0));
    tbb::parallel_for(size_t{0}, chunks, [&](size_t c) {
      const auto [begin, rows] = chunk_rows(c);
      for (size_t i = begin; i < begin + rows; ++i) {
        sums[c].row(assignment[i]) += x.row(static_cast<Eigen::Index>(i)).cast<double>();
        ++counts[c][assignment[i]];
      }
    });
    Eigen::MatrixXd total = Eigen::MatrixXd::Zero(k, dim);
    std::vector<int64_t> count(k, 0);
    for (size_t c = 0; c < chunks; ++c) {
      total += sums[c];
      for (int j = 0; j < k; ++j) count[j] += counts[c][j];
    }
    // An empty cluster takes the point farthest from its centre (ties: the
    // lower index), which is then no longer a candidate.
    std::vector<bool> taken(n, false);
    for (int j = 0; j < k; ++j) {
      if (count[j] > 0) {
        centers.row(j) = (total.row(j) / static_cast<double>(count[j])).cast<float>();
        continue;
      }
      size_t farthest = 0;
      float farthest_d2 = -1.0f;
      for (size_t i = 0; i < n; ++i) {
        if (!taken[i] && d2[i] > farthest_d2) {
          farthest = i;
          farthest_d2 = d2[i];
        }
      }
      taken[farthest] = true;
      centers.row(j) = x.row(static_cast<Eigen::Index>(farthest));
    }
  }

  Vocabulary vocabulary;
  vocabulary.num_clusters = k;
  vocabulary.dim = dim;
  vocabulary.centers.assign(centers.data(), centers.data() + centers.size());
  return vocabulary;
}

void WriteVocabulary(const Vocabulary& vocabulary, const std::string& path) {
  ThrowUnless(vocabulary.num_clusters > 0 && vocabulary.dim > 0 &&
                  vocabulary.centers.size() == static_cast<size_t>(vocabulary.num_clusters) * vocabulary.dim,
              {path},
              "vocabulary centres are not num_clusters x dim");
  std::string bytes(kVocabularyMagic, sizeof(kVocabularyMagic));
  auto append_u32 = [&](uint32_t v) {
    for (int b = 0; b < 4; ++b) bytes.push_back(static_cast<char>((v >> (8 * b)) & 0xff));
  };
  append_u32(static_cast<uint32_t>(vocabulary.num_clusters));
  append_u32(static_cast<uint32_t>(vocabulary.dim));
  static_assert(std::endian::native == std::endian::little, "the vocabulary format is little-endian");
  bytes.append(reinterpret_cast<const char*>(vocabulary.centers.data()), vocabulary.centers.size() * sizeof(float));
  WriteFileAtomic(path, bytes);
}

Vocabulary ReadVocabulary(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  ThrowUnless(static_cast<bool>(in), {path}, "cannot open the vocabulary file");
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ThrowUnless(bytes.size() >= 16 && std::memcmp(bytes.data(), kVocabularyMagic, 8) == 0,
              {path},
              "not a meshloc VLAD vocabulary (magic MLVLAD01 missing)");
  auto read_u32 = [&](size_t offset) {
    uint32_t v = 0;
    for (int b = 0; b < 4; ++b) v |= static_cast<uint32_t>(static_cast<uint8_t>(bytes[offset + b])) << (8 * b);
    return v;
  };
  Vocabulary vocabulary;
  const uint32_t k = read_u32(8), dim = read_u32(12);
  ThrowUnless(k >= 1 && dim >= 1 && k <= (1u << 20) && dim <= 4096, {path}, "implausible header (k, dim)");
  const size_t expected = 16 + size_t(k) * dim * sizeof(float);
  ThrowUnless(bytes.size() == expected,
              {path},
              "file holds " + std::to_string(bytes.size()) + " bytes, expected " + std::to_string(expected) + " for " +
                  std::to_string(k) + " x " + std::to_string(dim) + " centres");
  vocabulary.num_clusters = static_cast<int>(k);
  vocabulary.dim = static_cast<int>(dim);
  vocabulary.centers.resize(size_t(k) * dim);
  std::memcpy(vocabulary.centers.data(), bytes.data() + 16, vocabulary.centers.size() * sizeof(float));
  for (size_t i = 0; i < vocabulary.centers.size(); ++i) {
    ThrowUnless(
        std::isfinite(vocabulary.centers[i]), {path, -1, "centre " + std::to_string(i / dim)}, "non-finite value");
  }
  return vocabulary;
}

std::vector<float> ComputeVlad(const ImageFeatures& features, const Vocabulary& vocabulary) {
  const int k = vocabulary.num_clusters, dim = vocabulary.dim;
  std::vector<float> vlad(static_cast<size_t>(k) * dim, 0.0f);
  const size_t n = features.NumKeypoints();
  if (n == 0 || features.descriptor_dim == 0) return vlad;
  ThrowUnless(
      features.descriptor_dim == dim,
      {"", -1, "descriptors"},
      "dimension " + std::to_string(features.descriptor_dim) + " differs from the vocabulary's " + std::to_string(dim));
  const Eigen::Map<const RowMatrix> centers(vocabulary.centers.data(), k, dim);
  const RowMatrix centers_copy = centers;
  const Eigen::VectorXf center_norms = centers_copy.rowwise().squaredNorm();
  const Eigen::Map<const RowMatrix> x(features.descriptors.data(), static_cast<Eigen::Index>(n), dim);
  std::vector<int32_t> assignment(n);
  for (size_t begin = 0; begin < n; begin += kChunk) {
    const size_t rows = std::min(n, begin + kChunk) - begin;
    AssignNearest(x.middleRows(static_cast<Eigen::Index>(begin), static_cast<Eigen::Index>(rows)),
                  centers_copy,
                  center_norms,
                  assignment.data() + begin,
                  nullptr);
  }
  Eigen::Map<RowMatrix> v(vlad.data(), k, dim);
  for (size_t i = 0; i < n; ++i)
    v.row(assignment[i]) += x.row(static_cast<Eigen::Index>(i)) - centers.row(assignment[i]);
  // Intra-normalization, then the signed square root, then global L2.
  for (int j = 0; j < k; ++j) {
    const float norm = v.row(j).norm();
    if (norm > 0) v.row(j) /= norm;
  }
  for (float& value : vlad) value = std::copysign(std::sqrt(std::abs(value)), value);
  const float norm = v.norm();
  if (norm > 0) v /= norm;
  return vlad;
}

std::vector<mesh::ImagePair> RetrieveTopK(const GlobalDescriptors& queries,
                                          const GlobalDescriptors& database,
                                          int num,
                                          bool exclude_same_name) {
  ThrowUnless(num >= 1, {"", -1, "num"}, "must be >= 1");
  ThrowUnless(queries.dim == database.dim, {"", -1, "global descriptors"}, "query and database dimensions differ");
  const Eigen::Index nq = static_cast<Eigen::Index>(queries.names.size());
  const Eigen::Index ndb = static_cast<Eigen::Index>(database.names.size());
  std::vector<mesh::ImagePair> pairs;
  if (nq == 0 || ndb == 0) return pairs;
  const Eigen::Map<const RowMatrix> q(queries.values.data(), nq, queries.dim);
  const Eigen::Map<const RowMatrix> db(database.values.data(), ndb, database.dim);
  const Eigen::MatrixXf similarity = db * q.transpose();  // column per query
  std::vector<Eigen::Index> order;
  for (Eigen::Index i = 0; i < nq; ++i) {
    order.clear();
    for (Eigen::Index j = 0; j < ndb; ++j) {
      if (!exclude_same_name || database.names[j] != queries.names[i]) order.push_back(j);
    }
    const size_t keep = std::min(order.size(), static_cast<size_t>(num));
    std::partial_sort(order.begin(), order.begin() + keep, order.end(), [&](Eigen::Index a, Eigen::Index b) {
      const float sa = similarity(a, i), sb = similarity(b, i);
      return sa > sb || (sa == sb && a < b);
    });
    for (size_t r = 0; r < keep; ++r) pairs.emplace_back(queries.names[i], database.names[order[r]]);
  }
  return pairs;
}

namespace {

// VLADs of every image of `file`, read under FeatureFile's lock and
// aggregated in parallel.
GlobalDescriptors VladsOfFile(const FeatureFile& file, const Vocabulary& vocabulary) {
  GlobalDescriptors result;
  result.names = file.ImageNames();
  result.dim = vocabulary.num_clusters * vocabulary.dim;
  result.values.assign(result.names.size() * static_cast<size_t>(result.dim), 0.0f);
  tbb::parallel_for(size_t{0}, result.names.size(), [&](size_t i) {
    const ImageFeatures features = file.Read(result.names[i]);
    std::vector<float> vlad;
    try {
      vlad = ComputeVlad(features, vocabulary);
    } catch (const Error& e) {
      throw Error({file.path(), -1, "image '" + result.names[i] + "'"}, e.message());
    }
    std::copy(vlad.begin(), vlad.end(), result.values.begin() + i * result.dim);
  });
  return result;
}

// Up to `max_total` descriptors spread evenly over the images: each image
// gives the same share (more where others have fewer), evenly strided.
std::vector<float> SampleDescriptors(const FeatureFile& file, size_t max_total, int* dim) {
  const std::vector<std::string> names = file.ImageNames();
  ThrowUnless(!names.empty(), {file.path()}, "the database feature file holds no images");
  std::vector<size_t> counts(names.size());
  for (size_t i = 0; i < names.size(); ++i) counts[i] = file.NumKeypoints(names[i]);
  // Water-filling: the largest per-image quota whose total fits.
  std::vector<size_t> sorted = counts;
  std::sort(sorted.begin(), sorted.end());
  size_t quota = sorted.back(), used = 0;
  for (size_t i = 0; i < sorted.size(); ++i) {
    const size_t remaining = sorted.size() - i;
    if (used + sorted[i] * remaining >= max_total) {
      quota = (max_total - used) / remaining;
      break;
    }
    used += sorted[i];
  }
  std::vector<float> sample;
  *dim = 0;
  for (size_t i = 0; i < names.size(); ++i) {
    const size_t take = std::min(counts[i], quota);
    if (take == 0) continue;
    const ImageFeatures f = file.Read(names[i]);
    ThrowUnless(f.descriptor_dim > 0, {file.path(), -1, "image '" + names[i] + "'"}, "no descriptors");
    ThrowUnless(*dim == 0 || f.descriptor_dim == *dim,
                {file.path(), -1, "image '" + names[i] + "'"},
                "descriptor dimension " + std::to_string(f.descriptor_dim) + " differs from " + std::to_string(*dim));
    *dim = f.descriptor_dim;
    for (size_t s = 0; s < take; ++s) {
      const float* d = f.Descriptor(s * counts[i] / take);
      sample.insert(sample.end(), d, d + *dim);
    }
  }
  return sample;
}

}  // namespace

std::vector<mesh::ImagePair> RetrieveFromFeatureFiles(const FeatureFile& queries,
                                                      const FeatureFile& database,
                                                      const RetrievalOptions& options,
                                                      const std::string& vocabulary_path,
                                                      RetrievalReport* report,
                                                      const ProgressCallback& progress) {
  options.Check();
  RetrievalReport local_report;
  RetrievalReport& r = report ? *report : local_report;
  const tbb::global_control threads(tbb::global_control::max_allowed_parallelism, options.vocabulary.num_threads);
  auto now = [] { return std::chrono::steady_clock::now(); };
  const auto t0 = now();
  Vocabulary vocabulary;
  std::error_code ec;
  if (!vocabulary_path.empty() && std::filesystem::exists(vocabulary_path, ec)) {
    vocabulary = ReadVocabulary(vocabulary_path);
    r.vocabulary_trained = false;
  } else {
    int dim = 0;
    const std::vector<float> sample =
        SampleDescriptors(database, static_cast<size_t>(options.vocabulary.max_training_descriptors), &dim);
    ThrowUnless(sample.size() / std::max(dim, 1) >= static_cast<size_t>(options.vocabulary.num_clusters),
                {database.path()},
                "the database holds " + std::to_string(sample.size() / std::max(dim, 1)) +
                    " descriptors, fewer than the " + std::to_string(options.vocabulary.num_clusters) + " clusters");
    vocabulary = TrainVocabulary(sample, dim, options.vocabulary);
    r.vocabulary_trained = true;
    if (!vocabulary_path.empty()) WriteVocabulary(vocabulary, vocabulary_path);
  }
  if (progress) progress(1, 3);
  const auto t1 = now();
  const GlobalDescriptors db = VladsOfFile(database, vocabulary);
  if (progress) progress(2, 3);
  const GlobalDescriptors q = VladsOfFile(queries, vocabulary);
  if (progress) progress(3, 3);
  r.num_queries = q.names.size();
  r.num_database = db.names.size();
  r.seconds_vocabulary = std::chrono::duration<double>(t1 - t0).count();
  r.seconds_vlad = std::chrono::duration<double>(now() - t1).count();
  return RetrieveTopK(q, db, options.num_retrieved, options.exclude_same_name);
}

RetrievalRecall EvaluateRetrieval(const std::vector<mesh::ImagePair>& retrieved,
                                  const std::vector<mesh::ImagePair>& ground_truth,
                                  const std::vector<int>& ks) {
  std::map<std::string, std::set<std::string>> positives;
  for (const auto& [query, db] : ground_truth) positives[query].insert(db);
  std::map<std::string, std::vector<std::string>> ranked;
  for (const auto& [query, db] : retrieved) ranked[query].push_back(db);
  RetrievalRecall result;
  result.ks = ks;
  result.num_queries = positives.size();
  for (const int k : ks) {
    size_t hits = 0;
    for (const auto& [query, relevant] : positives) {
      const auto it = ranked.find(query);
      if (it == ranked.end()) continue;
      const size_t depth = std::min(it->second.size(), static_cast<size_t>(std::max(k, 0)));
      for (size_t r = 0; r < depth; ++r) {
        if (relevant.count(it->second[r])) {
          ++hits;
          break;
        }
      }
    }
    result.recall.push_back(positives.empty() ? 0.0 : static_cast<double>(hits) / positives.size());
  }
  return result;
}

std::string RetrievalRecall::ToTable() const {
  std::string header = "queries", row = std::to_string(num_queries);
  for (size_t i = 0; i < ks.size(); ++i) {
    char cell[32];
    std::snprintf(cell, sizeof(cell), "%.1f%%", 100.0 * recall[i]);
    header += "\trecall@" + std::to_string(ks[i]);
    row += std::string("\t") + cell;
  }
  return header + "\n" + row + "\n";
}

Json RetrievalRecall::ToJson() const {
  return Json{{"num_queries", num_queries}, {"ks", ks}, {"recall", recall}};
}

}  // namespace meshloc::loc
