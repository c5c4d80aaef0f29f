// ml-data import 12scenes: one scene of 12 Scenes (Valentin et al., 3DV
// 2016) from the original download.
#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "libmesh/colmap_model.h"
#include "libmesh/dataset_import.h"
#include "libmesh/dataset_import_internal.h"
#include "libmesh/error.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/io_internal.h"

namespace meshloc::mesh {

namespace fs = std::filesystem;
using import_internal::AbsolutePath;
using import_internal::RequireExists;

namespace {

// Orthonormality of the pose's rotation block: the files hold about 7
// significant digits, so |R^T R - I| is ~1e-6 for a valid pose; 1e-4 leaves
// margin while rejecting scaled or sheared matrices.
constexpr double kRotationTolerance = 1e-4;

struct Frame {
  int64_t index = 0;
  std::string stem;  // "frame-000123"
};

// data/frame-XXXXXX.color.jpg -> frames sorted by index.
std::vector<Frame> ListFrames(const fs::path& data) {
  std::vector<Frame> frames;
  constexpr std::string_view kPrefix = "frame-", kSuffix = ".color.jpg";
  for (const auto& entry : fs::directory_iterator(data)) {
    const std::string name = entry.path().filename().string();
    if (!name.starts_with(kPrefix) || !name.ends_with(kSuffix)) continue;
    const std::string_view digits =
        std::string_view(name).substr(kPrefix.size(), name.size() - kPrefix.size() - kSuffix.size());
    Frame f;
    if (!io::ParseNumber(digits, &f.index) || f.index < 0) {
      throw Error({entry.path().string()}, "frame file name without a frame number");
    }
    f.stem = name.substr(0, name.size() - std::string(".color.jpg").size());
    frames.push_back(f);
  }
  std::sort(frames.begin(), frames.end(), [](const Frame& a, const Frame& b) { return a.index < b.index; });
  return frames;
}

// The scene folder and its name ("apt1/kitchen").
fs::path SceneFolder(const DatasetImportOptions& options, std::string* scene) {
  fs::path src = AbsolutePath(options.source);
  RequireExists(src, "the 12 Scenes source folder", true);
  std::error_code ec;
  if (!options.scene.empty() && fs::exists(src / options.scene / "info.txt", ec)) {
    *scene = options.scene;
    return src / options.scene;
  }
  if (fs::exists(src / "info.txt", ec)) {
    *scene = options.scene.empty() ? (src.parent_path().filename() / src.filename()).generic_string() : options.scene;
    return src;
  }
  if (options.scene.empty()) {
    throw Error({src.string()}, "no info.txt here: pass the scene (--scene apt1/kitchen) of this 12 Scenes folder");
  }
  throw Error({(src / options.scene / "info.txt").string()}, "the scene's info.txt does not exist");
}

}  // namespace

std::optional<Rigid3> ReadTwelveScenesPose(const std::string& path) {
  const std::string text = io::ReadWholeFile(io::ExistingFile(path));
  io::LineScanner scanner(text);
  Eigen::Matrix4d m;
  int row = 0;
  bool valid = true;
  int64_t last_line = 0;
  std::vector<std::string_view> fields;
  for (std::string_view line; scanner.Next(&line);) {
    if (io::IsBlank(line)) continue;
    last_line = scanner.line_number();
    if (row == 4) throw Error({path, last_line}, "more than 4 rows in a 4x4 pose matrix");
    io::Split(line, &fields);
    if (fields.size() != 4) {
      throw Error({path, last_line}, "expected 4 numbers, got " + std::to_string(fields.size()));
    }
    for (int c = 0; c < 4; ++c) {
      double v = 0.0;
      if (!io::ParseNumber(fields[c], &v)) {
        throw Error({path, last_line, "column " + std::to_string(c + 1)}, "not a number: " + io::Quote(fields[c]));
      }
      valid = valid && std::isfinite(v);
      m(row, c) = v;
    }
    ++row;
  }
  if (row != 4) throw Error({path, last_line}, "expected 4 rows of a 4x4 pose matrix, got " + std::to_string(row));
  if (!valid) return std::nullopt;
  if (std::abs(m(3, 0)) > 1e-9 || std::abs(m(3, 1)) > 1e-9 || std::abs(m(3, 2)) > 1e-9 ||
      std::abs(m(3, 3) - 1.0) > 1e-9) {
    throw Error({path, last_line}, "the last row of a rigid transform must be 0 0 0 1");
  }
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  const double orthonormality = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orthonormality > kRotationTolerance || r.determinant() < 0) {
    throw Error({path}, "the rotation block is not a rotation (|R^T R - I| = " + std::to_string(orthonormality) + ")");
  }
  // The file holds world_from_cam (camera-to-world); COLMAP wants its
  // inverse.
  const Rigid3 world_from_cam = Rigid3::FromMatrix(m.topRows<3>());
  return world_from_cam.Inverse();
}

Camera ReadTwelveScenesInfo(const std::string& path, int64_t* num_frames) {
  const std::string text = io::ReadWholeFile(io::ExistingFile(path));
  io::LineScanner scanner(text);
  std::map<std::string, std::pair<std::string, int64_t>> values;  // key -> value, line
  for (std::string_view line; scanner.Next(&line);) {
    const size_t eq = line.find('=');
    if (eq == std::string_view::npos) continue;
    values[std::string(io::Trim(line.substr(0, eq)))] = {std::string(io::Trim(line.substr(eq + 1))),
                                                         scanner.line_number()};
  }
  auto get = [&](const std::string& key) -> const std::pair<std::string, int64_t>& {
    const auto it = values.find(key);
    if (it == values.end()) throw Error({path, -1, key}, "missing (expected a line '" + key + " = ...')");
    return it->second;
  };
  auto integer = [&](const std::string& key) {
    const auto& [value, line] = get(key);
    int64_t v = 0;
    if (!io::ParseNumber(value, &v) || v <= 0) throw Error({path, line, key}, "not a positive integer");
    return v;
  };
  const int64_t width = integer("m_colorWidth");
  const int64_t height = integer("m_colorHeight");
  const auto& [k_text, k_line] = get("m_calibrationColorIntrinsic");
  std::vector<std::string_view> fields;
  io::Split(k_text, &fields);
  if (fields.size() != 16) {
    throw Error({path, k_line, "m_calibrationColorIntrinsic"},
                "expected a 4x4 matrix (16 numbers), got " + std::to_string(fields.size()));
  }
  double k[16];
  for (int i = 0; i < 16; ++i) {
    if (!io::ParseNumber(fields[i], &k[i]) || !std::isfinite(k[i])) {
      throw Error({path, k_line, "m_calibrationColorIntrinsic"}, "not a finite number: " + io::Quote(fields[i]));
    }
  }
  if (k[1] != 0.0 || k[4] != 0.0 || k[8] != 0.0 || k[9] != 0.0) {
    throw Error({path, k_line, "m_calibrationColorIntrinsic"}, "skewed intrinsics are not supported");
  }
  if (num_frames != nullptr) *num_frames = values.contains("m_frames.size") ? integer("m_frames.size") : -1;
  // The sensor SDK (BundleFusion, as OpenCV) puts pixel centres at integer
  // coordinates; DESIGN.md's COLMAP convention puts them at +0.5.
  return Camera::Create(CameraModelId::kPinhole,
                        static_cast<uint64_t>(width),
                        static_cast<uint64_t>(height),
                        {k[0], k[5], k[2] + 0.5, k[6] + 0.5},
                        1);
}

int64_t ReadTwelveScenesSplit(const std::string& path) {
  const std::string text = io::ReadWholeFile(io::ExistingFile(path));
  io::LineScanner scanner(text);
  for (std::string_view line; scanner.Next(&line);) {
    if (io::IsBlank(line)) continue;
    // "sequence0 [frames=357]  [start=0 ; end=356]": the first sequence is
    // the test set.
    constexpr std::string_view kKey = "frames=";
    const size_t at = line.find(kKey);
    if (at == std::string_view::npos) {
      throw Error({path, scanner.line_number()}, "expected '[frames=N]' on the first line");
    }
    std::string_view rest = line.substr(at + kKey.size());
    rest = rest.substr(0, rest.find_first_not_of("0123456789"));
    int64_t n = 0;
    if (!io::ParseNumber(rest, &n) || n < 0) {
      throw Error({path, scanner.line_number()}, "'frames=' is not followed by a frame count");
    }
    return n;
  }
  throw Error({path}, "empty split file");
}

DatasetImportReport Import12Scenes(const DatasetImportOptions& options) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  DatasetImportReport report;
  report.dataset = "12scenes";
  const fs::path scene_dir = SceneFolder(options, &report.scene);
  report.source = scene_dir.string();
  report.out = AbsolutePath(options.out).string();
  const Camera camera = ReadTwelveScenesInfo((scene_dir / "info.txt").string());
  const int64_t num_test = ReadTwelveScenesSplit((scene_dir / "split.txt").string());
  const fs::path data = scene_dir / "data";
  RequireExists(data, "the scene's data folder", true);
  const std::vector<Frame> frames = ListFrames(data);
  if (frames.empty()) throw Error({data.string()}, "no frame-XXXXXX.color.jpg frames");

  std::error_code ec;
  fs::path mesh = options.mesh.empty() ? fs::path() : AbsolutePath(options.mesh);
  if (mesh.empty()) {
    std::vector<fs::path> plys;
    for (const auto& entry : fs::directory_iterator(scene_dir)) {
      if (entry.is_regular_file(ec) && io::LowerExtension(entry.path().string()) == ".ply")
        plys.push_back(entry.path());
    }
    if (plys.size() > 1) {
      throw Error({scene_dir.string()}, "several .ply files in the scene folder: pick the mesh with --mesh");
    }
    if (!plys.empty()) mesh = plys.front();
  }

  import_internal::StagedLayout layout(options.out, options.force);
  ColmapModel model;
  model.cameras[camera.camera_id] = camera;
  std::vector<QueryEntry> queries;
  std::vector<PoseEntry> ground_truth;
  std::set<std::string> names;
  for (const Frame& frame : frames) {
    const fs::path pose_path = data / (frame.stem + ".pose.txt");
    const std::optional<Rigid3> cam_from_world = ReadTwelveScenesPose(pose_path.string());
    const bool is_test = frame.index < num_test;
    if (!cam_from_world) {
      ++(is_test ? report.num_skipped_test : report.num_skipped_train);
      report.skipped_frames.push_back(frame.stem);
      continue;
    }
    const std::string file = frame.stem + ".color.jpg";
    const std::string name = (is_test ? "query/" : "db/") + file;
    layout.Symlink(data / file, "images/" + name);
    names.insert(name);
    if (is_test) {
      queries.push_back({name, camera});
      ground_truth.push_back({name, *cam_from_world});
    } else {
      ColmapImage image;
      image.image_id = static_cast<uint32_t>(model.images.size() + 1);
      image.camera_id = camera.camera_id;
      image.name = name;
      image.cam_from_world = *cam_from_world;
      model.images[image.image_id] = std::move(image);
    }
  }
  report.num_db_images = model.images.size();
  report.num_query_images = queries.size();
  fs::create_directories(layout.Path("sparse"));
  WriteColmapModel(model, layout.Path("sparse").string(), options.model_format);
  WriteQueryList(queries, layout.Path("queries.txt").string());
  WritePoses(ground_truth, layout.Path("queries_gt.txt").string());
  if (!mesh.empty()) layout.Symlink(mesh, "meshes/provided.ply");
  import_internal::CopyPairs(options.pairs, names, &layout, &report);
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  import_internal::Finish(&layout, &report);
  return report;
}

}  // namespace meshloc::mesh
