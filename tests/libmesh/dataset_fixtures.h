// Tiny datasets in the published layouts (hloc's Aachen v1.1, the 12 Scenes
// download, a COLMAP dense workspace) and in the canonical layout, written
// with the libmesh writers, for the dataset manifest / verify / import tests
// and the ml-data tool test. Images are small JPEGs (real files that
// ReadImageSize opens); cameras match their sizes.
#pragma once

#include <Eigen/Geometry>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "libmesh/colmap_model.h"
#include "libmesh/dataset_manifest.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/image_io.h"
#include "libmesh/json_io.h"
#include "libmesh/ply_io.h"
#include "libmesh/point_cloud.h"
#include "tests/support/test_support.h"

namespace meshloc::testing {

inline constexpr int kFixtureWidth = 32;
inline constexpr int kFixtureHeight = 24;

inline void WriteJpeg(const std::filesystem::path& path, int width = kFixtureWidth, int height = kFixtureHeight) {
  std::filesystem::create_directories(path.parent_path());
  mesh::ImageU8 image(width, height, 3);
  for (size_t i = 0; i < image.pixels.size(); ++i) image.pixels[i] = static_cast<uint8_t>((i * 37) % 251);
  mesh::WriteImage(image, path.string());
}

inline Rigid3 FixturePose(int i) {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d(0.3, 1.0, 0.2).normalized()));
  return Rigid3(q, Eigen::Vector3d(0.5 * i, -0.25 * i, 1.0 + i));
}

// A model of PINHOLE camera 1 (the fixture size) and one image per name.
inline mesh::ColmapModel FixtureModel(const std::vector<std::string>& names) {
  mesh::ColmapModel model;
  model.cameras[1] = Camera::Create(CameraModelId::kPinhole, kFixtureWidth, kFixtureHeight, {30, 30, 16, 12}, 1);
  for (size_t i = 0; i < names.size(); ++i) {
    mesh::ColmapImage image;
    image.image_id = static_cast<uint32_t>(i + 1);
    image.camera_id = 1;
    image.name = names[i];
    image.cam_from_world = FixturePose(static_cast<int>(i));
    model.images[image.image_id] = image;
  }
  return model;
}

inline Camera FixtureQueryCamera() {
  return Camera::Create(CameraModelId::kSimpleRadial, kFixtureWidth, kFixtureHeight, {28, 16, 12, -0.03});
}

// An oriented point cloud with `n` points and, if `vis`, its .vis file.
inline void WriteFusedPly(const std::filesystem::path& path, size_t n, bool vis) {
  std::filesystem::create_directories(path.parent_path());
  mesh::PointCloud cloud;
  for (size_t i = 0; i < n; ++i) {
    cloud.positions.push_back({float(i), 1.0f, 2.0f});
    cloud.normals.push_back({0.0f, 0.0f, 1.0f});
  }
  cloud.visibility_offsets.push_back(0);
  for (size_t i = 0; i < n; ++i) {
    cloud.visible_images.push_back(0);
    cloud.visible_images.push_back(1);
    cloud.visibility_offsets.push_back(cloud.visible_images.size());
  }
  mesh::WritePlyPointCloud(cloud, path.string());
  if (vis) mesh::WriteVisibility(cloud, path.string() + ".vis");
}

// A triangle mesh PLY (two triangles) with vertex colors.
inline void WriteMeshPly(const std::filesystem::path& path) {
  std::filesystem::create_directories(path.parent_path());
  WriteTextFile(path.string(),
                "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                "property uchar red\nproperty uchar green\nproperty uchar blue\nelement face 2\n"
                "property list uchar int vertex_indices\nend_header\n"
                "0 0 0 255 0 0\n1 0 0 0 255 0\n1 1 0 0 0 255\n0 1 0 9 9 9\n3 0 1 2\n3 0 2 3\n");
}

// hloc's Aachen v1.1 layout: 3 database images, 2 day and 1 night query.
struct AachenSource {
  std::filesystem::path root;
  std::vector<std::string> db = {"db/1.jpg", "db/2.jpg", "db/3.jpg"};
  std::vector<std::string> day = {"query/day/milestone/2010-10-30_17-47-25_73.jpg",
                                  "query/day/nexus4/IMG_20130210_163023.jpg"};
  std::vector<std::string> night = {"query/night/nexus5x_additional_night/IMG_20170702_003514.jpg"};

  explicit AachenSource(const std::filesystem::path& dir) : root(dir) {
    const auto images = root / "images" / "images_upright";
    for (const auto* list : {&db, &day, &night}) {
      for (const std::string& name : *list) WriteJpeg(images / name);
    }
    std::filesystem::create_directories(root / "3D-models" / "aachen_v_1_1");
    mesh::WriteColmapModel(
        FixtureModel(db), (root / "3D-models" / "aachen_v_1_1").string(), mesh::ColmapModelFormat::kBinary);
    std::filesystem::create_directories(root / "queries");
    std::vector<mesh::QueryEntry> day_queries, night_queries;
    for (const std::string& name : day) day_queries.push_back({name, FixtureQueryCamera()});
    for (const std::string& name : night) night_queries.push_back({name, FixtureQueryCamera()});
    mesh::WriteQueryList(day_queries, (root / "queries" / "day_time_queries_with_intrinsics.txt").string());
    mesh::WriteQueryList(night_queries, (root / "queries" / "night_time_queries_with_intrinsics.txt").string());
  }
};

// 12 Scenes' pose file text (camera-to-world, 4 rows) as the dataset
// writes it: space-separated, one row a line.
inline std::string TwelveScenesPoseText(const Rigid3& world_from_cam) {
  const Eigen::Matrix<double, 3, 4> m = world_from_cam.ToMatrix();
  std::string text;
  char buffer[64];
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 4; ++c) {
      std::snprintf(buffer, sizeof(buffer), "%.17g ", m(r, c));
      text += buffer;
    }
    text += "\n";
  }
  return text + "0 0 0 1 \n";
}

inline std::string TwelveScenesInfoText(int num_frames) {
  return "m_versionNumber = 4\nm_sensorName = StructureSensor\nm_colorWidth = " + std::to_string(kFixtureWidth) +
         "\nm_colorHeight = " + std::to_string(kFixtureHeight) +
         "\nm_depthWidth = 16\nm_depthHeight = 12\nm_depthShift = 1000\n"
         "m_calibrationColorIntrinsic = 29.5 0 15.25 0 0 29.5 11.75 0 0 0 1 0 0 0 0 1 \n"
         "m_calibrationColorExtrinsic = 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1 \n"
         "m_calibrationDepthIntrinsic = 14 0 8 0 0 14 6 0 0 0 1 0 0 0 0 1 \n"
         "m_calibrationDepthExtrinsic = 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1 \n"
         "m_frames.size = " +
         std::to_string(num_frames) + "\n";
}

// <root>/apt1/kitchen as in apt1.zip: 6 frames, frames 0-1 test
// (split.txt), frame 4 with an INF pose (train), a colored mesh.
struct TwelveScenesSource {
  std::filesystem::path root;
  std::filesystem::path scene_dir;
  static constexpr int kFrames = 6;
  static constexpr int kTest = 2;
  static constexpr int kInfFrame = 4;

  explicit TwelveScenesSource(const std::filesystem::path& dir) : root(dir), scene_dir(dir / "apt1" / "kitchen") {
    const auto data = scene_dir / "data";
    std::filesystem::create_directories(data);
    WriteTextFile((scene_dir / "info.txt").string(), TwelveScenesInfoText(kFrames));
    WriteTextFile((scene_dir / "split.txt").string(),
                  "sequence0 [frames=" + std::to_string(kTest) + "]  [start=0 ; end=" + std::to_string(kTest - 1) +
                      "]\nsequence1 [frames=4]  [start=2 ; end=5]\n");
    for (int i = 0; i < kFrames; ++i) {
      char stem[32];
      std::snprintf(stem, sizeof(stem), "frame-%06d", i);
      WriteJpeg(data / (std::string(stem) + ".color.jpg"));
      WriteTextFile((data / (std::string(stem) + ".pose.txt")).string(),
                    i == kInfFrame ? "-INF -INF -INF -INF\n-INF -INF -INF -INF\n-INF -INF -INF -INF\n0 0 0 1\n"
                                   : TwelveScenesPoseText(FixturePose(i).Inverse()));
    }
    WriteMeshPly(scene_dir / "kitchen.ply");
  }
};

// A COLMAP dense workspace (image_undistorter layout: sparse/ + stereo/)
// with 3 images and a fused point cloud with visibility.
struct ColmapWorkspace {
  std::filesystem::path root;
  std::vector<std::string> names = {"a.jpg", "sub/b.jpg", "c.jpg"};

  explicit ColmapWorkspace(const std::filesystem::path& dir, bool undistorted = true) : root(dir) {
    for (const std::string& name : names) WriteJpeg(root / "images" / name);
    const auto sparse = undistorted ? root / "sparse" : root / "sparse" / "0";
    std::filesystem::create_directories(sparse);
    mesh::ColmapModel model = FixtureModel(names);
    if (!undistorted) model.cameras[1] = FixtureQueryCamera();
    model.cameras[1].camera_id = 1;
    mesh::WriteColmapModel(model, sparse.string(), mesh::ColmapModelFormat::kText);
    if (undistorted) std::filesystem::create_directories(root / "stereo" / "depth_maps");
    WriteFusedPly(root / "fused.ply", 5, true);
  }
};

// The shipped manifest data_manifests/<name>.json with its counts replaced:
// `edit` gets the JSON to change before it is parsed.
template <typename F>
mesh::DatasetManifest ShippedManifestWith(const std::string& name, F&& edit) {
  const std::string path = std::string(MESHLOC_SOURCE_DIR) + "/data_manifests/" + name + ".json";
  Json json = ReadJsonFile(path);
  edit(json);
  return mesh::ParseDatasetManifest(json, path);
}

// Sets items[id].count.equals.
inline void SetCount(Json& manifest, const std::string& id, int64_t value) {
  for (Json& item : manifest["items"]) {
    if (item["id"] == id) item["count"] = {{"equals", value}};
  }
}

}  // namespace meshloc::testing
