// The Embree 3 scene of one mesh, built once and shared by every renderer,
// baker and ray-cast query.
//
// Memory: the mesh's face array is handed to Embree as a shared buffer and
// its position array too whenever it has room for the 4 bytes of padding
// Embree requires after the last vertex (a vertex buffer's last element must
// be readable with a 16-byte SSE load; rtcSetSharedGeometryBuffer(3)). Call
// PadPositionsForSharing() on a mesh before building to get that room; a mesh
// without it has its positions copied into an Embree-owned, padded buffer
// (reported as `copied_positions`). With `compact` the BVH also indexes into
// the shared vertex buffer instead of storing triangle copies
// (RTC_SCENE_FLAG_COMPACT), the mode for meshes of 100 M+ triangles.
//
// Ray masks: Debian's Embree is built with EMBREE_RAY_MASK on, so a ray whose
// mask is 0 hits nothing. Every ray meshloc builds sets mask = 0xFFFFFFFF
// (kRayMaskAll); code that builds RTCRay by hand must do the same.
#pragma once

#include <embree3/rtcore.h>

#include <Eigen/Geometry>
#include <cstdint>
#include <limits>
#include <mutex>
#include <string>
#include <vector>

#include "libmesh/json_io.h"
#include "libmesh/mesh.h"

namespace meshloc::render {

inline constexpr unsigned kRayMaskAll = 0xFFFFFFFFu;
inline constexpr uint32_t kNoHit = std::numeric_limits<uint32_t>::max();

// Embree's BVH build quality: low builds fastest (Morton), high traces
// fastest (spatial splits; also the slowest build and the most memory).
enum class BuildQuality { kLow, kMedium, kHigh };
std::string BuildQualityToString(BuildQuality quality);  // "low", "medium", "high"
BuildQuality BuildQualityFromString(const std::string& name);

struct SceneOptions {
  BuildQuality build_quality = BuildQuality::kMedium;
  // RTC_SCENE_FLAG_COMPACT: about half the BVH memory, slightly slower rays.
  bool compact = false;
  // RTC_SCENE_FLAG_ROBUST: watertight traversal (no rays slipping through
  // shared edges), slightly slower.
  bool robust = false;
  // Threads for the BVH build; 0 = all cores.
  int num_threads = 0;

  // Throws meshloc::Error naming the bad field.
  void Check() const;
  Json ToJson() const;
};

// Gives `mesh->positions` capacity for one more element so that Scene can
// share it with Embree without copying (see the file comment). Reallocates
// (and so briefly holds two copies) only when the capacity is exactly full.
void PadPositionsForSharing(mesh::Mesh* mesh);

class Scene {
 public:
  // Builds the BVH. `mesh` must outlive the scene and must not be modified
  // while the scene exists (Embree reads its arrays in place). Throws
  // meshloc::Error naming `source` for a mesh with no faces, one that fails
  // Mesh::Validate (out-of-range indices, non-finite positions or normals),
  // bad options, or an Embree failure. Degenerate (zero-area) triangles are
  // accepted: Embree never reports a hit on them.
  Scene(const mesh::Mesh& mesh, const SceneOptions& options = {}, const std::string& source = "");
  ~Scene();
  Scene(const Scene&) = delete;
  Scene& operator=(const Scene&) = delete;

  RTCScene rtc_scene() const { return scene_; }
  const mesh::Mesh& mesh() const { return mesh_; }
  const std::string& source() const { return source_; }
  const SceneOptions& options() const { return options_; }

  double build_seconds() const { return build_seconds_; }
  bool copied_positions() const { return copied_positions_; }

  // Unit vertex normals: the mesh's own when it has them, else area-weighted
  // face normals computed on first use (thread-safe; 12 bytes a vertex).
  // A vertex on no face, or whose faces cancel out, gets (0, 0, 0).
  const std::vector<mesh::Vec3f>& VertexNormals() const;

  // Unit geometric normal of face `face` (counter-clockwise = outside);
  // (0, 0, 0) for a degenerate face.
  mesh::Vec3f FaceNormal(uint32_t face) const;

  // {"build_seconds", "build_quality", "compact", "copied_positions", ...}
  Json ReportJson() const;

 private:
  const mesh::Mesh& mesh_;
  SceneOptions options_;
  std::string source_;
  RTCDevice device_ = nullptr;
  RTCScene scene_ = nullptr;
  double build_seconds_ = 0.0;
  bool copied_positions_ = false;
  mutable std::once_flag normals_once_;
  mutable std::vector<mesh::Vec3f> computed_normals_;
};

// Casts one ray; returns the face hit (kNoHit on a miss) and writes the ray
// parameter and Embree's barycentrics (point = (1-u-v) p0 + u p1 + v p2).
// `direction` need not be unit length; t is in units of it.
uint32_t IntersectRay(const Scene& scene,
                      const mesh::Vec3f& origin,
                      const mesh::Vec3f& direction,
                      float tnear,
                      float tfar,
                      float* t,
                      float* u,
                      float* v);

}  // namespace meshloc::render
