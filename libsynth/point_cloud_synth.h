// The MVS-like point cloud of the synthetic dataset (dense/fused.ply +
// fused.ply.vis), with the artefacts of real MVS output that the MeshLoc
// paper reports for AC14/AC15 meshes.
//
// Candidates are the database pixels on a `pixel_stride` grid whose rays hit
// the surface (ground truth from the rendered depth, so holes appear where no
// database camera looks). For each candidate point X of view A:
//  - visibility: A and every other view B (among A's covisible views) that
//    sees X (ViewDepth::Sees: in frame, not occluded);
//  - fusion: a real MVS fuses the pixels of all views that see a point into
//    one, so a candidate is kept with probability 1 / |visibility|: the
//    expected number of points a surface patch gets is what one view would
//    give, not the sum over all the views that see it; points seen by fewer
//    than min_views views (no triangulation) are dropped;
//  - position: X + e * r, r the unit ray from A's centre, e ~ N(0, sigma(z)),
//    sigma(z) = noise_sigma_m + noise_sigma_per_m2 * z^2 (z = A's z-depth):
//    MVS depth error grows with the square of the depth (stereo);
//  - outliers (outlier_fraction of the points): e uniform in
//    [-outlier_max_offset, +outlier_max_offset] * z instead;
//  - normal: the true surface normal (librender's interpolated normal)
//    perturbed by N(0, normal_noise_deg) per axis, facing A;
//  - color: the photo's pixel.
// Floating blobs (spurious geometry in front of the facades, e.g. from
// moving people or sky): num_blobs Gaussian clusters of blob_points points of
// radius ~blob_radius_m, centred 35-70 % of the way from a database camera to
// a surface point it sees, visible in every view that sees them in front of
// its surface.
//
// Every random draw comes from a counter-based hash of (seed, view, pixel,
// purpose), views are processed in parallel with TBB and their points
// concatenated in view order, so the cloud does not depend on the thread
// count.
#pragma once

#include <cstdint>
#include <vector>

#include "libmesh/image_io.h"
#include "libmesh/json_io.h"
#include "libmesh/point_cloud.h"
#include "libsynth/view_overlap.h"

namespace meshloc::synth {

struct PointCloudSynthOptions {
  uint64_t random_seed = 1;
  int pixel_stride = 4;  // candidate grid on each database photo, pixels; 1..64
  int min_views = 2;     // 1..100
  float max_depth_m = 70.0f;
  float noise_sigma_m = 0.004f;         // depth noise at z = 0, metres
  float noise_sigma_per_m2 = 0.00012f;  // growth with z^2, metres per metre^2 (2 cm at 12 m, 5 cm at 20 m)
  float normal_noise_deg = 4.0f;
  float outlier_fraction = 0.004f;   // [0, 1]
  float outlier_max_offset = 0.25f;  // of the z-depth
  int num_blobs = 6;
  int blob_points = 2500;
  float blob_radius_m = 0.6f;
  int num_threads = 0;  // 0 = all cores

  // Throws meshloc::Error naming the bad field.
  void Check() const;
  Json ToJson() const;
};

// The candidates of one database photo, compact: sampled pixels that hit.
struct CloudSamples {
  std::vector<uint32_t> pixel;         // y * width + x
  std::vector<float> depth;            // z-depth, world units
  std::vector<mesh::Rgb8> normal_cam;  // librender's `normal` encoding, camera frame
  std::vector<mesh::Rgb8> color;       // the photo's pixel

  size_t size() const { return pixel.size(); }
};

// Samples a photo on the options' pixel grid (pixels with 0 < depth <=
// max_depth_m). `depth`, `normal_cam` and `photo` are the view's buffers of
// camera.width x camera.height pixels.
CloudSamples SampleCloudCandidates(const std::vector<float>& depth,
                                   const mesh::ImageU8& normal_cam,
                                   const mesh::ImageU8& photo,
                                   const PointCloudSynthOptions& options);

enum class CloudPointKind : uint8_t { kSurface = 0, kOutlier = 1, kBlob = 2 };

struct SynthPointCloud {
  mesh::PointCloud cloud;  // positions, normals, colors, visibility (ascending view indices)
  // Per point, for tests and reports (not written to fused.ply):
  std::vector<CloudPointKind> kind;
  std::vector<Eigen::Vector3f> true_position;  // the surface point (blob: its centre)
  std::vector<uint32_t> reference_view;        // the view whose pixel made it
  std::vector<float> sigma_m;                  // the depth noise sigma drawn from (0 for blobs)

  double seconds = 0.0;
  uint64_t candidates = 0;
  Json StatsJson() const;
};

// `views[i]` and `samples[i]` belong to database view i; `covisible[i]`
// lists the views worth testing for points of view i (those with any
// overlap; testing all views gives the same cloud, slower). Throws
// meshloc::Error for mismatched sizes or bad options.
SynthPointCloud SynthesizePointCloud(const std::vector<ViewDepth>& views,
                                     const std::vector<CloudSamples>& samples,
                                     const std::vector<std::vector<uint32_t>>& covisible,
                                     const PointCloudSynthOptions& options);

}  // namespace meshloc::synth
