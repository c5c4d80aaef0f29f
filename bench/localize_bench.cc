// localize_bench: end-to-end throughput of localizing a query against a
// dataset in the canonical layout, with the time of every phase, one query at
// a time on one thread:
//
//   image I/O      decode the query photo
//   features       SIFT / RootSIFT of the query (ExtractSift)
//   retrieval      its VLAD and the top-k database images (ComputeVlad,
//                  RetrieveTopK against the database VLADs built at setup)
//   db features    read the top-k database images' features from the h5 file
//   matching       MatchFeatures, query against each of the top-k
//   lift / strategy / RANSAC / PA   Localizer::LocalizeQuery's own timings
//                  (depth maps read from the EXR files through the lifter's
//                  cache as ml-localize does, or with --mesh ray casts)
//
// Every phase is reported as wall time and as the thread's CPU time; on a
// loaded machine the CPU time is the meaningful number. As the anchor of the
// matching phase, `--opencv_anchor` also matches each query's top-k pairs with
// cv::BFMatcher (knnMatch k = 2 both ways, ratio, mutual: the same job) in
// the same run, timed the same way; its matches are not used.
//
//   localize_bench --dataset data/synth --db_features photo.h5 (--depth_dir renders/p9/depth_800 | --mesh p9.ply)
//                  --vocabulary v.bin [--top_k 20] [--num_queries 0] [--opencv_anchor]
#include <time.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <string>
#include <unordered_map>
#include <vector>

#include "libloc/feature_io.h"
#include "libloc/localizer.h"
#include "libloc/matching.h"
#include "libloc/retrieval.h"
#include "libloc/sift.h"
#include "libmesh/colmap_model.h"
#include "libmesh/error.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/image_io.h"
#include "libmesh/mesh_io.h"
#include "librender/scene.h"

namespace {

using namespace meshloc;       // NOLINT(google-build-using-namespace): a bench main
using namespace meshloc::loc;  // NOLINT(google-build-using-namespace)

double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Wall and CPU seconds of a phase, summed over the queries.
struct PhaseTime {
  double wall_s = 0;
  double cpu_s = 0;
};

class Stopwatch {
 public:
  Stopwatch() : wall_(std::chrono::steady_clock::now()), cpu_(ThreadCpuSeconds()) {}
  void AddTo(PhaseTime* phase) const {
    phase->wall_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_).count();
    phase->cpu_s += ThreadCpuSeconds() - cpu_;
  }

 private:
  std::chrono::steady_clock::time_point wall_;
  double cpu_;
};

// The query's features and its matches, held in memory for the localizer.
class MemorySource : public LocalizationSource {
 public:
  ImageFeatures query;
  std::unordered_map<std::string, ImageFeatures> db;
  std::unordered_map<std::string, PairMatches> matches;

  ImageFeatures QueryFeatures(const std::string& /*query*/) const override { return query; }
  ImageFeatures DbFeatures(const std::string& db_image) const override { return db.at(db_image); }
  PairMatches Matches(const std::string& /*query*/,
                      const std::string& db_image,
                      size_t /*num_query_keypoints*/,
                      size_t /*num_db_keypoints*/) const override {
    return matches.at(db_image);
  }
};

// The same job as MatchFeatures with ratio 0.8 and the mutual check, by OpenCV.
size_t OpenCvMutualRatio(const ImageFeatures& a, const ImageFeatures& b, float ratio) {
  const cv::Mat ma(
      static_cast<int>(a.NumKeypoints()), a.descriptor_dim, CV_32F, const_cast<float*>(a.descriptors.data()));
  const cv::Mat mb(
      static_cast<int>(b.NumKeypoints()), b.descriptor_dim, CV_32F, const_cast<float*>(b.descriptors.data()));
  const cv::BFMatcher matcher(cv::NORM_L2, /*crossCheck=*/false);
  std::vector<std::vector<cv::DMatch>> ab, ba;
  matcher.knnMatch(ma, mb, ab, 2);
  matcher.knnMatch(mb, ma, ba, 2);
  auto passes = [&](const std::vector<cv::DMatch>& m) {
    return m.size() == 1 || (m.size() == 2 && m[0].distance <= ratio * m[1].distance);
  };
  size_t n = 0;
  for (int i = 0; i < ma.rows; ++i) {
    if (ab[i].empty() || !passes(ab[i])) continue;
    const int j = ab[i][0].trainIdx;
    n += passes(ba[j]) && ba[j][0].trainIdx == i;
  }
  return n;
}

struct BenchOptions {
  std::string dataset, db_features, depth_dir, mesh_path, vocabulary;
  int top_k = 20;
  int num_queries = 0;
  bool opencv_anchor = false;
  std::string strategy = "I";
  bool position_averaging = true;
  SiftOptions sift;
};

int Run(const BenchOptions& options) {
  const auto setup_start = std::chrono::steady_clock::now();
  std::vector<mesh::QueryEntry> queries = mesh::ReadQueryList(options.dataset + "/queries.txt");
  if (options.num_queries > 0 && static_cast<size_t>(options.num_queries) < queries.size()) {
    // Evenly strided, so that day and night queries are both sampled.
    std::vector<mesh::QueryEntry> sampled;
    for (int k = 0; k < options.num_queries; ++k) sampled.push_back(queries[k * queries.size() / options.num_queries]);
    queries = sampled;
  }
  std::map<std::string, Rigid3> ground_truth;
  for (const auto& pose : mesh::ReadPoses(options.dataset + "/queries_gt.txt"))
    ground_truth[pose.name] = pose.cam_from_world;
  const mesh::ColmapModel model = mesh::ReadColmapModel(options.dataset + "/sparse");
  const FeatureFile db_file(options.db_features);

  const Vocabulary vocabulary = ReadVocabulary(options.vocabulary);
  GlobalDescriptors database;
  database.names = db_file.ImageNames();
  database.dim = vocabulary.num_clusters * vocabulary.dim;
  for (const auto& name : database.names) {
    const std::vector<float> vlad = ComputeVlad(db_file.Read(name), vocabulary);
    database.values.insert(database.values.end(), vlad.begin(), vlad.end());
  }
  const double setup_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - setup_start).count();

  LocalizerOptions lo;
  lo.top_k = options.top_k;
  lo.pose.max_error_px = 12;
  lo.matching.strategy = MatchStrategyFromString(options.strategy);
  lo.position_averaging = options.position_averaging;
  // Lifting (a) from the depth maps, or (b) by ray casts into --mesh.
  std::unique_ptr<KeypointLifter> lifter;
  mesh::Mesh mesh;
  std::unique_ptr<render::Scene> scene;
  if (options.mesh_path.empty()) {
    lifter = std::make_unique<DepthMapLifter>(options.depth_dir);
  } else {
    mesh = mesh::ReadMesh(options.mesh_path);
    render::PadPositionsForSharing(&mesh);
    scene = std::make_unique<render::Scene>(mesh, render::SceneOptions{}, options.mesh_path);
    lifter = std::make_unique<RaycastLifter>(*scene);
  }
  const MatchOptions match_options;  // ratio 0.8, mutual, as the pipeline

  enum Phase {
    kImage,
    kFeatures,
    kRetrieval,
    kDbFeatures,
    kMatching,
    kLift,
    kStrategy,
    kRansac,
    kPa,
    kOther,
    kTotal,
    kOpenCv,
    kNumPhases
  };
  const char* names[kNumPhases] = {"image I/O (decode)",
                                   "query features (SIFT)",
                                   "retrieval (VLAD + top-k)",
                                   "db features (h5 read)",
                                   "matching (MatchFeatures)",
                                   "lifting",
                                   "strategy",
                                   "RANSAC + refinement",
                                   "position averaging",
                                   "rest of LocalizeQuery",
                                   "total",
                                   "anchor: cv::BFMatcher x2"};
  PhaseTime phases[kNumPhases];
  size_t num_localized = 0, num_correct = 0, num_pairs = 0, num_matches = 0, num_anchor_matches = 0;
  for (size_t q = 0; q < queries.size(); ++q) {
    const mesh::QueryEntry& query = queries[q];
    const Stopwatch total;
    MemorySource source;
    mesh::ImageU8 image;
    {
      const Stopwatch sw;
      image = mesh::ReadImageU8(options.dataset + "/images/" + query.name);
      sw.AddTo(&phases[kImage]);
    }
    {
      const Stopwatch sw;
      source.query = ExtractSift(image, options.sift);
      sw.AddTo(&phases[kFeatures]);
    }
    std::vector<std::string> db_images;
    {
      const Stopwatch sw;
      GlobalDescriptors global;
      global.names = {query.name};
      global.dim = database.dim;
      global.values = ComputeVlad(source.query, vocabulary);
      for (const auto& pair : RetrieveTopK(global, database, options.top_k)) db_images.push_back(pair.second);
      sw.AddTo(&phases[kRetrieval]);
    }
    {
      const Stopwatch sw;
      for (const auto& name : db_images) source.db.emplace(name, db_file.Read(name));
      sw.AddTo(&phases[kDbFeatures]);
    }
    {
      const Stopwatch sw;
      for (const auto& name : db_images) {
        PairMatches m = MatchFeatures(source.query, source.db.at(name), match_options);
        num_matches += m.NumMatches();
        source.matches.emplace(name, std::move(m));
      }
      sw.AddTo(&phases[kMatching]);
    }
    num_pairs += db_images.size();
    const Stopwatch localize;
    const Localizer localizer(model, source, lifter.get(), lo);
    const QueryLog log = localizer.LocalizeQuery(query, db_images, QuerySeed(0, q));
    PhaseTime localize_time;
    localize.AddTo(&localize_time);
    total.AddTo(&phases[kTotal]);
    // LocalizeQuery's phases are wall times; its CPU time is split in the
    // same proportions (one thread, so the two differ only by the load).
    const double cpu_scale = localize_time.wall_s > 0 ? localize_time.cpu_s / localize_time.wall_s : 1.0;
    const double parts[] = {log.timings.lift_s, log.timings.strategy_s, log.timings.pose_s, log.timings.averaging_s};
    double accounted = 0;
    for (int p = 0; p < 4; ++p) {
      phases[kLift + p].wall_s += parts[p];
      phases[kLift + p].cpu_s += parts[p] * cpu_scale;
      accounted += parts[p];
    }
    phases[kOther].wall_s += localize_time.wall_s - accounted;
    phases[kOther].cpu_s += (localize_time.wall_s - accounted) * cpu_scale;

    if (log.success) {
      ++num_localized;
      const auto gt = ground_truth.find(query.name);
      if (gt != ground_truth.end()) {
        const double dc = (CameraCenter(log.cam_from_world) - CameraCenter(gt->second)).norm();
        const double dr = log.cam_from_world.rotation.angularDistance(gt->second.rotation) * 180.0 / M_PI;
        num_correct += dc <= 0.25 && dr <= 2.0;
      }
    }
    if (options.opencv_anchor) {
      const Stopwatch sw;
      for (const auto& name : db_images)
        num_anchor_matches += OpenCvMutualRatio(source.query, source.db.at(name), 0.8f);
      sw.AddTo(&phases[kOpenCv]);
    }
    std::fprintf(stderr, "\rquery %zu / %zu", q + 1, queries.size());
  }
  std::fprintf(stderr, "\n");

  const double n = static_cast<double>(queries.size());
  std::printf(
      "dataset %s: %zu queries, top-%d, SIFT max %d keypoints at max side %d%s, strategy %s%s, lifting %s, 1 thread\n",
      options.dataset.c_str(),
      queries.size(),
      options.top_k,
      options.sift.max_keypoints,
      options.sift.max_side,
      options.sift.root_sift ? " (RootSIFT)" : "",
      options.strategy.c_str(),
      options.position_averaging ? "+PA" : "",
      options.mesh_path.empty() ? ("depth maps " + options.depth_dir).c_str()
                                : ("ray casts into " + options.mesh_path).c_str());
  std::printf("setup (reading the vocabulary, %zu database VLADs, not in the per-query times): %.1f s\n",
              database.names.size(),
              setup_s);
  std::printf("localized %zu / %zu, within (0.25 m, 2 deg) %zu; %zu pairs, %.0f matches per pair\n",
              num_localized,
              queries.size(),
              num_correct,
              num_pairs,
              static_cast<double>(num_matches) / std::max<size_t>(1, num_pairs));
  std::printf("\n| phase | wall ms / query | CPU ms / query | share of CPU |\n|---|---|---|---|\n");
  for (int p = 0; p < kNumPhases; ++p) {
    if (p == kOpenCv && !options.opencv_anchor) continue;
    std::printf("| %s | %.1f | %.1f | %.1f %% |\n",
                names[p],
                1e3 * phases[p].wall_s / n,
                1e3 * phases[p].cpu_s / n,
                100.0 * phases[p].cpu_s / phases[kTotal].cpu_s);
  }
  std::printf("\nqueries / s: %.3f (wall), %.3f (CPU)\n", n / phases[kTotal].wall_s, n / phases[kTotal].cpu_s);
  std::printf("matching per pair: %.1f ms CPU", 1e3 * phases[kMatching].cpu_s / std::max<size_t>(1, num_pairs));
  if (options.opencv_anchor) {
    std::printf("; cv::BFMatcher %.1f ms CPU (%.2fx), %.0f matches per pair",
                1e3 * phases[kOpenCv].cpu_s / std::max<size_t>(1, num_pairs),
                phases[kOpenCv].cpu_s / phases[kMatching].cpu_s,
                static_cast<double>(num_anchor_matches) / std::max<size_t>(1, num_pairs));
  }
  std::printf("\n");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("End-to-end localization throughput with the time of every phase, one thread");
  BenchOptions options;
  options.sift.max_keypoints = 4096;
  options.sift.max_side = 800;
  options.sift.root_sift = true;
  app.add_option("--dataset", options.dataset, "dataset in the canonical layout")->required();
  app.add_option("--db_features", options.db_features, "features.h5 of the database photos")->required();
  auto* depth = app.add_option("--depth_dir", options.depth_dir, "depth maps of the database images (lifting a)");
  app.add_option("--mesh", options.mesh_path, "mesh to ray cast into instead (lifting b)")->excludes(depth);
  app.add_option("--vocabulary", options.vocabulary, "VLAD vocabulary, as ml-retrieve --vocabulary writes it")
      ->required();
  app.add_option("--top_k", options.top_k, "database images per query")->capture_default_str();
  app.add_option("--num_queries", options.num_queries, "queries, evenly strided (0 = all)")->capture_default_str();
  app.add_option("--strategy", options.strategy, "I, M or T")->capture_default_str();
  app.add_option("--max_keypoints", options.sift.max_keypoints, "SIFT keypoints")->capture_default_str();
  app.add_option("--max_side", options.sift.max_side, "SIFT max side, pixels")->capture_default_str();
  app.add_flag("--opencv_anchor", options.opencv_anchor, "also time cv::BFMatcher on the same pairs");
  bool no_pa = false;
  app.add_flag("--no_position_averaging", no_pa, "without PA");
  CLI11_PARSE(app, argc, argv);
  options.position_averaging = !no_pa;
  if (options.depth_dir.empty() == options.mesh_path.empty()) {
    std::fprintf(stderr, "localize_bench: give exactly one of --depth_dir and --mesh\n");
    return 1;
  }
  cv::setNumThreads(1);
  try {
    return Run(options);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "localize_bench: %s\n", e.what());
    return 1;
  }
}
