#include "libsynth/camera_placement.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>

#include "libmesh/error.h"
#include "libsynth/synth_random.h"

namespace meshloc::synth {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

void CheckRange(double value, double lo, double hi, const char* field) {
  ThrowUnless(std::isfinite(value) && value >= lo && value <= hi,
              {"", -1, field},
              "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + std::to_string(value));
}

std::string Numbered(const char* format, int index) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), format, index);
  return buffer;
}

// The probe test of the file comment (pinhole rays of the camera's
// intrinsics; distortion moves them by a few pixels, which does not matter
// for a coverage test).
bool ProbeView(const render::Scene& scene,
               const Camera& camera,
               const Rigid3& cam_from_world,
               const CameraPlacementOptions& options) {
  const Eigen::Matrix3f world_from_cam = cam_from_world.rotation.toRotationMatrix().transpose().cast<float>();
  const mesh::Vec3f origin = CameraCenter(cam_from_world).cast<float>();
  const double fx = camera.FocalLengthX(), fy = camera.FocalLengthY();
  const double cx = camera.PrincipalPointX(), cy = camera.PrincipalPointY();
  constexpr int kCols = 6, kRows = 4;
  int hits = 0;
  for (int j = 0; j < kRows; ++j) {
    for (int i = 0; i < kCols; ++i) {
      const double px = (i + 0.5) * static_cast<double>(camera.width) / kCols;
      const double py = (j + 0.5) * static_cast<double>(camera.height) / kRows;
      const mesh::Vec3f dir =
          world_from_cam * mesh::Vec3f(static_cast<float>((px - cx) / fx), static_cast<float>((py - cy) / fy), 1.0f);
      float t, u, v;
      hits += render::IntersectRay(scene, origin, dir, 0.0f, std::numeric_limits<float>::infinity(), &t, &u, &v) !=
              render::kNoHit;
    }
  }
  if (hits < options.min_hit_fraction * kCols * kRows) return false;
  float t, u, v;
  const mesh::Vec3f forward = world_from_cam * mesh::Vec3f(0.0f, 0.0f, 1.0f);
  if (render::IntersectRay(scene, origin, forward, 0.0f, std::numeric_limits<float>::infinity(), &t, &u, &v) ==
      render::kNoHit) {
    return false;
  }
  return t >= options.min_view_depth_m && t <= options.max_view_depth_m;
}

// A pose candidate drawn from `rng` inside the area; false when the drawn
// position is not walkable.
bool DrawPose(const WalkableArea& area, const CameraPlacementOptions& options, CounterRng* rng, Rigid3* pose) {
  const Eigen::Vector2f lo = area.open_area.min(), hi = area.open_area.max();
  const double x = rng->Uniform(lo.x(), hi.x());
  const double y = rng->Uniform(lo.y(), hi.y());
  const double height = rng->Uniform(options.eye_height_min_m, options.eye_height_max_m);
  const double spread = rng->Uniform(-options.yaw_spread_deg, options.yaw_spread_deg);
  const double free_yaw = rng->Uniform(0.0, 360.0);
  const bool free = rng->Uniform() < options.free_yaw_fraction;
  // Slightly more often up than down: people photograph facades.
  const double pitch = rng->Uniform(-0.5, 1.0) * options.pitch_max_deg;
  const double roll = rng->Uniform(-options.roll_max_deg, options.roll_max_deg);
  if (!area.is_walkable(static_cast<float>(x), static_cast<float>(y), static_cast<float>(options.clearance_m))) {
    return false;
  }
  const Eigen::Vector2d from_centre = Eigen::Vector2d(x, y) - area.open_area.center().cast<double>();
  // Within a metre of the centre there is no "away"; any direction will do.
  const double yaw =
      !free && from_centre.norm() > 1.0 ? std::atan2(from_centre.y(), from_centre.x()) / kDegToRad + spread : free_yaw;
  *pose = LookAtYawPitchRoll(Eigen::Vector3d(x, y, height), yaw, pitch, roll);
  return true;
}

Camera QueryCamera(const CameraPlacementOptions& options, int index) {
  CounterRng rng(options.random_seed, RandomPurpose::kQueryIntrinsics, static_cast<uint64_t>(index));
  static constexpr std::array<std::array<int, 2>, 6> kSizes = {
      {{800, 600}, {960, 720}, {1024, 768}, {1280, 720}, {600, 800}, {720, 960}}};
  const auto& size = kSizes[rng.Index(kSizes.size())];
  // Even sizes keep the principal point at a half-pixel-free centre.
  const auto scaled = [&](int s) { return std::max<int64_t>(16, 2 * std::lround(s * options.query_size_scale / 2.0)); };
  const int64_t width = scaled(size[0]), height = scaled(size[1]);
  const double fov = rng.Uniform(options.query_fov_min_deg, options.query_fov_max_deg);
  const double f = 0.5 * static_cast<double>(std::max(width, height)) / std::tan(0.5 * fov * kDegToRad);
  const double cx = 0.5 * width * (1.0 + rng.Uniform(-0.02, 0.02));
  const double cy = 0.5 * height * (1.0 + rng.Uniform(-0.02, 0.02));
  double k = rng.Uniform(-options.query_max_abs_k, options.query_max_abs_k);
  // Every pixel must unproject (the renderer marks pixels outside the
  // distortion's invertible domain as misses); halve k until the corners do.
  for (int tries = 0; tries < 30; ++tries) {
    const Camera camera = Camera::Create(
        CameraModelId::kSimpleRadial, static_cast<uint64_t>(width), static_cast<uint64_t>(height), {f, cx, cy, k});
    bool ok = true;
    for (const Eigen::Vector2d& corner : {Eigen::Vector2d(0, 0),
                                          Eigen::Vector2d(width, 0),
                                          Eigen::Vector2d(0, height),
                                          Eigen::Vector2d(width, height)}) {
      ok = ok && camera.CamFromImg(corner).has_value();
    }
    if (ok) return camera;
    k *= 0.5;
  }
  return Camera::Create(
      CameraModelId::kSimpleRadial, static_cast<uint64_t>(width), static_cast<uint64_t>(height), {f, cx, cy, 0.0});
}

}  // namespace

void CameraPlacementOptions::Check() const {
  CheckRange(num_db, 1, 5000, "num_db");
  CheckRange(num_queries, 0, 5000, "num_queries");
  CheckRange(night_fraction, 0.0, 1.0, "night_fraction");
  CheckRange(db_width, 16, 8192, "db_width");
  CheckRange(db_height, 16, 8192, "db_height");
  CheckRange(db_fov_min_deg, 10.0, 150.0, "db_fov_min_deg");
  CheckRange(db_fov_max_deg, db_fov_min_deg, 150.0, "db_fov_max_deg");
  CheckRange(query_size_scale, 0.02, 4.0, "query_size_scale");
  CheckRange(query_fov_min_deg, 10.0, 150.0, "query_fov_min_deg");
  CheckRange(query_fov_max_deg, query_fov_min_deg, 150.0, "query_fov_max_deg");
  CheckRange(query_max_abs_k, 0.0, 0.5, "query_max_abs_k");
  CheckRange(eye_height_min_m, 0.1, 100.0, "eye_height_min_m");
  CheckRange(eye_height_max_m, eye_height_min_m, 100.0, "eye_height_max_m");
  CheckRange(pitch_max_deg, 0.0, 60.0, "pitch_max_deg");
  CheckRange(roll_max_deg, 0.0, 45.0, "roll_max_deg");
  CheckRange(yaw_spread_deg, 0.0, 180.0, "yaw_spread_deg");
  CheckRange(free_yaw_fraction, 0.0, 1.0, "free_yaw_fraction");
  CheckRange(clearance_m, 0.0, 50.0, "clearance_m");
  CheckRange(min_hit_fraction, 0.0, 1.0, "min_hit_fraction");
  CheckRange(min_view_depth_m, 0.0, 1e4, "min_view_depth_m");
  CheckRange(max_view_depth_m, min_view_depth_m, 1e5, "max_view_depth_m");
  CheckRange(db_min_spacing_m, 0.0, 1e3, "db_min_spacing_m");
  CheckRange(query_min_distance_m, 0.0, 1e3, "query_min_distance_m");
  CheckRange(query_near_distance_m, query_min_distance_m, 1e3, "query_near_distance_m");
  CheckRange(query_min_angle_deg, 0.0, 180.0, "query_min_angle_deg");
  CheckRange(query_min_overlap, 0.0, 1.0, "query_min_overlap");
  CheckRange(max_attempts_per_view, 1, 1000000, "max_attempts_per_view");
}

Json CameraPlacementOptions::ToJson() const {
  return Json{{"random_seed", random_seed},
              {"num_db", num_db},
              {"num_queries", num_queries},
              {"night_fraction", night_fraction},
              {"db_width", db_width},
              {"db_height", db_height},
              {"db_fov_min_deg", db_fov_min_deg},
              {"db_fov_max_deg", db_fov_max_deg},
              {"query_size_scale", query_size_scale},
              {"query_fov_min_deg", query_fov_min_deg},
              {"query_fov_max_deg", query_fov_max_deg},
              {"query_max_abs_k", query_max_abs_k},
              {"eye_height_min_m", eye_height_min_m},
              {"eye_height_max_m", eye_height_max_m},
              {"pitch_max_deg", pitch_max_deg},
              {"roll_max_deg", roll_max_deg},
              {"yaw_spread_deg", yaw_spread_deg},
              {"free_yaw_fraction", free_yaw_fraction},
              {"clearance_m", clearance_m},
              {"min_hit_fraction", min_hit_fraction},
              {"min_view_depth_m", min_view_depth_m},
              {"max_view_depth_m", max_view_depth_m},
              {"db_min_spacing_m", db_min_spacing_m},
              {"query_min_distance_m", query_min_distance_m},
              {"query_near_distance_m", query_near_distance_m},
              {"query_min_angle_deg", query_min_angle_deg},
              {"query_min_overlap", query_min_overlap},
              {"max_attempts_per_view", max_attempts_per_view}};
}

Rigid3 LookAtYawPitchRoll(const Eigen::Vector3d& center, double yaw_deg, double pitch_deg, double roll_deg) {
  const double yaw = yaw_deg * kDegToRad, pitch = pitch_deg * kDegToRad, roll = roll_deg * kDegToRad;
  const Eigen::Vector3d forward(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw), std::sin(pitch));
  // Camera x right, y down, z forward: right = forward x up, down = forward x right.
  const Eigen::Vector3d right0 = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d down0 = forward.cross(right0);
  const Eigen::Vector3d right = std::cos(roll) * right0 + std::sin(roll) * down0;
  const Eigen::Vector3d down = -std::sin(roll) * right0 + std::cos(roll) * down0;
  Eigen::Matrix3d world_from_cam;
  world_from_cam << right, down, forward;
  Eigen::Quaterniond cam_from_world(world_from_cam.transpose());
  cam_from_world.normalize();
  return PoseFromCenter(cam_from_world, center);
}

Eigen::Vector3d ViewingDirection(const Rigid3& cam_from_world) {
  return cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitZ();
}

bool IsDuplicateOfDatabase(const Rigid3& query,
                           const std::vector<PlacedView>& database,
                           const CameraPlacementOptions& options) {
  const Eigen::Vector3d center = CameraCenter(query);
  const Eigen::Vector3d direction = ViewingDirection(query);
  const double cos_min_angle = std::cos(options.query_min_angle_deg * kDegToRad);
  for (const PlacedView& db : database) {
    const double distance = (CameraCenter(db.cam_from_world) - center).norm();
    if (distance < options.query_min_distance_m) return true;
    if (distance < options.query_near_distance_m &&
        ViewingDirection(db.cam_from_world).dot(direction) > cos_min_angle) {
      return true;
    }
  }
  return false;
}

std::vector<PlacedView> PlaceDatabaseViews(const render::Scene& scene,
                                           const WalkableArea& area,
                                           const CameraPlacementOptions& options) {
  options.Check();
  ThrowUnless(static_cast<bool>(area.is_walkable), {"", -1, "area"}, "no walkability test given");
  std::vector<PlacedView> views;
  views.reserve(options.num_db);
  for (int i = 0; i < options.num_db; ++i) {
    bool placed = false;
    for (int attempt = 0; attempt < options.max_attempts_per_view && !placed; ++attempt) {
      CounterRng rng(options.random_seed, RandomPurpose::kDbCamera, static_cast<uint64_t>(i), attempt);
      const double fov = rng.Uniform(options.db_fov_min_deg, options.db_fov_max_deg);
      Rigid3 pose;
      if (!DrawPose(area, options, &rng, &pose)) continue;
      // The spacing relaxes linearly over the attempts, so a crowded square
      // still gets its views (closer together) instead of failing.
      const double spacing =
          options.db_min_spacing_m * (1.0 - static_cast<double>(attempt) / options.max_attempts_per_view);
      const Eigen::Vector3d center = CameraCenter(pose);
      const bool crowded = std::any_of(views.begin(), views.end(), [&](const PlacedView& v) {
        return (CameraCenter(v.cam_from_world) - center).head<2>().norm() < spacing;
      });
      if (crowded) continue;
      const double f = 0.5 * options.db_width / std::tan(0.5 * fov * kDegToRad);
      const Camera camera = Camera::Create(CameraModelId::kPinhole,
                                           static_cast<uint64_t>(options.db_width),
                                           static_cast<uint64_t>(options.db_height),
                                           {f, f, 0.5 * options.db_width, 0.5 * options.db_height},
                                           static_cast<uint32_t>(i + 1));
      if (!ProbeView(scene, camera, pose, options)) continue;
      views.push_back({Numbered("db/%04d.jpg", i), camera, pose, LightingCondition::kDay});
      placed = true;
    }
    ThrowUnless(placed,
                {"", -1, "db view " + std::to_string(i)},
                "no acceptable camera position found in " + std::to_string(options.max_attempts_per_view) +
                    " attempts (is the open area walkable and surrounded by geometry?)");
  }
  return views;
}

std::vector<PlacedView> PlaceQueryViews(const render::Scene& scene,
                                        const WalkableArea& area,
                                        const std::vector<PlacedView>& database,
                                        const CameraPlacementOptions& options,
                                        const QueryOverlapFn& overlap) {
  options.Check();
  ThrowUnless(static_cast<bool>(area.is_walkable), {"", -1, "area"}, "no walkability test given");
  const int num_night = static_cast<int>(std::lround(options.night_fraction * options.num_queries));
  const int num_day = options.num_queries - num_night;
  std::vector<PlacedView> views;
  views.reserve(options.num_queries);
  for (int q = 0; q < options.num_queries; ++q) {
    const bool night = q >= num_day;
    Camera camera = QueryCamera(options, q);
    camera.camera_id = static_cast<uint32_t>(q + 1);
    bool placed = false;
    for (int attempt = 0; attempt < options.max_attempts_per_view && !placed; ++attempt) {
      CounterRng rng(options.random_seed, RandomPurpose::kQueryCamera, static_cast<uint64_t>(q), attempt);
      Rigid3 pose;
      if (!DrawPose(area, options, &rng, &pose)) continue;
      if (IsDuplicateOfDatabase(pose, database, options)) continue;
      if (!ProbeView(scene, camera, pose, options)) continue;
      if (overlap && overlap(camera, pose) < options.query_min_overlap) continue;
      const std::string name =
          night ? Numbered("query/night/%04d.jpg", q - num_day) : Numbered("query/day/%04d.jpg", q);
      views.push_back({name, camera, pose, night ? LightingCondition::kNight : LightingCondition::kDay});
      placed = true;
    }
    ThrowUnless(placed,
                {"", -1, "query view " + std::to_string(q)},
                "no acceptable camera position found in " + std::to_string(options.max_attempts_per_view) +
                    " attempts (too few database views to overlap, or query_min_distance_m too large?)");
  }
  return views;
}

}  // namespace meshloc::synth
