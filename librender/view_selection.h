// View selection for texturing a mesh from posed photos (Waechter, Moehrle
// and Goesele, "Let there be color! Large-scale texturing of 3D
// reconstructions", ECCV 2014, Sec. 4).
//
// Two steps:
//  1. ComputeViewCandidates streams the photos (one decoded image per worker
//     thread at a time) and lists, per photo, the faces it sees with a
//     quality: a face is a candidate of a photo only when it is in front of
//     the camera, faces it (angle between the face normal and the direction
//     to the camera centre below max_view_angle_deg), projects entirely
//     inside the image, and four sample points on it (the centroid and the
//     three corners moved 10 % towards it) are unoccluded: an occlusion ray
//     from the camera centre to each point hits nothing before it (Embree,
//     relative depth tolerance 1e-4). Its quality is the paper's data term,
//     the gradient magnitude integrated over the face's projection:
//       q = A_px * (mean |grad I| over the covered pixel centres + gradient_floor),
//     where A_px is the projected area in pixels and |grad I| the Sobel
//     gradient of the gray image in gray levels per pixel (the floor keeps
//     textureless faces preferring the views that see them larger).
//  2. SelectViews labels every face with one photo (or none) by minimizing
//       E = sum_f D_f(l_f) + smoothness_weight * sum_{f~g} [l_f != l_g]
//     (Potts, adjacent = sharing an edge) with alpha-expansion (Boykov,
//     Veksler and Zabih, PAMI 2001), each expansion move solved exactly by
//     Boost.Graph's Boykov-Kolmogorov max-flow. D_f(v) = 1 - q(f, v) / max_w
//     q(f, w) for candidate photos (so the best view costs 0), infinite for
//     photos that do not see f (hard visibility constraint), and
//     kUntexturedCost for "no photo".
//
// Photo-consistency (optional, the paper's Sec. 4.1 against moving
// objects): per face with at least 4 candidate views, a mean-shift fit of a
// Gaussian (weighted mean and covariance, weights the kernel's value, at
// most 20 rounds) to the views' mean colors (RGB in [0, 1]), started from
// all of them; views whose color has a density below outlier_threshold
// under the final fit are dropped.
//
// Determinism: results depend only on the inputs, never on num_threads
// (per-photo results are computed independently and combined in photo
// order; the optimizer is sequential).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "libmesh/camera.h"
#include "libmesh/json_io.h"
#include "libmesh/mesh.h"
#include "libmesh/progress.h"
#include "libmesh/rigid3.h"
#include "librender/scene.h"

namespace meshloc::render {

// One posed photo.
struct TextureView {
  std::string name;  // for messages and reports (the COLMAP image name)
  std::string path;  // image file
  Camera camera;     // must match the image's size
  Rigid3 cam_from_world;
};

// An edge shared by two faces f0 < f1 (vertices v0 < v1). A non-manifold
// edge with k faces yields every pair of them.
struct FaceEdge {
  uint32_t v0 = 0;
  uint32_t v1 = 0;
  uint32_t f0 = 0;
  uint32_t f1 = 0;
};
// Sorted by (v0, v1, f0, f1).
std::vector<FaceEdge> InteriorEdges(const mesh::Mesh& mesh);

inline constexpr float kUntexturedCost = 2.0f;

struct ViewSelectionOptions {
  // Faces seen more obliquely than this (normal vs. direction to the camera
  // centre) are not candidates, degrees in (0, 90).
  double max_view_angle_deg = 75.0;
  // Added to the mean gradient magnitude, gray levels (0..255) per pixel, >= 0.
  double gradient_floor = 1.0;
  // A face's projected corners must lie at least this far inside the image,
  // pixels >= 0 (so bilinear lookups of its texels stay inside the photo).
  double border_px = 1.0;
  // Potts weight per pair of adjacent faces with different labels, in units
  // of the normalized data cost (which is in [0, 1]), >= 0.
  double smoothness_weight = 0.5;
  // Alpha-expansion cycles over all labels (stops earlier when a cycle does
  // not lower the energy), >= 1.
  int max_cycles = 5;
  // Photo-consistency outlier rejection of views (moving objects).
  bool outlier_rejection = false;
  // Gaussian density (of the view colors, RGB in [0, 1]) below which a view
  // is an outlier; the paper's 6e-3.
  double outlier_threshold = 6e-3;
  int num_threads = 0;  // 0 = all cores

  // Throws meshloc::Error naming the bad field.
  void Check() const;
  Json ToJson() const;
};

// One face seen by one photo.
struct ViewCandidate {
  uint32_t face = 0;
  float quality = 0.0f;        // see the file comment; > 0
  float projected_area = 0;    // pixels
  Eigen::Vector3f mean_color;  // RGB in [0, 255] over the covered pixels (or at the centroid)
};

struct ViewSelectionReport {
  uint64_t num_views = 0;
  uint64_t num_faces = 0;
  uint64_t num_candidates = 0;       // (face, view) pairs
  uint64_t occluded_candidates = 0;  // pairs rejected by the occlusion rays
  uint64_t outliers_rejected = 0;    // pairs dropped by photo-consistency
  uint64_t untextured_faces = 0;     // faces labelled "no photo"
  uint64_t occlusion_rays = 0;
  double initial_energy = 0.0;
  double final_energy = 0.0;
  int cycles = 0;
  double candidates_seconds = 0.0;
  double optimize_seconds = 0.0;

  Json ToJson() const;
};

// Per photo (index into `views`), its candidates sorted by face. Reads each
// image once (ReadImageU8); throws meshloc::Error naming the view and the
// image file when it cannot be read or its size differs from the camera's.
// `progress` is called with (photos done, total).
std::vector<std::vector<ViewCandidate>> ComputeViewCandidates(const Scene& scene,
                                                              const std::vector<TextureView>& views,
                                                              const ViewSelectionOptions& options,
                                                              ViewSelectionReport* report = nullptr,
                                                              const ProgressCallback& progress = nullptr);

// Drops photo-inconsistent candidates in place (see the file comment).
void RejectOutlierViews(size_t num_faces,
                        const ViewSelectionOptions& options,
                        std::vector<std::vector<ViewCandidate>>* candidates,
                        ViewSelectionReport* report = nullptr);

// One label per face: an index into the photos, or -1 (no photo sees it, or
// leaving it untextured is cheaper). A face is only ever labelled with a
// photo in which it is a candidate.
std::vector<int32_t> SelectViews(const mesh::Mesh& mesh,
                                 const std::vector<FaceEdge>& edges,
                                 const std::vector<std::vector<ViewCandidate>>& candidates,
                                 const ViewSelectionOptions& options,
                                 ViewSelectionReport* report = nullptr);

}  // namespace meshloc::render
