// SIFT keypoints and descriptors (Lowe, "Distinctive Image Features from
// Scale-Invariant Keypoints", IJCV 2004) through OpenCV's features2d
// (cv::SIFT), optionally as RootSIFT (Arandjelovic & Zisserman, "Three things
// everyone should know to improve object retrieval", CVPR 2012).
//
// The image is converted to gray and, when its longer side exceeds
// `max_side`, resized to W' = round(W s), H' = round(H s) with
// s = max_side / max(W, H) (DESIGN.md's resolution convention). Keypoints are
// returned in COLMAP pixel coordinates of the ORIGINAL image: OpenCV reports
// positions with (0, 0) at the centre of the top-left pixel of the resized
// image, so x = (x_cv + 0.5) W / W' (and likewise y), corrected for OpenCV's
// quarter-pixel bias from its 2x initial upsampling (see sift.cc).
#pragma once

#include <string>
#include <vector>

#include "libloc/features.h"
#include "libmesh/image_io.h"
#include "libmesh/json_io.h"
#include "libmesh/progress.h"

namespace meshloc::loc {

struct SiftOptions {
  // Keep at most this many keypoints, the strongest by detector response
  // (ties broken by position, so the choice is deterministic); 0 = all.
  int max_keypoints = 8192;
  // Resize so that the longer side is at most this many pixels before
  // detection; 0 = detect at full resolution.
  int max_side = 1600;
  // RootSIFT: L1-normalize, then take the element-wise square root; the
  // descriptor then has unit L2 norm. Plain SIFT descriptors are
  // L2-normalized, so both kinds are unit vectors for matching.
  bool root_sift = false;
  // Orientation forced to 0 (no rotation invariance; keypoints that OpenCV
  // duplicates for several orientations are kept once). Better for upright
  // photos and renderings.
  bool upright = false;
  // OpenCV's contrastThreshold (its DoG threshold is this / octave_layers).
  // 0.02 is COLMAP's default peak threshold (0.02 / 3 per layer); OpenCV's own
  // default 0.04 finds about half as many keypoints. > 0.
  double contrast_threshold = 0.02;
  // Rejects edge-like extrema whose principal curvature ratio exceeds this
  // (Lowe's r = 10). > 1.
  double edge_threshold = 10.0;
  // Blur of the base octave, pixels of the (doubled) input (Lowe: 1.6). > 0.
  double sigma = 1.6;
  // DoG layers per octave (Lowe: 3). >= 1.
  int octave_layers = 3;

  // Throws meshloc::Error naming the bad field.
  void Check() const;
  Json ToJson() const;
};

// SIFT on an 8-bit image with 1 (gray), 3 (RGB) or 4 (RGBA) channels.
// Keypoints sorted by decreasing response; scores = response; 128-D unit
// descriptors; image_width/height of the original image. Throws
// meshloc::Error for an empty image or a bad channel count.
ImageFeatures ExtractSift(const mesh::ImageU8& image, const SiftOptions& options);

struct ExtractSiftReport {
  size_t num_images = 0;
  size_t num_keypoints = 0;  // over all images
  double seconds = 0.0;
  Json ToJson() const;
};

// The stage: SIFT on every image `images_dir`/(name + `image_suffix`) of
// `names`, stored under `name` (a suffix such as ".tricolor.png" reads the
// renderings ml-render writes beside each other, keyed by the database image
// names that pairs and models use),
// `num_threads` images at a time, written to the features.h5 `output_path`
// atomically (float16 datasets when `float16`). Before any work, throws
// meshloc::Error naming `names_source` (the list the names came from) and
// the 1-based entry for an empty or repeated name or an image file that does
// not exist.
ExtractSiftReport ExtractSiftToFile(const std::string& images_dir,
                                    const std::string& image_suffix,
                                    const std::vector<std::string>& names,
                                    const std::string& names_source,
                                    const SiftOptions& options,
                                    int num_threads,
                                    const std::string& output_path,
                                    bool float16 = false,
                                    const ProgressCallback& progress = {});

}  // namespace meshloc::loc
