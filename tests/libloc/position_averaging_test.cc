#include "libloc/position_averaging.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "libmesh/error.h"
#include "tests/libloc/synthetic_matches.h"

namespace meshloc::loc {
namespace {

using ::testing::HasSubstr;

TEST(PositionAveraging, MovesBiasedCentreTowardsTruth) {
  // A narrow camera far from its points (depths 2-20, a 12 px threshold) has
  // a position uncertainty of the order of the grid step, as in Aachen.
  const auto m = testing::MakeMatches(testing::TestPinholeCamera(), 500, 0.3, 1.0, 4);
  const Eigen::Vector3d truth = CameraCenter(m.cam_from_world);
  for (const Eigen::Vector3d& bias :
       {Eigen::Vector3d(0.5, 0, 0), Eigen::Vector3d(0, -0.4, 0.3), Eigen::Vector3d(0.25, 0.25, -0.5)}) {
    const Rigid3 biased = PoseFromCenter(m.cam_from_world.rotation, truth + bias);
    PositionAveragingOptions options;
    options.half_extent = 1.0;
    options.step = 0.25;
    options.max_error_px = 12.0;
    PositionAveragingReport report;
    const Rigid3 averaged = AveragePosition(m.points2D_px, m.points3D, m.camera, biased, options, &report);
    EXPECT_EQ(report.num_positions, 9 * 9 * 9);
    EXPECT_GT(report.total_inliers, 0);
    // The rotation is kept exactly; the centre moves back by at least 30 %
    // (about half on these seeds: far cells keep some inliers of the distant
    // points, which pulls the weighted mean towards the grid centre).
    EXPECT_EQ(averaged.rotation.coeffs(), biased.rotation.coeffs());
    EXPECT_LT((CameraCenter(averaged) - truth).norm(), 0.7 * bias.norm()) << bias.transpose();
    EXPECT_GE(report.max_inliers, report.input_inliers);
  }
}

TEST(PositionAveraging, SameResultForAnyThreadCount) {
  const auto m = testing::MakeMatches(testing::TestPinholeCamera(), 300, 0.2, 1.0, 5);
  const Rigid3 biased =
      PoseFromCenter(m.cam_from_world.rotation, CameraCenter(m.cam_from_world) + Eigen::Vector3d(0.1, 0, 0));
  PositionAveragingOptions options;
  options.half_extent = 0.25;
  options.step = 0.05;
  const Rigid3 one = AveragePosition(m.points2D_px, m.points3D, m.camera, biased, options);
  options.num_threads = 2;
  const Rigid3 two = AveragePosition(m.points2D_px, m.points3D, m.camera, biased, options);
  EXPECT_EQ(one.translation, two.translation);
}

TEST(PositionAveraging, NoInliersKeepsPose) {
  const auto m = testing::MakeMatches(testing::TestPinholeCamera(), 50, 0.0, 0.0, 6);
  // 100 units away: nothing reprojects within the threshold anywhere on the grid.
  const Rigid3 far =
      PoseFromCenter(m.cam_from_world.rotation, CameraCenter(m.cam_from_world) + Eigen::Vector3d(100, 0, 0));
  PositionAveragingReport report;
  const Rigid3 out = AveragePosition(m.points2D_px, m.points3D, m.camera, far, PositionAveragingOptions{}, &report);
  EXPECT_EQ(report.total_inliers, 0);
  EXPECT_EQ(out.translation, far.translation);
}

TEST(PositionAveraging, BadOptionsNameTheField) {
  PositionAveragingOptions o;
  o.step = 2.0;
  try {
    o.Check();
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("PositionAveragingOptions.step"));
  }
  o = PositionAveragingOptions{};
  o.half_extent = -1;
  EXPECT_THROW(o.Check(), Error);
}

}  // namespace
}  // namespace meshloc::loc
