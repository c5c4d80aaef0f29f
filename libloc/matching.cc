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

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define MESHLOC_MATCH_AVX2 1
#endif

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

// The portable kernel: Eigen's GEMM per block of image0's rows, then the
// scan of each block.
void NearestTwoPortable(const Eigen::Map<const RowMatrix>& da,
                        const Eigen::Map<const RowMatrix>& db,
                        const Eigen::VectorXf& norms_a,
                        const Eigen::VectorXf& norms_b,
                        Best2* best_a,
                        Best2* best_b) {
  const Eigen::Index na = da.rows(), nb = db.rows();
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
}

#ifdef MESHLOC_MATCH_AVX2
// The AVX2 + FMA kernel, chosen at run time (the build targets baseline
// x86-64, whose Eigen GEMM uses SSE2 at a quarter of an AVX2 + FMA core's
// peak). A GEMM micro-kernel (Goto & van de Geijn's register tile: 6 rows of
// image0 x 16 columns of image1 in 12 accumulators, image1 packed in panels
// of 16 transposed descriptors) with the nearest-neighbour scan fused into
// it, so the distances never leave the registers.
//
// Ties and order match Best2::Offer exactly: each image1 column sees image0's
// rows in increasing order; each image0 row keeps its two smallest distances
// per lane (lane l sees columns l, l + 8, ... in increasing order) and the
// lanes are merged at the end (smallest value, then lowest index). The
// distances themselves are |a|^2 + |b|^2 - 2 a.b with one fused rounding and
// a different summation order than Eigen's, so near-ties can resolve
// differently from the portable kernel; integer-valued descriptors give
// identical results.
constexpr int kPanel = 16;
constexpr int kTileRows = 6;
// Rows of image0 per cache block (a multiple of kTileRows; 240 x 128 floats
// = 120 KiB stays in L2 while every panel of image1 passes over it).
constexpr Eigen::Index kAvxBlockRows = 240;

// Two smallest distances and the index of the smallest, per lane.
struct alignas(32) LaneBest {
  float first[8];
  float second[8];
  int32_t index[8];
};

void ResetLanes(LaneBest* lanes, size_t n) {
  for (size_t k = 0; k < n; ++k) {
    std::fill_n(lanes[k].first, 8, std::numeric_limits<float>::infinity());
    std::fill_n(lanes[k].second, 8, std::numeric_limits<float>::infinity());
    std::fill_n(lanes[k].index, 8, -1);
  }
}

// Best2::Offer on 8 lanes: second = min(second, max(first, d)), first =
// min(first, d), index replaced where d < first (strictly).
__attribute__((target("avx2,fma"), always_inline)) inline void OfferLanes(
    __m256 d, __m256i candidate, __m256* first, __m256* second, __m256i* index) {
  const __m256 less = _mm256_cmp_ps(d, *first, _CMP_LT_OQ);
  *second = _mm256_min_ps(*second, _mm256_max_ps(*first, d));
  *first = _mm256_min_ps(*first, d);
  *index = _mm256_blendv_epi8(*index, candidate, _mm256_castps_si256(less));
}

// One tile: rows i0 .. i0 + R - 1 of image0 (row-major, `dim` floats each,
// squared norms `norms_a`) against the packed panel of image1 columns
// j0 .. j0 + 15 (`panel`: dim x 16, squared norms `norms_b`, +inf for
// padding). Updates the rows' lanes and the panel's two column lane sets.
template <int R>
__attribute__((target("avx2,fma"))) void Tile(const float* a,
                                              int dim,
                                              const float* norms_a,
                                              int32_t i0,
                                              const float* panel,
                                              const float* norms_b,
                                              int32_t j0,
                                              LaneBest* rows,
                                              LaneBest* columns) {
  __m256 acc[R][2];
#pragma GCC unroll 6
  for (int r = 0; r < R; ++r) acc[r][0] = acc[r][1] = _mm256_setzero_ps();
  for (int k = 0; k < dim; ++k) {
    const __m256 b0 = _mm256_loadu_ps(panel + k * kPanel);
    const __m256 b1 = _mm256_loadu_ps(panel + k * kPanel + 8);
#pragma GCC unroll 6
    for (int r = 0; r < R; ++r) {
      const __m256 ar = _mm256_broadcast_ss(a + static_cast<ptrdiff_t>(r) * dim + k);
      acc[r][0] = _mm256_fmadd_ps(ar, b0, acc[r][0]);
      acc[r][1] = _mm256_fmadd_ps(ar, b1, acc[r][1]);
    }
  }
  const __m256 nb[2] = {_mm256_loadu_ps(norms_b), _mm256_loadu_ps(norms_b + 8)};
  const __m256i j_lo = _mm256_add_epi32(_mm256_set1_epi32(j0), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
  const __m256i js[2] = {j_lo, _mm256_add_epi32(j_lo, _mm256_set1_epi32(8))};
  const __m256 minus_two = _mm256_set1_ps(-2.0f), zero = _mm256_setzero_ps();
  __m256 cf[2], cs[2];
  __m256i ci[2];
  for (int h = 0; h < 2; ++h) {
    cf[h] = _mm256_load_ps(columns[h].first);
    cs[h] = _mm256_load_ps(columns[h].second);
    ci[h] = _mm256_load_si256(reinterpret_cast<const __m256i*>(columns[h].index));
  }
#pragma GCC unroll 6
  for (int r = 0; r < R; ++r) {
    const __m256 na = _mm256_set1_ps(norms_a[r]);
    __m256 rf = _mm256_load_ps(rows[r].first), rs = _mm256_load_ps(rows[r].second);
    __m256i ri = _mm256_load_si256(reinterpret_cast<const __m256i*>(rows[r].index));
    const __m256i i_vec = _mm256_set1_epi32(i0 + r);
    for (int h = 0; h < 2; ++h) {
      // Clamped at 0 as the portable kernel: rounding can make the squared
      // distance of near-equal descriptors slightly negative.
      const __m256 d = _mm256_max_ps(_mm256_fmadd_ps(minus_two, acc[r][h], _mm256_add_ps(na, nb[h])), zero);
      OfferLanes(d, js[h], &rf, &rs, &ri);
      OfferLanes(d, i_vec, &cf[h], &cs[h], &ci[h]);
    }
    _mm256_store_ps(rows[r].first, rf);
    _mm256_store_ps(rows[r].second, rs);
    _mm256_store_si256(reinterpret_cast<__m256i*>(rows[r].index), ri);
  }
  for (int h = 0; h < 2; ++h) {
    _mm256_store_ps(columns[h].first, cf[h]);
    _mm256_store_ps(columns[h].second, cs[h]);
    _mm256_store_si256(reinterpret_cast<__m256i*>(columns[h].index), ci[h]);
  }
}

// The lanes of one row or column merged into Best2: the smallest value
// (lowest index among equal ones), and as second the smallest of the other
// lanes' firsts and the chosen lane's second (the multiset's second
// smallest, as Best2::Offer keeps it).
Best2 MergeLanes(const LaneBest& lanes, int lane_begin, int lane_end) {
  Best2 best;
  int chosen = -1;
  for (int l = lane_begin; l < lane_end; ++l) {
    if (lanes.index[l] < 0) continue;
    if (chosen < 0 || lanes.first[l] < best.first || (lanes.first[l] == best.first && lanes.index[l] < best.index)) {
      chosen = l;
      best.first = lanes.first[l];
      best.index = lanes.index[l];
    }
  }
  if (chosen < 0) return best;
  best.second = lanes.second[chosen];
  for (int l = lane_begin; l < lane_end; ++l) {
    if (l != chosen && lanes.index[l] >= 0) best.second = std::min(best.second, lanes.first[l]);
  }
  return best;
}

__attribute__((target("avx2,fma"))) void NearestTwoAvx2(const float* a,
                                                        Eigen::Index na,
                                                        const float* b,
                                                        Eigen::Index nb,
                                                        int dim,
                                                        const float* norms_a,
                                                        const float* norms_b,
                                                        Best2* best_a,
                                                        Best2* best_b) {
  const Eigen::Index num_panels = (nb + kPanel - 1) / kPanel;
  std::vector<float> packed(static_cast<size_t>(num_panels) * dim * kPanel, 0.0f);
  std::vector<float> packed_norms(static_cast<size_t>(num_panels) * kPanel, std::numeric_limits<float>::infinity());
  for (Eigen::Index j = 0; j < nb; ++j) {
    float* panel = packed.data() + static_cast<size_t>(j / kPanel) * dim * kPanel + j % kPanel;
    for (int k = 0; k < dim; ++k) panel[static_cast<size_t>(k) * kPanel] = b[j * dim + k];
    packed_norms[j] = norms_b[j];
  }
  std::vector<LaneBest> columns(2 * num_panels), rows(kAvxBlockRows);
  ResetLanes(columns.data(), columns.size());
  for (Eigen::Index start = 0; start < na; start += kAvxBlockRows) {
    const Eigen::Index block = std::min(kAvxBlockRows, na - start);
    ResetLanes(rows.data(), rows.size());
    for (Eigen::Index p = 0; p < num_panels; ++p) {
      const float* panel = packed.data() + static_cast<size_t>(p) * dim * kPanel;
      const float* panel_norms = packed_norms.data() + p * kPanel;
      const int32_t j0 = static_cast<int32_t>(p * kPanel);
      for (Eigen::Index g = 0; g < block; g += kTileRows) {
        const Eigen::Index i0 = start + g;
        const float* rows_a = a + i0 * dim;
        LaneBest* lanes = rows.data() + g;
        LaneBest* column_lanes = columns.data() + 2 * p;
        const int32_t i = static_cast<int32_t>(i0);
        switch (std::min<Eigen::Index>(kTileRows, block - g)) {
          case 6:
            Tile<6>(rows_a, dim, norms_a + i0, i, panel, panel_norms, j0, lanes, column_lanes);
            break;
          case 5:
            Tile<5>(rows_a, dim, norms_a + i0, i, panel, panel_norms, j0, lanes, column_lanes);
            break;
          case 4:
            Tile<4>(rows_a, dim, norms_a + i0, i, panel, panel_norms, j0, lanes, column_lanes);
            break;
          case 3:
            Tile<3>(rows_a, dim, norms_a + i0, i, panel, panel_norms, j0, lanes, column_lanes);
            break;
          case 2:
            Tile<2>(rows_a, dim, norms_a + i0, i, panel, panel_norms, j0, lanes, column_lanes);
            break;
          default:
            Tile<1>(rows_a, dim, norms_a + i0, i, panel, panel_norms, j0, lanes, column_lanes);
            break;
        }
      }
    }
    for (Eigen::Index g = 0; g < block; ++g) best_a[start + g] = MergeLanes(rows[g], 0, 8);
  }
  for (Eigen::Index j = 0; j < nb; ++j) {
    const int lane = static_cast<int>(j % 8);
    best_b[j] = MergeLanes(columns[j / 8], lane, lane + 1);
  }
}

bool CpuHasAvx2Fma() {
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
}
#endif  // MESHLOC_MATCH_AVX2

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
  return Json{{"ratio_test", ratio_test},
              {"max_distance", max_distance},
              {"mutual_check", mutual_check},
              {"kernel", kernel == MatchKernel::kAuto ? "auto" : "portable"}};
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
#ifdef MESHLOC_MATCH_AVX2
  if (options.kernel == MatchKernel::kAuto && CpuHasAvx2Fma()) {
    NearestTwoAvx2(da.data(),
                   na,
                   db.data(),
                   nb,
                   static_cast<int>(d),
                   norms_a.data(),
                   norms_b.data(),
                   best_a.data(),
                   best_b.data());
  } else {
    NearestTwoPortable(da, db, norms_a, norms_b, best_a.data(), best_b.data());
  }
#else
  NearestTwoPortable(da, db, norms_a, norms_b, best_a.data(), best_b.data());
#endif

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
