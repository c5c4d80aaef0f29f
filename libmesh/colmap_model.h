// COLMAP sparse models (cameras, images, points3D) in text and binary form,
// byte-compatible with what `colmap model_converter` reads and writes.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "libmesh/camera.h"
#include "libmesh/rigid3.h"

namespace meshloc::mesh {

inline constexpr uint64_t kInvalidPoint3DId = std::numeric_limits<uint64_t>::max();

struct ColmapImage {
  uint32_t image_id = 0;
  uint32_t camera_id = 0;
  std::string name;      // relative to the dataset's images/ folder
  Rigid3 cam_from_world;
  std::vector<Eigen::Vector2d> points2D;  // pixels (COLMAP convention)
  std::vector<uint64_t> point3D_ids;      // kInvalidPoint3DId where untriangulated
};

struct TrackElement {
  uint32_t image_id = 0;
  uint32_t point2D_idx = 0;
};

struct ColmapPoint3D {
  uint64_t point3D_id = 0;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  std::array<uint8_t, 3> color{0, 0, 0};
  double error = -1.0;  // mean reprojection error in pixels; -1 if unknown
  std::vector<TrackElement> track;
};

// Ordered maps so that writing is deterministic and matches COLMAP's id order.
struct ColmapModel {
  std::map<uint32_t, Camera> cameras;
  std::map<uint32_t, ColmapImage> images;
  std::map<uint64_t, ColmapPoint3D> points3D;

  // Image id by name; throws meshloc::Error if absent.
  const ColmapImage& ImageByName(const std::string& name) const;
  const ColmapImage* FindImageByName(const std::string& name) const;

  // Every image's camera exists, every track references an existing image
  // and 2D point, and point3D_ids of observations are consistent. Throws
  // meshloc::Error naming `source` and the element.
  void Validate(const std::string& source) const;
};

enum class ColmapModelFormat { kText, kBinary };

// Reads cameras/images/points3D.{txt,bin} from `folder`; picks binary when
// all .bin files exist, else text. A missing points3D file is an error.
ColmapModel ReadColmapModel(const std::string& folder);
ColmapModel ReadColmapModelText(const std::string& folder);
ColmapModel ReadColmapModelBinary(const std::string& folder);

// Writes the three files into `folder` (which must exist), each atomically.
void WriteColmapModel(const ColmapModel& model, const std::string& folder, ColmapModelFormat format);

}  // namespace meshloc::mesh
