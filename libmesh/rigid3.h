// Rigid transforms in COLMAP's convention: x_target = R * x_source + t, with
// R stored as a unit quaternion (written qw qx qy qz) and frames named
// `target_from_source` (e.g. cam_from_world).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>

namespace meshloc {

struct Rigid3 {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3() = default;
  Rigid3(const Eigen::Quaterniond& r, const Eigen::Vector3d& t) : rotation(r), translation(t) {}

  // From a 3x4 [R | t]; R is re-orthonormalized through the quaternion.
  static Rigid3 FromMatrix(const Eigen::Matrix<double, 3, 4>& matrix);

  Eigen::Matrix<double, 3, 4> ToMatrix() const;
  Rigid3 Inverse() const;
  Eigen::Vector3d operator*(const Eigen::Vector3d& point_in_source) const {
    return rotation * point_in_source + translation;
  }

  // "qw qx qy qz tx ty tz" with 17 significant digits (round-trips exactly).
  std::string ToString() const;
};

// a_from_c = a_from_b * b_from_c.
Rigid3 operator*(const Rigid3& a_from_b, const Rigid3& b_from_c);

// The camera centre in world coordinates, -R^T t.
Eigen::Vector3d CameraCenter(const Rigid3& cam_from_world);

// The pose whose camera sits at `center_in_world` with rotation R.
Rigid3 PoseFromCenter(const Eigen::Quaterniond& cam_from_world_rotation, const Eigen::Vector3d& center_in_world);

// Angle of R_a * R_b^T in degrees, in [0, 180]; computed from the quaternion
// dot product, which stays accurate for tiny angles (unlike acos of the
// rotation matrix trace).
double RotationErrorDeg(const Rigid3& a, const Rigid3& b);

// Distance between the camera centres of two cam_from_world poses, in world
// units (the localization benchmarks' position error).
double PositionError(const Rigid3& cam_from_world_a, const Rigid3& cam_from_world_b);

}  // namespace meshloc
