// Lifting database keypoints to 3D (MeshLoc Sec. 3, "Stage 3"): the 3D
// point (world frame) a database keypoint observes, from
//  (a) a depth map of the database view (the render cache,
//      librender/render_cache.h: `<depth_dir>/<name>.depth.exr`),
//  (b) a ray cast into the mesh on the fly (librender/ray_queries.h), or
//  (c) an SfM model's points3D through the image's points2D.
//
// Keypoint scaling. Keypoints are in COLMAP pixel coordinates (the centre of
// pixel (i, j) is (i + 0.5, j + 0.5)) of the image they were detected on,
// W_f x H_f (features.h). Database features may come from a photo (full size)
// or from a rendering at a max side length, and a depth map may have yet
// another size W_d x H_d; since every size is a rescaling of one camera
// (DESIGN.md: borders map to borders), a keypoint x maps to x * W_d / W_f,
// y * H_d / H_f. ScaleKeypoints checks that both sizes have the same aspect
// ratio (up to the rounding of each side to whole pixels) and throws
// otherwise: features of a different image, or a depth map of another camera.
//
// Depth look-up (a). The paper and its supplementary do not specify the
// interpolation; we interpolate bilinearly over the 2x2 pixel centres around
// the keypoint and drop the keypoint when any of the four depths is invalid
// (0, no surface): a neighbourhood with an invalid pixel straddles a
// silhouette, where any interpolated depth would invent a surface between
// foreground and background. Keypoints in the outer half pixel of the image
// use the border pixels (the neighbourhood is clamped); keypoints outside the
// image are dropped. A keypoint exactly at a pixel centre gets exactly that
// pixel's depth. The 3D point is the keypoint's ray through the depth map's
// own camera (Camera::CamFromImg) at z = depth, moved to the world frame with
// the depth map's cam_from_world (both from its EXR header).
//
// SfM look-up (c). Keypoint i of a database image is points2D[i] of that
// image in the SfM model: the model was triangulated from exactly these
// features (the SfM baseline imports them into COLMAP in file order), which
// is what hloc's triangulation does too. LiftFromSfmModel checks the
// correspondence: the keypoint count must equal the number of points2D and
// every keypoint (scaled to the model camera) must lie within
// `max_keypoint_offset_px` of its points2D, else it throws: the features are
// not the ones the model was built from.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "libloc/features.h"
#include "libmesh/camera.h"
#include "libmesh/colmap_model.h"
#include "libmesh/depth_map_io.h"
#include "libmesh/rigid3.h"
#include "librender/scene.h"

namespace meshloc::loc {

enum class LiftingSource { kDepth, kRaycast, kSfm };
// "depth", "raycast", "sfm".
std::string LiftingSourceToString(LiftingSource source);
// Throws meshloc::Error for an unknown name, listing the valid ones.
LiftingSource LiftingSourceFromString(const std::string& name);

// One entry per keypoint asked for; points_in_world[i] is meaningful only
// where valid[i] != 0.
struct LiftedKeypoints {
  std::vector<Eigen::Vector3d> points_in_world;
  std::vector<char> valid;

  size_t NumValid() const;
};

// Scales keypoints detected on a `from_width` x `from_height` image to a
// `to_width` x `to_height` one (x * W_to / W_from, y * H_to / H_from). A
// `from` size of 0 x 0 (a features file without image_size) means "the same
// size". Throws meshloc::Error naming `where` when the aspect ratios differ
// by more than the rounding of the sides to whole pixels allows
// (|W_to / W_from - H_to / H_from| > (W_to / W_from) (1 / min(W_from, H_from) +
// 1 / min(W_to, H_to))) or a keypoint is not finite.
std::vector<Eigen::Vector2d> ScaleKeypoints(const std::vector<Eigen::Vector2f>& keypoints,
                                            const std::vector<uint32_t>& indices,
                                            uint64_t from_width,
                                            uint64_t from_height,
                                            uint64_t to_width,
                                            uint64_t to_height,
                                            const ErrorLocation& where);

// The bilinearly interpolated depth at `pixel` (COLMAP coordinates of the
// depth map), or 0 when the keypoint is outside the map, not finite, or any
// of its 2x2 neighbours has depth 0 (see the file comment).
float InterpolateDepth(const mesh::DepthMap& depth, const Eigen::Vector2d& pixel);

// (a) Lifts `pixels` (COLMAP coordinates of the depth map, i.e. already
// scaled to its size) with InterpolateDepth and the map's camera and pose.
// Pixels the camera cannot unproject are dropped. Throws meshloc::Error
// naming `source` when the map's value array does not have width * height
// entries.
LiftedKeypoints LiftFromDepthMap(const mesh::DepthMap& depth,
                                 const std::vector<Eigen::Vector2d>& pixels,
                                 const std::string& source = "");

// (b) Ray casts `pixels` (COLMAP coordinates of `camera`) into `scene`, one
// thread (callers parallelize over images).
LiftedKeypoints LiftByRaycast(const render::Scene& scene,
                              const Camera& camera,
                              const Rigid3& cam_from_world,
                              const std::vector<Eigen::Vector2d>& pixels);

// (c) Lifts keypoints `indices` of `features` (db image `image` of `model`)
// through points2D[i].point3D_id; untriangulated ones are invalid. Throws
// meshloc::Error naming `source` and the image when the keypoint count
// differs from the number of points2D or a keypoint is farther than
// `max_keypoint_offset_px` from its points2D (see the file comment), or an
// index is out of range.
LiftedKeypoints LiftFromSfmModel(const mesh::ColmapModel& model,
                                 const mesh::ColmapImage& image,
                                 const ImageFeatures& features,
                                 const std::vector<uint32_t>& indices,
                                 double max_keypoint_offset_px,
                                 const std::string& source = "");

}  // namespace meshloc::loc
