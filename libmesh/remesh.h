// Isotropic remeshing: a uniform mesh of a given edge length, through CGAL's
// Polygon_mesh_processing::isotropic_remeshing (Botsch & Kobbelt, "A Remeshing
// Approach to Multiresolution Modeling", SGP 2004: split long edges, collapse
// short ones, flip towards valence 6, tangential relaxation, reprojection).
// The uniform alternative to quadric simplification (an Instant Meshes
// analogue): every triangle about the same size, whatever the input density.
#pragma once

#include <cstdint>
#include <string>

#include "libmesh/json_io.h"
#include "libmesh/mesh.h"

namespace meshloc::mesh {

struct RemeshOptions {
  // Target edge length, world units, > 0.
  double edge_length = 0;
  // Split / collapse / flip / relax rounds, >= 1.
  int iterations = 3;

  // Throws meshloc::Error naming the bad field.
  void Check() const;
};

struct RemeshReport {
  int64_t input_vertices = 0, input_faces = 0;
  int64_t output_vertices = 0, output_faces = 0;
  double mean_edge_length = 0;  // of the output, world units
  double seconds = 0;

  Json ToJson() const;
};

// Remeshes `input` (a manifold triangle mesh; `source` names it in errors).
// Vertex colors and scalars are carried over from the nearest point of the
// input surface (barycentric interpolation); vertex normals are recomputed
// when the input has any; face scalars and wedge UVs are not kept. Throws
// meshloc::Error naming the face that makes the input non-manifold.
Mesh IsotropicRemesh(const Mesh& input,
                     const RemeshOptions& options,
                     RemeshReport* report = nullptr,
                     const std::string& source = "");

}  // namespace meshloc::mesh
