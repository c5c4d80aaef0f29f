#include "libmesh/rigid3.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <sstream>
#include <vector>

namespace meshloc {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Eigen's default constructor leaves vectors uninitialized: spell zero out.
const Eigen::Vector3d kNoTranslation = Eigen::Vector3d::Zero();

Eigen::Quaterniond AxisAngleDeg(double angle_deg, const Eigen::Vector3d& axis) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle_deg * kPi / 180, axis.normalized()));
}

std::vector<Rigid3> SomePoses() {
  return {
      Rigid3(),
      Rigid3(AxisAngleDeg(30, {0, 0, 1}), {1, 2, 3}),
      Rigid3(AxisAngleDeg(-117.3, {0.3, -1, 0.2}), {-40.5, 3.25, 1e3}),
      Rigid3(AxisAngleDeg(179.9, {1, 1, 1}), {0, -7, 0.001}),
  };
}

// Poses here have translations up to 1e3; products of a few doubles of that
// size are exact to ~1e3 * 1e-16 per operation, so 1e-12 bounds the rounding.
constexpr double kTol = 1e-12;

TEST(Rigid3, ApplyIsRotationThenTranslation) {
  const Rigid3 pose(AxisAngleDeg(90, {0, 0, 1}), {1, 2, 3});
  // Rotating (1,0,0) by 90 degrees about z gives (0,1,0).
  EXPECT_LT((pose * Eigen::Vector3d(1, 0, 0) - Eigen::Vector3d(1, 3, 3)).norm(), 1e-15);
  EXPECT_LT((pose.ToMatrix() * Eigen::Vector4d(1, 0, 0, 1) - Eigen::Vector3d(1, 3, 3)).norm(), 1e-15);
}

TEST(Rigid3, CompositionAndInverseIdentities) {
  const Eigen::Vector3d x(0.7, -2.5, 11);
  for (const Rigid3& a_from_b : SomePoses()) {
    for (const Rigid3& b_from_c : SomePoses()) {
      const Rigid3 a_from_c = a_from_b * b_from_c;
      EXPECT_LT((a_from_c * x - a_from_b * (b_from_c * x)).norm(), kTol);
      EXPECT_NEAR(a_from_c.rotation.norm(), 1, 1e-15);
      for (const Rigid3& c_from_d : SomePoses()) {
        const Rigid3 left = (a_from_b * b_from_c) * c_from_d;
        const Rigid3 right = a_from_b * (b_from_c * c_from_d);
        EXPECT_LT((left.ToMatrix() - right.ToMatrix()).norm(), kTol);
      }
    }
    const Rigid3 b_from_a = a_from_b.Inverse();
    EXPECT_LT((b_from_a * (a_from_b * x) - x).norm(), kTol);
    EXPECT_TRUE((a_from_b * b_from_a).ToMatrix().leftCols<3>().isIdentity(1e-15));
    EXPECT_LT((a_from_b * b_from_a).translation.norm(), kTol);
    EXPECT_LT((b_from_a * a_from_b).translation.norm(), kTol);
    EXPECT_LT((b_from_a.Inverse().ToMatrix() - a_from_b.ToMatrix()).norm(), kTol);
    // Inverse's matrix is [R^T | -R^T t].
    const Eigen::Matrix3d r = a_from_b.rotation.toRotationMatrix();
    EXPECT_LT((b_from_a.ToMatrix().leftCols<3>() - r.transpose()).norm(), 1e-15);
    EXPECT_LT((b_from_a.translation + r.transpose() * a_from_b.translation).norm(), kTol);
  }
}

TEST(Rigid3, CameraCenterAndPoseFromCenter) {
  for (const Rigid3& cam_from_world : SomePoses()) {
    const Eigen::Vector3d center = CameraCenter(cam_from_world);
    // The centre maps to the camera's origin.
    EXPECT_LT((cam_from_world * center).norm(), kTol);
    EXPECT_LT((center - cam_from_world.Inverse().translation).norm(), kTol);
    const Rigid3 rebuilt = PoseFromCenter(cam_from_world.rotation, center);
    EXPECT_LT((rebuilt.ToMatrix() - cam_from_world.ToMatrix()).norm(), kTol);
  }
  const Rigid3 pose = PoseFromCenter(AxisAngleDeg(45, {0, 1, 0}), {10, -20, 30});
  EXPECT_LT((CameraCenter(pose) - Eigen::Vector3d(10, -20, 30)).norm(), kTol);
}

TEST(Rigid3, RotationErrorForOrdinaryAngles) {
  const Rigid3 a(AxisAngleDeg(30, {0, 0, 1}), {0, 0, 0});
  const Rigid3 b(AxisAngleDeg(-15, {0, 0, 1}), {5, 5, 5});
  EXPECT_NEAR(RotationErrorDeg(a, b), 45, 1e-12);
  EXPECT_NEAR(RotationErrorDeg(b, a), 45, 1e-12);
  EXPECT_EQ(RotationErrorDeg(a, a), 0);
  // q and -q are the same rotation.
  const Rigid3 negated(Eigen::Quaterniond(-a.rotation.coeffs()), a.translation);
  EXPECT_EQ(RotationErrorDeg(a, negated), 0);
  // A 200 degree rotation is 160 degrees the other way.
  EXPECT_NEAR(RotationErrorDeg(Rigid3(AxisAngleDeg(200, {1, 2, 3}), kNoTranslation), Rigid3()), 160, 1e-12);
  // Unnormalized quaternions (as read from a text file) are normalized first.
  const Rigid3 scaled(Eigen::Quaterniond(2 * b.rotation.coeffs()), b.translation);
  EXPECT_NEAR(RotationErrorDeg(a, scaled), 45, 1e-12);
}

// acos((trace(R) - 1) / 2) loses everything below ~1e-6 degrees (acos near 1
// has infinite slope); the quaternion form keeps full relative precision.
TEST(Rigid3, RotationErrorIsAccurateForTinyAngles) {
  for (double angle_deg : {1e-7, 1e-9, 3e-5}) {
    const Rigid3 identity;
    const Rigid3 tiny(AxisAngleDeg(angle_deg, {0.2, -0.5, 1}), kNoTranslation);
    EXPECT_NEAR(RotationErrorDeg(tiny, identity), angle_deg, angle_deg * 1e-9);
    // Relative to a general rotation: the composition rounds at ~1e-16 rad
    // (~1e-14 deg), so 1e-12 deg absolute.
    const Rigid3 base(AxisAngleDeg(63, {1, -2, 0.5}), kNoTranslation);
    const Rigid3 perturbed = Rigid3(tiny.rotation, kNoTranslation) * base;
    EXPECT_NEAR(RotationErrorDeg(perturbed, base), angle_deg, 1e-12);
  }
}

TEST(Rigid3, RotationErrorIsAccurateNear180Degrees) {
  const Rigid3 identity;
  EXPECT_NEAR(RotationErrorDeg(Rigid3(AxisAngleDeg(180, {0, 1, 0}), kNoTranslation), identity), 180, 1e-12);
  EXPECT_NEAR(
      RotationErrorDeg(Rigid3(AxisAngleDeg(180 - 1e-7, {0, 1, 0}), kNoTranslation), identity), 180 - 1e-7, 1e-11);
  // Two rotations 179.99 degrees apart about an oblique axis.
  const Eigen::Vector3d axis(1, 1, -2);
  const Rigid3 a(AxisAngleDeg(100, axis), kNoTranslation);
  const Rigid3 b(AxisAngleDeg(-79.99, axis), kNoTranslation);
  EXPECT_NEAR(RotationErrorDeg(a, b), 179.99, 1e-11);
  const double error = RotationErrorDeg(Rigid3(AxisAngleDeg(181, axis), kNoTranslation), identity);
  EXPECT_NEAR(error, 179, 1e-11);
  EXPECT_LE(error, 180);
}

TEST(Rigid3, PositionErrorIsTheDistanceBetweenCentres) {
  const Rigid3 a = PoseFromCenter(AxisAngleDeg(10, {0, 0, 1}), {1, 2, 3});
  const Rigid3 b = PoseFromCenter(AxisAngleDeg(-70, {1, 0, 0}), {4, 6, 3});
  EXPECT_NEAR(PositionError(a, b), 5, 1e-14);
  EXPECT_NEAR(PositionError(b, a), 5, 1e-14);
  // Same centre, different rotation: zero position error, although the
  // translations differ.
  const Rigid3 c = PoseFromCenter(AxisAngleDeg(90, {0, 1, 0}), {1, 2, 3});
  EXPECT_GT((a.translation - c.translation).norm(), 1);
  EXPECT_NEAR(PositionError(a, c), 0, 1e-14);
}

TEST(Rigid3, ToStringRoundTripsExactly) {
  std::vector<Rigid3> poses = SomePoses();
  poses.push_back(Rigid3(Eigen::Quaterniond(0.1, 0.2, 0.3, 0.4).normalized(), {1.0 / 3, -1e-300, 5e-324}));
  for (const Rigid3& pose : poses) {
    std::istringstream in(pose.ToString());
    std::vector<double> values;
    for (std::string token; in >> token;) values.push_back(std::strtod(token.c_str(), nullptr));
    ASSERT_EQ(values.size(), 7u) << pose.ToString();
    EXPECT_EQ(values[0], pose.rotation.w());
    EXPECT_EQ(values[1], pose.rotation.x());
    EXPECT_EQ(values[2], pose.rotation.y());
    EXPECT_EQ(values[3], pose.rotation.z());
    EXPECT_EQ(values[4], pose.translation.x());
    EXPECT_EQ(values[5], pose.translation.y());
    EXPECT_EQ(values[6], pose.translation.z());
  }
  EXPECT_EQ(Rigid3().ToString(), "1 0 0 0 0 0 0");
}

TEST(Rigid3, FromMatrix) {
  for (const Rigid3& pose : SomePoses()) {
    const Rigid3 back = Rigid3::FromMatrix(pose.ToMatrix());
    EXPECT_LT((back.ToMatrix() - pose.ToMatrix()).norm(), 1e-14);
    EXPECT_NEAR(back.rotation.norm(), 1, 1e-15);
    EXPECT_LT(RotationErrorDeg(back, pose), 1e-12);
  }
  // A 90 degree rotation about x written out by hand.
  Eigen::Matrix<double, 3, 4> m;
  m << 1, 0, 0, 5,  //
      0, 0, -1, 6,  //
      0, 1, 0, 7;
  const Rigid3 pose = Rigid3::FromMatrix(m);
  EXPECT_NEAR(RotationErrorDeg(pose, Rigid3(AxisAngleDeg(90, {1, 0, 0}), kNoTranslation)), 0, 1e-12);
  EXPECT_EQ(pose.translation, Eigen::Vector3d(5, 6, 7));
  // A slightly non-orthonormal R (as printed with 6 digits) gives a unit
  // quaternion close to it.
  Eigen::Matrix<double, 3, 4> rounded = Rigid3(AxisAngleDeg(33, {1, 2, 3}), {1, 1, 1}).ToMatrix();
  rounded = (rounded * 1e6).array().round() / 1e6;
  const Rigid3 approx = Rigid3::FromMatrix(rounded);
  EXPECT_NEAR(approx.rotation.norm(), 1, 1e-15);
  EXPECT_LT(RotationErrorDeg(approx, Rigid3(AxisAngleDeg(33, {1, 2, 3}), kNoTranslation)), 1e-4);
}

}  // namespace
}  // namespace meshloc
