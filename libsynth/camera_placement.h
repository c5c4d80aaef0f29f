// Where the synthetic photos are taken from: database and query cameras at
// human height on the open square, looking at the facades.
//
// A candidate view draws a walkable position, an eye height, a yaw (pointing
// away from the square's centre, +- yaw_spread_deg, so that cameras look at
// the buildings around it; uniform for free_yaw_fraction of the candidates),
// and small pitch and roll jitter. It is accepted
// when a 6 x 4 grid of probe rays over its field of view (render::IntersectRay)
// hits geometry for at least min_hit_fraction of the rays, the central ray
// hits within [min_view_depth_m, max_view_depth_m], and (database) it keeps
// db_min_spacing_m from every accepted database camera, or (query) it is no
// duplicate of a database view (IsDuplicateOfDatabase) and the caller's
// overlap score reaches query_min_overlap (so every query can be localized).
//
// Candidates are drawn from a counter-based hash of (seed, view, attempt)
// and tested in a fixed order on one thread, so the views depend only on the
// seed and the options.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "libmesh/camera.h"
#include "libmesh/json_io.h"
#include "libmesh/rigid3.h"
#include "librender/scene.h"
#include "libsynth/photo_model.h"

namespace meshloc::synth {

// Where cameras may stand, in the ground plane (world x, y in metres).
struct WalkableArea {
  Eigen::AlignedBox2f open_area;
  // True where a person can stand at (x, y) keeping clearance_m from every
  // obstacle; must accept every point it is asked about inside open_area
  // somewhere, or placement fails.
  std::function<bool(float x, float y, float clearance_m)> is_walkable;
};

struct CameraPlacementOptions {
  uint64_t random_seed = 1;
  int num_db = 200;             // database views; 1..5000
  int num_queries = 60;         // query views; 0..5000
  double night_fraction = 0.4;  // of the queries taken at night; [0, 1]

  // Database intrinsics: PINHOLE, this size, horizontal field of view drawn
  // uniformly from [db_fov_min_deg, db_fov_max_deg] per image.
  int db_width = 1024;
  int db_height = 768;
  double db_fov_min_deg = 55.0;
  double db_fov_max_deg = 70.0;

  // Query intrinsics: SIMPLE_RADIAL, a phone-like size (800x600, 960x720,
  // 1024x768, 1280x720 or portrait 600x800, 720x960) times query_size_scale,
  // the field of view of the long side drawn from [query_fov_min_deg,
  // query_fov_max_deg], k uniform in [-query_max_abs_k, query_max_abs_k]
  // (radial distortion actually applied to the rendered pixels), and the
  // principal point up to 1 % of the size off centre.
  double query_size_scale = 1.0;  // (0, 4]
  double query_fov_min_deg = 50.0;
  double query_fov_max_deg = 72.0;
  double query_max_abs_k = 0.06;

  // Pose: eye height above the ground, metres; uniform pitch (positive up)
  // and roll jitter, degrees; yaw within +- yaw_spread_deg of the direction
  // away from the square's centre.
  double eye_height_min_m = 1.5;
  double eye_height_max_m = 1.8;
  double pitch_max_deg = 6.0;
  double roll_max_deg = 2.5;
  double yaw_spread_deg = 75.0;
  // Fraction of the views whose yaw is uniform instead (they look across
  // the square, so its centre and props are seen too); [0, 1].
  double free_yaw_fraction = 0.3;
  double clearance_m = 1.0;  // distance kept from building and prop footprints

  double min_hit_fraction = 0.6;  // of the probe rays
  double min_view_depth_m = 4.0;  // central ray
  double max_view_depth_m = 90.0;
  double db_min_spacing_m = 1.5;  // between database camera centres

  // A query is a duplicate of a database view (and redrawn) when it stands
  // closer than query_min_distance_m to it, or closer than
  // query_near_distance_m while looking within query_min_angle_deg of its
  // viewing direction.
  double query_min_distance_m = 1.5;
  double query_near_distance_m = 4.0;
  double query_min_angle_deg = 15.0;
  double query_min_overlap = 0.15;  // best overlap with a database view

  int max_attempts_per_view = 400;

  // Throws meshloc::Error naming the bad field.
  void Check() const;
  Json ToJson() const;
};

struct PlacedView {
  std::string name;  // relative to images/: "db/0007.jpg", "query/night/0003.jpg"
  Camera camera;
  Rigid3 cam_from_world;
  LightingCondition condition = LightingCondition::kDay;
};

// The pose at `center` looking along yaw (counter-clockwise from +x),
// pitched up by pitch and rolled clockwise (in the image) by roll, degrees.
Rigid3 LookAtYawPitchRoll(const Eigen::Vector3d& center, double yaw_deg, double pitch_deg, double roll_deg);

// The viewing direction (camera +z) in the world frame.
Eigen::Vector3d ViewingDirection(const Rigid3& cam_from_world);

// The rule of CameraPlacementOptions' comment for query_min_distance_m.
bool IsDuplicateOfDatabase(const Rigid3& query,
                           const std::vector<PlacedView>& database,
                           const CameraPlacementOptions& options);

// options.num_db views named "db/%04d.jpg". Throws meshloc::Error naming
// the view when no acceptable candidate is found in max_attempts_per_view.
std::vector<PlacedView> PlaceDatabaseViews(const render::Scene& scene,
                                           const WalkableArea& area,
                                           const CameraPlacementOptions& options);

// Scores a candidate query by its best overlap with the database (see
// view_overlap.h); the caller owns the database depth.
using QueryOverlapFn = std::function<double(const Camera& camera, const Rigid3& cam_from_world)>;

// options.num_queries views: the first round((1 - night_fraction) n) are
// day queries "query/day/%04d.jpg", the rest night "query/night/%04d.jpg"
// (numbered within their condition). Throws like PlaceDatabaseViews.
std::vector<PlacedView> PlaceQueryViews(const render::Scene& scene,
                                        const WalkableArea& area,
                                        const std::vector<PlacedView>& database,
                                        const CameraPlacementOptions& options,
                                        const QueryOverlapFn& overlap);

}  // namespace meshloc::synth
