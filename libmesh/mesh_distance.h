// Distance between two surfaces measured on dense surface samples: the
// error metric of mesh simplification and remeshing.
//
// Each mesh gets `num_samples` points drawn area-uniformly on its faces; each
// point's distance to the other mesh is its exact distance to the nearest
// triangle (an AABB tree of the triangles). The symmetric RMS pools the
// squared distances of both directions; the max is the larger of the two
// one-sided maxima (a sampled Hausdorff distance). Results are also given
// relative to the reference mesh's bounding-box diagonal.
#pragma once

#include <cstdint>
#include <string>

#include "libmesh/json_io.h"
#include "libmesh/mesh.h"

namespace meshloc::mesh {

struct MeshDistanceOptions {
  // Samples on each mesh, >= 1.
  int64_t num_samples = 1000000;
  // Seed of the sample positions; the result does not depend on num_threads.
  uint64_t random_seed = 0;
  // Threads (0 = all cores).
  int num_threads = 0;

  // Throws meshloc::Error naming the bad field.
  void Check() const;
};

struct MeshDistance {
  // World units.
  double rms = 0;  // symmetric: sqrt of the mean squared distance over both sample sets
  double max = 0;  // symmetric: max over both sample sets
  double reference_to_other_rms = 0, reference_to_other_max = 0;
  double other_to_reference_rms = 0, other_to_reference_max = 0;
  // Bounding-box diagonal of the reference mesh; rms and max divided by it.
  double bbox_diagonal = 0;
  double rms_relative = 0, max_relative = 0;
  int64_t num_samples = 0;  // per mesh
  double seconds = 0;

  Json ToJson() const;
  std::string ToString() const;
};

// Throws meshloc::Error when either mesh has no face of non-zero area.
MeshDistance MeasureMeshDistance(const Mesh& reference, const Mesh& other, const MeshDistanceOptions& options = {});

}  // namespace meshloc::mesh
