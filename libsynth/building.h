// One building of the synthetic town square: a random specification
// (footprint, storeys, openings, materials, roof) and its geometry with
// procedural facades.
//
// Local frame of a building (Frame): x along the front facade, y from the
// front to the back (away from the square), z up; the footprint is
// [0, width] x [0, depth], the ground at z = 0. Facades are numbered
// counter-clockwise seen from above starting with the front (0: y = 0,
// facing -y; 1: x = width; 2: y = depth; 3: x = 0); facade f runs from its
// start corner along e_f with its outward normal n_f = e_f x z.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "libsynth/mesh_builder.h"
#include "libsynth/procedural_texture.h"

namespace meshloc::synth {

enum class RoofKind { kGabled, kHipped };

// A window, door or shop window in facade coordinates (s along the facade
// from its start corner, h up from the ground), metres.
struct Opening {
  enum class Kind { kWindow, kDoor, kShop };
  Kind kind = Kind::kWindow;
  float s0 = 0, s1 = 0, h0 = 0, h1 = 0;
  float depth = 0.2f;  // recess behind the wall plane
  uint64_t seed = 0;
};

struct BuildingSpec {
  Frame frame;  // local -> world
  float width = 0.0f;
  float depth = 0.0f;
  float ground_floor_m = 4.0f;
  float storey_m = 3.0f;
  int upper_storeys = 2;
  float wall_height_m = 10.0f;  // eave line (top of the walls under the roof)
  RoofKind roof = RoofKind::kGabled;
  bool ridge_along_x = true;  // gabled: gables on facades 1 and 3
  float roof_slope = 0.7f;    // tan(pitch)
  float overhang_m = 0.4f;
  bool string_courses = true;  // a ledge at every floor line, not just above the ground floor
  bool shutters = false;
  bool shops = false;
  std::vector<Opening> openings[4];
  Material wall, ground_floor, trim, roof_material, frame_material, glass, door, chimney;
  Rgb shutter_color{0.2f, 0.35f, 0.25f};
  Rgb sign_color{0.6f, 0.1f, 0.1f};
  float weathering = 0.5f;
  uint64_t seed = 0;
  std::vector<Eigen::Vector4f> chimneys;  // x, y (centre, local), side, height above the roof

  // Facade f: length, start corner (local x, y) and direction.
  float FacadeLength(int f) const { return f % 2 == 0 ? width : depth; }
  bool IsGable(int f) const { return roof == RoofKind::kGabled && (ridge_along_x ? f % 2 == 1 : f % 2 == 0); }
  // Height of the roof's top surface above local (x, y) inside the eave rectangle.
  float RoofHeight(float x, float y) const;
};

// A random building of the given footprint (metres), every choice drawn
// from SceneRng(seed, stream).
BuildingSpec RandomBuilding(uint64_t seed, uint64_t stream, const Frame& frame, float width, float depth);

// Emits the building's triangles into `builder` and its charts into texture
// `texture` of the builder's atlas: the front (facade 0) at `texel_m` metres
// a texel, the sides at 1.5x, the back at 3x, roofs at 2x and the roof
// undersides at 4x (what a camera in the square sees obliquely or not at
// all).
void EmitBuilding(const BuildingSpec& spec, int texture, float texel_m, MeshBuilder* builder);

}  // namespace meshloc::synth
