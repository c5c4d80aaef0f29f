// Shared pieces of the dataset importers (dataset_import*.cc): the staged
// output folder that becomes the dataset only when complete, and the
// helpers every adapter uses. Internal to libmesh.
#pragma once

#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "libmesh/dataset_import.h"

namespace meshloc::mesh::import_internal {

// The new layout, built in a hidden folder beside `out` and renamed to `out`
// by Commit(); removed by the destructor when Commit() was not reached.
class StagedLayout {
 public:
  // Throws meshloc::Error naming `out` when it is a file, or a non-empty
  // folder and `force` is false.
  StagedLayout(const std::string& out, bool force);
  ~StagedLayout();
  StagedLayout(const StagedLayout&) = delete;
  StagedLayout& operator=(const StagedLayout&) = delete;

  // <staging folder>/<relative>, its parent folders created.
  std::filesystem::path Path(const std::string& relative) const;
  // A symlink <staging>/<relative> -> the absolute form of `target`, which
  // must exist (meshloc::Error naming it otherwise).
  void Symlink(const std::filesystem::path& target, const std::string& relative);
  size_t num_symlinks() const { return num_symlinks_; }

  // Renames the staging folder to `out` (replacing it under `force`).
  void Commit();

 private:
  std::filesystem::path out_;
  std::filesystem::path temp_;
  bool force_ = false;
  bool committed_ = false;
  size_t num_symlinks_ = 0;
};

// `path` made absolute and normalized (symlinks in it are kept).
std::filesystem::path AbsolutePath(const std::string& path);

// Throws meshloc::Error naming `path` ("<what> does not exist") unless it
// exists as a file (`folder` false) or folder.
void RequireExists(const std::filesystem::path& path, const std::string& what, bool folder);

// Validates every pairs file (ReadPairs) and that each name is in `names`,
// then writes it to pairs/<file name>. Throws meshloc::Error naming the
// file and the first unknown image.
void CopyPairs(const std::vector<std::string>& pairs_files,
               const std::set<std::string>& names,
               StagedLayout* layout,
               DatasetImportReport* report);

// Links `fused` as dense/fused.ply and, when present, `fused`.vis as
// dense/fused.ply.vis.
void LinkFused(const std::filesystem::path& fused, StagedLayout* layout);

// Writes report.ToJson() to dataset.json in the layout and commits it.
void Finish(StagedLayout* layout, DatasetImportReport* report);

}  // namespace meshloc::mesh::import_internal
