#include "libsynth/synth_dataset.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <sstream>

#include "libmesh/cli.h"
#include "libmesh/colmap_model.h"
#include "libmesh/error.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/mesh_io.h"
#include "librender/ray_queries.h"
#include "librender/render.h"
#include "librender/scene.h"
#include "librender/texture.h"
#include "libsynth/synth_random.h"

namespace meshloc::synth {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Runs `check`, prefixing the element of its error with `prefix`.
template <typename F>
void CheckPrefixed(const std::string& prefix, F&& check) {
  try {
    check();
  } catch (const Error& e) {
    throw Error({"", -1, prefix + e.where().element}, e.message());
  }
}

// The staging folder of the file comment, removed unless committed.
class StagingFolder {
 public:
  explicit StagingFolder(const fs::path& destination) : destination_(destination) {
    fs::path name = destination_.filename();
    if (name.empty()) name = destination_.parent_path().filename();  // "out/" -> "out"
    destination_ = destination_.parent_path() / name;
    parent_ = destination_.parent_path().empty() ? fs::path(".") : destination_.parent_path();
    const std::string suffix = "-" + std::to_string(::getpid());
    path_ = parent_ / ("." + name.string() + ".tmp" + suffix);
    old_ = parent_ / ("." + name.string() + ".old" + suffix);
    CheckReplaceable(destination_);
    std::error_code ec;
    fs::create_directories(parent_, ec);
    fs::remove_all(path_, ec);
    ThrowUnless(fs::create_directories(path_, ec) && !ec,
                {destination_.string()},
                "cannot create the output folder's staging folder " + path_.string() + ": " +
                    (ec ? ec.message() : "unknown error"));
  }
  ~StagingFolder() {
    std::error_code ec;
    if (!committed_) fs::remove_all(path_, ec);
  }
  StagingFolder(const StagingFolder&) = delete;
  StagingFolder& operator=(const StagingFolder&) = delete;

  const fs::path& path() const { return path_; }

  void Commit() {
    CheckReplaceable(destination_);
    std::error_code ec;
    const bool replace = fs::exists(destination_, ec);
    if (replace) {
      fs::rename(destination_, old_, ec);
      ThrowUnless(!ec, {destination_.string()}, "cannot move the previous dataset aside: " + ec.message());
    }
    fs::rename(path_, destination_, ec);
    if (ec) {
      std::error_code ignored;
      if (replace) fs::rename(old_, destination_, ignored);
      throw Error({destination_.string()}, "cannot rename the staging folder into place: " + ec.message());
    }
    committed_ = true;
    if (replace) fs::remove_all(old_, ec);
  }

  // An existing destination must be an empty folder or a previous dataset.
  static void CheckReplaceable(const fs::path& destination) {
    std::error_code ec;
    if (!fs::exists(destination, ec)) return;
    ThrowUnless(fs::is_directory(destination, ec), {destination.string()}, "exists and is not a folder");
    const bool empty = fs::is_empty(destination, ec);
    ThrowUnless(empty || fs::exists(destination / "dataset.json", ec),
                {destination.string()},
                "exists, is not empty and holds no dataset.json: not replacing it");
  }

 private:
  fs::path destination_, parent_, path_, old_;
  bool committed_ = false;
};

// Runs body(i) for i in [0, n) on `arena`, one index per task.
template <typename F>
void ParallelFor(tbb::task_arena& arena, size_t n, F&& body) {
  arena.execute([&] {
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, n, 1),
        [&](const tbb::blocked_range<size_t>& r) {
          for (size_t i = r.begin(); i != r.end(); ++i) body(i);
        },
        tbb::simple_partitioner());
  });
}

// Thread-safe progress forwarding for one phase.
class PhaseCounter {
 public:
  PhaseCounter(const PhaseProgressFn& fn, std::string phase, uint64_t total)
      : fn_(fn), phase_(std::move(phase)), total_(total) {
    Report(0);
  }
  void Step() { Report(++done_); }

 private:
  void Report(uint64_t done) {
    if (!fn_) return;
    std::lock_guard<std::mutex> lock(mutex_);
    fn_(phase_, done, total_);
  }
  const PhaseProgressFn& fn_;
  std::string phase_;
  uint64_t total_;
  std::atomic<uint64_t> done_{0};
  std::mutex mutex_;
};

// What one photo leaves behind for the later phases.
struct ViewProducts {
  ViewDepth depth;
  std::vector<Eigen::Vector3f> overlap_points;
  CloudSamples samples;
  double exposure = 1.0;
};

}  // namespace

void SynthDatasetOptions::Check() const {
  CheckPrefixed("scene.", [&] { scene.Check(); });
  CheckPrefixed("cameras.", [&] { cameras.Check(); });
  CheckPrefixed("photo.", [&] { photo.Check(); });
  CheckPrefixed("cloud.", [&] { cloud.Check(); });
  CheckPrefixed("visibility.", [&] { visibility.Check(); });
  ThrowUnless(num_threads >= 0, {"", -1, "num_threads"}, "must be >= 0 (0 = all cores)");
  ThrowUnless(std::isfinite(sun_azimuth_deg), {"", -1, "sun_azimuth_deg"}, "must be finite");
  ThrowUnless(std::isfinite(sun_elevation_deg) && sun_elevation_deg > 0.0 && sun_elevation_deg <= 90.0,
              {"", -1, "sun_elevation_deg"},
              "must be in (0, 90]");
  ThrowUnless(std::isfinite(query_sun_jitter_deg) && query_sun_jitter_deg >= 0.0 && query_sun_jitter_deg <= 180.0,
              {"", -1, "query_sun_jitter_deg"},
              "must be in [0, 180]");
  ThrowUnless(jpeg_quality >= 1 && jpeg_quality <= 100, {"", -1, "jpeg_quality"}, "must be in [1, 100]");
  for (int k : pairs_top_k) ThrowUnless(k >= 1 && k <= 100000, {"", -1, "pairs_top_k"}, "each K must be >= 1");
  ThrowUnless(db_covis_top_k >= 0, {"", -1, "db_covis_top_k"}, "must be >= 0 (0 = no db_covis.txt)");
  ThrowUnless(overlap_stride_px >= 1 && overlap_stride_px <= 256, {"", -1, "overlap_stride_px"}, "must be in [1, 256]");
  ThrowUnless(query_probe_grid >= 2 && query_probe_grid <= 256, {"", -1, "query_probe_grid"}, "must be in [2, 256]");
}

Json SynthDatasetOptions::ToJson() const {
  // Thread counts do not change the output, so they are not recorded.
  Json scene_json = scene.ToJson();
  scene_json.erase("num_threads");
  return Json{{"random_seed", random_seed},
              {"scene", scene_json},
              {"cameras", cameras.ToJson()},
              {"photo", photo.ToJson()},
              {"cloud", cloud.ToJson()},
              {"visibility",
               Json{{"block_px", visibility.block_px},
                    {"rel_tolerance", visibility.rel_tolerance},
                    {"abs_tolerance_m", visibility.abs_tolerance_m}}},
              {"sun_azimuth_deg", sun_azimuth_deg},
              {"sun_elevation_deg", sun_elevation_deg},
              {"query_sun_jitter_deg", query_sun_jitter_deg},
              {"jpeg_quality", jpeg_quality},
              {"pairs_top_k", pairs_top_k},
              {"db_covis_top_k", db_covis_top_k},
              {"overlap_stride_px", overlap_stride_px},
              {"query_probe_grid", query_probe_grid}};
}

SynthDatasetOptions SynthDatasetOptions::Preset(const std::string& name) {
  SynthDatasetOptions o;
  if (name == "default") {
    o.scene = CitySceneOptions::Preset("default");
    o.cloud.pixel_stride = 3;
    return o;
  }
  if (name == "tiny") {
    o.scene = CitySceneOptions::Preset("tiny");
    o.cameras.num_db = 12;
    o.cameras.num_queries = 6;
    o.cameras.night_fraction = 0.5;
    o.cameras.db_width = 320;
    o.cameras.db_height = 240;
    o.cameras.query_size_scale = 0.35;
    o.cameras.db_min_spacing_m = 1.0;
    o.cloud.pixel_stride = 2;
    o.cloud.num_blobs = 2;
    o.cloud.blob_points = 200;
    o.visibility.block_px = 2;
    o.overlap_stride_px = 6;
    o.query_probe_grid = 8;
    o.pairs_top_k = {5, 10};
    o.db_covis_top_k = 5;
    return o;
  }
  throw Error({"", -1, "preset"}, "unknown preset '" + name + "' (expected tiny or default)");
}

std::string SynthDatasetReport::Summary() const {
  std::ostringstream out;
  out << num_db << " database photos, " << num_queries_day << " day + " << num_queries_night << " night queries, "
      << cloud_points << " cloud points, " << scene_faces << " scene faces in " << total_seconds << " s (";
  for (size_t i = 0; i < phase_seconds.size(); ++i) {
    out << (i ? ", " : "") << phase_seconds[i].first << " " << phase_seconds[i].second << " s";
  }
  out << ")";
  return out.str();
}

SynthDatasetReport GenerateSynthDataset(const SynthWorld& world,
                                        const SynthDatasetOptions& options_in,
                                        const std::string& out_dir,
                                        const PhaseProgressFn& progress) {
  const auto start = Clock::now();
  SynthDatasetOptions options = options_in;
  options.scene.random_seed = options.random_seed;
  options.cameras.random_seed = options.random_seed;
  options.cloud.random_seed = options.random_seed;
  options.cloud.num_threads = options.num_threads;
  options.Check();
  ThrowUnless(world.mesh != nullptr && world.textures != nullptr, {"", -1, "world"}, "no mesh or textures given");
  ThrowUnless(!out_dir.empty(), {"", -1, "out"}, "no output folder given");

  SynthDatasetReport report;
  if (world.build_seconds > 0.0) report.phase_seconds.emplace_back("scene", world.build_seconds);
  auto phase_start = Clock::now();
  auto end_phase = [&](const std::string& name) {
    report.phase_seconds.emplace_back(name, SecondsSince(phase_start));
    phase_start = Clock::now();
  };

  StagingFolder staging(out_dir);
  const fs::path root = staging.path();
  for (const char* dir : {"images/db", "images/query/day", "images/query/night", "sparse", "dense", "pairs"}) {
    fs::create_directories(root / dir);
  }

  // Scene and renderer.
  render::SceneOptions scene_options;
  scene_options.num_threads = options.num_threads;
  const render::Scene scene(*world.mesh, scene_options, "synthetic scene");
  std::vector<render::MipTexture> textures;
  textures.reserve(world.textures->size());
  for (size_t i = 0; i < world.textures->size(); ++i) {
    textures.push_back(render::MipTexture::FromImage((*world.textures)[i], "texture " + std::to_string(i)));
  }
  const render::Renderer renderer(scene, std::move(textures));
  const PhotoRenderer photos(renderer, world.lamp_positions, options.photo, options.random_seed);
  tbb::task_arena arena(options.num_threads > 0 ? options.num_threads : tbb::task_arena::automatic);
  end_phase("bvh");

  // Database views and photos.
  const std::vector<PlacedView> db = PlaceDatabaseViews(scene, world.area, options.cameras);
  end_phase("db_placement");
  const Eigen::Vector3f db_sun = SunDirection(options.sun_azimuth_deg, options.sun_elevation_deg);
  std::vector<ViewProducts> db_products(db.size());
  {
    PhaseCounter counter(progress, "database photos", db.size());
    ParallelFor(arena, db.size(), [&](size_t i) {
      PhotoRequest request{db[i].camera, db[i].cam_from_world, LightingCondition::kDay, db_sun, i};
      Photo photo = photos.Render(request);
      mesh::WriteImage(photo.image, (root / "images" / db[i].name).string(), options.jpeg_quality);
      ViewProducts& p = db_products[i];
      p.samples = SampleCloudCandidates(photo.depth, photo.normal_cam, photo.image, options.cloud);
      p.overlap_points =
          SampleSurfacePoints(db[i].camera, db[i].cam_from_world, photo.depth, options.overlap_stride_px);
      p.depth = ViewDepth(db[i].camera, db[i].cam_from_world, photo.depth, options.visibility);
      p.exposure = photo.exposure;
      counter.Step();
    });
  }
  end_phase("db_photos");

  std::vector<ViewDepth> db_depth;
  std::vector<std::vector<Eigen::Vector3f>> db_points;
  std::vector<CloudSamples> samples;
  for (ViewProducts& p : db_products) {
    db_depth.push_back(std::move(p.depth));
    db_points.push_back(std::move(p.overlap_points));
    samples.push_back(std::move(p.samples));
  }
  db_products.clear();
  std::vector<std::string> db_names;
  for (const PlacedView& v : db) db_names.push_back(v.name);
  const auto db_overlap = OverlapMatrix(db_points, db_depth, options.num_threads);
  std::vector<std::vector<uint32_t>> covisible(db.size());
  for (size_t i = 0; i < db.size(); ++i) {
    for (size_t j = 0; j < db.size(); ++j) {
      if (i != j && (db_overlap[i][j] > 0.0f || db_overlap[j][i] > 0.0f))
        covisible[i].push_back(static_cast<uint32_t>(j));
    }
  }
  end_phase("db_overlap");

  // Query views: each must overlap the database (a sparse grid of lifted
  // pixels, scored against the database depth).
  const int grid = options.query_probe_grid;
  const QueryOverlapFn query_overlap = [&](const Camera& camera, const Rigid3& pose) {
    std::vector<Eigen::Vector2d> pixels;
    for (int j = 0; j < grid; ++j) {
      for (int i = 0; i < grid; ++i) {
        pixels.emplace_back((i + 0.5) * static_cast<double>(camera.width) / grid,
                            (j + 0.5) * static_cast<double>(camera.height) / grid);
      }
    }
    render::LiftOptions lift_options;
    lift_options.num_threads = 1;
    std::vector<Eigen::Vector3f> points;
    for (const auto& lifted : render::LiftPixels(scene, camera, pose, pixels, lift_options)) {
      if (lifted.hit) points.push_back(lifted.point_in_world.cast<float>());
    }
    if (points.empty()) return 0.0;
    float best = 0.0f;
    for (const ViewDepth& view : db_depth) best = std::max(best, OverlapFraction(points, view));
    // Relative to the whole grid: sky does not count as overlap.
    return static_cast<double>(best) * static_cast<double>(points.size()) / static_cast<double>(pixels.size());
  };
  const std::vector<PlacedView> queries = PlaceQueryViews(scene, world.area, db, options.cameras, query_overlap);
  end_phase("query_placement");

  std::vector<std::vector<Eigen::Vector3f>> query_points(queries.size());
  {
    PhaseCounter counter(progress, "query photos", queries.size());
    ParallelFor(arena, queries.size(), [&](size_t q) {
      CounterRng sun_rng(options.random_seed, RandomPurpose::kSun, q);
      const double azimuth =
          options.sun_azimuth_deg + sun_rng.Uniform(-options.query_sun_jitter_deg, options.query_sun_jitter_deg);
      const double elevation = std::clamp(options.sun_elevation_deg + sun_rng.Uniform(-10.0, 5.0), 5.0, 90.0);
      PhotoRequest request{queries[q].camera,
                           queries[q].cam_from_world,
                           queries[q].condition,
                           SunDirection(azimuth, elevation),
                           (uint64_t{1} << 32) + q};
      Photo photo = photos.Render(request);
      mesh::WriteImage(photo.image, (root / "images" / queries[q].name).string(), options.jpeg_quality);
      query_points[q] =
          SampleSurfacePoints(queries[q].camera, queries[q].cam_from_world, photo.depth, options.overlap_stride_px);
      counter.Step();
    });
  }
  end_phase("query_photos");

  // Ground-truth pairs.
  std::vector<std::string> query_names;
  for (const PlacedView& v : queries) query_names.push_back(v.name);
  const auto query_overlap_matrix = OverlapMatrix(query_points, db_depth, options.num_threads);
  for (int k : options.pairs_top_k) {
    mesh::WritePairs(RankPairs(query_overlap_matrix, query_names, db_names, k, 1e-6f, false),
                     (root / "pairs" / ("gt_top" + std::to_string(k) + ".txt")).string());
  }
  if (options.db_covis_top_k > 0) {
    mesh::WritePairs(RankPairs(db_overlap, db_names, db_names, options.db_covis_top_k, 1e-6f, true),
                     (root / "pairs" / "db_covis.txt").string());
  }
  end_phase("pairs");

  // Point cloud.
  SynthPointCloud cloud;
  {
    PhaseCounter counter(progress, "point cloud", 1);
    cloud = SynthesizePointCloud(db_depth, samples, covisible, options.cloud);
    counter.Step();
  }
  samples.clear();
  mesh::WritePointCloud(cloud.cloud, (root / "dense" / "fused.ply").string());
  mesh::WriteVisibility(cloud.cloud, (root / "dense" / "fused.ply.vis").string());
  end_phase("point_cloud");

  // COLMAP model of the database, query lists, ground-truth mesh.
  mesh::ColmapModel model;
  for (size_t i = 0; i < db.size(); ++i) {
    const uint32_t id = static_cast<uint32_t>(i + 1);
    Camera camera = db[i].camera;
    camera.camera_id = id;
    model.cameras.emplace(id, camera);
    mesh::ColmapImage image;
    image.image_id = id;
    image.camera_id = id;
    image.name = db[i].name;
    image.cam_from_world = db[i].cam_from_world;
    model.images.emplace(id, std::move(image));
  }
  mesh::WriteColmapModel(model, (root / "sparse").string(), mesh::ColmapModelFormat::kText);
  std::vector<mesh::QueryEntry> query_list;
  std::vector<mesh::PoseEntry> query_gt;
  for (const PlacedView& q : queries) {
    query_list.push_back({q.name, q.camera});
    query_gt.push_back({q.name, q.cam_from_world});
  }
  mesh::WriteQueryList(query_list, (root / "queries.txt").string());
  mesh::WritePoses(query_gt, (root / "queries_gt.txt").string());
  if (world.write_ground_truth) {
    fs::create_directories(root / "gt");
    world.write_ground_truth((root / "gt").string());
  }
  end_phase("write");

  report.num_db = static_cast<int>(db.size());
  for (const PlacedView& q : queries) {
    (q.condition == LightingCondition::kNight ? report.num_queries_night : report.num_queries_day)++;
  }
  report.cloud_points = cloud.cloud.NumPoints();
  report.scene_faces = world.mesh->NumFaces();
  report.total_seconds = SecondsSince(start) + world.build_seconds;

  Json timings = Json::object();
  for (const auto& [name, seconds] : report.phase_seconds) timings[name] = seconds;
  for (const auto& [name, seconds] : world.stage_seconds) timings[name] = seconds;
  timings["total"] = report.total_seconds;
  Json pairs_files = Json::array();
  for (int k : options.pairs_top_k) pairs_files.push_back("pairs/gt_top" + std::to_string(k) + ".txt");
  if (options.db_covis_top_k > 0) pairs_files.push_back("pairs/db_covis.txt");
  report.dataset_json =
      Json{{"format", "meshloc synthetic dataset"},
           {"generator", "ml-synth " + MeshlocVersion()},
           {"random_seed", options.random_seed},
           {"units", "metres"},
           {"scale", 1.0},
           {"up_axis", "+z"},
           {"conditions", Json::array({"day", "night"})},
           {"counts",
            Json{{"db_images", report.num_db},
                 {"query_images", queries.size()},
                 {"query_day", report.num_queries_day},
                 {"query_night", report.num_queries_night},
                 {"cloud_points", report.cloud_points},
                 {"cloud_candidates", cloud.candidates},
                 {"cloud_outliers", std::count(cloud.kind.begin(), cloud.kind.end(), CloudPointKind::kOutlier)},
                 {"cloud_blob_points", std::count(cloud.kind.begin(), cloud.kind.end(), CloudPointKind::kBlob)},
                 {"cloud_visibility_entries", cloud.cloud.visible_images.size()},
                 {"scene_faces", report.scene_faces},
                 {"scene_vertices", world.mesh->NumVertices()}}},
           {"files",
            Json{{"db_images", "images/db/"},
                 {"query_images", "images/query/{day,night}/"},
                 {"sparse", "sparse/"},
                 {"dense", "dense/fused.ply"},
                 {"queries", "queries.txt"},
                 {"queries_gt", "queries_gt.txt"},
                 {"pairs", pairs_files},
                 {"ground_truth_mesh", world.write_ground_truth ? Json("gt/scene.ply") : Json()}}},
           {"scene", world.stats},
           {"options", options.ToJson()},
           {"timings", timings}};
  WriteJsonFile(report.dataset_json, (root / "dataset.json").string());
  staging.Commit();
  return report;
}

SynthDatasetReport WriteSynthDataset(const SynthDatasetOptions& options,
                                     const std::string& out_dir,
                                     const PhaseProgressFn& progress) {
  options.Check();
  // Fail on an output folder that cannot be replaced before building the scene.
  StagingFolder::CheckReplaceable(out_dir);
  const auto start = Clock::now();
  CitySceneOptions scene_options = options.scene;
  scene_options.random_seed = options.random_seed;
  scene_options.num_threads = options.num_threads;
  if (progress) progress("scene", 0, 1);
  CityScene city = BuildCityScene(scene_options);
  // The thread count does not change the scene; recorded (in gt/scene.ply's
  // header and the stats) it would make files differ between thread counts.
  if (city.options_json.is_object()) city.options_json.erase("num_threads");
  if (progress) progress("scene", 1, 1);
  render::PadPositionsForSharing(&city.mesh);
  const double scene_seconds = SecondsSince(start);

  SynthWorld world;
  world.mesh = &city.mesh;
  world.textures = &city.texture_images;
  world.lamp_positions = city.lamp_positions;
  world.area.open_area = city.open_area;
  world.area.is_walkable = [&city](float x, float y, float clearance_m) { return city.IsWalkable(x, y, clearance_m); };
  world.write_ground_truth = [&city](const std::string& dir) { WriteCityScene(city, dir); };
  // The scene's wall times go to the timings, not the deterministic stats.
  world.stats = city.StatsJson();
  for (const char* key : {"geometry_seconds", "texture_seconds", "color_seconds"}) {
    if (world.stats.contains(key)) {
      world.stage_seconds.emplace_back(std::string("scene_") + key, world.stats[key].get<double>());
      world.stats.erase(key);
    }
  }
  world.build_seconds = scene_seconds;
  return GenerateSynthDataset(world, options, out_dir, progress);
}

}  // namespace meshloc::synth
