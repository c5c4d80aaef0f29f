// View selection for texturing a mesh from posed photos (Waechter, Moehrle
// and Goesele, "Let there be color! Large-scale texturing of 3D
// reconstructions", ECCV 2014, Sec. 4).
//
// Two steps:
//  0. RefineForViews splits the faces that no photo sees whole but some
//     photo sees in part (crossing a photo's border, reaching behind its
//     camera, partly occluded): rounds of conforming midpoint splits (a split
//     face is cut 1-to-4, its neighbours 1-to-2 or 1-to-3 along the split
//     edges, so no T-junction appears), each round re-testing only the new
//     faces, until every piece is seen whole by some photo, or is smaller
//     than min_split_px in the photos that see part of it, or
//     max_split_levels rounds are done. "Seen in part" means one of ten
//     sample points (the barycentric grid of step 1/3, moved 5 % towards the
//     centroid) lies inside the image, in front of the camera, within
//     max_view_angle_deg and unoccluded. With clip_at_photo_borders, a face
//     crossing a photo's border is instead cut along it (one conforming cut,
//     its cut points found by bisection along the edges), and sample points
//     within border_px + 0.5 px of the border do not count as seen.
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
  // centre) are not candidates, degrees in (0, 90). Within it obliqueness is
  // a cost through the data term (the projected area shrinks with the
  // cosine). Measured on the tiny synthetic dataset (docs/TEXTURE.md): 85
  // textures 14 % more of the area but loses 0.7 dB of held-out PSNR, as
  // grazing views magnify the compact mesh's geometric error into texture
  // shifts; hence 75.
  double max_view_angle_deg = 75.0;
  // Rounds of splitting faces seen only in part (RefineForViews), >= 0; 0
  // leaves the mesh as it is.
  int max_split_levels = 6;
  // A face seen only in part is split while its longest projected edge, in a
  // photo that sees part of it, is at least this long, pixels > 0 (pieces
  // smaller than this along a photo's border stay with the vertex colors).
  // TextureOptions (the bake, ml-texture) uses 4 levels and 16 px instead,
  // with clip_at_photo_borders.
  double min_split_px = 4.0;
  // Cut a face seen only in part exactly along the border of the photo that
  // sees most of it (of the photos whose border it crosses, the one whose
  // image holds the most of its ten sample points, the first in photo order
  // on ties), instead of at edge midpoints: one conforming cut (the face
  // into 3 pieces, or 2 through a corner on the border; its neighbours
  // across the cut edges into 2) makes the inner
  // piece seen whole by that photo, where midpoint splits need a round per
  // halving of the untextured strip along the border. Faces seen in part
  // for other reasons (occlusion) are still split at midpoints. Cuts are
  // made while the face's longest projected edge in that photo is at least
  // min_clip_px (> 0). TextureOptions (the bake) turns it on.
  bool clip_at_photo_borders = false;
  double min_clip_px = 4.0;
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
  // Color consistency with the mesh's vertex colors (ScoreColorConsistency;
  // only for meshes with vertex colors). A candidate view whose mean color
  // over the face, after its photo's gain, differs from the face's vertex
  // colors by d (RMS over RGB, gray levels) costs an extra
  //   consistency_weight * min((d / consistency_sigma)^2, consistency_cap).
  // The vertex colors are the fused cloud's multi-photo average: a view that
  // disagrees with it sees something else there (an occluder the mesh lacks,
  // or the mesh is far from the true surface), and its texture would land
  // in the wrong place; with every view disagreeing, the face keeps its
  // vertex colors (kUntexturedCost). 0 turns the term off.
  double consistency_weight = 1.0;
  double consistency_sigma = 24.0;  // gray levels (0..255), > 0
  double consistency_cap = 4.0;     // > 0
  // Parallax: where the mesh is off the true surface by a depth error e
  // along its normal, a photo seeing the face at angle theta (to the normal)
  // reads the surface e * tan(theta) away along its viewing direction u in
  // the face's plane; a later view from direction h sees it shifted by
  // e * |tan(theta_v) u_v - tan(theta_h) u_h|. A candidate costs an extra
  //   parallax_weight * |t_v - mean of t over the face's candidates|,
  // t = tan(theta) u, so the photo chosen is the one whose offset is closest
  // to that of the typical view of the face (the held-out poses come from
  // the same distribution), which also penalizes grazing views. 0 = off.
  double parallax_weight = 0.25;
  // Scale each photo's texels by its gain (ScoreCandidates: the gain per
  // photo and channel that maps its colors onto the vertex colors, which
  // the consistency term always uses) before baking. Off by default:
  // measured on the default synthetic dataset (docs/TEXTURE.md) it lowers
  // the raw held-out PSNR by 0.5 dB (the estimate comes out a few percent
  // dark) and raises the gain-compensated one by 0.25 dB; on the tiny one
  // it raises both. Seam leveling removes what exposure differences show at
  // seams.
  bool normalize_gain = false;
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
  float penalty = 0.0f;        // extra data cost (ScoreColorConsistency), >= 0
};

struct ViewSelectionReport {
  // RefineForViews.
  uint64_t input_faces = 0;
  uint64_t split_levels = 0;      // rounds that split something
  uint64_t clipped_faces = 0;     // faces cut along a photo's border (over all rounds)
  uint64_t refined_faces = 0;     // faces after refinement
  uint64_t seen_faces = 0;        // faces of the refined mesh some photo sees whole or in part
  uint64_t seen_whole_faces = 0;  // faces some photo sees whole (can be textured)
  double seen_area = 0.0;         // area of the seen faces, mesh units^2
  double seen_whole_area = 0.0;   // area of the faces seen whole
  double refine_seconds = 0.0;
  uint64_t num_views = 0;
  uint64_t num_faces = 0;
  uint64_t num_candidates = 0;       // (face, view) pairs
  uint64_t occluded_candidates = 0;  // pairs rejected by the occlusion rays
  uint64_t outliers_rejected = 0;    // pairs dropped by photo-consistency
  // ScoreColorConsistency: pairs whose penalty reached the cap, the mean
  // penalty, and the range of the per-photo gains (over photos and
  // channels).
  uint64_t inconsistent_candidates = 0;
  double mean_penalty = 0.0;
  double min_gain = 1.0;
  double max_gain = 1.0;
  uint64_t untextured_faces = 0;  // faces labelled "no photo"
  uint64_t occlusion_rays = 0;
  double initial_energy = 0.0;
  double final_energy = 0.0;
  int cycles = 0;
  double candidates_seconds = 0.0;
  double optimize_seconds = 0.0;

  Json ToJson() const;
};

// The mesh refined for texturing: faces no photo sees whole but some photo
// sees in part are split (see the file comment). Vertex attributes (normals,
// colors, scalars) are interpolated at the new vertices, face scalars copied
// to the pieces; wedge UVs and textures are dropped (the bake replaces
// them). An unsplit face keeps its index; a split one's first piece takes
// its index and the others are appended.
struct RefinedMesh {
  mesh::Mesh mesh;
  std::vector<uint32_t> source_face;  // per face: the input face it is part of
};
// Needs only the cameras, not the photos. Throws meshloc::Error naming
// `source` for a mesh the ray-casting scene cannot be built from.
RefinedMesh RefineForViews(const mesh::Mesh& mesh,
                           const std::vector<TextureView>& views,
                           const ViewSelectionOptions& options,
                           ViewSelectionReport* report = nullptr,
                           const std::string& source = "");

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

// Sets every candidate's penalty from its color consistency with the
// mesh's vertex colors and its parallax (see ViewSelectionOptions::
// consistency_weight and parallax_weight) and returns the gain per photo and
// channel that maps its colors onto the vertex colors (the ratio of sums of
// face mean colors over the faces within a factor 1.5 of the median ratio;
// 1 for a channel with fewer than 16 usable faces): all ones, and no color
// penalty, for a mesh without vertex colors. `candidates` are indexed like `views`.
// Deterministic.
std::vector<Eigen::Vector3f> ScoreCandidates(const mesh::Mesh& mesh,
                                             const std::vector<TextureView>& views,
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
