#include "libmesh/camera.h"

#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <limits>
#include <string_view>
#include <system_error>

namespace meshloc {
namespace {

struct ModelInfo {
  CameraModelId id;
  const char* name;
  size_t num_params;
  bool single_focal;  // f shared by x and y
};

constexpr std::array<ModelInfo, 6> kModels = {{
    {CameraModelId::kSimplePinhole, "SIMPLE_PINHOLE", 3, true},
    {CameraModelId::kPinhole, "PINHOLE", 4, false},
    {CameraModelId::kSimpleRadial, "SIMPLE_RADIAL", 4, true},
    {CameraModelId::kRadial, "RADIAL", 5, true},
    {CameraModelId::kOpenCV, "OPENCV", 8, false},
    {CameraModelId::kFullOpenCV, "FULL_OPENCV", 12, false},
}};

// COLMAP models meshloc recognizes but does not implement (fisheye lenses);
// named so that the error says "not supported" instead of "unknown".
struct UnsupportedModel {
  int32_t id;
  const char* name;
};
constexpr std::array<UnsupportedModel, 6> kUnsupportedModels = {{
    {5, "OPENCV_FISHEYE"},
    {7, "FOV"},
    {8, "SIMPLE_RADIAL_FISHEYE"},
    {9, "RADIAL_FISHEYE"},
    {10, "THIN_PRISM_FISHEYE"},
    {11, "RAD_TAN_THIN_PRISM_FISHEYE"},
}};

const ModelInfo& Info(CameraModelId model) {
  for (const ModelInfo& info : kModels) {
    if (info.id == model) return info;
  }
  throw Error({}, "invalid camera model id " + std::to_string(static_cast<int32_t>(model)));
}

std::string SupportedModelNames() {
  std::string names;
  for (const ModelInfo& info : kModels) {
    if (!names.empty()) names += ", ";
    names += info.name;
  }
  return names;
}

std::string FormatDouble(double value) {
  // Shortest representation that parses back to the same double.
  char buf[64];
  const auto result = std::to_chars(buf, buf + sizeof(buf), value);
  return std::string(buf, result.ptr);
}

// Newton's method for Undistort: bounded so that a pathological input cannot
// hang; realistic cameras converge in 3-6 iterations.
constexpr int kMaxNewtonIterations = 100;
// Backtracking: a Newton step is halved at most this often (2^-40 ~ 1e-12,
// far below any useful step) before the iteration gives up.
constexpr int kMaxStepHalvings = 40;
// Convergence threshold on |Distort(x) - target| converted to pixels.
constexpr double kUndistortTolerancePx = 1e-10;
// Samples along the segment origin -> solution at which the radial
// derivative (FULL_OPENCV) or the Jacobian determinant (models with a
// tangential term) must stay positive; see OnInvertibleBranch. The radial
// samples cost a few flops each; the determinant samples are fewer because
// realistic tangential coefficients (|p| ~ 1e-3) never fold the map on their
// own, and the radial check already catches the radial fold exactly.
constexpr int kRadialSamples = 32;
constexpr int kTangentialSamples = 8;

}  // namespace

std::string CameraModelToString(CameraModelId model) {
  return Info(model).name;
}

CameraModelId CameraModelFromString(const std::string& name) {
  for (const ModelInfo& info : kModels) {
    if (name == info.name) return info.id;
  }
  for (const UnsupportedModel& unsupported : kUnsupportedModels) {
    if (name == unsupported.name) {
      throw Error({}, "camera model " + name + " is not supported (supported: " + SupportedModelNames() + ")");
    }
  }
  throw Error({}, "unknown camera model '" + name + "' (supported: " + SupportedModelNames() + ")");
}

CameraModelId CameraModelFromId(int32_t id) {
  for (const ModelInfo& info : kModels) {
    if (static_cast<int32_t>(info.id) == id) return info.id;
  }
  for (const UnsupportedModel& unsupported : kUnsupportedModels) {
    if (unsupported.id == id) {
      throw Error({},
                  "camera model id " + std::to_string(id) + " (" + unsupported.name +
                      ") is not supported (supported: " + SupportedModelNames() + ")");
    }
  }
  throw Error({}, "unknown camera model id " + std::to_string(id) + " (supported: " + SupportedModelNames() + ")");
}

size_t CameraModelNumParams(CameraModelId model) {
  return Info(model).num_params;
}

Camera Camera::Create(
    CameraModelId model, uint64_t width, uint64_t height, std::vector<double> params, uint32_t camera_id) {
  const ModelInfo& info = Info(model);
  if (params.size() != info.num_params) {
    throw Error({"", -1, "camera " + std::to_string(camera_id)},
                std::string(info.name) + " takes " + std::to_string(info.num_params) + " params, got " +
                    std::to_string(params.size()));
  }
  Camera camera;
  camera.camera_id = camera_id;
  camera.model = model;
  camera.width = width;
  camera.height = height;
  camera.params = std::move(params);
  return camera;
}

// Parameter layout: single-focal models are f, cx, cy, extra...; two-focal
// models fx, fy, cx, cy, extra...
double Camera::FocalLengthX() const {
  return params.at(0);
}
double Camera::FocalLengthY() const {
  return Info(model).single_focal ? params.at(0) : params.at(1);
}
double Camera::PrincipalPointX() const {
  return Info(model).single_focal ? params.at(1) : params.at(2);
}
double Camera::PrincipalPointY() const {
  return Info(model).single_focal ? params.at(2) : params.at(3);
}

bool Camera::HasDistortion() const {
  const size_t first_extra = Info(model).single_focal ? 3 : 4;
  for (size_t i = first_extra; i < params.size(); ++i) {
    if (params[i] != 0.0) return true;
  }
  return false;
}

void Camera::Check(const std::string& source) const {
  const ErrorLocation where{source, -1, "camera " + std::to_string(camera_id)};
  const ModelInfo& info = Info(model);
  ThrowUnless(width > 0 && height > 0,
              where,
              "image size " + std::to_string(width) + "x" + std::to_string(height) + " is not positive");
  ThrowUnless(params.size() == info.num_params,
              where,
              std::string(info.name) + " takes " + std::to_string(info.num_params) + " params, got " +
                  std::to_string(params.size()));
  for (size_t i = 0; i < params.size(); ++i) {
    ThrowUnless(std::isfinite(params[i]), where, "param " + std::to_string(i) + " is not finite");
  }
  ThrowUnless(
      FocalLengthX() > 0 && FocalLengthY() > 0,
      where,
      "focal length " + FormatDouble(FocalLengthX()) + " / " + FormatDouble(FocalLengthY()) + " is not positive");
}

// The distortion map of every model has the form
//   d(p) = s(r²) p + t(p),   p = (u, v) normalized, r² = u² + v²,
// with a radial scale s and a tangential term t (OPENCV, FULL_OPENCV):
//   SIMPLE_RADIAL  s = 1 + k r²
//   RADIAL, OPENCV s = 1 + k1 r² + k2 r⁴
//   FULL_OPENCV    s = (1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶)
//   t = (2 p1 u v + p2 (r² + 2u²), 2 p2 u v + p1 (r² + 2v²)).
// This is COLMAP's u + du with du = u (s - 1) + t_u, written without the
// cancelling "-u + u" so that the Jacobian below is its exact derivative.
Eigen::Vector2d Camera::Distort(const Eigen::Vector2d& undistorted) const {
  Eigen::Vector2d distorted;
  DistortWithJacobian(undistorted, &distorted, nullptr);
  return distorted;
}

Eigen::Matrix2d Camera::DistortionJacobian(const Eigen::Vector2d& undistorted) const {
  Eigen::Vector2d distorted;
  Eigen::Matrix2d jacobian;
  DistortWithJacobian(undistorted, &distorted, &jacobian);
  return jacobian;
}

void Camera::DistortWithJacobian(const Eigen::Vector2d& p,
                                 Eigen::Vector2d* distorted,
                                 Eigen::Matrix2d* jacobian) const {
  const double u = p.x();
  const double v = p.y();
  const double r2 = u * u + v * v;
  double s = 1.0;   // radial scale s(r²)
  double ds = 0.0;  // ds/d(r²)
  double p1 = 0.0;
  double p2 = 0.0;
  switch (model) {
    case CameraModelId::kSimplePinhole:
    case CameraModelId::kPinhole:
      break;
    case CameraModelId::kSimpleRadial: {
      const double k = params[3];
      s = 1.0 + k * r2;
      ds = k;
      break;
    }
    case CameraModelId::kRadial:
    case CameraModelId::kOpenCV: {
      const size_t e = model == CameraModelId::kRadial ? 3 : 4;
      const double k1 = params[e];
      const double k2 = params[e + 1];
      s = 1.0 + r2 * (k1 + k2 * r2);
      ds = k1 + 2.0 * k2 * r2;
      if (model == CameraModelId::kOpenCV) {
        p1 = params[6];
        p2 = params[7];
      }
      break;
    }
    case CameraModelId::kFullOpenCV: {
      const double k1 = params[4], k2 = params[5], k3 = params[8];
      const double k4 = params[9], k5 = params[10], k6 = params[11];
      p1 = params[6];
      p2 = params[7];
      const double num = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
      const double den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6));
      const double dnum = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
      const double dden = k4 + r2 * (2.0 * k5 + 3.0 * k6 * r2);
      s = num / den;
      ds = (dnum * den - num * dden) / (den * den);
      break;
    }
  }
  const double uv = u * v;
  distorted->x() = s * u + 2.0 * p1 * uv + p2 * (r2 + 2.0 * u * u);
  distorted->y() = s * v + 2.0 * p2 * uv + p1 * (r2 + 2.0 * v * v);
  if (jacobian != nullptr) {
    // d(s p)/dp = s I + 2 s'(r²) p pᵀ; the tangential part differentiated
    // term by term.
    (*jacobian)(0, 0) = s + 2.0 * ds * u * u + 2.0 * p1 * v + 6.0 * p2 * u;
    (*jacobian)(0, 1) = 2.0 * ds * uv + 2.0 * p1 * u + 2.0 * p2 * v;
    (*jacobian)(1, 0) = 2.0 * ds * uv + 2.0 * p2 * v + 2.0 * p1 * u;
    (*jacobian)(1, 1) = s + 2.0 * ds * v * v + 2.0 * p2 * u + 6.0 * p1 * v;
  }
}

// The distortion map is a bijection only on the region around the origin
// where it has not yet folded over: for the radial part ρ(r) = r s(r²) that is
// r < r_fold, the first radius where dρ/dr = 0 (e.g. r_fold = 1/sqrt(-3k) for
// SIMPLE_RADIAL with k < 0). Beyond it, several undistorted points share one
// distorted point and the model's projection is meaningless (points behind
// the lens fold back into the image). A point is accepted when dρ/dr > 0 on
// the whole segment [0, r] — exactly for the polynomial models (dρ/dr is a
// polynomial of degree <= 2 in r²), at kRadialSamples radii for FULL_OPENCV
// (degree 6, with a denominator that must not vanish) — and, when there is a
// tangential term, det J > 0 at kTangentialSamples points along the segment
// from the origin to the point.
bool Camera::OnInvertibleBranch(const Eigen::Vector2d& undistorted) const {
  const double t_end = undistorted.squaredNorm();
  if (!std::isfinite(t_end)) return false;
  switch (model) {
    case CameraModelId::kSimplePinhole:
    case CameraModelId::kPinhole:
      return true;
    case CameraModelId::kSimpleRadial:
      // dρ/dr = 1 + 3k t, linear in t = r², positive at t = 0.
      return 1.0 + 3.0 * params[3] * t_end > 0.0;
    case CameraModelId::kRadial:
    case CameraModelId::kOpenCV: {
      const size_t e = model == CameraModelId::kRadial ? 3 : 4;
      const double k1 = params[e];
      const double k2 = params[e + 1];
      // q(t) = dρ/dr = 1 + 3 k1 t + 5 k2 t²: q(0) = 1, so q > 0 on [0, T]
      // iff q(T) > 0 and q > 0 at an interior minimum (vertex, when k2 > 0).
      const auto q = [&](double t) { return 1.0 + t * (3.0 * k1 + 5.0 * k2 * t); };
      if (!(q(t_end) > 0.0)) return false;
      if (k2 > 0.0) {
        const double t_vertex = -3.0 * k1 / (10.0 * k2);
        if (t_vertex > 0.0 && t_vertex < t_end && !(q(t_vertex) > 0.0)) return false;
      }
      break;
    }
    case CameraModelId::kFullOpenCV: {
      const double k1 = params[4], k2 = params[5], k3 = params[8];
      const double k4 = params[9], k5 = params[10], k6 = params[11];
      for (int i = 1; i <= kRadialSamples; ++i) {
        const double t = t_end * i / kRadialSamples;
        const double num = 1.0 + t * (k1 + t * (k2 + t * k3));
        const double den = 1.0 + t * (k4 + t * (k5 + t * k6));
        const double dnum = k1 + t * (2.0 * k2 + 3.0 * k3 * t);
        const double dden = k4 + t * (2.0 * k5 + 3.0 * k6 * t);
        // dρ/dr · den² = num den + 2t (num' den - num den').
        if (!(den > 0.0) || !(num * den + 2.0 * t * (dnum * den - num * dden) > 0.0)) return false;
      }
      break;
    }
  }
  const bool tangential = (model == CameraModelId::kOpenCV || model == CameraModelId::kFullOpenCV) &&
                          (params[6] != 0.0 || params[7] != 0.0);
  if (tangential) {
    for (int i = 1; i <= kTangentialSamples; ++i) {
      if (!(DistortionJacobian(undistorted * (double(i) / kTangentialSamples)).determinant() > 0.0)) return false;
    }
  }
  return true;
}

std::optional<Eigen::Vector2d> Camera::Undistort(const Eigen::Vector2d& distorted) const {
  if (!distorted.allFinite()) return std::nullopt;
  if (model == CameraModelId::kSimplePinhole || model == CameraModelId::kPinhole) return distorted;
  // Residuals are measured in pixels so that the tolerance means the same for
  // every focal length.
  const Eigen::Vector2d to_px(FocalLengthX(), FocalLengthY());
  const auto residual_px = [&](const Eigen::Vector2d& d) { return (d - distorted).cwiseProduct(to_px).norm(); };

  // Newton's method on d(x) = distorted from x = distorted (the solution for
  // zero distortion), with the analytic Jacobian. A step that would increase
  // the residual or leave the region where det J > 0 is halved: that keeps
  // the iterates on the branch around the origin instead of jumping across
  // the fold to a spurious root.
  Eigen::Vector2d x = distorted;
  Eigen::Vector2d d;
  Eigen::Matrix2d jacobian;
  DistortWithJacobian(x, &d, &jacobian);
  // Pincushion-then-barrel lenses (k1 > 0, k2 < 0) can map points inside the
  // fold radius beyond it, so the start may lie past the fold: pull it
  // towards the origin (where J = I) until det J > 0.
  for (int pull = 0; pull < kMaxStepHalvings && !(jacobian.determinant() > 0.0); ++pull) {
    x *= 0.5;
    DistortWithJacobian(x, &d, &jacobian);
  }
  double error_px = residual_px(d);
  for (int iteration = 0; iteration < kMaxNewtonIterations && error_px > kUndistortTolerancePx; ++iteration) {
    const double det = jacobian.determinant();
    if (!(det > 0.0) || !std::isfinite(det)) return std::nullopt;
    const Eigen::Vector2d step = jacobian.inverse() * (d - distorted);
    double scale = 1.0;
    bool improved = false;
    for (int halving = 0; halving < kMaxStepHalvings; ++halving, scale *= 0.5) {
      const Eigen::Vector2d candidate = x - scale * step;
      Eigen::Vector2d candidate_d;
      Eigen::Matrix2d candidate_jacobian;
      DistortWithJacobian(candidate, &candidate_d, &candidate_jacobian);
      const double candidate_error = residual_px(candidate_d);
      if (candidate_error < error_px && candidate_jacobian.determinant() > 0.0) {
        x = candidate;
        d = candidate_d;
        jacobian = candidate_jacobian;
        error_px = candidate_error;
        improved = true;
        break;
      }
    }
    // No decrease along the Newton direction: stuck at a local minimum of the
    // residual (the target lies outside the image of the branch).
    if (!improved) break;
  }
  if (!(error_px <= kUndistortTolerancePx)) return std::nullopt;
  // One more full Newton step: the loop stops anywhere below the tolerance
  // (1e-10 px can be the result of a step from 3e-4 px), and with quadratic
  // convergence this step lands at the rounding floor (~1e-13 px), so that
  // ImgFromCam(CamFromImg(p)) stays within 1e-10 px after its own rounding.
  if (error_px > 0.0 && jacobian.determinant() > 0.0) {
    const Eigen::Vector2d candidate = x - jacobian.inverse() * (d - distorted);
    DistortWithJacobian(candidate, &d, nullptr);
    if (residual_px(d) < error_px) x = candidate;
  }
  if (!OnInvertibleBranch(x)) return std::nullopt;
  return x;
}

Eigen::Vector2d Camera::ImgFromCam(const Eigen::Vector2d& normalized) const {
  const Eigen::Vector2d d = Distort(normalized);
  return Eigen::Vector2d(FocalLengthX() * d.x() + PrincipalPointX(), FocalLengthY() * d.y() + PrincipalPointY());
}

std::optional<Eigen::Vector2d> Camera::ProjectPoint(const Eigen::Vector3d& point_in_cam) const {
  if (!(point_in_cam.z() > 0.0)) return std::nullopt;
  const Eigen::Vector2d normalized = point_in_cam.head<2>() / point_in_cam.z();
  if (!OnInvertibleBranch(normalized)) return std::nullopt;
  return ImgFromCam(normalized);
}

std::optional<Eigen::Vector2d> Camera::CamFromImg(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d distorted((pixel.x() - PrincipalPointX()) / FocalLengthX(),
                                  (pixel.y() - PrincipalPointY()) / FocalLengthY());
  return Undistort(distorted);
}

std::optional<Eigen::Vector3d> Camera::RayInCam(const Eigen::Vector2d& pixel) const {
  const std::optional<Eigen::Vector2d> normalized = CamFromImg(pixel);
  if (!normalized) return std::nullopt;
  return Eigen::Vector3d(normalized->x(), normalized->y(), 1.0).normalized();
}

Camera Camera::PinholeOnly() const {
  return Create(CameraModelId::kPinhole,
                width,
                height,
                {FocalLengthX(), FocalLengthY(), PrincipalPointX(), PrincipalPointY()},
                camera_id);
}

Camera Camera::Rescaled(uint64_t new_width, uint64_t new_height) const {
  const ErrorLocation where{"", -1, "camera " + std::to_string(camera_id)};
  ThrowUnless(width > 0 && height > 0, where, "cannot rescale a camera of size 0");
  ThrowUnless(new_width > 0 && new_height > 0, where, "cannot rescale to size 0");
  const double scale_x = double(new_width) / double(width);
  const double scale_y = double(new_height) / double(height);
  Camera out = *this;
  out.width = new_width;
  out.height = new_height;
  if (Info(model).single_focal) {
    out.params[0] *= 0.5 * (scale_x + scale_y);
    out.params[1] *= scale_x;
    out.params[2] *= scale_y;
  } else {
    out.params[0] *= scale_x;
    out.params[1] *= scale_y;
    out.params[2] *= scale_x;
    out.params[3] *= scale_y;
  }
  return out;
}

Camera Camera::RescaledToMaxSide(uint64_t max_side, bool allow_upscale) const {
  const ErrorLocation where{"", -1, "camera " + std::to_string(camera_id)};
  ThrowUnless(max_side > 0, where, "max side must be positive");
  ThrowUnless(width > 0 && height > 0, where, "cannot rescale a camera of size 0");
  const uint64_t current = std::max(width, height);
  if (current == max_side || (current < max_side && !allow_upscale)) return *this;
  const double s = double(max_side) / double(current);
  // The longer side becomes exactly max_side (W s rounds to S); the shorter
  // one at least 1 pixel.
  const auto scaled = [&](uint64_t side) {
    return side == current ? max_side : std::max<uint64_t>(1, uint64_t(std::llround(double(side) * s)));
  };
  return Rescaled(scaled(width), scaled(height));
}

std::string Camera::ToString() const {
  std::string out = CameraModelToString(model) + " " + std::to_string(width) + " " + std::to_string(height);
  for (double p : params) out += " " + FormatDouble(p);
  return out;
}

namespace {

uint64_t ParseSize(const std::string& token, const char* what, const ErrorLocation& where) {
  uint64_t value = 0;
  const char* end = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), end, value);
  if (ec != std::errc() || ptr != end || value == 0) {
    throw Error(where, std::string("camera ") + what + " '" + token + "' is not a positive integer");
  }
  return value;
}

double ParseParam(const std::string& token, size_t index, const ErrorLocation& where) {
  double value = 0.0;
  const char* begin = token.data();
  const char* end = token.data() + token.size();
  // from_chars rejects a leading '+', which printf-style writers may emit.
  if (begin != end && *begin == '+') ++begin;
  const auto [ptr, ec] = std::from_chars(begin, end, value);
  if (ec != std::errc() || ptr != end || begin == end) {
    throw Error(where, "camera param " + std::to_string(index) + " '" + token + "' is not a number");
  }
  return value;
}

}  // namespace

Camera ParseCamera(const std::vector<std::string>& tokens, size_t first, const ErrorLocation& where) {
  if (first + 3 > tokens.size()) {
    throw Error(where,
                "expected a camera 'MODEL WIDTH HEIGHT params...', got only " +
                    std::to_string(tokens.size() > first ? tokens.size() - first : 0) + " tokens");
  }
  CameraModelId model;
  try {
    model = CameraModelFromString(tokens[first]);
  } catch (const Error& e) {
    throw Error(where, e.message());
  }
  const uint64_t width = ParseSize(tokens[first + 1], "width", where);
  const uint64_t height = ParseSize(tokens[first + 2], "height", where);
  const size_t expected = CameraModelNumParams(model);
  const size_t got = tokens.size() - first - 3;
  if (got != expected) {
    throw Error(where, tokens[first] + " takes " + std::to_string(expected) + " params, got " + std::to_string(got));
  }
  std::vector<double> params(expected);
  for (size_t i = 0; i < expected; ++i) params[i] = ParseParam(tokens[first + 3 + i], i, where);
  Camera camera = Camera::Create(model, width, height, std::move(params));
  try {
    camera.Check();
  } catch (const Error& e) {
    throw Error(where, e.message());
  }
  return camera;
}

}  // namespace meshloc
