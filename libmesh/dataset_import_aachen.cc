// ml-data import aachen: Aachen Day-Night v1.1 from the hloc layout.
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "libmesh/atomic_file.h"
#include "libmesh/colmap_model.h"
#include "libmesh/dataset_import.h"
#include "libmesh/dataset_import_internal.h"
#include "libmesh/error.h"
#include "libmesh/hloc_lists.h"

namespace meshloc::mesh {

namespace fs = std::filesystem;
using import_internal::AbsolutePath;
using import_internal::RequireExists;

namespace {

bool HasModel(const fs::path& dir) {
  std::error_code ec;
  return fs::exists(dir / "cameras.bin", ec) || fs::exists(dir / "cameras.txt", ec);
}

// Throws naming the first of `missing` (paths under `images`) and how many.
void ThrowIfMissing(const std::vector<std::string>& missing, const fs::path& images, const std::string& what) {
  if (missing.empty()) return;
  throw Error({(images / missing.front()).string()},
              std::to_string(missing.size()) + " " + what + " missing under " + images.string() + " (first: '" +
                  missing.front() + "')");
}

}  // namespace

DatasetImportReport ImportAachen(const DatasetImportOptions& options) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  const fs::path src = AbsolutePath(options.source);
  RequireExists(src, "the Aachen source folder", true);
  fs::path images = src / "images" / "images_upright";
  std::error_code ec;
  if (!fs::is_directory(images, ec)) images = src / "images_upright";
  RequireExists(images, "images/images_upright (unzip database_and_query_images.zip into images/)", true);
  fs::path model_dir = src / "3D-models" / "aachen_v_1_1";
  if (!HasModel(model_dir)) model_dir = src / "3D-models";
  if (!HasModel(model_dir)) {
    throw Error({(src / "3D-models" / "aachen_v_1_1").string()},
                "no COLMAP model (cameras/images/points3D .bin or .txt): unzip aachen_v1_1.zip into the source folder");
  }
  std::vector<fs::path> query_lists;
  const fs::path queries_dir = src / "queries";
  RequireExists(queries_dir, "the queries folder (from aachen_v1_1.zip)", true);
  for (const auto& entry : fs::directory_iterator(queries_dir)) {
    const std::string name = entry.path().filename().string();
    if (name.ends_with("_time_queries_with_intrinsics.txt")) query_lists.push_back(entry.path());
  }
  std::sort(query_lists.begin(), query_lists.end());
  if (query_lists.empty()) {
    throw Error({queries_dir.string()}, "no *_time_queries_with_intrinsics.txt (day and night query lists)");
  }

  import_internal::StagedLayout layout(options.out, options.force);
  DatasetImportReport report;
  report.dataset = "aachen_v1.1";
  report.source = src.string();
  report.out = AbsolutePath(options.out).string();

  const ColmapModel model = ReadColmapModel(model_dir.string());
  std::set<std::string> names;
  std::vector<std::string> missing;
  for (const auto& [id, image] : model.images) {
    if (!fs::exists(images / image.name, ec)) missing.push_back(image.name);
  }
  ThrowIfMissing(missing, images, "database images of the model are");
  for (const auto& [id, image] : model.images) {
    layout.Symlink(images / image.name, "images/" + image.name);
    names.insert(image.name);
  }
  report.num_db_images = model.images.size();
  fs::create_directories(layout.Path("sparse"));
  WriteColmapModel(model, layout.Path("sparse").string(), options.model_format);

  // Queries keep their list order, day before night; the condition is the
  // list's prefix ("day_time_queries..." -> day).
  std::vector<QueryEntry> queries;
  std::string conditions;
  std::map<std::string, std::string> list_of;
  for (const fs::path& list : query_lists) {
    const std::string file = list.filename().string();
    const std::string condition = file.substr(0, file.find("_time_queries_with_intrinsics.txt"));
    for (QueryEntry& q : ReadQueryList(list.string())) {
      if (const auto [it, inserted] = list_of.emplace(q.name, file); !inserted) {
        throw Error({list.string(), -1, "query '" + q.name + "'"}, "also listed in " + it->second);
      }
      if (!fs::exists(images / q.name, ec)) missing.push_back(q.name);
      conditions += q.name + " " + condition + "\n";
      queries.push_back(std::move(q));
    }
  }
  ThrowIfMissing(missing, images, "query images of the query lists are");
  for (const QueryEntry& q : queries) {
    if (names.insert(q.name).second) layout.Symlink(images / q.name, "images/" + q.name);
  }
  report.num_query_images = queries.size();
  WriteQueryList(queries, layout.Path("queries.txt").string());
  WriteFileAtomic(layout.Path("conditions.txt").string(), conditions);

  import_internal::CopyPairs(options.pairs, names, &layout, &report);
  if (!options.fused.empty()) import_internal::LinkFused(AbsolutePath(options.fused), &layout);
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  import_internal::Finish(&layout, &report);
  return report;
}

}  // namespace meshloc::mesh
