#include "libloc/p3p.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <random>

#include "tests/libloc/synthetic_matches.h"

namespace meshloc::loc {
namespace {

struct P3PProblem {
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  std::array<Eigen::Vector3d, 3> rays, points;
};

// Three points at depths [1, 10] in a 90 degree field of view seen from a
// random pose.
P3PProblem RandomProblem(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> xy(-1.0, 1.0), depth(1.0, 10.0), c(-10.0, 10.0);
  P3PProblem p;
  p.R = testing::RandomRotation(rng).toRotationMatrix();
  p.t = Eigen::Vector3d(c(rng), c(rng), c(rng));
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d in_cam = Eigen::Vector3d(xy(rng), xy(rng), 1.0) * depth(rng);
    p.rays[i] = in_cam.normalized();
    p.points[i] = p.R.transpose() * (in_cam - p.t);
  }
  return p;
}

// Smallest pose difference (max of |R - R_true| Frobenius and |t - t_true| /
// (1 + |t_true|)) over the returned solutions.
double BestError(const P3PProblem& p, const std::array<P3PSolution, 4>& sols, int n) {
  double best = 1e300;
  for (int i = 0; i < n; ++i) {
    best = std::min(best,
                    std::max((sols[i].rotation - p.R).norm(), (sols[i].translation - p.t).norm() / (1 + p.t.norm())));
  }
  return best;
}

TEST(P3P, ExactRandomDataContainsTruePose) {
  // Lambda Twist with Gauss-Newton polishing reaches ~1e-14 on generic data;
  // 1e-8 leaves room for the occasional ill-conditioned random triangle
  // while still failing any algebraic mistake (those give O(1) errors).
  std::mt19937_64 rng(1);
  const int kTrials = 20000;
  int within = 0;
  double worst = 0;
  for (int trial = 0; trial < kTrials; ++trial) {
    const P3PProblem p = RandomProblem(rng);
    std::array<P3PSolution, 4> sols;
    const int n = SolveP3P(p.rays, p.points, &sols);
    ASSERT_GE(n, 1) << "trial " << trial;
    ASSERT_LE(n, 4);
    const double e = BestError(p, sols, n);
    worst = std::max(worst, e);
    within += e < 1e-8;
  }
  EXPECT_EQ(within, kTrials) << "worst error " << worst;
}

TEST(P3P, EverySolutionIsConsistentRotationInFront) {
  std::mt19937_64 rng(2);
  for (int trial = 0; trial < 2000; ++trial) {
    const P3PProblem p = RandomProblem(rng);
    std::array<P3PSolution, 4> sols;
    const int n = SolveP3P(p.rays, p.points, &sols);
    for (int i = 0; i < n; ++i) {
      // A proper rotation (orthonormal, det +1) to 1e-9, and each ray passes
      // through its point (angle below 1e-9 rad) with the point in front.
      EXPECT_NEAR((sols[i].rotation * sols[i].rotation.transpose() - Eigen::Matrix3d::Identity()).norm(), 0, 1e-9);
      EXPECT_NEAR(sols[i].rotation.determinant(), 1.0, 1e-9);
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3d q = sols[i].rotation * p.points[k] + sols[i].translation;
        EXPECT_GT(q.z(), 0.0);
        EXPECT_LT(q.normalized().cross(p.rays[k]).norm(), 1e-9);
      }
    }
  }
}

TEST(P3P, CollinearAndCoincidentPointsGiveNoSolution) {
  std::array<Eigen::Vector3d, 3> rays = {
      Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.1, 0, 1).normalized(), Eigen::Vector3d(0.2, 0, 1).normalized()};
  std::array<Eigen::Vector3d, 3> points = {
      Eigen::Vector3d(0, 0, 5), Eigen::Vector3d(1, 0, 5), Eigen::Vector3d(2, 0, 5)};
  std::array<P3PSolution, 4> sols;
  EXPECT_EQ(SolveP3P(rays, points, &sols), 0);
  points[2] = points[1];
  EXPECT_EQ(SolveP3P(rays, points, &sols), 0);
}

TEST(P3P, NearDegenerateConfigurationsStayFinite) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int solved = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    P3PProblem p = RandomProblem(rng);
    // Nearly collinear world points (third within 1e-7 of the first two's line).
    const double s = u(rng);
    p.points[2] = p.points[0] + s * (p.points[1] - p.points[0]) + 1e-7 * Eigen::Vector3d(u(rng), u(rng), u(rng));
    const Eigen::Vector3d q = p.R * p.points[2] + p.t;
    if (q.z() <= 0) continue;
    p.rays[2] = q.normalized();
    std::array<P3PSolution, 4> sols;
    const int n = SolveP3P(p.rays, p.points, &sols);
    ASSERT_GE(n, 0);
    ASSERT_LE(n, 4);
    solved += n > 0;
    for (int i = 0; i < n; ++i) {
      EXPECT_TRUE(sols[i].rotation.allFinite());
      EXPECT_TRUE(sols[i].translation.allFinite());
    }
  }
  EXPECT_GT(solved, 0);
}

TEST(P3P, DangerCylinderStaysFiniteAndAccurateNearby) {
  // Camera centres on the cylinder through the three points whose axis is
  // perpendicular to their plane make the problem singular (the solutions
  // merge). Sample centres on and near it.
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> angle(0, 2 * M_PI), height(-3.0, 3.0), eps(-1e-3, 1e-3);
  const std::array<Eigen::Vector3d, 3> points = {Eigen::Vector3d(1, 0, 0),
                                                 Eigen::Vector3d(-0.5, std::sqrt(3) / 2, 0),
                                                 Eigen::Vector3d(-0.5, -std::sqrt(3) / 2, 0)};
  int near_ok = 0, near_total = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const double a = angle(rng);
    const double radius = 1.0 + (trial % 2 == 0 ? 0.0 : eps(rng));
    const Eigen::Vector3d center(radius * std::cos(a), radius * std::sin(a), height(rng) + (height(rng) > 0 ? 4 : -4));
    // Look at the triangle's centroid.
    const Eigen::Vector3d z = (-center).normalized();
    const Eigen::Vector3d x = z.unitOrthogonal();
    Eigen::Matrix3d R;
    R << x.transpose(), z.cross(x).transpose(), z.transpose();
    const Eigen::Vector3d t = -R * center;
    std::array<Eigen::Vector3d, 3> rays;
    bool in_front = true;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d q = R * points[k] + t;
      in_front = in_front && q.z() > 0;
      rays[k] = q.normalized();
    }
    if (!in_front) continue;
    std::array<P3PSolution, 4> sols;
    const int n = SolveP3P(rays, points, &sols);
    ASSERT_LE(n, 4);
    for (int i = 0; i < n; ++i) {
      ASSERT_TRUE(sols[i].rotation.allFinite());
      ASSERT_TRUE(sols[i].translation.allFinite());
    }
    if (trial % 2 == 1) {
      ++near_total;
      P3PProblem p{R, t, rays, points};
      // Within 1e-3 of the cylinder the conditioning is ~1/distance^2 worse;
      // 1e-4 is the accuracy the RANSAC refinement step easily recovers from.
      near_ok += n > 0 && BestError(p, sols, n) < 1e-4;
    }
  }
  EXPECT_GE(near_ok, near_total * 95 / 100);
}

}  // namespace
}  // namespace meshloc::loc
