#include "libloc/matching.h"

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <set>

#include "libmesh/error.h"

namespace meshloc::loc {
namespace {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Rows of image0 per GEMM block: the block of distances (kBlockRows x N1
// floats, 32 MiB at N1 = 8192) stays in memory instead of N0 x N1.
constexpr Eigen::Index kBlockRows = 1024;

// The two smallest squared distances and the index of the smallest; an equal
// later value becomes `second` (so an exact tie fails the ratio test) and
// never displaces the lower index.
struct Best2 {
  float first = std::numeric_limits<float>::infinity();
  float second = std::numeric_limits<float>::infinity();
  int32_t index = -1;
  void Offer(float d, int32_t i) {
    if (d < first) {
      second = first;
      first = d;
      index = i;
    } else if (d < second) {
      second = d;
    }
  }
};

// hloc's find_nn test on squared distances: d1 <= r^2 d2 and d1 <= t^2.
bool Passes(const Best2& best, float ratio2, float max_distance2) {
  if (best.index < 0) return false;
  if (ratio2 < 1.0f && !(best.first <= ratio2 * best.second)) return false;
  return max_distance2 <= 0.0f || best.first <= max_distance2;
}

void CheckDescriptors(const ImageFeatures& f, const char* which) {
  const ErrorLocation where{"", -1, std::string("image ") + which};
  ThrowUnless(f.NumKeypoints() == 0 || f.descriptor_dim > 0, where, "the features have no descriptors");
  ThrowUnless(f.descriptors.size() == f.NumKeypoints() * static_cast<size_t>(std::max(f.descriptor_dim, 0)),
              where,
              "descriptor array size does not match keypoints x dimension");
}

}  // namespace

void MatchOptions::Check() const {
  auto where = [](const char* field) { return ErrorLocation{"", -1, std::string("MatchOptions.") + field}; };
  ThrowUnless(std::isfinite(ratio_test) && ratio_test > 0 && ratio_test <= 1, where("ratio_test"), "must be in (0, 1]");
  ThrowUnless(std::isfinite(max_distance) && max_distance >= 0, where("max_distance"), "must be >= 0 (0 = off)");
}

Json MatchOptions::ToJson() const {
  return Json{{"ratio_test", ratio_test}, {"max_distance", max_distance}, {"mutual_check", mutual_check}};
}

Json MatchPairsReport::ToJson() const {
  return Json{{"num_pairs", num_pairs}, {"num_matches", num_matches}, {"seconds", seconds}};
}

PairMatches MatchFeatures(const ImageFeatures& a, const ImageFeatures& b, const MatchOptions& options) {
  options.Check();
  CheckDescriptors(a, "0");
  CheckDescriptors(b, "1");
  const Eigen::Index na = static_cast<Eigen::Index>(a.NumKeypoints());
  const Eigen::Index nb = static_cast<Eigen::Index>(b.NumKeypoints());
  PairMatches result;
  result.matches0.assign(na, -1);
  result.scores0.assign(na, 0.0f);
  if (na == 0 || nb == 0) return result;
  ThrowUnless(a.descriptor_dim == b.descriptor_dim,
              {"", -1, "descriptors"},
              "dimensions differ: " + std::to_string(a.descriptor_dim) + " and " + std::to_string(b.descriptor_dim));
  const Eigen::Index d = a.descriptor_dim;
  const Eigen::Map<const RowMatrix> da(a.descriptors.data(), na, d);
  const Eigen::Map<const RowMatrix> db(b.descriptors.data(), nb, d);
  const Eigen::VectorXf norms_a = da.rowwise().squaredNorm();
  const Eigen::VectorXf norms_b = db.rowwise().squaredNorm();

  std::vector<Best2> best_a(na), best_b(nb);
  // Column-major block: column i holds the dot products of a's row i with
  // every b, so the scan for a's nearest runs down contiguous memory and
  // b's nearest are updated in a sequential sweep.
  Eigen::MatrixXf dots;
  for (Eigen::Index start = 0; start < na; start += kBlockRows) {
    const Eigen::Index rows = std::min(kBlockRows, na - start);
    dots.noalias() = db * da.middleRows(start, rows).transpose();
    for (Eigen::Index c = 0; c < rows; ++c) {
      const Eigen::Index i = start + c;
      const float* column = dots.col(c).data();
      const float norm_a = norms_a[i];
      Best2& bi = best_a[i];
      for (Eigen::Index j = 0; j < nb; ++j) {
        // Clamped: rounding can make the squared distance of near-equal
        // descriptors slightly negative.
        const float dist2 = std::max(norm_a + norms_b[j] - 2.0f * column[j], 0.0f);
        bi.Offer(dist2, static_cast<int32_t>(j));
        best_b[j].Offer(dist2, static_cast<int32_t>(i));
      }
    }
  }

  const float ratio2 = static_cast<float>(options.ratio_test * options.ratio_test);
  const float max_distance2 = static_cast<float>(options.max_distance * options.max_distance);
  for (Eigen::Index i = 0; i < na; ++i) {
    const Best2& bi = best_a[i];
    if (!Passes(bi, ratio2, max_distance2)) continue;
    if (options.mutual_check) {
      const Best2& bj = best_b[bi.index];
      if (!Passes(bj, ratio2, max_distance2) || bj.index != i) continue;
    }
    result.matches0[i] = bi.index;
    result.scores0[i] = 1.0f - bi.first / 4.0f;
  }
  return result;
}

MatchPairsReport MatchPairsToFile(const std::vector<mesh::ImagePair>& pairs,
                                  const std::string& pairs_path,
                                  const FeatureFile& features0,
                                  const FeatureFile& features1,
                                  const MatchOptions& options,
                                  int num_threads,
                                  const std::string& output_path,
                                  const ProgressCallback& progress) {
  options.Check();
  ThrowUnless(num_threads >= 1, {"", -1, "num_threads"}, "must be >= 1");
  const auto start_time = std::chrono::steady_clock::now();

  // Unique pairs in file order, a pair and its reverse counted once; every
  // image checked before any work.
  std::vector<mesh::ImagePair> unique;
  std::set<mesh::ImagePair> seen;
  for (size_t k = 0; k < pairs.size(); ++k) {
    const auto& [name0, name1] = pairs[k];
    for (const auto& [file, name] : {std::pair{&features0, &name0}, std::pair{&features1, &name1}}) {
      if (file->Contains(*name)) continue;
      std::string element = "pair " + std::to_string(k + 1);
      for (const char* part : {" ('", name0.c_str(), "', '", name1.c_str(), "')"}) element += part;
      throw Error({pairs_path, -1, element}, "no features for '" + *name + "' in " + file->path());
    }
    if (seen.count({name1, name0}) || !seen.insert({name0, name1}).second) continue;
    unique.push_back(pairs[k]);
  }

  MatchPairsReport report;
  report.num_pairs = unique.size();
  MatchFileWriter writer(output_path);
  // Pairs go in batches: the batch's images are read once (HDF5 reads are
  // serialized anyway), matched in parallel, and written in order, so memory
  // holds one batch of features however long the list is.
  const size_t batch_size = 64 * static_cast<size_t>(num_threads);
  const tbb::global_control threads(tbb::global_control::max_allowed_parallelism, num_threads);
  for (size_t begin = 0; begin < unique.size(); begin += batch_size) {
    const size_t end = std::min(unique.size(), begin + batch_size);
    std::map<std::string, ImageFeatures> cache0, cache1;
    for (size_t k = begin; k < end; ++k) {
      if (!cache0.count(unique[k].first)) cache0.emplace(unique[k].first, features0.Read(unique[k].first));
      if (!cache1.count(unique[k].second)) cache1.emplace(unique[k].second, features1.Read(unique[k].second));
    }
    std::vector<PairMatches> batch(end - begin);
    tbb::parallel_for(begin, end, [&](size_t k) {
      try {
        batch[k - begin] = MatchFeatures(cache0.at(unique[k].first), cache1.at(unique[k].second), options);
      } catch (const Error& e) {
        throw Error({pairs_path, -1, "pair ('" + unique[k].first + "', '" + unique[k].second + "')"},
                    e.where().element + ": " + e.message());
      }
    });
    for (size_t k = begin; k < end; ++k) {
      report.num_matches += batch[k - begin].NumMatches();
      writer.Add(unique[k].first, unique[k].second, batch[k - begin]);
    }
    if (progress) progress(end, unique.size());
  }
  writer.Commit();
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_time).count();
  return report;
}

}  // namespace meshloc::loc
