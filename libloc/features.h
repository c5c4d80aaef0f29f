// Local features and pairwise matches of images, in memory.
//
// Keypoints are always held in COLMAP pixel coordinates (DESIGN.md): (0, 0)
// is the top-left corner of the top-left pixel, so the centre of pixel
// (col i, row j) is (i + 0.5, j + 0.5). hloc's features.h5 stores keypoints
// with (0, 0) at the *centre* of the top-left pixel (OpenCV / PyTorch
// convention; hloc adds 0.5 when it hands keypoints to COLMAP), so the h5
// reader adds 0.5 and the writer subtracts it (libloc/feature_io.h).
//
// Descriptors are stored row-major, one row of `descriptor_dim` floats per
// keypoint (N x D), the layout matching wants; hloc's files hold D x N and
// the reader transposes.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace meshloc::loc {

struct ImageFeatures {
  std::vector<Eigen::Vector2f> keypoints;  // COLMAP pixel coordinates of the image (size image_width x image_height)
  std::vector<float> scores;               // empty or one detector score per keypoint
  int descriptor_dim = 0;                  // D; 0 when the file holds no descriptors
  std::vector<float> descriptors;          // N * D, row-major (keypoint i at [i * D, (i + 1) * D))
  int image_width = 0;                     // pixels of the image the keypoints were detected on
  int image_height = 0;

  size_t NumKeypoints() const { return keypoints.size(); }
  const float* Descriptor(size_t i) const { return descriptors.data() + i * static_cast<size_t>(descriptor_dim); }
};

// The matches of one image pair (image0, image1), as hloc's matches.h5:
// matches0[i] is the index of the keypoint of image1 matched to keypoint i of
// image0, or -1; scores0[i] its score (empty when the file has none).
struct PairMatches {
  std::vector<int32_t> matches0;
  std::vector<float> scores0;

  size_t NumMatches() const {
    size_t n = 0;
    for (const int32_t m : matches0) n += m >= 0 ? 1 : 0;
    return n;
  }
};

}  // namespace meshloc::loc
