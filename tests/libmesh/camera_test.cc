#include "libmesh/camera.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

namespace meshloc {
namespace {

using ::testing::HasSubstr;

std::vector<std::string> Split(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> tokens;
  for (std::string token; in >> token;) tokens.push_back(token);
  return tokens;
}

Camera Parse(const std::string& line) {
  return ParseCamera(Split(line), 0, {"queries.txt", 7, "query 'q.jpg'"});
}

// Realistic intrinsics for every model: what Aachen's queries, phones and
// calibrated rigs produce.
std::vector<Camera> RealisticCameras() {
  return {
      Camera::Create(CameraModelId::kSimplePinhole, 1600, 1200, {1500, 800, 600}),
      Camera::Create(CameraModelId::kPinhole, 1024, 768, {800, 810, 512, 384}),
      // Aachen Day-Night query camera (hloc's queries_with_intrinsics).
      Camera::Create(CameraModelId::kSimpleRadial, 1600, 1200, {1469.2, 800, 600, -0.0353}),
      Camera::Create(CameraModelId::kRadial, 1600, 1067, {1300, 800, 533.5, -0.08, 0.02}),
      // A phone camera calibrated with OpenCV.
      Camera::Create(CameraModelId::kOpenCV, 1920, 1440, {1500, 1502, 960.3, 719.4, 0.08, -0.2, 1e-3, -5e-4}),
      // A rational model with all of k1..k6.
      Camera::Create(CameraModelId::kFullOpenCV,
                     1280,
                     960,
                     {900, 901, 640.5, 479.5, -0.3, 0.1, 1e-3, -1e-3, 0.01, 0.05, -0.01, 0.002}),
  };
}

TEST(CameraModel, NamesRoundTrip) {
  for (CameraModelId id : {CameraModelId::kSimplePinhole,
                           CameraModelId::kPinhole,
                           CameraModelId::kSimpleRadial,
                           CameraModelId::kRadial,
                           CameraModelId::kOpenCV,
                           CameraModelId::kFullOpenCV}) {
    EXPECT_EQ(CameraModelFromString(CameraModelToString(id)), id);
    EXPECT_EQ(CameraModelFromId(static_cast<int32_t>(id)), id);
  }
  EXPECT_EQ(CameraModelToString(CameraModelId::kFullOpenCV), "FULL_OPENCV");
  EXPECT_EQ(CameraModelNumParams(CameraModelId::kSimplePinhole), 3u);
  EXPECT_EQ(CameraModelNumParams(CameraModelId::kPinhole), 4u);
  EXPECT_EQ(CameraModelNumParams(CameraModelId::kSimpleRadial), 4u);
  EXPECT_EQ(CameraModelNumParams(CameraModelId::kRadial), 5u);
  EXPECT_EQ(CameraModelNumParams(CameraModelId::kOpenCV), 8u);
  EXPECT_EQ(CameraModelNumParams(CameraModelId::kFullOpenCV), 12u);
}

TEST(CameraModel, UnknownAndUnsupportedModels) {
  try {
    CameraModelFromString("FISHEYE_X");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("unknown camera model 'FISHEYE_X'"));
    EXPECT_THAT(e.what(), HasSubstr("SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV"));
  }
  EXPECT_THROW(CameraModelFromString("pinhole"), Error);  // names are case-sensitive, as in COLMAP
  try {
    CameraModelFromId(5);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("OPENCV_FISHEYE"));
    EXPECT_THAT(e.what(), HasSubstr("not supported"));
  }
  EXPECT_THAT([] { CameraModelFromString("FOV"); }, ::testing::ThrowsMessage<Error>(HasSubstr("not supported")));
  EXPECT_THROW(CameraModelFromId(42), Error);
  EXPECT_THROW(CameraModelFromId(-1), Error);
}

TEST(Camera, CreateChecksParamCount) {
  EXPECT_THAT(
      [] {
        Camera::Create(CameraModelId::kOpenCV, 640, 480, {500, 500, 320, 240}, 3);
      },
      ::testing::ThrowsMessage<Error>(AllOf(HasSubstr("camera 3"), HasSubstr("OPENCV takes 8 params, got 4"))));
}

TEST(Camera, Accessors) {
  const Camera simple = Camera::Create(CameraModelId::kSimpleRadial, 1600, 1200, {1469.2, 800, 600, -0.0353});
  EXPECT_EQ(simple.FocalLengthX(), 1469.2);
  EXPECT_EQ(simple.FocalLengthY(), 1469.2);
  EXPECT_EQ(simple.PrincipalPointX(), 800);
  EXPECT_EQ(simple.PrincipalPointY(), 600);
  EXPECT_TRUE(simple.HasDistortion());
  const Camera opencv = Camera::Create(CameraModelId::kOpenCV, 1920, 1440, {1500, 1502, 960, 720, 0, 0, 0, 0});
  EXPECT_EQ(opencv.FocalLengthX(), 1500);
  EXPECT_EQ(opencv.FocalLengthY(), 1502);
  EXPECT_EQ(opencv.PrincipalPointX(), 960);
  EXPECT_EQ(opencv.PrincipalPointY(), 720);
  // All distortion coefficients zero: projects like a pinhole.
  EXPECT_FALSE(opencv.HasDistortion());
  EXPECT_FALSE(Camera::Create(CameraModelId::kPinhole, 10, 10, {5, 5, 5, 5}).HasDistortion());
}

TEST(Camera, PinholeOnlyKeepsIntrinsics) {
  const Camera opencv =
      Camera::Create(CameraModelId::kOpenCV, 1920, 1440, {1500, 1502, 960.3, 719.4, 0.08, -0.2, 1e-3, -5e-4}, 9);
  const Camera pinhole = opencv.PinholeOnly();
  EXPECT_EQ(pinhole.model, CameraModelId::kPinhole);
  EXPECT_EQ(pinhole.camera_id, 9u);
  EXPECT_EQ(pinhole.width, 1920u);
  EXPECT_EQ(pinhole.height, 1440u);
  EXPECT_EQ(pinhole.params, (std::vector<double>{1500, 1502, 960.3, 719.4}));
  const Camera simple = Camera::Create(CameraModelId::kSimpleRadial, 1600, 1200, {1469.2, 800, 600, -0.0353});
  EXPECT_EQ(simple.PinholeOnly().params, (std::vector<double>{1469.2, 1469.2, 800, 600}));
}

// Pixel convention (DESIGN.md, COLMAP): (0,0) is the top-left corner of the
// top-left pixel, so pixel (col i, row j) covers [i, i+1) x [j, j+1) and its
// centre is (i+0.5, j+0.5); a principal point cx = W/2, cy = H/2 puts the
// optical axis (ray (0,0,1)) at the image centre.
TEST(Camera, PixelCentreConvention) {
  const Camera even = Camera::Create(CameraModelId::kPinhole, 640, 480, {500, 500, 320, 240});
  const auto centre = even.ProjectPoint(Eigen::Vector3d(0, 0, 1));
  ASSERT_TRUE(centre.has_value());
  EXPECT_EQ(*centre, Eigen::Vector2d(320, 240));  // the corner shared by the 4 middle pixels

  // Odd size: the centre of the middle pixel (320, 240) is (320.5, 240.5).
  const Camera odd = Camera::Create(CameraModelId::kPinhole, 641, 481, {500, 500, 320.5, 240.5});
  const auto axis = odd.RayInCam(Eigen::Vector2d(320 + 0.5, 240 + 0.5));
  ASSERT_TRUE(axis.has_value());
  EXPECT_EQ(*axis, Eigen::Vector3d(0, 0, 1));

  // The ray through the centre of the top-left pixel.
  const auto top_left = even.RayInCam(Eigen::Vector2d(0.5, 0.5));
  ASSERT_TRUE(top_left.has_value());
  EXPECT_NEAR((*top_left - Eigen::Vector3d(-319.5 / 500, -239.5 / 500, 1).normalized()).norm(), 0, 1e-15);
}

TEST(Camera, ProjectPointRejectsPointsBehindTheCamera) {
  const Camera camera = Camera::Create(CameraModelId::kSimpleRadial, 1600, 1200, {1469.2, 800, 600, -0.0353});
  EXPECT_FALSE(camera.ProjectPoint(Eigen::Vector3d(0.1, 0.2, 0)).has_value());
  EXPECT_FALSE(camera.ProjectPoint(Eigen::Vector3d(0.1, 0.2, -3)).has_value());
  EXPECT_FALSE(camera.ProjectPoint(Eigen::Vector3d(0, 0, std::nan(""))).has_value());
  const auto in_front = camera.ProjectPoint(Eigen::Vector3d(0.1, 0.2, 2));
  ASSERT_TRUE(in_front.has_value());
  EXPECT_NEAR((*in_front - camera.ImgFromCam(Eigen::Vector2d(0.05, 0.1))).norm(), 0, 1e-12);
}

// The distortion formulas, evaluated by hand at one point per model
// (COLMAP's camera_models.h).
TEST(Camera, DistortMatchesColmapFormulas) {
  const double u = 0.3, v = -0.2, r2 = u * u + v * v;
  {
    const Camera c = Camera::Create(CameraModelId::kSimpleRadial, 100, 100, {100, 50, 50, -0.1});
    const Eigen::Vector2d d = c.Distort({u, v});
    EXPECT_NEAR(d.x(), u + u * -0.1 * r2, 1e-16);
    EXPECT_NEAR(d.y(), v + v * -0.1 * r2, 1e-16);
  }
  {
    const Camera c = Camera::Create(CameraModelId::kRadial, 100, 100, {100, 50, 50, -0.1, 0.03});
    const Eigen::Vector2d d = c.Distort({u, v});
    EXPECT_NEAR(d.x(), u * (1 - 0.1 * r2 + 0.03 * r2 * r2), 1e-16);
    EXPECT_NEAR(d.y(), v * (1 - 0.1 * r2 + 0.03 * r2 * r2), 1e-16);
  }
  const double k1 = -0.1, k2 = 0.03, p1 = 0.002, p2 = -0.003, k3 = 0.01, k4 = 0.02, k5 = -0.01, k6 = 0.005;
  {
    const Camera c = Camera::Create(CameraModelId::kOpenCV, 100, 100, {100, 110, 50, 50, k1, k2, p1, p2});
    const Eigen::Vector2d d = c.Distort({u, v});
    const double radial = 1 + k1 * r2 + k2 * r2 * r2;
    EXPECT_NEAR(d.x(), u * radial + 2 * p1 * u * v + p2 * (r2 + 2 * u * u), 1e-16);
    EXPECT_NEAR(d.y(), v * radial + 2 * p2 * u * v + p1 * (r2 + 2 * v * v), 1e-16);
  }
  {
    const Camera c =
        Camera::Create(CameraModelId::kFullOpenCV, 100, 100, {100, 110, 50, 50, k1, k2, p1, p2, k3, k4, k5, k6});
    const Eigen::Vector2d d = c.Distort({u, v});
    const double r4 = r2 * r2, r6 = r4 * r2;
    const double radial = (1 + k1 * r2 + k2 * r4 + k3 * r6) / (1 + k4 * r2 + k5 * r4 + k6 * r6);
    EXPECT_NEAR(d.x(), u * radial + 2 * p1 * u * v + p2 * (r2 + 2 * u * u), 1e-16);
    EXPECT_NEAR(d.y(), v * radial + 2 * p2 * u * v + p1 * (r2 + 2 * v * v), 1e-16);
  }
  // Pixel from normalized: f * distorted + c.
  const Camera c = Camera::Create(CameraModelId::kOpenCV, 100, 100, {100, 110, 50, 40, k1, k2, p1, p2});
  const Eigen::Vector2d d = c.Distort({u, v});
  EXPECT_NEAR((c.ImgFromCam({u, v}) - Eigen::Vector2d(100 * d.x() + 50, 110 * d.y() + 40)).norm(), 0, 1e-13);
}

// Central differences with h = 1e-6 have truncation error ~h² |d³f| ~ 1e-12
// and rounding error ~1e-16 / h = 1e-10; 1e-8 leaves a margin over both and
// still catches any wrong term (those are >= 1e-3 here).
TEST(Camera, JacobianMatchesFiniteDifferences) {
  const double h = 1e-6;
  for (const Camera& camera : RealisticCameras()) {
    for (const Eigen::Vector2d& p : {Eigen::Vector2d(0, 0),
                                     Eigen::Vector2d(0.3, -0.2),
                                     Eigen::Vector2d(-0.5, 0.4),
                                     Eigen::Vector2d(0.6, 0.45),
                                     Eigen::Vector2d(-0.1, -0.7)}) {
      const Eigen::Matrix2d analytic = camera.DistortionJacobian(p);
      Eigen::Matrix2d numeric;
      for (int k = 0; k < 2; ++k) {
        Eigen::Vector2d dp = Eigen::Vector2d::Zero();
        dp[k] = h;
        numeric.col(k) = (camera.Distort(p + dp) - camera.Distort(p - dp)) / (2 * h);
      }
      EXPECT_LT((analytic - numeric).cwiseAbs().maxCoeff(), 1e-8)
          << CameraModelToString(camera.model) << " at " << p.transpose() << "\nanalytic\n"
          << analytic << "\nnumeric\n"
          << numeric;
    }
  }
}

// Every pixel of a grid spanning the whole image, borders included, is
// unprojected and projected back. Undistort stops at a residual of 1e-10 px
// (Newton converges quadratically, so the final residual is normally near
// 1e-13 px, the rounding of f * x + c), hence the 1e-10 px bound.
TEST(Camera, ProjectionRoundTripOverTheWholeImage) {
  for (const Camera& camera : RealisticCameras()) {
    SCOPED_TRACE(camera.ToString());
    ASSERT_NO_THROW(camera.Check());
    constexpr int kSteps = 64;
    double max_error_px = 0;
    int failures = 0;
    for (int iy = 0; iy <= kSteps; ++iy) {
      for (int ix = 0; ix <= kSteps; ++ix) {
        const Eigen::Vector2d pixel(double(camera.width) * ix / kSteps, double(camera.height) * iy / kSteps);
        const std::optional<Eigen::Vector3d> ray = camera.RayInCam(pixel);
        if (!ray) {
          ++failures;
          continue;
        }
        EXPECT_NEAR(ray->norm(), 1.0, 1e-15);
        // A point 7.5 units along the ray projects to the same pixel.
        const std::optional<Eigen::Vector2d> back = camera.ProjectPoint(7.5 * *ray);
        ASSERT_TRUE(back.has_value()) << pixel.transpose();
        max_error_px = std::max(max_error_px, (*back - pixel).norm());
        const std::optional<Eigen::Vector2d> normalized = camera.CamFromImg(pixel);
        ASSERT_TRUE(normalized.has_value());
        max_error_px = std::max(max_error_px, (camera.ImgFromCam(*normalized) - pixel).norm());
      }
    }
    EXPECT_EQ(failures, 0);
    EXPECT_LT(max_error_px, 1e-10);
  }
}

// The other direction: undistorted points -> distort -> undistort recovers
// the point (the solution on the branch around the origin is unique).
TEST(Camera, UndistortInvertsDistort) {
  for (const Camera& camera : RealisticCameras()) {
    SCOPED_TRACE(camera.ToString());
    for (double u = -0.6; u <= 0.6; u += 0.05) {
      for (double v = -0.45; v <= 0.45; v += 0.05) {
        const Eigen::Vector2d p(u, v);
        const std::optional<Eigen::Vector2d> q = camera.Undistort(camera.Distort(p));
        ASSERT_TRUE(q.has_value()) << p.transpose();
        // 1e-10 px over a focal length of ~1000 px is 1e-13 normalized; the
        // Jacobian is ~1 here, so the point is recovered to ~1e-13.
        EXPECT_LT((*q - p).norm(), 1e-12) << p.transpose();
      }
    }
  }
}

// SIMPLE_RADIAL with strong barrel distortion k = -0.5: the radial map
// ρ(r) = r (1 + k r²) peaks at r_fold = 1/sqrt(-3k) = 0.8165 with
// ρ_max = 0.5443, i.e. 272 px from the centre at f = 500. Pixels farther out
// are images of no valid ray (their preimages lie beyond the fold, where the
// lens model is meaningless) and must give nullopt, not a wrong ray.
TEST(Camera, StrongDistortionOutsideTheValidDomainGivesNullopt) {
  const double k = -0.5;
  const Camera camera = Camera::Create(CameraModelId::kSimpleRadial, 1000, 1000, {500, 500, 500, k});
  const double r_fold = 1 / std::sqrt(-3 * k);
  const double rho_max_px = 500 * r_fold * (1 + k * r_fold * r_fold);
  ASSERT_NEAR(rho_max_px, 272.166, 1e-3);

  // The corners (707 px from the centre) and pixels just beyond the fold.
  EXPECT_FALSE(camera.RayInCam(Eigen::Vector2d(0, 0)).has_value());
  EXPECT_FALSE(camera.RayInCam(Eigen::Vector2d(1000, 1000)).has_value());
  EXPECT_FALSE(camera.RayInCam(Eigen::Vector2d(500 + rho_max_px + 0.01, 500)).has_value());
  EXPECT_FALSE(camera.RayInCam(Eigen::Vector2d(500, 500 - rho_max_px - 0.01)).has_value());
  EXPECT_FALSE(camera.CamFromImg(Eigen::Vector2d(500 + 400, 500 + 100)).has_value());

  // Just inside: a valid ray on the branch around the origin (r < r_fold).
  for (double rho_px : {1.0, 100.0, 200.0, 260.0, rho_max_px - 0.5}) {
    const Eigen::Vector2d pixel(500 + rho_px * 0.6, 500 - rho_px * 0.8);
    const std::optional<Eigen::Vector2d> normalized = camera.CamFromImg(pixel);
    ASSERT_TRUE(normalized.has_value()) << rho_px;
    EXPECT_LT(normalized->norm(), r_fold);
    EXPECT_LT((camera.ImgFromCam(*normalized) - pixel).norm(), 1e-10);
  }

  // A point beyond the fold (r = 1.2, s = 1 + k r² = 0.28) lands 168 px from
  // the centre, inside the image: projecting it would be silently wrong.
  const Eigen::Vector3d beyond(1.2, 0, 1);
  EXPECT_FALSE(camera.ProjectPoint(beyond).has_value());
  // Undistorting that pixel finds the preimage on the valid branch, not 1.2.
  const std::optional<Eigen::Vector2d> valid = camera.Undistort(camera.Distort({1.2, 0}));
  ASSERT_TRUE(valid.has_value());
  EXPECT_LT(valid->norm(), r_fold);
  EXPECT_NEAR((camera.Distort(*valid) - camera.Distort({1.2, 0})).norm(), 0, 1e-12);
  // And beyond the zero of s (r > sqrt(2), where det J > 0 again because
  // both factors are negative) is rejected too.
  EXPECT_FALSE(camera.ProjectPoint(Eigen::Vector3d(1.6, 0, 1)).has_value());
}

// RADIAL/OPENCV: dρ/dr = 1 + 3 k1 r² + 5 k2 r⁴ can dip below zero between
// r = 0 and a point where it is positive again (k1 < 0, k2 > 0): such a point
// is beyond the fold although det J > 0 there.
TEST(Camera, FoldBetweenOriginAndPointIsDetected) {
  // q(t) = 1 - 3 t + 2 t² has roots t = 0.5 and 1; q(2) = 3 > 0.
  const Camera camera = Camera::Create(CameraModelId::kRadial, 1000, 1000, {500, 500, 500, -1.0, 0.4});
  const Eigen::Vector2d beyond(std::sqrt(2.0), 0);
  EXPECT_GT(camera.DistortionJacobian(beyond).determinant(), 0);
  EXPECT_FALSE(camera.ProjectPoint(Eigen::Vector3d(beyond.x(), 0, 1)).has_value());
  EXPECT_TRUE(camera.ProjectPoint(Eigen::Vector3d(0.5, 0, 1)).has_value());
  // FULL_OPENCV with a denominator that vanishes at r² = 1 / 0.8.
  const Camera rational =
      Camera::Create(CameraModelId::kFullOpenCV, 1000, 1000, {500, 500, 500, 500, 0, 0, 0, 0, 0, -0.8, 0, 0});
  EXPECT_FALSE(rational.ProjectPoint(Eigen::Vector3d(1.2, 0, 1)).has_value());
  EXPECT_TRUE(rational.ProjectPoint(Eigen::Vector3d(0.5, 0, 1)).has_value());
}

// Pincushion near the centre, barrel outside (k1 > 0, k2 < 0): the fold is
// at r = 1 (dρ/dr = 1 + 2.25 r² - 3.25 r⁴) but ρ(1) = 1.1, so valid points
// just inside the fold distort to radii beyond it, where Newton's usual start
// (the distorted point itself) has det J < 0.
TEST(Camera, PincushionThenBarrelRecoversPointsNearTheFold) {
  const Camera camera = Camera::Create(CameraModelId::kRadial, 1000, 1000, {500, 500, 500, 0.75, -0.65});
  for (double r : {0.5, 0.9, 0.98, 0.995}) {
    const Eigen::Vector2d p(0.6 * r, -0.8 * r);
    const Eigen::Vector2d distorted = camera.Distort(p);
    ASSERT_GT(distorted.norm(), r);
    const std::optional<Eigen::Vector2d> q = camera.Undistort(distorted);
    ASSERT_TRUE(q.has_value()) << r;
    // Near the fold dρ/dr -> 0 amplifies the 1e-13 residual: 1e-9 at r = 0.995.
    EXPECT_LT((*q - p).norm(), 1e-9) << r;
  }
  EXPECT_FALSE(camera.ProjectPoint(Eigen::Vector3d(1.01, 0, 1)).has_value());
}

TEST(Camera, NonFiniteInputGivesNullopt) {
  const Camera camera = Camera::Create(CameraModelId::kOpenCV, 1920, 1440, {1500, 1502, 960, 720, 0.08, -0.2, 0, 0});
  EXPECT_FALSE(camera.CamFromImg(Eigen::Vector2d(std::nan(""), 3)).has_value());
  EXPECT_FALSE(camera.RayInCam(Eigen::Vector2d(1, INFINITY)).has_value());
  const Camera pinhole = camera.PinholeOnly();
  EXPECT_FALSE(pinhole.CamFromImg(Eigen::Vector2d(std::nan(""), 3)).has_value());
}

TEST(Camera, RescaleKeepsTheBorders) {
  for (const Camera& camera : RealisticCameras()) {
    SCOPED_TRACE(camera.ToString());
    const Camera small = camera.RescaledToMaxSide(1024);
    EXPECT_EQ(std::max(small.width, small.height), 1024u);
    const double s = 1024.0 / double(std::max(camera.width, camera.height));
    EXPECT_EQ(small.width, uint64_t(std::llround(double(camera.width) * s)));
    EXPECT_EQ(small.height, uint64_t(std::llround(double(camera.height) * s)));
    const bool two_focal = camera.model == CameraModelId::kPinhole || camera.model == CameraModelId::kOpenCV ||
                           camera.model == CameraModelId::kFullOpenCV;
    // Distortion coefficients act on normalized coordinates: unchanged.
    const size_t first_extra = two_focal ? 4 : 3;
    EXPECT_EQ(std::vector<double>(small.params.begin() + first_extra, small.params.end()),
              std::vector<double>(camera.params.begin() + first_extra, camera.params.end()));
    if (!two_focal) continue;
    // Two-focal models: the image corners map to the corners (to rounding).
    const double sx = double(small.width) / double(camera.width);
    const double sy = double(small.height) / double(camera.height);
    EXPECT_DOUBLE_EQ(small.FocalLengthX(), camera.FocalLengthX() * sx);
    EXPECT_DOUBLE_EQ(small.FocalLengthY(), camera.FocalLengthY() * sy);
    for (const Eigen::Vector2d& corner : {Eigen::Vector2d(0, 0),
                                          Eigen::Vector2d(double(camera.width), 0),
                                          Eigen::Vector2d(double(camera.width), double(camera.height))}) {
      const std::optional<Eigen::Vector2d> normalized = camera.CamFromImg(corner);
      ASSERT_TRUE(normalized.has_value());
      const Eigen::Vector2d mapped = small.ImgFromCam(*normalized);
      EXPECT_NEAR(mapped.x(), corner.x() * sx, 1e-9);
      EXPECT_NEAR(mapped.y(), corner.y() * sy, 1e-9);
    }
    EXPECT_NEAR((small.ImgFromCam(*camera.CamFromImg({double(camera.width), double(camera.height)})) -
                 Eigen::Vector2d(double(small.width), double(small.height)))
                    .norm(),
                0,
                1e-9);
  }
}

TEST(Camera, RescaleSingleFocalUsesTheMeanFactor) {
  // 1600 x 1067 -> 1024 x 683 (1067 * 0.64 = 682.88 rounds to 683).
  const Camera camera = Camera::Create(CameraModelId::kRadial, 1600, 1067, {1300, 800, 533.5, -0.08, 0.02});
  const Camera small = camera.RescaledToMaxSide(1024);
  EXPECT_EQ(small.width, 1024u);
  EXPECT_EQ(small.height, 683u);
  const double sx = 1024.0 / 1600, sy = 683.0 / 1067;
  EXPECT_DOUBLE_EQ(small.params[0], 1300 * 0.5 * (sx + sy));
  EXPECT_DOUBLE_EQ(small.params[1], 800 * sx);
  EXPECT_DOUBLE_EQ(small.params[2], 533.5 * sy);
  EXPECT_EQ(small.params[3], -0.08);
  EXPECT_EQ(small.params[4], 0.02);
}

TEST(Camera, RescaleToMaxSideDoesNotUpscaleUnlessAsked) {
  const Camera camera = Camera::Create(CameraModelId::kPinhole, 800, 600, {700, 700, 400, 300});
  EXPECT_EQ(camera.RescaledToMaxSide(1024).ToString(), camera.ToString());
  EXPECT_EQ(camera.RescaledToMaxSide(800).ToString(), camera.ToString());
  const Camera up = camera.RescaledToMaxSide(1600, /*allow_upscale=*/true);
  EXPECT_EQ(up.width, 1600u);
  EXPECT_EQ(up.height, 1200u);
  EXPECT_EQ(up.params, (std::vector<double>{1400, 1400, 800, 600}));
  // Portrait images: the height is the max side.
  const Camera portrait = Camera::Create(CameraModelId::kPinhole, 3024, 4032, {3000, 3000, 1512, 2016});
  const Camera small = portrait.RescaledToMaxSide(1024);
  EXPECT_EQ(small.width, 768u);
  EXPECT_EQ(small.height, 1024u);
  EXPECT_THROW(camera.RescaledToMaxSide(0), Error);
  EXPECT_THROW(camera.Rescaled(0, 10), Error);
}

TEST(Camera, CheckRejectsBadParams) {
  const Camera good = Camera::Create(CameraModelId::kOpenCV, 1920, 1440, {1500, 1502, 960, 720, 0.08, -0.2, 0, 0}, 4);
  EXPECT_NO_THROW(good.Check("cameras.txt"));
  const auto expect_rejected = [](const Camera& camera, const std::string& why) {
    try {
      camera.Check("cameras.txt");
      ADD_FAILURE() << "accepted: " << why;
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), HasSubstr("cameras.txt"));
      EXPECT_THAT(e.what(), HasSubstr("camera 4"));
      EXPECT_THAT(e.what(), HasSubstr(why));
    }
  };
  Camera bad = good;
  bad.width = 0;
  expect_rejected(bad, "image size 0x1440 is not positive");
  bad = good;
  bad.height = 0;
  expect_rejected(bad, "is not positive");
  bad = good;
  bad.params[5] = std::nan("");
  expect_rejected(bad, "param 5 is not finite");
  bad = good;
  bad.params[2] = INFINITY;
  expect_rejected(bad, "param 2 is not finite");
  bad = good;
  bad.params[0] = 0;
  expect_rejected(bad, "focal length");
  bad = good;
  bad.params[1] = -1500;
  expect_rejected(bad, "focal length");
  bad = good;
  bad.params.pop_back();
  expect_rejected(bad, "OPENCV takes 8 params, got 7");
}

TEST(Camera, ToStringRoundTripsExactly) {
  const std::vector<Camera> cameras = {
      Camera::Create(CameraModelId::kSimpleRadial, 1600, 1200, {1469.2, 800, 600, -0.0353}),
      Camera::Create(CameraModelId::kFullOpenCV,
                     4032,
                     3024,
                     {1.0 / 3, 2.0 / 3, 0.1, 1e300, 1e-300, -0.0, 5e-324, 123456789.12345678, -1.0 / 7, 0.2, 0.3, 1}),
  };
  EXPECT_EQ(cameras[0].ToString(), "SIMPLE_RADIAL 1600 1200 1469.2 800 600 -0.0353");
  for (const Camera& camera : cameras) {
    const Camera parsed = Parse(camera.ToString());
    EXPECT_EQ(parsed.model, camera.model);
    EXPECT_EQ(parsed.width, camera.width);
    EXPECT_EQ(parsed.height, camera.height);
    ASSERT_EQ(parsed.params.size(), camera.params.size());
    for (size_t i = 0; i < camera.params.size(); ++i) {
      EXPECT_EQ(std::signbit(parsed.params[i]), std::signbit(camera.params[i]));
      EXPECT_EQ(parsed.params[i], camera.params[i]) << i;
    }
  }
}

TEST(ParseCamera, ReadsAnHlocQueryTail) {
  const std::vector<std::string> tokens = Split("query/night/IMG_1.jpg SIMPLE_RADIAL 1600 1200 1469.2 800 600 -0.0353");
  const Camera camera = ParseCamera(tokens, 1, {"queries.txt", 3, ""});
  EXPECT_EQ(camera.model, CameraModelId::kSimpleRadial);
  EXPECT_EQ(camera.width, 1600u);
  EXPECT_EQ(camera.height, 1200u);
  EXPECT_EQ(camera.params, (std::vector<double>{1469.2, 800, 600, -0.0353}));
  // Exponents and a leading '+' (printf %+g) are numbers too.
  EXPECT_EQ(Parse("PINHOLE 10 20 1e3 +1.5E2 5 -0").params, (std::vector<double>{1000, 150, 5, 0}));
}

TEST(ParseCamera, ErrorsNameTheLocationAndTheProblem) {
  const auto expect_error = [](const std::string& line, const std::string& why) {
    try {
      Parse(line);
      ADD_FAILURE() << "accepted: " << line;
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), HasSubstr("queries.txt:7: query 'q.jpg': ")) << line;
      EXPECT_THAT(e.what(), HasSubstr(why)) << line;
    }
  };
  expect_error("FISHEYE 10 10 1 2 3", "unknown camera model 'FISHEYE' (supported: SIMPLE_PINHOLE, PINHOLE");
  expect_error("OPENCV_FISHEYE 10 10 1 2 3 4 5 6 7 8", "not supported");
  expect_error("PINHOLE 0 10 1 1 5 5", "camera width '0' is not a positive integer");
  expect_error("PINHOLE -5 10 1 1 5 5", "camera width '-5' is not a positive integer");
  expect_error("PINHOLE 12.5 10 1 1 5 5", "camera width '12.5' is not a positive integer");
  expect_error("PINHOLE 10 abc 1 1 5 5", "camera height 'abc' is not a positive integer");
  expect_error("PINHOLE 10 99999999999999999999999 1 1 5 5", "camera height");
  expect_error("PINHOLE 10 10 1 1 5", "PINHOLE takes 4 params, got 3");
  expect_error("PINHOLE 10 10 1 1 5 5 6", "PINHOLE takes 4 params, got 5");
  expect_error("PINHOLE 10 10 1 x 5 5", "camera param 1 'x' is not a number");
  expect_error("PINHOLE 10 10 1 1.5y 5 5", "camera param 1 '1.5y' is not a number");
  expect_error("PINHOLE 10 10 1 1 5 +", "camera param 3 '+' is not a number");
  expect_error("PINHOLE 10 10 1 1 nan 5", "param 2 is not finite");
  expect_error("PINHOLE 10 10 0 1 5 5", "focal length");
  expect_error("PINHOLE 10", "expected a camera 'MODEL WIDTH HEIGHT params...'");
}

}  // namespace
}  // namespace meshloc
