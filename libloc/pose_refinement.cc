#include "libloc/pose_refinement.h"

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <utility>

#include "libmesh/error.h"

namespace meshloc::loc {
namespace {

struct LossEval {
  double rho;
  double weight;  // rho'(s)
};

inline LossEval EvaluateLoss(RobustLoss loss, double s, double c2) {
  switch (loss) {
    case RobustLoss::kTrivial:
      return {s, 1.0};
    case RobustLoss::kHuber:
      if (s <= c2) return {s, 1.0};
      {
        const double r = std::sqrt(s), c = std::sqrt(c2);
        return {2.0 * c * r - c2, c / r};
      }
    case RobustLoss::kCauchy: {
      // log(1 + x) is several times cheaper than log1p in glibc and, for
      // x >= 1e-3, within 1e-13 relative of it; log1p only where 1 + x
      // would round x away.
      const double x = s / c2;
      return {c2 * (x < 1e-3 ? std::log1p(x) : std::log(1.0 + x)), 1.0 / (1.0 + x)};
    }
    case RobustLoss::kTruncated:
      return s < c2 ? LossEval{s, 1.0} : LossEval{c2, 0.0};
  }
  return {s, 1.0};
}

struct System {
  double cost = 0;
  int num_residuals = 0;
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
};

// Cost at (R, t); with `linearize`, also J^T W J and J^T W r.
template <RobustLoss kLoss>
System EvaluateWith(const std::vector<Eigen::Vector2d>& normalized,
                    const std::vector<Eigen::Vector3d>& points3D,
                    double fx,
                    double fy,
                    double c2,
                    const Eigen::Matrix3d& R,
                    const Eigen::Vector3d& t,
                    bool linearize) {
  System sys;
  // The 21 upper-triangle entries of H and the 6 of g in local scalars (the
  // compiler keeps them in registers; writing through sys.H each point was
  // measured ~2x slower), mirrored into sys.H at the end.
  double h[21] = {};
  double g[6] = {};
  double cost = 0;
  int num_residuals = 0;
  for (size_t i = 0; i < normalized.size(); ++i) {
    const Eigen::Vector3d a = R * points3D[i];
    const double pz = a.z() + t.z();
    if (!(pz > 0.0)) continue;
    const double inv_z = 1.0 / pz;
    const double u = (a.x() + t.x()) * inv_z, v = (a.y() + t.y()) * inv_z;
    const double rx = fx * (u - normalized[i].x()), ry = fy * (v - normalized[i].y());
    const LossEval l = EvaluateLoss(kLoss, rx * rx + ry * ry, c2);
    cost += l.rho;
    ++num_residuals;
    if (!linearize || l.weight == 0.0) continue;
    // d(u)/dp and d(v)/dp, scaled to pixels: gu = (fx/z, 0, -fx u/z),
    // gv = (0, fy/z, -fy v/z); d/dw of g.p is a x g.
    const double gu0 = fx * inv_z, gu2 = -gu0 * u;
    const double gv1 = fy * inv_z, gv2 = -gv1 * v;
    const double ju[6] = {a.y() * gu2, a.z() * gu0 - a.x() * gu2, -a.y() * gu0, gu0, 0.0, gu2};
    const double jv[6] = {a.y() * gv2 - a.z() * gv1, -a.x() * gv2, a.x() * gv1, 0.0, gv1, gv2};
    const double w = l.weight;
    int k = 0;
    for (int c = 0; c < 6; ++c) {
      const double wu = w * ju[c], wv = w * jv[c];
      for (int r = 0; r <= c; ++r) h[k++] += wu * ju[r] + wv * jv[r];
      g[c] += wu * rx + wv * ry;
    }
  }
  sys.cost = cost;
  sys.num_residuals = num_residuals;
  int k = 0;
  for (int c = 0; c < 6; ++c) {
    for (int r = 0; r <= c; ++r) sys.H(r, c) = sys.H(c, r) = h[k++];
    sys.g[c] = g[c];
  }
  return sys;
}

System Evaluate(const std::vector<Eigen::Vector2d>& normalized,
                const std::vector<Eigen::Vector3d>& points3D,
                double fx,
                double fy,
                RobustLoss loss,
                double c2,
                const Eigen::Matrix3d& R,
                const Eigen::Vector3d& t,
                bool linearize) {
  switch (loss) {
    case RobustLoss::kTrivial:
      return EvaluateWith<RobustLoss::kTrivial>(normalized, points3D, fx, fy, c2, R, t, linearize);
    case RobustLoss::kHuber:
      return EvaluateWith<RobustLoss::kHuber>(normalized, points3D, fx, fy, c2, R, t, linearize);
    case RobustLoss::kCauchy:
      return EvaluateWith<RobustLoss::kCauchy>(normalized, points3D, fx, fy, c2, R, t, linearize);
    case RobustLoss::kTruncated:
      return EvaluateWith<RobustLoss::kTruncated>(normalized, points3D, fx, fy, c2, R, t, linearize);
  }
  return EvaluateWith<RobustLoss::kTrivial>(normalized, points3D, fx, fy, c2, R, t, linearize);
}

}  // namespace

std::string RobustLossToString(RobustLoss loss) {
  switch (loss) {
    case RobustLoss::kTrivial:
      return "trivial";
    case RobustLoss::kHuber:
      return "huber";
    case RobustLoss::kCauchy:
      return "cauchy";
    case RobustLoss::kTruncated:
      return "truncated";
  }
  return "unknown";
}

RobustLoss RobustLossFromString(const std::string& name) {
  for (RobustLoss loss : {RobustLoss::kTrivial, RobustLoss::kHuber, RobustLoss::kCauchy, RobustLoss::kTruncated}) {
    if (RobustLossToString(loss) == name) return loss;
  }
  throw Error(ErrorLocation{}, "unknown robust loss '" + name + "' (valid: trivial, huber, cauchy, truncated)");
}

void PoseRefinementOptions::Check() const {
  ThrowUnless(std::isfinite(loss_scale_px) && loss_scale_px > 0,
              ErrorLocation{"", -1, "PoseRefinementOptions.loss_scale_px"},
              "must be > 0, got " + std::to_string(loss_scale_px));
  ThrowUnless(max_iterations >= 1,
              ErrorLocation{"", -1, "PoseRefinementOptions.max_iterations"},
              "must be >= 1, got " + std::to_string(max_iterations));
  ThrowUnless(
      function_tolerance >= 0, ErrorLocation{"", -1, "PoseRefinementOptions.function_tolerance"}, "must be >= 0");
  ThrowUnless(step_tolerance >= 0, ErrorLocation{"", -1, "PoseRefinementOptions.step_tolerance"}, "must be >= 0");
}

std::string PoseRefinementReport::ToString() const {
  char buf[256];
  std::snprintf(buf,
                sizeof(buf),
                "refinement: %d iterations, %d residuals, cost %.6g -> %.6g px^2%s",
                iterations,
                num_residuals,
                initial_cost,
                final_cost,
                converged ? " (converged)" : "");
  return buf;
}

Json PoseRefinementReport::ToJson() const {
  return Json{{"iterations", iterations},
              {"num_residuals", num_residuals},
              {"initial_cost", initial_cost},
              {"final_cost", final_cost},
              {"converged", converged}};
}

bool RefineAbsolutePose(const std::vector<Eigen::Vector2d>& normalized,
                        const std::vector<Eigen::Vector3d>& points3D,
                        double fx,
                        double fy,
                        const PoseRefinementOptions& options,
                        Rigid3* cam_from_world,
                        PoseRefinementReport* report) {
  options.Check();
  ThrowUnless(normalized.size() == points3D.size(),
              ErrorLocation{},
              "RefineAbsolutePose: " + std::to_string(normalized.size()) + " keypoints but " +
                  std::to_string(points3D.size()) + " 3D points");
  PoseRefinementReport local;
  PoseRefinementReport& rep = report ? *report : local;
  rep = PoseRefinementReport{};
  const double c2 = options.loss_scale_px * options.loss_scale_px;
  Eigen::Matrix3d R = cam_from_world->rotation.normalized().toRotationMatrix();
  Eigen::Vector3d t = cam_from_world->translation;

  System sys = Evaluate(normalized, points3D, fx, fy, options.loss, c2, R, t, true);
  rep.initial_cost = rep.final_cost = sys.cost;
  rep.num_residuals = sys.num_residuals;
  if (sys.num_residuals < 3) return false;
  double mu = 1e-4;
  for (int it = 0; it < options.max_iterations; ++it) {
    rep.iterations = it + 1;
    if (sys.g.norm() < 1e-16) {
      rep.converged = true;
      break;
    }
    Eigen::Matrix<double, 6, 6> A = sys.H;
    A.diagonal() += mu * sys.H.diagonal().cwiseMax(1e-12);
    const Eigen::Matrix<double, 6, 1> step = A.ldlt().solve(-sys.g);
    if (!step.allFinite()) {
      if (it == 0) return false;
      break;
    }
    const Eigen::Vector3d w = step.head<3>();
    const double angle = w.norm();
    const Eigen::Matrix3d dR =
        angle > 0 ? Eigen::AngleAxisd(angle, w / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
    const Eigen::Matrix3d R_new = dR * R;
    const Eigen::Vector3d t_new = t + step.tail<3>();
    System cand = Evaluate(normalized, points3D, fx, fy, options.loss, c2, R_new, t_new, true);
    // Accept only if no point fell behind the camera (the cost would drop for
    // the wrong reason) and the cost decreased.
    if (cand.num_residuals == sys.num_residuals && cand.cost <= sys.cost) {
      const double decrease = sys.cost - cand.cost;
      R = R_new;
      t = t_new;
      sys = std::move(cand);
      mu = std::max(mu * 0.1, 1e-12);
      if (decrease <= options.function_tolerance * std::max(sys.cost, 1e-300) ||
          step.norm() <= options.step_tolerance * (1.0 + t.norm())) {
        rep.converged = true;
        break;
      }
    } else {
      mu *= 10.0;
      if (mu > 1e12) {
        rep.converged = true;
        break;
      }
    }
  }
  rep.final_cost = sys.cost;
  cam_from_world->rotation = Eigen::Quaterniond(R).normalized();
  cam_from_world->translation = t;
  return true;
}

}  // namespace meshloc::loc
