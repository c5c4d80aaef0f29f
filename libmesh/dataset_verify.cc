#include "libmesh/dataset_verify.h"

#include <fnmatch.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <utility>

#include "libmesh/colmap_model.h"
#include "libmesh/error.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/image_io.h"
#include "libmesh/io_internal.h"
#include "libmesh/mesh_io.h"
#include "libmesh/ply_io.h"

namespace meshloc::mesh {
namespace {

namespace fs = std::filesystem;

constexpr std::pair<DatasetProblemKind, const char*> kProblemNames[] = {
    {DatasetProblemKind::kMissing, "missing"},
    {DatasetProblemKind::kWrongCount, "wrong_count"},
    {DatasetProblemKind::kUnreadable, "unreadable"},
    {DatasetProblemKind::kBadFormat, "bad_format"},
    {DatasetProblemKind::kBadCamera, "bad_camera"},
    {DatasetProblemKind::kDanglingPair, "dangling_pair"},
    {DatasetProblemKind::kMissingIntrinsics, "missing_intrinsics"},
};

// A file found under a folder: its '/'-separated path relative to the
// folder, and whether it is a symlink whose target is gone.
struct FoundFile {
  std::string name;
  bool dangling = false;
};

// Every non-folder entry under `dir` (recursively, through symlinked
// folders), sorted by name so that reports and samples are deterministic.
std::vector<FoundFile> ListFiles(const fs::path& dir) {
  std::vector<FoundFile> files;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return files;
  const auto opts = fs::directory_options::follow_directory_symlink | fs::directory_options::skip_permission_denied;
  for (fs::recursive_directory_iterator it(dir, opts, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code entry_ec;
    const fs::file_status target = fs::status(it->path(), entry_ec);
    if (fs::is_directory(target)) continue;
    FoundFile f;
    f.name = it->path().lexically_relative(dir).generic_string();
    f.dangling = !fs::exists(target) && fs::is_symlink(it->symlink_status(entry_ec));
    files.push_back(std::move(f));
  }
  std::sort(files.begin(), files.end(), [](const FoundFile& a, const FoundFile& b) { return a.name < b.name; });
  return files;
}

bool MatchesPattern(const std::string& pattern, const std::string& name) {
  if (pattern.empty()) return true;
  const std::string file_name = fs::path(name).filename().string();
  return ::fnmatch(pattern.c_str(), file_name.c_str(), 0) == 0;
}

std::string JoinModels(const std::vector<CameraModelId>& models) {
  std::string out;
  for (CameraModelId m : models) out += (out.empty() ? "" : ", ") + CameraModelToString(m);
  return out;
}

class Verifier {
 public:
  Verifier(const DatasetManifest& manifest,
           const std::string& root,
           const DatasetVerifyOptions& options,
           DatasetVerifyReport* report)
      : manifest_(manifest), root_(root), options_(options), report_(report) {}

  void Run() {
    ResolveScene();
    for (const DatasetItem& item : manifest_.items) {
      DatasetItemStatus status;
      status.id = item.id;
      status.path = item.path;
      status.required = item.required;
      status.fix_hint = item.fix_hint;
      report_->items.push_back(status);
    }
    std::error_code ec;
    if (!fs::is_directory(root_, ec)) {
      report_->problems.push_back(
          {DatasetProblemKind::kMissing, "", ".", "the dataset root " + root_.string() + " is not a folder", ""});
      return;
    }
    for (const FoundFile& f : ListFiles(root_ / "images")) {
      (f.dangling ? dangling_images_ : present_images_).insert(f.name);
    }
    // Images first: the model and query checks compare camera sizes with
    // the headers read here.
    for (size_t i = 0; i < manifest_.items.size(); ++i) {
      if (manifest_.items[i].kind == DatasetItemKind::kImages) CheckItem(i);
    }
    for (size_t i = 0; i < manifest_.items.size(); ++i) {
      if (manifest_.items[i].kind != DatasetItemKind::kImages) CheckItem(i);
    }
    std::stable_sort(report_->problems.begin(), report_->problems.end(), [&](const auto& a, const auto& b) {
      return ItemIndex(a.item_id) < ItemIndex(b.item_id);
    });
  }

 private:
  size_t ItemIndex(const std::string& id) const {
    for (size_t i = 0; i < manifest_.items.size(); ++i) {
      if (manifest_.items[i].id == id) return i;
    }
    return manifest_.items.size();
  }

  void ResolveScene() {
    std::string scene = options_.scene;
    if (manifest_.scenes.empty()) {
      if (!scene.empty()) {
        throw Error({manifest_.source_path}, "manifest '" + manifest_.name + "' has no scenes (got '" + scene + "')");
      }
      return;
    }
    if (scene.empty()) {
      const fs::path dataset_json = root_ / "dataset.json";
      std::error_code ec;
      if (fs::exists(dataset_json, ec)) {
        try {
          const Json j = ReadJsonFile(dataset_json.string());
          if (j.is_object() && j.contains("scene") && j["scene"].is_string()) scene = j["scene"].get<std::string>();
        } catch (const Error&) {
          // Reported by the dataset.json item; the scene is then unknown.
        }
      }
    }
    std::string names;
    for (const DatasetScene& s : manifest_.scenes) names += (names.empty() ? "" : ", ") + s.name;
    if (scene.empty()) {
      throw Error({manifest_.source_path},
                  "manifest '" + manifest_.name + "' has several scenes and " + root_.string() +
                      "/dataset.json names none: pass the scene (one of " + names + ")");
    }
    scene_ = manifest_.FindScene(scene);
    if (scene_ == nullptr) {
      throw Error({manifest_.source_path}, "unknown scene '" + scene + "' (one of " + names + ")");
    }
    report_->scene = scene;
  }

  void Add(size_t item_index, DatasetProblemKind kind, const std::string& path, const std::string& message) {
    DatasetItemStatus& status = report_->items[item_index];
    ++status.num_problems;
    if (status.num_problems > options_.max_problems_per_item) {
      ++status.num_problems_not_listed;
      return;
    }
    report_->problems.push_back({kind, status.id, path, message, manifest_.items[item_index].fix_hint});
  }

  // "sparse/images.bin:12" or "sparse/images.bin" from an Error's location,
  // relative to the root when it lies inside it.
  std::string RelativeLocation(const ErrorLocation& where, const std::string& fallback) const {
    std::string path = fallback;
    if (!where.file.empty()) {
      const fs::path rel = fs::path(where.file).lexically_relative(root_);
      path = (rel.empty() || rel.native().starts_with("..")) ? where.file : rel.generic_string();
    }
    if (where.line > 0) path += ":" + std::to_string(where.line);
    return path;
  }
  static std::string ErrorText(const Error& e) {
    return e.where().element.empty() ? e.message() : e.where().element + ": " + e.message();
  }

  // Image names under images/ for an item path ("images/db/x.jpg" ->
  // "db/x.jpg"); empty when the item is not under images/.
  static std::string ImageName(const std::string& item_path, const std::string& relative) {
    if (item_path == "images") return relative;
    if (item_path.starts_with("images/")) return item_path.substr(7) + "/" + relative;
    return {};
  }

  bool ImageExists(size_t item_index, const std::string& name, const std::string& what, DatasetProblemKind kind) {
    if (present_images_.contains(name)) return true;
    const std::string detail =
        dangling_images_.contains(name) ? " is a symlink whose target is gone" : " is not under images/";
    Add(item_index, kind, "images/" + name, what + " '" + name + "'" + detail);
    return false;
  }

  void CheckCameraSize(size_t item_index, const std::string& name, const Camera& camera, const std::string& what) {
    const auto it = image_sizes_.find(name);
    if (it == image_sizes_.end()) return;
    if (static_cast<uint64_t>(it->second.first) != camera.width ||
        static_cast<uint64_t>(it->second.second) != camera.height) {
      Add(item_index,
          DatasetProblemKind::kBadCamera,
          "images/" + name,
          "image is " + std::to_string(it->second.first) + "x" + std::to_string(it->second.second) + " but " + what +
              " says " + std::to_string(camera.width) + "x" + std::to_string(camera.height));
    }
  }

  bool ModelAllowed(const DatasetItem& item, CameraModelId model) const {
    return item.camera_models.empty() ||
           std::find(item.camera_models.begin(), item.camera_models.end(), model) != item.camera_models.end();
  }

  std::optional<int64_t> JsonNumber(size_t item_index, const DatasetJsonValue& ref) {
    const fs::path path = root_ / ref.file;
    const std::string what = " (needed for the expected count of '" + manifest_.items[item_index].id + "')";
    std::error_code ec;
    if (!fs::exists(path, ec)) {
      Add(item_index, DatasetProblemKind::kMissing, ref.file, ref.file + " does not exist" + what);
      return std::nullopt;
    }
    auto cached = json_files_.find(ref.file);
    if (cached == json_files_.end()) {
      try {
        cached = json_files_.emplace(ref.file, ReadJsonFile(path.string())).first;
      } catch (const Error& e) {
        Add(item_index, DatasetProblemKind::kBadFormat, RelativeLocation(e.where(), ref.file), ErrorText(e) + what);
        return std::nullopt;
      }
    }
    try {
      const Json& value = cached->second.at(Json::json_pointer(ref.pointer));
      if (value.is_number_integer() && value.get<int64_t>() >= 0) return value.get<int64_t>();
    } catch (const Json::exception&) {
      // Falls through to the problem below.
    }
    Add(item_index,
        DatasetProblemKind::kBadFormat,
        ref.file,
        "no non-negative integer at JSON pointer " + ref.pointer + what);
    return std::nullopt;
  }

  std::optional<int64_t> Expected(size_t item_index) {
    const DatasetCount& c = manifest_.items[item_index].count;
    if (!c.IsSet()) return std::nullopt;
    std::optional<int64_t> value;
    if (c.equals) {
      value = c.equals;
    } else if (!c.scene_count.empty()) {
      value = scene_->counts.at(c.scene_count);
    } else {
      value = JsonNumber(item_index, *c.from_json);
    }
    if (value && c.minus_json) {
      const std::optional<int64_t> minus = JsonNumber(item_index, *c.minus_json);
      if (!minus) return std::nullopt;
      value = *value - *minus;
    }
    return value;
  }

  void CheckCount(size_t item_index, int64_t found, const std::string& what) {
    DatasetItemStatus& status = report_->items[item_index];
    status.found = found;
    const std::optional<int64_t> expected = Expected(item_index);
    if (!expected) return;
    status.expected = *expected;
    if (found != *expected) {
      const DatasetCount& c = manifest_.items[item_index].count;
      std::string message = std::to_string(found) + " " + what + ", expected " + std::to_string(*expected);
      if (!c.scene_count.empty()) message += " (" + c.scene_count + " of scene " + scene_->name + ")";
      if (!c.verified) message += " (the manifest marks this count as not verified against the source)";
      Add(item_index, DatasetProblemKind::kWrongCount, manifest_.items[item_index].path, message);
    }
  }

  void CheckItem(size_t i) {
    const DatasetItem& item = manifest_.items[i];
    const fs::path full = root_ / item.path;
    std::error_code ec;
    bool present = fs::exists(full, ec);
    if (item.kind == DatasetItemKind::kColmapModel && present) {
      present = fs::exists(full / "cameras.bin", ec) || fs::exists(full / "cameras.txt", ec);
    }
    report_->items[i].present = present;
    if (!present) {
      if (item.required) {
        const bool dangling = fs::is_symlink(fs::symlink_status(full, ec));
        Add(i,
            DatasetProblemKind::kMissing,
            item.path,
            item.kind == DatasetItemKind::kColmapModel && fs::exists(full, ec)
                ? "no COLMAP model (cameras/images/points3D .bin or .txt) in " + item.path + "/"
                : item.path + (dangling ? " is a symlink whose target is gone" : " does not exist"));
      }
      return;
    }
    const bool wants_folder = item.kind == DatasetItemKind::kFolder || item.kind == DatasetItemKind::kImages ||
                              item.kind == DatasetItemKind::kColmapModel;
    const bool is_folder = fs::is_directory(full, ec);
    if (wants_folder != is_folder && item.kind != DatasetItemKind::kPairs) {
      Add(i, DatasetProblemKind::kBadFormat, item.path, wants_folder ? "is a file, not a folder" : "is a folder");
      return;
    }
    switch (item.kind) {
      case DatasetItemKind::kFile:
      case DatasetItemKind::kFolder:
        return;
      case DatasetItemKind::kImages:
        return CheckImages(i, full);
      case DatasetItemKind::kColmapModel:
        return CheckModel(i, full);
      case DatasetItemKind::kQueryList:
        return CheckQueryList(i, full);
      case DatasetItemKind::kPoses:
        return CheckPoses(i, full);
      case DatasetItemKind::kPairs:
        return CheckPairs(i, full);
      case DatasetItemKind::kPointCloud:
      case DatasetItemKind::kMesh:
        return CheckGeometry(i, full);
      case DatasetItemKind::kVisibility:
        return CheckVisibility(i, full);
      case DatasetItemKind::kJson:
        try {
          ReadJsonFile(full.string());
        } catch (const Error& e) {
          Add(i, DatasetProblemKind::kBadFormat, RelativeLocation(e.where(), item.path), ErrorText(e));
        }
        return;
    }
  }

  void CheckImages(size_t i, const fs::path& full) {
    const DatasetItem& item = manifest_.items[i];
    std::vector<FoundFile> files = ListFiles(full);
    std::erase_if(files, [&](const FoundFile& f) { return !MatchesPattern(item.pattern, f.name); });
    std::vector<std::string>& names = image_names_[item.id];
    for (const FoundFile& f : files) {
      const std::string name = ImageName(item.path, f.name);
      names.push_back(name.empty() ? f.name : name);
      // Items may overlap (images/query and images/query/night): each file
      // is counted in the totals and reported once.
      const bool first =
          counted_images_.insert((fs::path(item.path) / f.name).lexically_normal().generic_string()).second;
      if (f.dangling && first) {
        Add(i, DatasetProblemKind::kMissing, item.path + "/" + f.name, "symlink whose target is gone");
      }
    }
    report_->num_images_found = counted_images_.size();
    CheckCount(i, static_cast<int64_t>(files.size()), "images matching '" + item.pattern + "'");

    std::vector<size_t> to_read;
    const size_t n = files.size();
    if (options_.quick && n > options_.quick_sample_images) {
      const size_t k = options_.quick_sample_images;
      for (size_t s = 0; s < k; ++s) to_read.push_back(s * n / k);
    } else {
      for (size_t s = 0; s < n; ++s) to_read.push_back(s);
    }
    for (size_t index : to_read) {
      const FoundFile& f = files[index];
      if (f.dangling) continue;
      const std::string path = item.path + "/" + f.name;
      const std::string key = (fs::path(item.path) / f.name).lexically_normal().generic_string();
      if (!headers_done_.insert(key).second) continue;
      int width = 0, height = 0, channels = 0;
      try {
        ReadImageSize((full / f.name).string(), &width, &height, &channels);
      } catch (const std::exception& e) {
        Add(i, DatasetProblemKind::kUnreadable, path, std::string("image header does not read: ") + e.what());
        continue;
      }
      ++report_->num_image_headers_read;
      const std::string name = ImageName(item.path, f.name);
      if (!name.empty()) image_sizes_[name] = {width, height};
    }
  }

  void CheckModel(size_t i, const fs::path& full) {
    const DatasetItem& item = manifest_.items[i];
    ColmapModel model;
    try {
      model = ReadColmapModel(full.string());
    } catch (const Error& e) {
      Add(i, DatasetProblemKind::kBadFormat, RelativeLocation(e.where(), item.path), ErrorText(e));
      return;
    }
    CheckCount(i, static_cast<int64_t>(model.images.size()), "images in the model");
    const std::string cameras_file = item.path + (fs::exists(full / "cameras.bin") ? "/cameras.bin" : "/cameras.txt");
    for (const auto& [id, camera] : model.cameras) {
      if (!ModelAllowed(item, camera.model)) {
        Add(i,
            DatasetProblemKind::kBadCamera,
            cameras_file,
            "camera " + std::to_string(id) + " is " + CameraModelToString(camera.model) +
                "; allowed: " + JoinModels(item.camera_models));
      }
    }
    for (const auto& [id, image] : model.images) {
      if (!ImageExists(i, image.name, "image " + std::to_string(id) + " of the model", DatasetProblemKind::kMissing)) {
        continue;
      }
      CheckCameraSize(i, image.name, model.cameras.at(image.camera_id), "camera " + std::to_string(image.camera_id));
    }
  }

  void CheckQueryList(size_t i, const fs::path& full) {
    const DatasetItem& item = manifest_.items[i];
    std::string text;
    try {
      text = io::ReadWholeFile(full.string());
    } catch (const Error& e) {
      Add(i, DatasetProblemKind::kUnreadable, item.path, e.message());
      return;
    }
    std::map<std::string, int64_t> lines_by_name;
    io::LineScanner scanner(text);
    std::vector<std::string_view> fields;
    for (std::string_view line; scanner.Next(&line);) {
      const std::string_view trimmed = io::Trim(line);
      if (trimmed.empty() || trimmed.front() == '#') continue;
      const int64_t line_number = scanner.line_number();
      const std::string at = item.path + ":" + std::to_string(line_number);
      io::Split(trimmed, &fields);
      const std::string name(fields[0]);
      if (const auto [it, inserted] = lines_by_name.emplace(name, line_number); !inserted) {
        Add(i,
            DatasetProblemKind::kBadFormat,
            at,
            "query '" + name + "' is listed twice (first on line " + std::to_string(it->second) + ")");
        continue;
      }
      if (fields.size() == 1) {
        Add(i,
            DatasetProblemKind::kMissingIntrinsics,
            at,
            "query '" + name + "' has no intrinsics (expected 'name MODEL WIDTH HEIGHT PARAMS...')");
        continue;
      }
      const std::vector<std::string> tokens(fields.begin(), fields.end());
      Camera camera;
      try {
        camera = ParseCamera(tokens, 1, {full.string(), line_number, "query '" + name + "'"});
      } catch (const Error& e) {
        Add(i, DatasetProblemKind::kBadFormat, at, ErrorText(e));
        continue;
      }
      if (!ModelAllowed(item, camera.model)) {
        Add(i,
            DatasetProblemKind::kBadCamera,
            at,
            "query '" + name + "' has camera model " + CameraModelToString(camera.model) +
                "; allowed: " + JoinModels(item.camera_models));
      }
      if (ImageExists(i, name, "query", DatasetProblemKind::kMissing)) {
        CheckCameraSize(i, name, camera, item.path + " line " + std::to_string(line_number));
      }
    }
    CheckCount(i, static_cast<int64_t>(lines_by_name.size()), "queries");
    for (const std::string& covered : item.covers) {
      for (const std::string& name : image_names_[covered]) {
        if (!lines_by_name.contains(name)) {
          Add(i,
              DatasetProblemKind::kMissingIntrinsics,
              "images/" + name,
              "query image '" + name + "' has no line (no intrinsics) in " + item.path);
        }
      }
    }
  }

  void CheckPoses(size_t i, const fs::path& full) {
    const DatasetItem& item = manifest_.items[i];
    std::vector<PoseEntry> poses;
    try {
      poses = ReadPoses(full.string());
    } catch (const Error& e) {
      Add(i, DatasetProblemKind::kBadFormat, RelativeLocation(e.where(), item.path), ErrorText(e));
      return;
    }
    CheckCount(i, static_cast<int64_t>(poses.size()), "poses");
    for (const PoseEntry& pose : poses) ImageExists(i, pose.name, "pose of image", DatasetProblemKind::kMissing);
  }

  void CheckPairs(size_t i, const fs::path& full) {
    const DatasetItem& item = manifest_.items[i];
    std::vector<std::string> files;  // relative to the root
    std::error_code ec;
    if (fs::is_directory(full, ec)) {
      for (const FoundFile& f : ListFiles(full)) {
        if (MatchesPattern(item.pattern.empty() ? "*.txt" : item.pattern, f.name)) {
          files.push_back(item.path + "/" + f.name);
        }
      }
      if (files.empty()) {
        if (item.required) Add(i, DatasetProblemKind::kMissing, item.path, "no pairs files in " + item.path + "/");
        report_->items[i].present = false;
        return;
      }
    } else {
      files.push_back(item.path);
    }
    int64_t num_pairs = 0;
    std::vector<std::string_view> fields;
    for (const std::string& file : files) {
      std::string text;
      try {
        text = io::ReadWholeFile((root_ / file).string());
      } catch (const Error& e) {
        Add(i, DatasetProblemKind::kUnreadable, file, e.message());
        continue;
      }
      io::LineScanner scanner(text);
      for (std::string_view line; scanner.Next(&line);) {
        const std::string_view trimmed = io::Trim(line);
        if (trimmed.empty() || trimmed.front() == '#') continue;
        const std::string at = file + ":" + std::to_string(scanner.line_number());
        io::Split(trimmed, &fields);
        if (fields.size() != 2) {
          Add(i, DatasetProblemKind::kBadFormat, at, "expected 'query database', two names");
          continue;
        }
        ++num_pairs;
        for (std::string_view name : fields) {
          const std::string n(name);
          if (!present_images_.contains(n)) {
            Add(i,
                DatasetProblemKind::kDanglingPair,
                at,
                "pair names '" + n + "', which " +
                    (dangling_images_.contains(n) ? "is a symlink whose target is gone" : "is not under images/"));
          }
        }
      }
    }
    CheckCount(i, num_pairs, "pairs");
  }

  void CheckGeometry(size_t i, const fs::path& full) {
    const DatasetItem& item = manifest_.items[i];
    const bool is_mesh = item.kind == DatasetItemKind::kMesh;
    try {
      int64_t vertices = 0;
      std::set<std::string> properties;
      if (io::LowerExtension(full.string()) == ".ply") {
        const PlyHeader header = ReadPlyHeader(full.string());
        const PlyElement* vertex = nullptr;
        bool has_faces = false;
        for (const PlyElement& e : header.elements) {
          if (e.name == "vertex") vertex = &e;
          if (e.name == "face" && e.count > 0) has_faces = true;
        }
        if (vertex == nullptr || vertex->count == 0) {
          Add(i, DatasetProblemKind::kBadFormat, item.path, "the PLY file has no vertices");
          return;
        }
        if (is_mesh && !has_faces) {
          Add(i, DatasetProblemKind::kBadFormat, item.path, "the PLY file has no faces (a point cloud, not a mesh)");
          return;
        }
        vertices = static_cast<int64_t>(vertex->count);
        for (const PlyProperty& p : vertex->properties) properties.insert(p.name);
      } else if (is_mesh) {
        vertices = static_cast<int64_t>(ReadMesh(full.string()).positions.size());
      } else {
        const PointCloud cloud = ReadPointCloud(full.string());
        vertices = static_cast<int64_t>(cloud.NumPoints());
        properties = {"x", "y", "z"};
        if (cloud.HasNormals()) properties.insert({"nx", "ny", "nz"});
        if (cloud.HasColors()) properties.insert({"red", "green", "blue"});
      }
      for (const std::string& p : item.required_properties) {
        if (!properties.contains(p)) {
          Add(i, DatasetProblemKind::kBadFormat, item.path, "vertex property '" + p + "' is missing");
        }
      }
      if (!is_mesh) point_counts_[item.path] = static_cast<uint64_t>(vertices);
      CheckCount(i, vertices, is_mesh ? "vertices" : "points");
    } catch (const Error& e) {
      Add(i, DatasetProblemKind::kBadFormat, RelativeLocation(e.where(), item.path), ErrorText(e));
    }
  }

  // fused.ply.vis: uint64 count, then per point uint32 n and n uint32
  // indices (little-endian, as COLMAP writes it).
  void CheckVisibility(size_t i, const fs::path& full) {
    const DatasetItem& item = manifest_.items[i];
    std::ifstream in(full, std::ios::binary);
    uint64_t count = 0;
    if (!in || !in.read(reinterpret_cast<char*>(&count), sizeof(count))) {
      Add(i, DatasetProblemKind::kUnreadable, item.path, "cannot read the point count");
      return;
    }
    // The point cloud it belongs to: the same path without ".vis".
    std::string cloud_path = item.path;
    if (cloud_path.ends_with(".vis")) cloud_path.resize(cloud_path.size() - 4);
    if (const auto it = point_counts_.find(cloud_path); it != point_counts_.end() && it->second != count) {
      Add(i,
          DatasetProblemKind::kBadFormat,
          item.path,
          "holds " + std::to_string(count) + " points but " + cloud_path + " has " + std::to_string(it->second));
    }
    CheckCount(i, static_cast<int64_t>(count), "points");
    if (options_.quick) return;
    const uint64_t file_size = fs::file_size(full);
    uint64_t offset = sizeof(count);
    for (uint64_t p = 0; p < count; ++p) {
      uint32_t n = 0;
      if (!in.read(reinterpret_cast<char*>(&n), sizeof(n)) || offset + 4 + uint64_t{n} * 4 > file_size) {
        Add(i, DatasetProblemKind::kBadFormat, item.path, "truncated at point " + std::to_string(p));
        return;
      }
      in.ignore(static_cast<std::streamsize>(n) * 4);
      offset += 4 + uint64_t{n} * 4;
    }
    if (offset != file_size) {
      Add(i,
          DatasetProblemKind::kBadFormat,
          item.path,
          std::to_string(file_size - offset) + " bytes after the last point's record");
    }
  }

  const DatasetManifest& manifest_;
  fs::path root_;
  const DatasetVerifyOptions& options_;
  DatasetVerifyReport* report_;
  const DatasetScene* scene_ = nullptr;
  std::set<std::string> present_images_;                         // names under images/
  std::set<std::string> dangling_images_;                        // symlinks under images/ with no target
  std::map<std::string, std::pair<int, int>> image_sizes_;       // name -> width, height of headers read
  std::map<std::string, std::vector<std::string>> image_names_;  // images item id -> names
  std::map<std::string, uint64_t> point_counts_;                 // point cloud path -> points
  std::map<std::string, Json> json_files_;
  std::set<std::string> counted_images_;  // root-relative paths of the images found
  std::set<std::string> headers_done_;    // root-relative paths whose header was read (or failed)
};

}  // namespace

std::string DatasetProblemKindToString(DatasetProblemKind kind) {
  for (const auto& [k, name] : kProblemNames) {
    if (k == kind) return name;
  }
  return "unknown";
}

DatasetProblemKind DatasetProblemKindFromString(const std::string& name) {
  std::string names;
  for (const auto& [k, n] : kProblemNames) {
    if (name == n) return k;
    names += (names.empty() ? "" : ", ") + std::string(n);
  }
  throw Error({}, "unknown problem kind '" + name + "' (expected one of " + names + ")");
}

void DatasetVerifyOptions::Check() const {
  ThrowUnless(quick_sample_images >= 1, {"DatasetVerifyOptions", -1, "quick_sample_images"}, "must be at least 1");
  ThrowUnless(max_problems_per_item >= 1, {"DatasetVerifyOptions", -1, "max_problems_per_item"}, "must be at least 1");
}

size_t DatasetVerifyReport::NumProblemsNotListed() const {
  size_t n = 0;
  for (const DatasetItemStatus& item : items) n += item.num_problems_not_listed;
  return n;
}

std::string DatasetVerifyReport::ToString(bool fix_hints) const {
  std::ostringstream out;
  out << "dataset " << manifest << (scene.empty() ? "" : " scene " + scene) << " at " << root << ": ";
  if (ok()) {
    out << "OK";
  } else {
    out << NumProblems() << (NumProblems() == 1 ? " problem" : " problems");
  }
  out << " (" << num_images_found << " images, " << num_image_headers_read << " headers read)\n";
  size_t n = 0;
  for (const DatasetProblem& p : problems) {
    out << "  " << ++n << ". [" << DatasetProblemKindToString(p.kind) << "] " << p.path << ": " << p.message << "\n";
    if (fix_hints && !p.fix_hint.empty()) out << "     fix: " << p.fix_hint << "\n";
  }
  for (const DatasetItemStatus& item : items) {
    if (item.num_problems_not_listed > 0) {
      out << "  ... and " << item.num_problems_not_listed << " more problems of item '" << item.id << "'\n";
    }
  }
  out << "items:\n";
  size_t id_width = 0, path_width = 0;
  for (const DatasetItemStatus& item : items) {
    id_width = std::max(id_width, item.id.size());
    path_width = std::max(path_width, item.path.size());
  }
  for (const DatasetItemStatus& item : items) {
    const std::string state = item.num_problems > 0 ? "FAIL" : item.present ? "ok" : item.required ? "FAIL" : "absent";
    out << "  " << state << std::string(8 - state.size(), ' ') << item.id
        << std::string(id_width - item.id.size() + 2, ' ') << item.path;
    if (item.found >= 0 || item.expected >= 0 || (!item.present && !item.required)) {
      out << std::string(path_width - item.path.size() + 2, ' ');
    }
    if (item.found >= 0) out << item.found;
    if (item.expected >= 0) out << " (expected " << item.expected << ")";
    if (!item.present && !item.required) out << "optional";
    out << "\n";
    if (fix_hints && !item.present && !item.required && !item.fix_hint.empty()) {
      out << "     to get it: " << item.fix_hint << "\n";
    }
  }
  return out.str();
}

Json DatasetVerifyReport::ToJson() const {
  Json j;
  j["manifest"] = manifest;
  j["manifest_path"] = manifest_path;
  j["root"] = root;
  j["scene"] = scene;
  j["ok"] = ok();
  j["num_problems"] = NumProblems();
  j["num_images_found"] = num_images_found;
  j["num_image_headers_read"] = num_image_headers_read;
  j["seconds"] = seconds;
  j["problems"] = Json::array();
  for (const DatasetProblem& p : problems) {
    j["problems"].push_back({{"kind", DatasetProblemKindToString(p.kind)},
                             {"item", p.item_id},
                             {"path", p.path},
                             {"message", p.message},
                             {"fix_hint", p.fix_hint}});
  }
  j["items"] = Json::array();
  for (const DatasetItemStatus& item : items) {
    j["items"].push_back({{"id", item.id},
                          {"path", item.path},
                          {"required", item.required},
                          {"present", item.present},
                          {"found", item.found},
                          {"expected", item.expected},
                          {"num_problems", item.num_problems}});
  }
  return j;
}

DatasetVerifyReport VerifyDataset(const DatasetManifest& manifest,
                                  const std::string& root,
                                  const DatasetVerifyOptions& options) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  DatasetVerifyReport report;
  report.manifest = manifest.name;
  report.manifest_path = manifest.source_path;
  report.root = root;
  Verifier(manifest, root, options, &report).Run();
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

}  // namespace meshloc::mesh
