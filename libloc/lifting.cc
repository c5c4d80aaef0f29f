#include "libloc/lifting.h"

#include <algorithm>
#include <cmath>

#include "libmesh/error.h"
#include "librender/ray_queries.h"

namespace meshloc::loc {

std::string LiftingSourceToString(LiftingSource source) {
  switch (source) {
    case LiftingSource::kDepth:
      return "depth";
    case LiftingSource::kRaycast:
      return "raycast";
    case LiftingSource::kSfm:
      return "sfm";
  }
  return "unknown";
}

LiftingSource LiftingSourceFromString(const std::string& name) {
  if (name == "depth") return LiftingSource::kDepth;
  if (name == "raycast") return LiftingSource::kRaycast;
  if (name == "sfm") return LiftingSource::kSfm;
  throw Error({}, "unknown lifting source '" + name + "' (valid: depth, raycast, sfm)");
}

size_t LiftedKeypoints::NumValid() const {
  return size_t(std::count_if(valid.begin(), valid.end(), [](char v) { return v != 0; }));
}

std::vector<Eigen::Vector2d> ScaleKeypoints(const std::vector<Eigen::Vector2f>& keypoints,
                                            const std::vector<uint32_t>& indices,
                                            uint64_t from_width,
                                            uint64_t from_height,
                                            uint64_t to_width,
                                            uint64_t to_height,
                                            const ErrorLocation& where) {
  if (from_width == 0 && from_height == 0) {
    from_width = to_width;
    from_height = to_height;
  }
  ThrowUnless(from_width > 0 && from_height > 0 && to_width > 0 && to_height > 0,
              where,
              "image size " + std::to_string(from_width) + "x" + std::to_string(from_height) + " or " +
                  std::to_string(to_width) + "x" + std::to_string(to_height) + " is empty");
  const double sx = double(to_width) / double(from_width);
  const double sy = double(to_height) / double(from_height);
  // Each side was rounded to whole pixels when the image was resized, which
  // changes its scale by up to 0.5 / side (relative); allow both roundings
  // twice over.
  const double tolerance =
      sx * (1.0 / double(std::min(from_width, from_height)) + 1.0 / double(std::min(to_width, to_height)));
  ThrowUnless(std::abs(sx - sy) <= tolerance,
              where,
              "keypoints of a " + std::to_string(from_width) + "x" + std::to_string(from_height) +
                  " image do not scale to " + std::to_string(to_width) + "x" + std::to_string(to_height) +
                  " (different aspect ratio: not the same camera)");
  std::vector<Eigen::Vector2d> scaled;
  scaled.reserve(indices.size());
  for (const uint32_t i : indices) {
    ThrowUnless(
        i < keypoints.size(),
        where,
        "keypoint index " + std::to_string(i) + " out of range (" + std::to_string(keypoints.size()) + " keypoints)");
    const Eigen::Vector2f& k = keypoints[i];
    ThrowUnless(
        std::isfinite(k.x()) && std::isfinite(k.y()), where, "keypoint " + std::to_string(i) + " is not finite");
    scaled.emplace_back(double(k.x()) * sx, double(k.y()) * sy);
  }
  return scaled;
}

float InterpolateDepth(const mesh::DepthMap& depth, const Eigen::Vector2d& pixel) {
  const double width = double(depth.camera.width);
  const double height = double(depth.camera.height);
  if (!(pixel.x() >= 0.0 && pixel.x() <= width && pixel.y() >= 0.0 && pixel.y() <= height)) return 0.0f;
  // Pixel-centre coordinates: centre of pixel i is at i + 0.5, so the
  // continuous index is x - 0.5; clamping to [0, W - 1] makes the outer half
  // pixel use the border pixels.
  const double u = std::clamp(pixel.x() - 0.5, 0.0, width - 1.0);
  const double v = std::clamp(pixel.y() - 0.5, 0.0, height - 1.0);
  const int i0 = int(std::floor(u));
  const int j0 = int(std::floor(v));
  const int i1 = std::min(i0 + 1, int(depth.camera.width) - 1);
  const int j1 = std::min(j0 + 1, int(depth.camera.height) - 1);
  const double a = u - i0;
  const double b = v - j0;
  const float d00 = depth.At(i0, j0), d10 = depth.At(i1, j0);
  const float d01 = depth.At(i0, j1), d11 = depth.At(i1, j1);
  // A neighbour with zero weight (the keypoint on its row or column of
  // centres) does not take part, so a keypoint exactly at a pixel centre
  // depends on that pixel alone and returns exactly its depth.
  const bool use10 = a > 0.0, use01 = b > 0.0, use11 = a > 0.0 && b > 0.0;
  if (!(d00 > 0.0f) || (use10 && !(d10 > 0.0f)) || (use01 && !(d01 > 0.0f)) || (use11 && !(d11 > 0.0f))) {
    return 0.0f;
  }
  const double z = (1 - a) * (1 - b) * d00 + (use10 ? a * (1 - b) * d10 : 0.0) + (use01 ? (1 - a) * b * d01 : 0.0) +
                   (use11 ? a * b * d11 : 0.0);
  return float(z);
}

LiftedKeypoints LiftFromDepthMap(const mesh::DepthMap& depth,
                                 const std::vector<Eigen::Vector2d>& pixels,
                                 const std::string& source) {
  ThrowUnless(depth.z.size() == depth.camera.width * depth.camera.height,
              {source},
              "depth map holds " + std::to_string(depth.z.size()) + " values, expected " +
                  std::to_string(depth.camera.width) + " x " + std::to_string(depth.camera.height));
  LiftedKeypoints lifted;
  lifted.points_in_world.assign(pixels.size(), Eigen::Vector3d::Zero());
  lifted.valid.assign(pixels.size(), 0);
  const Rigid3 world_from_cam = depth.cam_from_world.Inverse();
  for (size_t i = 0; i < pixels.size(); ++i) {
    const float z = InterpolateDepth(depth, pixels[i]);
    if (!(z > 0.0f)) continue;
    const std::optional<Eigen::Vector2d> normalized = depth.camera.CamFromImg(pixels[i]);
    if (!normalized) continue;
    lifted.points_in_world[i] = world_from_cam * (Eigen::Vector3d(normalized->x(), normalized->y(), 1.0) * double(z));
    lifted.valid[i] = 1;
  }
  return lifted;
}

LiftedKeypoints LiftByRaycast(const render::Scene& scene,
                              const Camera& camera,
                              const Rigid3& cam_from_world,
                              const std::vector<Eigen::Vector2d>& pixels) {
  render::LiftOptions options;
  options.num_threads = 1;
  const std::vector<render::LiftedPoint> points = render::LiftPixels(scene, camera, cam_from_world, pixels, options);
  LiftedKeypoints lifted;
  lifted.points_in_world.resize(points.size());
  lifted.valid.resize(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    lifted.points_in_world[i] = points[i].point_in_world;
    lifted.valid[i] = points[i].hit ? 1 : 0;
  }
  return lifted;
}

LiftedKeypoints LiftFromSfmModel(const mesh::ColmapModel& model,
                                 const mesh::ColmapImage& image,
                                 const ImageFeatures& features,
                                 const std::vector<uint32_t>& indices,
                                 double max_keypoint_offset_px,
                                 const std::string& source) {
  const ErrorLocation where{source, -1, "image '" + image.name + "'"};
  ThrowUnless(features.keypoints.size() == image.points2D.size(),
              where,
              std::to_string(features.keypoints.size()) + " keypoints but the SfM model has " +
                  std::to_string(image.points2D.size()) + " points2D: the model was not built from these features");
  const auto camera_it = model.cameras.find(image.camera_id);
  ThrowUnless(
      camera_it != model.cameras.end(), where, "camera " + std::to_string(image.camera_id) + " not in the model");
  const Camera& camera = camera_it->second;
  const std::vector<Eigen::Vector2d> scaled = ScaleKeypoints(
      features.keypoints, indices, features.image_width, features.image_height, camera.width, camera.height, where);
  LiftedKeypoints lifted;
  lifted.points_in_world.assign(indices.size(), Eigen::Vector3d::Zero());
  lifted.valid.assign(indices.size(), 0);
  for (size_t k = 0; k < indices.size(); ++k) {
    const uint32_t i = indices[k];
    const double offset = (scaled[k] - image.points2D[i]).norm();
    ThrowUnless(offset <= max_keypoint_offset_px,
                where,
                "keypoint " + std::to_string(i) + " lies " + std::to_string(offset) + " px from the model's points2D[" +
                    std::to_string(i) + "]: the model was not built from these features");
    const uint64_t id = image.point3D_ids[i];
    if (id == mesh::kInvalidPoint3DId) continue;
    const auto point = model.points3D.find(id);
    if (point == model.points3D.end()) continue;
    lifted.points_in_world[k] = point->second.xyz;
    lifted.valid[k] = 1;
  }
  return lifted;
}

}  // namespace meshloc::loc
