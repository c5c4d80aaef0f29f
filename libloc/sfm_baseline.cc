#include "libloc/sfm_baseline.h"

#include <sqlite3.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>
#include <regex>
#include <set>

#include "libmesh/error.h"
#include "libmesh/subprocess.h"

namespace meshloc::loc {
namespace fs = std::filesystem;
namespace {

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// A thin RAII layer over the sqlite3 C API for the few statements we need.
class Database {
 public:
  explicit Database(const std::string& path) : path_(path) {
    if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE, nullptr) != SQLITE_OK) {
      const std::string message = db_ ? sqlite3_errmsg(db_) : "out of memory";
      sqlite3_close(db_);
      throw Error(ErrorLocation{path, -1, ""}, "cannot open the COLMAP database: " + message);
    }
  }
  ~Database() { sqlite3_close(db_); }
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  void Exec(const std::string& sql) {
    char* message = nullptr;
    if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &message) != SQLITE_OK) {
      const std::string text = message ? message : "";
      sqlite3_free(message);
      throw Error(ErrorLocation{path_, -1, sql.substr(0, 40)}, "sqlite: " + text);
    }
  }

  // Prepares `sql`; Bind* then Step() run it once, and it is reset for reuse.
  class Statement {
   public:
    Statement(Database& db, const std::string& sql) : db_(db) {
      if (sqlite3_prepare_v2(db.db_, sql.c_str(), -1, &stmt_, nullptr) != SQLITE_OK) {
        throw Error(ErrorLocation{db.path_, -1, sql.substr(0, 40)}, std::string("sqlite: ") + sqlite3_errmsg(db.db_));
      }
    }
    ~Statement() { sqlite3_finalize(stmt_); }
    Statement(const Statement&) = delete;
    Statement& operator=(const Statement&) = delete;
    void BindInt(int i, int64_t v) { sqlite3_bind_int64(stmt_, i, v); }
    void BindText(int i, const std::string& v) { sqlite3_bind_text(stmt_, i, v.c_str(), -1, SQLITE_TRANSIENT); }
    void BindBlob(int i, const void* data, size_t bytes) {
      sqlite3_bind_blob64(stmt_, i, data, bytes, SQLITE_TRANSIENT);
    }
    void Step(const std::string& element) {
      if (sqlite3_step(stmt_) != SQLITE_DONE) {
        throw Error(ErrorLocation{db_.path_, -1, element}, std::string("sqlite: ") + sqlite3_errmsg(db_.db_));
      }
      sqlite3_reset(stmt_);
      sqlite3_clear_bindings(stmt_);
    }

   private:
    Database& db_;
    sqlite3_stmt* stmt_ = nullptr;
  };

 private:
  std::string path_;
  sqlite3* db_ = nullptr;
};

// The viewing direction (camera +z) in the world frame.
Eigen::Vector3d ViewingDirection(const Rigid3& cam_from_world) {
  return cam_from_world.rotation.toRotationMatrix().row(2).transpose();
}

uint64_t FolderBytes(const fs::path& dir) {
  uint64_t bytes = 0;
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    if (entry.is_regular_file()) bytes += entry.file_size();
  }
  return bytes;
}

}  // namespace

void SfmBaselineOptions::Check() const {
  auto bad = [](const std::string& field, const std::string& why) {
    throw Error(ErrorLocation{"", -1, "SfmBaselineOptions::" + field}, why);
  };
  if (pairs_per_image < 1) bad("pairs_per_image", "must be at least 1");
  if (!(max_rotation_deg > 0.0 && max_rotation_deg <= 180.0)) bad("max_rotation_deg", "must be in (0, 180]");
  if (colmap_binary.empty()) bad("colmap_binary", "must name the COLMAP executable");
  if (num_threads < 0) bad("num_threads", "must be >= 0 (0 = all cores)");
  match.Check();
}

Json SfmBaselineOptions::ToJson() const {
  return Json{{"pairs_per_image", pairs_per_image},
              {"max_rotation_deg", max_rotation_deg},
              {"match", match.ToJson()},
              {"colmap_binary", colmap_binary},
              {"image_dir", image_dir},
              {"num_threads", num_threads}};
}

Json SfmBaselineReport::ToJson() const {
  return Json{{"num_images", num_images},
              {"num_pairs", num_pairs},
              {"num_raw_matches", num_raw_matches},
              {"num_points3D", num_points3D},
              {"num_observations", num_observations},
              {"mean_track_length", mean_track_length},
              {"model_bytes", model_bytes},
              {"seconds",
               {{"pairs", seconds_pairs},
                {"matching", seconds_matching},
                {"database", seconds_database},
                {"verification", seconds_verification},
                {"triangulation", seconds_triangulation},
                {"total", seconds_total}}}};
}

std::vector<mesh::ImagePair> PairsFromPoses(const mesh::ColmapModel& model,
                                            int pairs_per_image,
                                            double max_rotation_deg) {
  std::vector<const mesh::ColmapImage*> images;
  for (const auto& [id, image] : model.images) images.push_back(&image);
  std::sort(images.begin(), images.end(), [](const auto* a, const auto* b) { return a->name < b->name; });
  const size_t n = images.size();
  std::vector<Eigen::Vector3d> centres(n), directions(n);
  for (size_t i = 0; i < n; ++i) {
    centres[i] = CameraCenter(images[i]->cam_from_world);
    directions[i] = ViewingDirection(images[i]->cam_from_world);
  }
  const double min_cos = std::cos(max_rotation_deg * M_PI / 180.0);
  std::vector<mesh::ImagePair> pairs;
  std::set<std::pair<size_t, size_t>> seen;
  std::vector<std::pair<double, size_t>> candidates;
  for (size_t i = 0; i < n; ++i) {
    candidates.clear();
    for (size_t j = 0; j < n; ++j) {
      if (j == i || directions[i].dot(directions[j]) < min_cos) continue;
      candidates.emplace_back((centres[i] - centres[j]).squaredNorm(), j);
    }
    const size_t k = std::min(candidates.size(), static_cast<size_t>(pairs_per_image));
    std::partial_sort(candidates.begin(), candidates.begin() + static_cast<std::ptrdiff_t>(k), candidates.end());
    for (size_t c = 0; c < k; ++c) {
      const size_t j = candidates[c].second;
      if (seen.insert({std::min(i, j), std::max(i, j)}).second) pairs.emplace_back(images[i]->name, images[j]->name);
    }
  }
  return pairs;
}

SfmBaselineReport BuildSfmBaseline(const mesh::ColmapModel& model,
                                   const FeatureFile& features,
                                   const std::string& output_dir,
                                   const SfmBaselineOptions& options,
                                   const ProgressCallback& progress) {
  options.Check();
  model.Validate("the database model");
  const auto start = std::chrono::steady_clock::now();
  SfmBaselineReport report;
  report.num_images = model.images.size();
  for (const auto& [id, image] : model.images) {
    if (!features.Contains(image.name)) {
      throw Error(ErrorLocation{features.path(), -1, "image " + image.name},
                  "no features for this database image of the model");
    }
  }

  // 1. Pairs.
  auto phase = std::chrono::steady_clock::now();
  const std::vector<mesh::ImagePair> pairs = PairsFromPoses(model, options.pairs_per_image, options.max_rotation_deg);
  report.num_pairs = pairs.size();
  report.seconds_pairs = SecondsSince(phase);

  // A fresh folder beside the destination; removed unless renamed at the end.
  const fs::path out(output_dir);
  const fs::path tmp = out.parent_path() / (out.filename().string() + ".tmp-" + std::to_string(getpid()));
  fs::remove_all(tmp);
  fs::create_directories(tmp);
  struct Cleanup {
    fs::path dir;
    bool keep = false;
    ~Cleanup() {
      std::error_code ec;
      if (!keep) fs::remove_all(dir, ec);
    }
  } cleanup{tmp};

  // 2. Matching, in parallel over pairs; the matches are written as COLMAP's
  // raw match list ("name0 name1", then "i j" lines, then a blank line).
  phase = std::chrono::steady_clock::now();
  std::vector<PairMatches> matches(pairs.size());
  {
    tbb::task_arena arena(options.num_threads > 0 ? options.num_threads : tbb::task_arena::automatic);
    std::atomic<uint64_t> done{0};
    arena.execute([&] {
      tbb::parallel_for(size_t{0}, pairs.size(), [&](size_t p) {
        const ImageFeatures a = features.Read(pairs[p].first);
        const ImageFeatures b = features.Read(pairs[p].second);
        matches[p] = MatchFeatures(a, b, options.match);
        const uint64_t d = ++done;
        if (progress) progress(d, pairs.size());
      });
    });
  }
  const fs::path match_list = tmp / "matches.txt";
  {
    std::ofstream list(match_list);
    for (size_t p = 0; p < pairs.size(); ++p) {
      list << pairs[p].first << ' ' << pairs[p].second << '\n';
      for (size_t i = 0; i < matches[p].matches0.size(); ++i) {
        if (matches[p].matches0[i] < 0) continue;
        list << i << ' ' << matches[p].matches0[i] << '\n';
        ++report.num_raw_matches;
      }
      list << '\n';
    }
    if (!list.good()) throw Error(ErrorLocation{match_list.string(), -1, ""}, "cannot write the match list");
  }
  matches.clear();
  mesh::WritePairs(pairs, (tmp / "pairs.txt").string());
  report.seconds_matching = SecondsSince(phase);

  // 3. The database: COLMAP creates the schema, we fill cameras, images and
  // keypoints under the model's ids.
  phase = std::chrono::steady_clock::now();
  const fs::path database_path = tmp / "database.db";
  RunProcessOrThrow({options.colmap_binary, "database_creator", "--database_path", database_path.string()},
                    "colmap database_creator");
  {
    Database db(database_path.string());
    db.Exec("BEGIN TRANSACTION");
    {
      Database::Statement insert(db,
                                 "INSERT INTO cameras (camera_id, model, width, height, params, prior_focal_length) "
                                 "VALUES (?, ?, ?, ?, ?, 1)");
      for (const auto& [id, camera] : model.cameras) {
        insert.BindInt(1, id);
        insert.BindInt(2, static_cast<int64_t>(camera.model));
        insert.BindInt(3, static_cast<int64_t>(camera.width));
        insert.BindInt(4, static_cast<int64_t>(camera.height));
        insert.BindBlob(5, camera.params.data(), camera.params.size() * sizeof(double));
        insert.Step("camera " + std::to_string(id));
      }
    }
    {
      Database::Statement insert_image(db, "INSERT INTO images (image_id, name, camera_id) VALUES (?, ?, ?)");
      Database::Statement insert_keypoints(db,
                                           "INSERT INTO keypoints (image_id, rows, cols, data) VALUES (?, ?, 2, ?)");
      std::vector<float> xy;
      for (const auto& [id, image] : model.images) {
        insert_image.BindInt(1, id);
        insert_image.BindText(2, image.name);
        insert_image.BindInt(3, image.camera_id);
        insert_image.Step("image " + image.name);
        const ImageFeatures f = features.Read(image.name, /*with_descriptors=*/false);
        xy.resize(2 * f.keypoints.size());
        for (size_t k = 0; k < f.keypoints.size(); ++k) {
          xy[2 * k] = f.keypoints[k].x();
          xy[2 * k + 1] = f.keypoints[k].y();
        }
        insert_keypoints.BindInt(1, id);
        insert_keypoints.BindInt(2, static_cast<int64_t>(f.keypoints.size()));
        insert_keypoints.BindBlob(3, xy.data(), xy.size() * sizeof(float));
        insert_keypoints.Step("keypoints of " + image.name);
      }
    }
    db.Exec("COMMIT");
  }
  report.seconds_database = SecondsSince(phase);

  // Geometric verification of the raw matches by COLMAP itself (two-view
  // geometries), as hloc does before triangulating.
  phase = std::chrono::steady_clock::now();
  const std::string threads = std::to_string(options.num_threads > 0 ? options.num_threads : -1);
  RunProcessOrThrow({options.colmap_binary,
                     "matches_importer",
                     "--database_path",
                     database_path.string(),
                     "--match_list_path",
                     match_list.string(),
                     "--match_type",
                     "raw",
                     "--SiftMatching.use_gpu",
                     "0",
                     "--SiftMatching.num_threads",
                     threads},
                    "colmap matches_importer");
  report.seconds_verification = SecondsSince(phase);

  // 4. Triangulation with the poses fixed: the input model is the database
  // model without points (COLMAP then takes each image's points2D from the
  // database keypoints).
  phase = std::chrono::steady_clock::now();
  mesh::ColmapModel input = model;
  input.points3D.clear();
  for (auto& [id, image] : input.images) {
    image.points2D.clear();
    image.point3D_ids.clear();
  }
  const fs::path input_dir = tmp / "input";
  const fs::path model_dir = tmp / "model";
  fs::create_directories(input_dir);
  fs::create_directories(model_dir);
  mesh::WriteColmapModel(input, input_dir.string(), mesh::ColmapModelFormat::kText);
  fs::path image_dir = options.image_dir;
  if (image_dir.empty()) {
    image_dir = tmp / "no_images";
    fs::create_directories(image_dir);
  }
  const std::vector<std::string> triangulate = {options.colmap_binary,
                                                "point_triangulator",
                                                "--database_path",
                                                database_path.string(),
                                                "--image_path",
                                                image_dir.string(),
                                                "--input_path",
                                                input_dir.string(),
                                                "--output_path",
                                                model_dir.string(),
                                                "--Mapper.ba_refine_focal_length",
                                                "0",
                                                "--Mapper.ba_refine_principal_point",
                                                "0",
                                                "--Mapper.ba_refine_extra_params",
                                                "0",
                                                "--Mapper.num_threads",
                                                threads};
  const ProcessResult triangulated_run = RunProcess(triangulate);
  if (triangulated_run.exit_code != 0) {
    // COLMAP aborts in its bundle adjustment when it triangulated nothing
    // (an empty problem); say that instead of its stack trace.
    if (triangulated_run.output.find("Triangulated") != std::string::npos &&
        !std::regex_search(triangulated_run.output, std::regex("Triangulated [1-9]"))) {
      throw Error(ErrorLocation{"", -1, "colmap point_triangulator"},
                  "COLMAP triangulated no point from the " + std::to_string(report.num_raw_matches) +
                      " raw matches of " + std::to_string(report.num_pairs) +
                      " pairs: the database images overlap too little (more pairs_per_image or keypoints may help)");
    }
    ThrowProcessFailure(triangulate, triangulated_run, "colmap point_triangulator");
  }
  report.seconds_triangulation = SecondsSince(phase);
  fs::remove_all(input_dir);
  if (options.image_dir.empty()) fs::remove_all(image_dir);

  const mesh::ColmapModel triangulated = mesh::ReadColmapModel(model_dir.string());
  report.num_points3D = triangulated.points3D.size();
  for (const auto& [id, point] : triangulated.points3D) report.num_observations += point.track.size();
  report.mean_track_length =
      report.num_points3D ? static_cast<double>(report.num_observations) / static_cast<double>(report.num_points3D) : 0;
  report.model_bytes = FolderBytes(model_dir);
  fs::remove(match_list);

  // Into place: an existing output is replaced only now that the new one is complete.
  std::error_code ec;
  const fs::path old = out.parent_path() / (out.filename().string() + ".old-" + std::to_string(getpid()));
  if (fs::exists(out)) fs::rename(out, old);
  fs::rename(tmp, out);
  cleanup.keep = true;
  fs::remove_all(old, ec);
  report.seconds_total = SecondsSince(start);
  return report;
}

}  // namespace meshloc::loc
