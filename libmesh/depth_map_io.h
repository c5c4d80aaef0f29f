// Depth maps as EXR (DESIGN.md): one float32 channel "Z" holding z-depth
// along the optical axis in world units (0 where no surface was hit), with
// header attributes that make the file self-describing:
//   meshloc:camera          "MODEL W H params..." (round-trip precision)
//   meshloc:cam_from_world  "qw qx qy qz tx ty tz"
//   meshloc:mesh_hash       content hash of the mesh that was rendered
//   meshloc:options         JSON of the options that produced the map
// Written losslessly (ZIP) and atomically through OpenEXR; read back exactly.
#pragma once

#include <string>
#include <vector>

#include "libmesh/camera.h"
#include "libmesh/rigid3.h"

namespace meshloc::mesh {

struct DepthMap {
  Camera camera;  // width/height are the map's size
  Rigid3 cam_from_world;
  std::string mesh_hash;
  std::string options_json;  // "{}" when none
  std::vector<float> z;      // row-major, width * height, 0 = no hit

  float At(int col, int row) const { return z[size_t(row) * camera.width + col]; }
};

void WriteDepthMap(const DepthMap& depth, const std::string& path);
// Throws meshloc::Error naming the file when it is not an EXR, has no Z
// channel, or lacks / has malformed meshloc attributes.
DepthMap ReadDepthMap(const std::string& path);

}  // namespace meshloc::mesh
