// COLMAP camera models with projection, unprojection and (un)distortion.
//
// Conventions (DESIGN.md): the camera looks down +z, +x right, +y down; pixel
// coordinates are continuous with (0,0) at the top-left corner of the
// top-left pixel, so the centre of pixel (col i, row j) is (i+0.5, j+0.5).
// Distortion acts on normalized image coordinates (x/z, y/z) exactly as in
// COLMAP's src/base/camera_models.h, so parameters read from a COLMAP model
// mean the same thing here.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "libmesh/error.h"

namespace meshloc {

// Ids match COLMAP's (they are written in binary models).
enum class CameraModelId : int32_t {
  kSimplePinhole = 0,  // f, cx, cy
  kPinhole = 1,        // fx, fy, cx, cy
  kSimpleRadial = 2,   // f, cx, cy, k
  kRadial = 3,         // f, cx, cy, k1, k2
  kOpenCV = 4,         // fx, fy, cx, cy, k1, k2, p1, p2
  kFullOpenCV = 6,     // fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6
};

// "PINHOLE" <-> kPinhole etc.; FromString throws meshloc::Error for an unknown
// name, listing the supported ones.
std::string CameraModelToString(CameraModelId model);
CameraModelId CameraModelFromString(const std::string& name);
// Throws for ids COLMAP has but meshloc does not support (fisheye models).
CameraModelId CameraModelFromId(int32_t id);
size_t CameraModelNumParams(CameraModelId model);

struct Camera {
  uint32_t camera_id = 0;
  CameraModelId model = CameraModelId::kPinhole;
  uint64_t width = 0;          // pixels
  uint64_t height = 0;         // pixels
  std::vector<double> params;  // in the model's order (see CameraModelId)

  // A camera with the given intrinsics; throws if params has the wrong size.
  static Camera Create(
      CameraModelId model, uint64_t width, uint64_t height, std::vector<double> params, uint32_t camera_id = 0);

  double FocalLengthX() const;
  double FocalLengthY() const;
  double PrincipalPointX() const;
  double PrincipalPointY() const;
  // True when any distortion parameter is non-zero (a SIMPLE_RADIAL with
  // k = 0 projects like a pinhole).
  bool HasDistortion() const;

  // Throws meshloc::Error (element "camera <id>") when the size, the number
  // of params or a value is invalid (non-finite, focal length <= 0).
  void Check(const std::string& source = "") const;

  // Projection and distortion functions below require params to have the
  // model's size (Check() passes): they index params without checking.

  // Normalized (x/z, y/z) -> distorted -> pixel.
  Eigen::Vector2d ImgFromCam(const Eigen::Vector2d& normalized) const;
  // Point in camera frame -> pixel; nullopt when z <= 0 (behind the camera)
  // or when the point lies beyond the radius where the distortion map folds
  // over (see Undistort), where the model's projection is meaningless.
  std::optional<Eigen::Vector2d> ProjectPoint(const Eigen::Vector3d& point_in_cam) const;

  // Pixel -> undistorted normalized coordinates (x/z, y/z) by Newton's method
  // on the distortion map; nullopt when it does not converge to 1e-10 px
  // (outside the model's valid, invertible domain).
  std::optional<Eigen::Vector2d> CamFromImg(const Eigen::Vector2d& pixel) const;
  // Unit-length viewing ray through `pixel` in the camera frame.
  std::optional<Eigen::Vector3d> RayInCam(const Eigen::Vector2d& pixel) const;

  // Distortion on normalized coordinates; identity for pinhole models.
  Eigen::Vector2d Distort(const Eigen::Vector2d& undistorted) const;
  // d Distort / d undistorted (analytic), the matrix Newton's method uses.
  Eigen::Matrix2d DistortionJacobian(const Eigen::Vector2d& undistorted) const;
  // The inverse of Distort on its invertible branch around the origin (the
  // region reachable from (0,0) without crossing det J = 0, i.e. inside the
  // radius where d(r s(r²))/dr first vanishes): Newton's method with the
  // analytic Jacobian, at most 100 iterations, converged when
  // |Distort(x) - distorted| scaled by (fx, fy) is <= 1e-10 px. nullopt when
  // it does not converge, the Jacobian becomes singular, or the solution is
  // beyond the fold (a spurious root with det J <= 0 somewhere on the way).
  std::optional<Eigen::Vector2d> Undistort(const Eigen::Vector2d& distorted) const;

  // The same camera without distortion (PINHOLE, same fx, fy, cx, cy, size).
  Camera PinholeOnly() const;

  // Rescaled to new_width x new_height: cx, fx scaled by W'/W and cy, fy by
  // H'/H, so the image borders map to the borders; single-focal models scale
  // f by the mean of the two factors (as COLMAP's Camera::Rescale).
  Camera Rescaled(uint64_t new_width, uint64_t new_height) const;
  // "max side length S": s = S / max(W, H), W' = round(W s), H' = round(H s).
  // A camera whose max side is already <= S is returned unchanged unless
  // `allow_upscale`.
  Camera RescaledToMaxSide(uint64_t max_side, bool allow_upscale = false) const;

  // "MODEL W H p1 p2 ..." with round-trip precision (the hloc query format).
  std::string ToString() const;

 private:
  void DistortWithJacobian(const Eigen::Vector2d& undistorted,
                           Eigen::Vector2d* distorted,
                           Eigen::Matrix2d* jacobian) const;
  bool OnInvertibleBranch(const Eigen::Vector2d& undistorted) const;
};

// Parses "MODEL W H params..." (the tail of an hloc query line, tokens
// [first, end)); throws meshloc::Error naming `where` on an unknown model
// (listing the supported ones), a size that is not a positive integer, a
// wrong number of params, a non-numeric param, or one that fails Check().
Camera ParseCamera(const std::vector<std::string>& tokens, size_t first, const ErrorLocation& where);

}  // namespace meshloc
