#include "libmesh/dataset_import.h"

#include <unistd.h>

#include <cstdio>
#include <sstream>

#include "libmesh/dataset_import_internal.h"
#include "libmesh/error.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/json_io.h"

namespace meshloc::mesh {

namespace fs = std::filesystem;

void DatasetImportOptions::Check() const {
  ThrowUnless(!source.empty(), {"DatasetImportOptions", -1, "source"}, "the source folder must be given");
  ThrowUnless(!out.empty(), {"DatasetImportOptions", -1, "out"}, "the output folder must be given");
}

std::string DatasetImportReport::ToString() const {
  std::ostringstream s;
  s << "imported " << dataset << (scene.empty() ? "" : " scene " + scene) << " from " << source << " into " << out
    << ": " << num_db_images << " database images, " << num_query_images << " query images, " << num_symlinks
    << " symlinks, " << num_pairs_files << " pairs files";
  if (num_skipped_train + num_skipped_test > 0) {
    s << "; skipped " << num_skipped_train << " train and " << num_skipped_test << " test frames with invalid poses";
  }
  char seconds_text[32];
  std::snprintf(seconds_text, sizeof(seconds_text), "%.2f", seconds);
  s << " (" << seconds_text << " s)";
  return s.str();
}

Json DatasetImportReport::ToJson() const {
  // No timings: the same source gives the same dataset.json.
  Json j;
  j["dataset"] = dataset;
  j["scene"] = scene;
  j["source"] = source;
  j["counts"] = {{"db_images", num_db_images}, {"query_images", num_query_images}, {"queries", num_query_images}};
  j["skipped_invalid_pose"] = {{"train", num_skipped_train}, {"test", num_skipped_test}, {"frames", skipped_frames}};
  j["undistorted"] = undistorted;
  j["num_pairs_files"] = num_pairs_files;
  return j;
}

namespace import_internal {

StagedLayout::StagedLayout(const std::string& out, bool force) : out_(AbsolutePath(out)), force_(force) {
  std::error_code ec;
  if (fs::exists(out_, ec)) {
    if (!fs::is_directory(out_, ec)) throw Error({out_.string()}, "the output exists and is not a folder");
    if (!fs::is_empty(out_, ec) && !force_) {
      throw Error({out_.string()}, "the output folder is not empty; pass --force to replace it");
    }
  }
  const fs::path parent = out_.parent_path();
  fs::create_directories(parent, ec);
  if (ec) throw Error({parent.string()}, "cannot create the output's parent folder: " + ec.message());
  temp_ = parent / ("." + out_.filename().string() + ".import-" + std::to_string(::getpid()));
  fs::remove_all(temp_, ec);
  if (!fs::create_directory(temp_, ec)) throw Error({temp_.string()}, "cannot create the staging folder");
}

StagedLayout::~StagedLayout() {
  if (!committed_) {
    std::error_code ignored;
    fs::remove_all(temp_, ignored);
  }
}

fs::path StagedLayout::Path(const std::string& relative) const {
  fs::path path = temp_ / relative;
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  if (ec) throw Error({path.parent_path().string()}, "cannot create folder: " + ec.message());
  return path;
}

void StagedLayout::Symlink(const fs::path& target, const std::string& relative) {
  const fs::path absolute = AbsolutePath(target.string());
  std::error_code ec;
  if (!fs::exists(absolute, ec)) throw Error({absolute.string()}, "file to link does not exist");
  const fs::path link = Path(relative);
  fs::create_symlink(absolute, link, ec);
  if (ec) throw Error({link.string()}, "cannot create symlink to " + absolute.string() + ": " + ec.message());
  ++num_symlinks_;
}

void StagedLayout::Commit() {
  std::error_code ec;
  fs::path old;
  if (fs::exists(out_, ec)) {
    if (!fs::is_empty(out_, ec)) {
      if (!force_) throw Error({out_.string()}, "the output folder is not empty; pass --force to replace it");
      old = out_.parent_path() / ("." + out_.filename().string() + ".old-" + std::to_string(::getpid()));
      fs::remove_all(old, ec);
      fs::rename(out_, old, ec);
      if (ec) throw Error({out_.string()}, "cannot move the old output aside: " + ec.message());
    } else {
      fs::remove(out_, ec);
    }
  }
  fs::rename(temp_, out_, ec);
  if (ec) throw Error({out_.string()}, "cannot rename the staged layout into place: " + ec.message());
  committed_ = true;
  // remove_all removes symlinks themselves, never what they point to.
  if (!old.empty()) fs::remove_all(old, ec);
}

fs::path AbsolutePath(const std::string& path) {
  return fs::absolute(path).lexically_normal();
}

void RequireExists(const fs::path& path, const std::string& what, bool folder) {
  std::error_code ec;
  const bool ok = folder ? fs::is_directory(path, ec) : fs::is_regular_file(path, ec);
  if (!ok) throw Error({path.string()}, what + (folder ? " (a folder)" : "") + " does not exist");
}

void CopyPairs(const std::vector<std::string>& pairs_files,
               const std::set<std::string>& names,
               StagedLayout* layout,
               DatasetImportReport* report) {
  std::set<std::string> written;
  for (const std::string& file : pairs_files) {
    const std::vector<ImagePair> pairs = ReadPairs(file);
    for (size_t i = 0; i < pairs.size(); ++i) {
      for (const std::string* name : {&pairs[i].first, &pairs[i].second}) {
        if (!names.contains(*name)) {
          throw Error({file, -1, "pair " + std::to_string(i + 1)},
                      "names image '" + *name + "', which is not in the imported dataset");
        }
      }
    }
    const std::string base = fs::path(file).filename().string();
    if (!written.insert(base).second) throw Error({file}, "two pairs files named '" + base + "'");
    WritePairs(pairs, layout->Path("pairs/" + base).string());
    ++report->num_pairs_files;
  }
}

void LinkFused(const fs::path& fused, StagedLayout* layout) {
  RequireExists(fused, "the point cloud", false);
  layout->Symlink(fused, "dense/fused.ply");
  fs::path vis = fused;
  vis += ".vis";
  std::error_code ec;
  if (fs::exists(vis, ec)) layout->Symlink(vis, "dense/fused.ply.vis");
}

void Finish(StagedLayout* layout, DatasetImportReport* report) {
  report->num_symlinks = layout->num_symlinks();
  WriteJsonFile(report->ToJson(), layout->Path("dataset.json").string());
  layout->Commit();
}

}  // namespace import_internal
}  // namespace meshloc::mesh
