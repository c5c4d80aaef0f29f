// A tiny localization problem for the lifting / strategy / localizer tests:
// a box room (a mesh), database cameras with a COLMAP model, query cameras,
// and features / matches made by projecting points sampled on the walls
// (visibility checked by ray casting), with noise and wrong matches.
#pragma once

#include <Eigen/Geometry>
#include <map>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include "libloc/features.h"
#include "libmesh/camera.h"
#include "libmesh/colmap_model.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/mesh.h"
#include "libmesh/rigid3.h"
#include "librender/ray_queries.h"
#include "librender/scene.h"
#include "tests/librender/test_scenes.h"

namespace meshloc::loc::testing {

// The camera at `center` looking at `target`, world +z up (image y down).
inline Rigid3 LookAt(const Eigen::Vector3d& center, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - center).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d(0, 0, -1).cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r;
  r.row(0) = x;
  r.row(1) = y;
  r.row(2) = z;
  return Rigid3(Eigen::Quaterniond(r), -r * center);
}

// The inside of the box [-4, 4] x [-4, 4] x [-2, 2]: six walls, 4 x 4 quads each.
inline mesh::Mesh MakeRoom() {
  using render::test_scenes::Append;
  using render::test_scenes::MakeGrid;
  mesh::Mesh room;
  auto add = [&room](const mesh::Mesh& grid, const Eigen::Matrix3f& rotation) {
    mesh::Mesh g = grid;
    for (auto& p : g.positions) p = rotation * p;
    Append(g, &room);
  };
  const Eigen::Matrix3f identity = Eigen::Matrix3f::Identity();
  add(MakeGrid(-4, 4, -4, 4, 2, 4), identity);   // ceiling z = 2
  add(MakeGrid(-4, 4, -4, 4, -2, 4), identity);  // floor z = -2
  // Walls x = +-4: grid in (y, z) at "height" x, via the cyclic rotation (x, y, z) -> (z, x, y).
  Eigen::Matrix3f to_x;
  to_x << 0, 0, 1, 1, 0, 0, 0, 1, 0;
  add(MakeGrid(-4, 4, -2, 2, 4, 4), to_x);
  add(MakeGrid(-4, 4, -2, 2, -4, 4), to_x);
  // Walls y = +-4: (x, y, z) -> (x, z, y) maps the grid's height onto y.
  Eigen::Matrix3f to_y;
  to_y << 1, 0, 0, 0, 0, 1, 0, 1, 0;
  add(MakeGrid(-4, 4, -2, 2, 4, 4), to_y);
  add(MakeGrid(-4, 4, -2, 2, -4, 4), to_y);
  return room;
}

struct SyntheticView {
  std::string name;
  Camera camera;
  Rigid3 cam_from_world;
  ImageFeatures features;              // keypoints in pixels of `camera`, or of the features' own size
  std::vector<int> point_of_keypoint;  // index into SyntheticScene::points
};

struct SyntheticScene {
  mesh::Mesh room;
  std::vector<Eigen::Vector3d> points;  // on the walls
  std::vector<SyntheticView> db;
  std::vector<SyntheticView> queries;
  // matches[(query, db)] in hloc's matches0 form.
  std::map<std::pair<std::string, std::string>, PairMatches> matches;
  std::vector<mesh::ImagePair> pairs;

  mesh::ColmapModel Model() const {
    mesh::ColmapModel model;
    for (size_t i = 0; i < db.size(); ++i) {
      Camera c = db[i].camera;
      c.camera_id = uint32_t(i + 1);
      model.cameras[c.camera_id] = c;
      mesh::ColmapImage image;
      image.image_id = uint32_t(i + 1);
      image.camera_id = c.camera_id;
      image.name = db[i].name;
      image.cam_from_world = db[i].cam_from_world;
      model.images[image.image_id] = image;
    }
    return model;
  }
  std::vector<mesh::QueryEntry> QueryList() const {
    std::vector<mesh::QueryEntry> list;
    for (const SyntheticView& q : queries) list.push_back({q.name, q.camera});
    return list;
  }
  std::vector<mesh::PoseEntry> GroundTruth() const {
    std::vector<mesh::PoseEntry> gt;
    for (const SyntheticView& q : queries) gt.push_back({q.name, q.cam_from_world});
    return gt;
  }
};

struct SyntheticSceneOptions {
  int num_points = 1500;
  int num_queries = 2;
  int num_db = 5;
  double noise_px = 0.5;
  double outlier_ratio = 0.2;   // of the query-db matches, replaced by random db keypoints
  int db_feature_max_side = 0;  // db keypoints stored at this max side (0 = full size)
  uint64_t seed = 1;
};

// Cameras inside the room looking at the +x wall; db cameras spread 0.6 m
// around the queries.
inline SyntheticScene MakeSyntheticScene(const SyntheticSceneOptions& o, const render::Scene& scene) {
  SyntheticScene s;
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> uy(-4, 4), uz(-2, 2), unit(0, 1);
  std::normal_distribution<double> noise(0, o.noise_px);
  // Points on the +x wall and the parts of floor / ceiling / side walls near it.
  for (int i = 0; i < o.num_points; ++i) {
    const double r = unit(rng);
    if (r < 0.7) {
      s.points.emplace_back(4.0, uy(rng), uz(rng));
    } else if (r < 0.85) {
      s.points.emplace_back(1 + 3 * unit(rng), uy(rng), unit(rng) < 0.5 ? 2.0 : -2.0);
    } else {
      s.points.emplace_back(1 + 3 * unit(rng), unit(rng) < 0.5 ? 4.0 : -4.0, uz(rng));
    }
  }
  const Camera camera = Camera::Create(CameraModelId::kPinhole, 640, 480, {400, 400, 320, 240});
  auto make_view = [&](const std::string& name, const Eigen::Vector3d& center, const Eigen::Vector3d& target) {
    SyntheticView v;
    v.name = name;
    v.camera = camera;
    v.cam_from_world = LookAt(center, target);
    // Visibility: the point projects into the image and is the first hit.
    std::vector<Eigen::Vector2d> pixels;
    std::vector<int> ids;
    for (size_t k = 0; k < s.points.size(); ++k) {
      const Eigen::Vector3d pc = v.cam_from_world * s.points[k];
      const auto px = camera.ProjectPoint(pc);
      if (!px || px->x() < 1 || px->y() < 1 || px->x() > camera.width - 1 || px->y() > camera.height - 1) continue;
      pixels.push_back(*px);
      ids.push_back(int(k));
    }
    const auto hits = render::LiftPixels(scene, camera, v.cam_from_world, pixels);
    for (size_t k = 0; k < pixels.size(); ++k) {
      if (!hits[k].hit || (hits[k].point_in_world - s.points[size_t(ids[k])]).norm() > 1e-3) continue;
      const Eigen::Vector2d noisy = pixels[k] + Eigen::Vector2d(noise(rng), noise(rng));
      v.features.keypoints.push_back(noisy.cast<float>());
      v.point_of_keypoint.push_back(ids[k]);
    }
    v.features.image_width = int(camera.width);
    v.features.image_height = int(camera.height);
    return v;
  };
  std::uniform_real_distribution<double> jitter(-0.6, 0.6);
  for (int q = 0; q < o.num_queries; ++q) {
    const Eigen::Vector3d c(-1.0 + 0.4 * q, 0.3 * q, 0.1 * q);
    s.queries.push_back(make_view("query/q" + std::to_string(q) + ".jpg", c, Eigen::Vector3d(4, 0.5 * q, 0)));
  }
  for (int d = 0; d < o.num_db; ++d) {
    const Eigen::Vector3d c(-1.0 + jitter(rng), jitter(rng), 0.5 * jitter(rng));
    const Eigen::Vector3d target(4, jitter(rng), 0.5 * jitter(rng));
    s.db.push_back(make_view("db/d" + std::to_string(d) + ".jpg", c, target));
  }
  for (const SyntheticView& q : s.queries) {
    for (const SyntheticView& d : s.db) {
      std::map<int, int> db_keypoint_of_point;
      for (size_t k = 0; k < d.point_of_keypoint.size(); ++k) db_keypoint_of_point[d.point_of_keypoint[k]] = int(k);
      PairMatches m;
      m.matches0.assign(q.features.keypoints.size(), -1);
      std::uniform_int_distribution<int> any_db(0, std::max(int(d.features.keypoints.size()) - 1, 0));
      for (size_t k = 0; k < q.point_of_keypoint.size(); ++k) {
        const auto it = db_keypoint_of_point.find(q.point_of_keypoint[k]);
        if (it == db_keypoint_of_point.end()) continue;
        m.matches0[k] = unit(rng) < o.outlier_ratio ? any_db(rng) : it->second;
      }
      s.matches[{q.name, d.name}] = m;
      s.pairs.emplace_back(q.name, d.name);
    }
  }
  if (o.db_feature_max_side > 0) {
    for (SyntheticView& d : s.db) {
      const Camera small = d.camera.RescaledToMaxSide(uint64_t(o.db_feature_max_side));
      const float sx = float(small.width) / float(d.camera.width);
      const float sy = float(small.height) / float(d.camera.height);
      for (auto& k : d.features.keypoints) k = Eigen::Vector2f(k.x() * sx, k.y() * sy);
      d.features.image_width = int(small.width);
      d.features.image_height = int(small.height);
    }
  }
  return s;
}

}  // namespace meshloc::loc::testing
