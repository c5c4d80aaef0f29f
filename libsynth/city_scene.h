// The ground-truth scene of the synthetic dataset: a procedural town square.
//
// A square of `square_size_m` x `square_size_m` metres (metric, z up, ground
// at z = 0, the square centred on the origin) paved with stone, surrounded by
// 8-16 buildings whose facades carry real geometric relief (windows recessed
// into the wall, doors, ledges and cornices, gabled or hipped roofs with
// chimneys) and procedural textures (bricks, plaster, paving; several octaves
// of hash-based noise, per-brick colour variation, stains and cracks) so that
// local features find many distinct keypoints. Props stand on the square: a
// fountain, columns, benches, trees (trunk + crown) and street lamps.
//
// Determinism: every random choice is drawn from a counter-based hash of
// (random_seed, purpose, index) and every texel from a hash of its
// coordinates, so the same options give byte-identical meshes and textures
// whatever `num_threads` is (textures are filled in parallel over rows with
// TBB; geometry is built serially, building by building, in a fixed order).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "libmesh/image_io.h"
#include "libmesh/json_io.h"
#include "libmesh/mesh.h"

namespace meshloc::synth {

struct CitySceneOptions {
  uint64_t random_seed = 1;
  // Side of the square area in metres (buildings stand around/inside its
  // border); 40..400.
  double square_size_m = 100.0;
  // Buildings around the square; 8..16.
  int num_buildings = 12;
  // Texture resolution on facades and ground, metres per texel; 0.005..0.5.
  double texel_size_m = 0.03;
  // Target edge length of the geometric relief in metres (walls, roofs and
  // ground are subdivided to about this size); smaller = more triangles;
  // 0.05..5.
  double tessellation_m = 0.25;
  // Threads for texture synthesis; 0 = all cores. The output is identical
  // for any value.
  int num_threads = 0;

  // Throws meshloc::Error naming the bad field.
  void Check() const;
  Json ToJson() const;
  // "tiny" (tests: builds in well under 2 s) or "default" (the dataset of
  // `make demo`); throws meshloc::Error naming an unknown preset.
  static CitySceneOptions Preset(const std::string& name);
};

// A footprint that cameras must keep clear of, in the ground plane (world
// x, y in metres): an oriented rectangle (half_extents > 0) or, when
// `radius` > 0, a disc.
struct Obstacle2D {
  Eigen::Vector2f center = Eigen::Vector2f::Zero();
  Eigen::Vector2f half_extents = Eigen::Vector2f::Zero();  // along the rotated axes
  float angle_rad = 0.0f;                                  // rotation of the rectangle about +z
  float radius = 0.0f;                                     // > 0: a disc instead of a rectangle
  // Distance from (x, y) to the footprint; 0 inside it.
  float Distance(float x, float y) const;
};

struct CityScene {
  // Metric, z up, ground at z = 0. Carries normals, vertex colors (the mean
  // albedo of the texels the vertex's faces cover), wedge_uvs, face_texture
  // and textures (paths "textures/<k>.png", relative to the scene's folder).
  mesh::Mesh mesh;
  // RGB, parallel to mesh.textures.
  std::vector<mesh::ImageU8> texture_images;
  // Light sources of the street lamps (night lighting), world frame, metres.
  std::vector<Eigen::Vector3f> lamp_positions;
  // The open square where people (cameras) stand, world x, y in metres.
  Eigen::AlignedBox2f open_area;
  // Footprints of every building, prop and tree (IsWalkable).
  std::vector<Obstacle2D> obstacles;
  int num_buildings = 0;
  int num_props = 0;
  // Wall time of each phase of BuildCityScene, seconds.
  double geometry_seconds = 0.0;
  double texture_seconds = 0.0;
  double color_seconds = 0.0;
  // Echo of the options that built the scene.
  Json options_json;

  // True where a camera at (x, y), human height, stands in free space:
  // inside open_area, at least `clearance_m` from every building, prop and
  // tree footprint.
  bool IsWalkable(float x, float y, float clearance_m = 0.5f) const;

  // {"vertices", "faces", "buildings", "props", "lamps", "textures",
  //  "texels", "geometry_seconds", "texture_seconds", "color_seconds",
  //  "options"}.
  Json StatsJson() const;
};

// Throws meshloc::Error for options that fail Check().
CityScene BuildCityScene(const CitySceneOptions& options);

// Writes <dir>/scene.ply (binary little-endian PLY with wedge UVs, texture
// numbers and "comment TextureFile textures/<k>.png" lines; readable by
// mesh::ReadMesh, renderable by ml-render --styles textured) and
// <dir>/textures/<k>.png, each file atomically (the PNGs first, so a
// scene.ply that exists references complete textures). Creates `dir` and
// `dir`/textures as needed; throws meshloc::Error naming the path that
// cannot be written. Textures are written in parallel (PNG encoding is most
// of the write time).
void WriteCityScene(const CityScene& scene, const std::string& dir);

}  // namespace meshloc::synth
