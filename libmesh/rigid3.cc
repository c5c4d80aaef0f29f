#include "libmesh/rigid3.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace meshloc {

Rigid3 Rigid3::FromMatrix(const Eigen::Matrix<double, 3, 4>& matrix) {
  Eigen::Quaterniond q(Eigen::Matrix3d(matrix.leftCols<3>()));
  q.normalize();
  return Rigid3(q, matrix.col(3));
}

Eigen::Matrix<double, 3, 4> Rigid3::ToMatrix() const {
  Eigen::Matrix<double, 3, 4> m;
  m.leftCols<3>() = rotation.toRotationMatrix();
  m.col(3) = translation;
  return m;
}

Rigid3 Rigid3::Inverse() const {
  const Eigen::Quaterniond r_inv = rotation.conjugate();
  return Rigid3(r_inv, -(r_inv * translation));
}

std::string Rigid3::ToString() const {
  char buf[256];
  std::snprintf(buf,
                sizeof(buf),
                "%.17g %.17g %.17g %.17g %.17g %.17g %.17g",
                rotation.w(),
                rotation.x(),
                rotation.y(),
                rotation.z(),
                translation.x(),
                translation.y(),
                translation.z());
  return buf;
}

Rigid3 operator*(const Rigid3& a_from_b, const Rigid3& b_from_c) {
  return Rigid3((a_from_b.rotation * b_from_c.rotation).normalized(),
                a_from_b.rotation * b_from_c.translation + a_from_b.translation);
}

Eigen::Vector3d CameraCenter(const Rigid3& cam_from_world) {
  return -(cam_from_world.rotation.conjugate() * cam_from_world.translation);
}

Rigid3 PoseFromCenter(const Eigen::Quaterniond& cam_from_world_rotation, const Eigen::Vector3d& center_in_world) {
  return Rigid3(cam_from_world_rotation, -(cam_from_world_rotation * center_in_world));
}

double RotationErrorDeg(const Rigid3& a, const Rigid3& b) {
  // |<qa, qb>| = cos(theta / 2); use atan2 of the vector part of qa * qb^-1
  // for accuracy near 0 and 180 degrees.
  const Eigen::Quaterniond d = a.rotation.normalized() * b.rotation.normalized().conjugate();
  const double s = d.vec().norm();
  const double c = std::abs(d.w());
  return 2.0 * std::atan2(s, c) * 180.0 / M_PI;
}

double PositionError(const Rigid3& cam_from_world_a, const Rigid3& cam_from_world_b) {
  return (CameraCenter(cam_from_world_a) - CameraCenter(cam_from_world_b)).norm();
}

}  // namespace meshloc
