#include "libloc/sift.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <tuple>

#include "tests/libloc/synthetic_images.h"
#include "tests/support/test_support.h"

namespace meshloc::loc {
namespace {

using meshloc::testing::ErrorOf;
using ::testing::HasSubstr;

// The keypoint nearest to `p`.
Eigen::Vector2f Nearest(const ImageFeatures& f, const Eigen::Vector2d& p) {
  Eigen::Vector2f best(1e9f, 1e9f);
  for (const Eigen::Vector2f& k : f.keypoints) {
    if ((k.cast<double>() - p).norm() < (best.cast<double>() - p).norm()) best = k;
  }
  return best;
}

// A blob at sub-pixel positions is found where it is, in COLMAP coordinates
// (this is what pins the +0.5 and OpenCV's quarter-pixel upsampling bias:
// without the correction the error is 0.25 px in each axis). 0.1 px: SIFT's
// quadratic refinement on a symmetric blob is measured within 0.05 px.
TEST(Sift, BlobAtKnownPositionFullResolution) {
  for (const double cx : {100.0, 100.25, 100.5, 100.75}) {
    const Eigen::Vector2d center(cx, 80.3);
    SiftOptions options;
    options.max_side = 0;
    const ImageFeatures f = ExtractSift(testing::BlobImage(200, 160, center, 4.0), options);
    ASSERT_FALSE(f.keypoints.empty());
    const Eigen::Vector2f k = Nearest(f, center);
    EXPECT_NEAR(k.x(), center.x(), 0.1) << cx;
    EXPECT_NEAR(k.y(), center.y(), 0.1) << cx;
    EXPECT_EQ(f.image_width, 200);
    EXPECT_EQ(f.image_height, 160);
  }
}

// Under max_side the keypoints are mapped back to the original image: the
// detection-image error (0.1 px) grows by the inverse scale. s = 0.5 (exact)
// and s = 150 / 400 = 0.375 (W' = 150, H' = 120) check x = (x_cv + 0.5) W / W'.
TEST(Sift, MaxSideMapsToOriginalCoordinates) {
  const Eigen::Vector2d center(201.3, 150.7);
  const mesh::ImageU8 image = testing::BlobImage(400, 320, center, 8.0);
  for (const int max_side : {200, 150}) {
    SiftOptions options;
    options.max_side = max_side;
    const ImageFeatures f = ExtractSift(image, options);
    ASSERT_FALSE(f.keypoints.empty()) << max_side;
    const double tolerance = 0.1 * 400.0 / max_side;
    const Eigen::Vector2f k = Nearest(f, center);
    EXPECT_NEAR(k.x(), center.x(), tolerance) << max_side;
    EXPECT_NEAR(k.y(), center.y(), tolerance) << max_side;
    // The feature's image is the original one.
    EXPECT_EQ(f.image_width, 400);
    EXPECT_EQ(f.image_height, 320);
  }
}

TEST(Sift, DescriptorsAreUnitAndRootSiftIsNonNegative) {
  const testing::DiscTexture texture(320, 240, 150, 7);
  const mesh::ImageU8 image = texture.Render(320, 240, 0.0, 1.0, {0, 0});
  for (const bool root : {false, true}) {
    SiftOptions options;
    options.root_sift = root;
    const ImageFeatures f = ExtractSift(image, options);
    ASSERT_GT(f.NumKeypoints(), 50u);
    ASSERT_EQ(f.descriptor_dim, 128);
    ASSERT_EQ(f.descriptors.size(), f.NumKeypoints() * 128);
    ASSERT_EQ(f.scores.size(), f.NumKeypoints());
    for (size_t i = 0; i < f.NumKeypoints(); ++i) {
      const Eigen::Map<const Eigen::VectorXf> d(f.Descriptor(i), 128);
      EXPECT_NEAR(d.norm(), 1.0f, 1e-5f) << i;  // float rounding of 128 terms
      if (root) {
        EXPECT_GE(d.minCoeff(), 0.0f);
        EXPECT_NEAR(d.cwiseAbs2().sum(), 1.0f, 1e-5f);  // (sqrt of L1-normalized)^2 sums to 1
      }
    }
  }
}

TEST(Sift, MaxKeypointsKeepsTheStrongestDeterministically) {
  const testing::DiscTexture texture(320, 240, 200, 11);
  const mesh::ImageU8 image = texture.Render(320, 240, 0.0, 1.0, {0, 0});
  SiftOptions options;
  options.max_keypoints = 0;
  const ImageFeatures all = ExtractSift(image, options);
  ASSERT_GT(all.NumKeypoints(), 40u);
  for (size_t i = 1; i < all.NumKeypoints(); ++i) EXPECT_GE(all.scores[i - 1], all.scores[i]);
  options.max_keypoints = 25;
  const ImageFeatures top = ExtractSift(image, options);
  ASSERT_EQ(top.NumKeypoints(), 25u);
  for (size_t i = 0; i < 25; ++i) {
    EXPECT_EQ(top.keypoints[i], all.keypoints[i]) << i;
    EXPECT_EQ(top.scores[i], all.scores[i]);
  }
  // Descriptors do not depend on which other keypoints were kept.
  EXPECT_TRUE(std::equal(top.descriptors.begin(), top.descriptors.end(), all.descriptors.begin()));
  const ImageFeatures again = ExtractSift(image, options);
  EXPECT_EQ(again.keypoints, top.keypoints);
  EXPECT_EQ(again.descriptors, top.descriptors);
}

TEST(Sift, UprightKeepsEachKeypointOnce) {
  const testing::DiscTexture texture(320, 240, 200, 13);
  const mesh::ImageU8 image = texture.Render(320, 240, 0.0, 1.0, {0, 0});
  SiftOptions options;
  options.max_keypoints = 0;
  const ImageFeatures oriented = ExtractSift(image, options);
  options.upright = true;
  const ImageFeatures upright = ExtractSift(image, options);
  std::set<std::tuple<float, float, float>> unique_oriented, unique_upright;
  for (size_t i = 0; i < oriented.NumKeypoints(); ++i) {
    unique_oriented.insert({oriented.keypoints[i].x(), oriented.keypoints[i].y(), oriented.scores[i]});
  }
  for (size_t i = 0; i < upright.NumKeypoints(); ++i) {
    unique_upright.insert({upright.keypoints[i].x(), upright.keypoints[i].y(), upright.scores[i]});
  }
  // OpenCV splits some keypoints into several orientations; upright keeps
  // one of each, and finds the same set of positions.
  EXPECT_GT(oriented.NumKeypoints(), unique_oriented.size());
  EXPECT_EQ(upright.NumKeypoints(), unique_upright.size());
  EXPECT_EQ(unique_upright, unique_oriented);
}

// Upright descriptors of a rotated image differ, oriented ones match: checks
// that `upright` really fixes the orientation. The texture is rotated by 90
// degrees about the image centre (an exact pixel permutation).
TEST(Sift, UprightIsNotRotationInvariant) {
  const testing::DiscTexture texture(240, 240, 150, 17);
  const mesh::ImageU8 image = texture.Render(240, 240, 0.0, 1.0, {0, 0});
  mesh::ImageU8 rotated(240, 240, 3);
  for (int j = 0; j < 240; ++j) {
    for (int i = 0; i < 240; ++i) {
      for (int c = 0; c < 3; ++c) rotated.at(239 - j, i, c) = image.at(i, j, c);
    }
  }
  auto mean_nn_distance = [&](bool upright) {
    SiftOptions options;
    options.upright = upright;
    options.max_keypoints = 200;
    const ImageFeatures a = ExtractSift(image, options), b = ExtractSift(rotated, options);
    double sum = 0;
    for (size_t i = 0; i < a.NumKeypoints(); ++i) {
      // The rotated position of keypoint i: (x, y) -> (240 - y, x).
      const Eigen::Vector2d p(240.0 - a.keypoints[i].y(), a.keypoints[i].x());
      double best = 1e9;
      for (size_t j = 0; j < b.NumKeypoints(); ++j) {
        if ((b.keypoints[j].cast<double>() - p).norm() > 1.0) continue;
        const Eigen::Map<const Eigen::VectorXf> da(a.Descriptor(i), 128), db(b.Descriptor(j), 128);
        best = std::min(best, static_cast<double>((da - db).norm()));
      }
      sum += std::min(best, 2.0);
    }
    return sum / std::max<size_t>(a.NumKeypoints(), 1);
  };
  const double oriented = mean_nn_distance(false), upright = mean_nn_distance(true);
  EXPECT_LT(oriented, 0.5);
  EXPECT_GT(upright, oriented + 0.3);
}

TEST(Sift, BadImagesAndOptions) {
  EXPECT_THAT(ErrorOf([] { ExtractSift(mesh::ImageU8(), SiftOptions()); }), HasSubstr("image: the image is empty"));
  EXPECT_THAT(ErrorOf([] { ExtractSift(mesh::ImageU8(8, 8, 2), SiftOptions()); }),
              HasSubstr("unsupported channel count 2"));
  SiftOptions options;
  options.contrast_threshold = 0;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("SiftOptions.contrast_threshold"));
  options = SiftOptions();
  options.max_side = -1;
  EXPECT_THAT(ErrorOf([&] { ExtractSift(mesh::ImageU8(8, 8, 1), options); }), HasSubstr("SiftOptions.max_side"));
}

}  // namespace
}  // namespace meshloc::loc
