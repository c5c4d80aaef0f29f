// Per-vertex ambient occlusion (Zhukov et al. 1998; MeshLoc renders it as the
// `ao` style, computed there in MeshLab).
//
// The value of a vertex is the fraction of the cosine-weighted hemisphere
// around its normal that is unoccluded within `max_distance`:
//   ao = (1/pi) * integral over the hemisphere of V(w) (n . w) dw,
// estimated with `num_rays` cosine-distributed directions, so the estimate is
// simply the fraction of rays that escape (1 = fully open, 0 = closed).
// Directions are a Hammersley set (stratified in the polar coordinate, radical
// inverse in the azimuth) shifted per vertex by a Cranley-Patterson rotation
// drawn from a hash of (random_seed, vertex index): low-discrepancy within a
// vertex, decorrelated across vertices, and independent of the thread count
// (each vertex's rays depend only on the seed and its index).
//
// Self-intersection: rays start at the vertex moved `offset` along its
// normal, so the incident faces (which pass through the vertex) are behind
// the origin and a vertex on a thin wall or a boundary does not hit its own
// surface; the offset must stay below the thinnest wall (the default,
// 1e-5 of the bounding-box diagonal, is 5 mm on a 500 m scene).
//
// Smoothing: the per-vertex estimates carry independent Monte-Carlo noise
// (variance about p(1-p)/num_rays), while the true AO of adjacent vertices of
// a fine mesh is nearly equal, so averaging each vertex with its 1-ring
// neighbours (Jacobi iterations, `smoothing_iterations`) divides the noise
// variance by about the ring size (~7) at the cost of a blur of a ring or
// two. On the Stanford dragon against MeshLab's 128-view AO it lifts Pearson's
// r at 8 rays from 0.944 to 0.988 (docs/RENDER.md), so 1 iteration is the
// default. It averages only values, so a uniformly lit region keeps its mean.
#pragma once

#include <cstdint>
#include <vector>

#include "libmesh/json_io.h"
#include "libmesh/progress.h"
#include "librender/scene.h"

namespace meshloc::render {

struct AoOptions {
  int num_rays = 128;         // per vertex, >= 1
  double max_distance = 0.0;  // world units; 0 = unbounded
  // Ray origin offset along the normal in world units; 0 = 1e-5 x the mesh's
  // bounding-box diagonal.
  double offset = 0.0;
  uint64_t random_seed = 0;
  int num_threads = 0;  // 0 = all cores
  // Rays per Embree call: 1 (rtcOccluded1, vertex by vertex) or 16
  // (rtcOccluded16, one ray each of 16 vertices consecutive in Morton order,
  // so the packet's origins are close). Same result either way.
  int packet_size = 16;
  // Iterations of 1-ring averaging of the Monte-Carlo estimate (0 = off,
  // <= 100; see the file comment). Assumes the mesh resolves the AO, i.e.
  // edges much shorter than the distances to the occluders, as on scanned
  // and MVS meshes; turn it off for meshes of a few large triangles.
  int smoothing_iterations = 1;

  void Check() const;
  Json ToJson() const;
};

struct AoReport {
  uint64_t num_vertices = 0;
  uint64_t num_rays = 0;
  uint64_t vertices_without_normal = 0;  // isolated or degenerate: ao = 1
  double offset = 0.0;                   // the offset actually used
  double seconds = 0.0;

  Json ToJson() const;
};

// One value in [0, 1] per vertex of scene.mesh(), using Scene::VertexNormals.
// A vertex without a normal (on no face, or whose faces cancel) gets 1.
// `progress` (optional) is called with (vertices done, total).
std::vector<float> BakeAmbientOcclusion(const Scene& scene,
                                        const AoOptions& options,
                                        AoReport* report = nullptr,
                                        const ProgressCallback& progress = nullptr);

}  // namespace meshloc::render
