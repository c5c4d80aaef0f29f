// ml-data import colmap: a COLMAP (dense) workspace.
#include <chrono>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "libmesh/colmap_model.h"
#include "libmesh/dataset_import.h"
#include "libmesh/dataset_import_internal.h"
#include "libmesh/error.h"
#include "libmesh/hloc_lists.h"

namespace meshloc::mesh {

namespace fs = std::filesystem;
using import_internal::AbsolutePath;
using import_internal::RequireExists;

DatasetImportReport ImportColmapWorkspace(const DatasetImportOptions& options) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  const fs::path src = AbsolutePath(options.source);
  RequireExists(src, "the COLMAP workspace", true);
  const fs::path images = src / "images";
  RequireExists(images, "the workspace's images folder", true);
  // image_undistorter writes the model straight into sparse/ (beside
  // stereo/); the mapper writes sparse/0, sparse/1, ... of which the first
  // is the largest reconstruction.
  std::error_code ec;
  auto has_model = [&](const fs::path& dir) {
    return fs::exists(dir / "cameras.bin", ec) || fs::exists(dir / "cameras.txt", ec);
  };
  fs::path model_dir = src / "sparse";
  if (!has_model(model_dir)) model_dir = src / "sparse" / "0";
  if (!has_model(model_dir)) {
    throw Error({(src / "sparse").string()}, "no COLMAP model in sparse/ or sparse/0/ (cameras, images, points3D)");
  }

  import_internal::StagedLayout layout(options.out, options.force);
  DatasetImportReport report;
  report.dataset = "colmap_workspace";
  report.source = src.string();
  report.out = AbsolutePath(options.out).string();

  const ColmapModel model = ReadColmapModel(model_dir.string());
  report.undistorted = true;
  for (const auto& [id, camera] : model.cameras) report.undistorted = report.undistorted && !camera.HasDistortion();
  std::set<std::string> names;
  for (const auto& [id, image] : model.images) {
    layout.Symlink(images / image.name, "images/" + image.name);
    names.insert(image.name);
  }
  report.num_db_images = model.images.size();
  fs::create_directories(layout.Path("sparse"));
  WriteColmapModel(model, layout.Path("sparse").string(), options.model_format);

  if (!options.queries.empty()) {
    const std::vector<QueryEntry> queries = ReadQueryList(options.queries);
    for (const QueryEntry& q : queries) {
      if (names.insert(q.name).second) layout.Symlink(images / q.name, "images/" + q.name);
    }
    report.num_query_images = queries.size();
    WriteQueryList(queries, layout.Path("queries.txt").string());
  }
  import_internal::CopyPairs(options.pairs, names, &layout, &report);
  fs::path fused = options.fused.empty() ? src / "fused.ply" : AbsolutePath(options.fused);
  if (options.fused.empty() && !fs::exists(fused, ec)) fused = src / "dense" / "fused.ply";
  if (!options.fused.empty() || fs::exists(fused, ec)) import_internal::LinkFused(fused, &layout);
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  import_internal::Finish(&layout, &report);
  return report;
}

}  // namespace meshloc::mesh
