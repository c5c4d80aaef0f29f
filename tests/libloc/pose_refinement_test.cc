#include "libloc/pose_refinement.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "libloc/correspondences.h"
#include "libmesh/error.h"
#include "tests/libloc/synthetic_matches.h"

namespace meshloc::loc {
namespace {

using ::testing::HasSubstr;

Rigid3 Perturbed(const Rigid3& pose, double angle_rad, double offset) {
  const Eigen::Quaterniond dq(Eigen::AngleAxisd(angle_rad, Eigen::Vector3d(1, 2, 3).normalized()));
  return PoseFromCenter((dq * pose.rotation).normalized(), CameraCenter(pose) + Eigen::Vector3d(offset, -offset, 0));
}

TEST(PoseRefinement, EveryLossConvergesOnExactData) {
  const auto m = testing::MakeMatches(testing::TestPinholeCamera(), 200, 0.0, 0.0, 1);
  const UndistortedCorrespondences c = UndistortCorrespondences(m.points2D_px, m.points3D, m.camera);
  for (RobustLoss loss : {RobustLoss::kTrivial, RobustLoss::kHuber, RobustLoss::kCauchy, RobustLoss::kTruncated}) {
    PoseRefinementOptions options;
    options.loss = loss;
    // Truncation at 50 px keeps every point of this ~1 degree / 5 cm start.
    options.loss_scale_px = loss == RobustLoss::kTruncated ? 50.0 : 2.0;
    Rigid3 pose = Perturbed(m.cam_from_world, 0.01, 0.05);
    PoseRefinementReport report;
    ASSERT_TRUE(RefineAbsolutePose(c.normalized, c.points3D, c.fx, c.fy, options, &pose, &report));
    EXPECT_LT(RotationErrorDeg(pose, m.cam_from_world), 1e-7) << RobustLossToString(loss);
    EXPECT_LT(PositionError(pose, m.cam_from_world), 1e-7) << RobustLossToString(loss);
    EXPECT_LT(report.final_cost, 1e-12 * report.initial_cost + 1e-12);
    EXPECT_EQ(report.num_residuals, 200);
  }
}

TEST(PoseRefinement, CauchyResistsOutliersWhereTrivialDoesNot) {
  const auto m = testing::MakeMatches(testing::TestPinholeCamera(), 300, 0.2, 0.5, 2);
  const UndistortedCorrespondences c = UndistortCorrespondences(m.points2D_px, m.points3D, m.camera);
  PoseRefinementOptions cauchy;
  cauchy.loss = RobustLoss::kCauchy;
  cauchy.loss_scale_px = 2.0;
  Rigid3 robust = Perturbed(m.cam_from_world, 0.002, 0.01);
  ASSERT_TRUE(RefineAbsolutePose(c.normalized, c.points3D, c.fx, c.fy, cauchy, &robust));
  PoseRefinementOptions trivial;
  trivial.loss = RobustLoss::kTrivial;
  Rigid3 plain = Perturbed(m.cam_from_world, 0.002, 0.01);
  ASSERT_TRUE(RefineAbsolutePose(c.normalized, c.points3D, c.fx, c.fy, trivial, &plain));
  // 20 % gross outliers: least squares is dragged far off, Cauchy is not.
  EXPECT_LT(RotationErrorDeg(robust, m.cam_from_world), 0.05);
  EXPECT_GT(RotationErrorDeg(plain, m.cam_from_world), 4 * RotationErrorDeg(robust, m.cam_from_world));
}

TEST(PoseRefinement, TooFewPointsReturnsFalseAndKeepsPose) {
  const auto m = testing::MakeMatches(testing::TestPinholeCamera(), 2, 0.0, 0.0, 3);
  const UndistortedCorrespondences c = UndistortCorrespondences(m.points2D_px, m.points3D, m.camera);
  Rigid3 pose = Perturbed(m.cam_from_world, 0.01, 0.1);
  const Rigid3 before = pose;
  EXPECT_FALSE(RefineAbsolutePose(c.normalized, c.points3D, c.fx, c.fy, PoseRefinementOptions{}, &pose));
  EXPECT_EQ(pose.translation, before.translation);
}

TEST(RobustLoss, NamesRoundTripAndUnknownThrows) {
  for (RobustLoss loss : {RobustLoss::kTrivial, RobustLoss::kHuber, RobustLoss::kCauchy, RobustLoss::kTruncated}) {
    EXPECT_EQ(RobustLossFromString(RobustLossToString(loss)), loss);
  }
  try {
    RobustLossFromString("tukey");
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("tukey"));
    EXPECT_THAT(e.what(), HasSubstr("cauchy"));
  }
}

TEST(PoseRefinementOptions, CheckNamesTheField) {
  PoseRefinementOptions o;
  o.max_iterations = 0;
  try {
    o.Check();
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("max_iterations"));
  }
}

}  // namespace
}  // namespace meshloc::loc
