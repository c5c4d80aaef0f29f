#include "librender/ao_baker.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <utility>

#include "tests/librender/test_scenes.h"

namespace meshloc::render {
namespace {

using test_scenes::MakeGrid;

// Monte-Carlo bound: the estimate is a mean of N Bernoulli(p) indicators
// (cosine-weighted directions); i.i.d. sampling has sigma = sqrt(p(1-p)/N)
// and the stratified (rotated Hammersley) set we use is no worse in
// practice, so |estimate - p| <= 4 sigma (+ 1/N for the discrete set).
double Bound(double p, int n) {
  return 4.0 * std::sqrt(p * (1.0 - p) / n) + 1.0 / n;
}

// Vertex v of a mesh gets a given normal (the baker uses the mesh's normals).
void SetNormals(mesh::Mesh* m, const mesh::Vec3f& n) {
  m->normals.assign(m->positions.size(), n.normalized());
}

// An open plane: nothing above it, every ray escapes.
TEST(BakeAmbientOcclusion, OpenPlaneIsFullyUnoccluded) {
  mesh::Mesh plane = MakeGrid(-1, 1, -1, 1, 0.0f, 4);
  Scene scene(plane);
  AoOptions options;
  options.num_rays = 64;
  AoReport report;
  const std::vector<float> ao = BakeAmbientOcclusion(scene, options, &report);
  ASSERT_EQ(ao.size(), plane.positions.size());
  for (float a : ao) EXPECT_EQ(a, 1.0f);
  EXPECT_EQ(report.num_rays, 64u * plane.positions.size());
}

// Inside corner of a box: three mutually perpendicular walls x = 0, y = 0,
// z = 0 (extending to 1000), the vertex at the corner with normal
// (1,1,1)/sqrt(3). Open directions are the positive octant, whose
// cosine-weighted measure is (1/pi) n . integral(w) = (1/pi)(3/sqrt 3)(pi/4)
// = sqrt(3)/4 = 0.4330.
TEST(BakeAmbientOcclusion, InsideBoxCornerMatchesAnalyticValue) {
  const float l = 1000.0f;
  mesh::Mesh corner;
  corner.positions = {{0, 0, 0}, {l, 0, 0}, {0, l, 0}, {0, 0, l}, {l, l, 0}, {0, l, l}, {l, 0, l}};
  // Walls z = 0 (0,1,4,2), x = 0 (0,2,5,3), y = 0 (0,3,6,1).
  corner.faces = {{0, 1, 4}, {0, 4, 2}, {0, 2, 5}, {0, 5, 3}, {0, 3, 6}, {0, 6, 1}};
  SetNormals(&corner, {1, 1, 1});
  Scene scene(corner);
  const double expected = std::sqrt(3.0) / 4.0;
  for (int rays : {128, 4096}) {
    AoOptions options;
    options.num_rays = rays;
    options.offset = 1e-4;
    // Six 1000-long triangles do not resolve the AO (the corner's neighbours
    // are the walls' far corners), the case the smoothing option excludes.
    options.smoothing_iterations = 0;
    const std::vector<float> ao = BakeAmbientOcclusion(scene, options);
    EXPECT_NEAR(ao[0], expected, Bound(expected, rays)) << rays << " rays";
  }
}

// At the foot of a wall: floor z = 0 and wall x = 0 (both large); the wall
// blocks exactly the half-hemisphere x < 0, so ao = 0.5.
TEST(BakeAmbientOcclusion, FootOfAWallIsHalfOccluded) {
  mesh::Mesh m = MakeGrid(0, 1000, -1000, 1000, 0.0f);
  mesh::Mesh wall;
  wall.positions = {{0, -1000, 0}, {0, 1000, 0}, {0, 1000, 1000}, {0, -1000, 1000}};
  wall.faces = {{0, 1, 2}, {0, 2, 3}};
  m.normals.assign(m.positions.size(), {0, 0, 1});
  wall.normals.assign(4, {1, 0, 0});
  test_scenes::Append(wall, &m);
  // A vertex at the wall's foot, in the middle, 1e-3 in front of the wall
  // (on the wall's plane the rays along it would start on it).
  m.positions.push_back({1e-3f, 0, 0});
  m.normals.push_back({0, 0, 1});
  Scene scene(m);
  AoOptions options;
  options.num_rays = 2048;
  options.offset = 1e-4;
  const std::vector<float> ao = BakeAmbientOcclusion(scene, options);
  EXPECT_NEAR(ao.back(), 0.5, Bound(0.5, 2048));
}

// Floor and a ceiling at height h, with max_distance d > h: a ray at angle
// theta escapes iff h / cos(theta) > d; with cosine-weighted directions
// cos^2(theta) is uniform, so ao = P(cos < h/d) = (h/d)^2. With d < h nothing
// is reached: ao = 1.
TEST(BakeAmbientOcclusion, MaxDistanceUnderACeiling) {
  mesh::Mesh m = MakeGrid(-1000, 1000, -1000, 1000, 0.0f);
  test_scenes::Append(MakeGrid(-1000, 1000, -1000, 1000, 1.0f), &m);
  m.positions.push_back({0, 0, 0});
  m.normals.assign(m.positions.size(), {0, 0, 1});
  Scene scene(m);
  AoOptions options;
  options.num_rays = 2048;
  options.offset = 1e-5;
  options.max_distance = 2.0;
  const double expected = 0.25;
  EXPECT_NEAR(BakeAmbientOcclusion(scene, options).back(), expected, Bound(expected, 2048));
  options.max_distance = 0.9;
  EXPECT_EQ(BakeAmbientOcclusion(scene, options).back(), 1.0f);
}

// A thin double-sided wall (two faces 1e-3 apart, normals outwards): with the
// default offset (1e-5 of the diagonal, far below the wall thickness) no
// vertex sees its own surface, so an isolated wall is fully open on each
// side; a vertex on the wall's boundary likewise.
TEST(BakeAmbientOcclusion, ThinWallAndBoundaryVerticesDoNotSelfOcclude) {
  mesh::Mesh front = MakeGrid(-1, 1, -1, 1, 0.0f, 8);
  front.normals.assign(front.positions.size(), {0, 0, 1});
  mesh::Mesh back = MakeGrid(-1, 1, -1, 1, -1e-3f, 8);
  for (auto& f : back.faces) std::swap(f[1], f[2]);
  back.normals.assign(back.positions.size(), {0, 0, -1});
  test_scenes::Append(back, &front);
  Scene scene(front);
  AoOptions options;
  options.num_rays = 256;
  const std::vector<float> ao = BakeAmbientOcclusion(scene, options);
  for (size_t i = 0; i < ao.size(); ++i) EXPECT_EQ(ao[i], 1.0f) << "vertex " << i;
}

// Smoothing on a fine floor under a ceiling at h = 0.1 with max_distance
// 0.2, where the true AO is the same at every floor vertex: with the normal
// straight up it is (h/d)^2 = 0.25, and smoothing must stay within the Monte
// Carlo bound of it; with the normals tilted by 40 degrees the rays' azimuth
// matters too (no closed form, but still one value for all vertices), and
// smoothing must keep the mean (no bias) while shrinking the spread of the
// per-vertex estimates around it (the point of the option).
TEST(BakeAmbientOcclusion, SmoothingKeepsTheMeanAndShrinksTheNoise) {
  const int kRays = 16;
  for (const float tilt_deg : {0.0f, 40.0f}) {
    SCOPED_TRACE(tilt_deg);
    mesh::Mesh m = MakeGrid(-1, 1, -1, 1, 0.0f, 40);
    const size_t floor_vertices = m.positions.size();
    const float tilt = tilt_deg * std::numbers::pi_v<float> / 180.0f;
    m.normals.assign(floor_vertices, {0, std::sin(tilt), std::cos(tilt)});
    mesh::Mesh ceiling = MakeGrid(-1000, 1000, -1000, 1000, 0.1f);
    ceiling.normals.assign(ceiling.positions.size(), {0, 0, 1});
    test_scenes::Append(ceiling, &m);
    Scene scene(m);
    AoOptions options;
    options.num_rays = kRays;
    options.offset = 1e-5;
    options.max_distance = 0.2;
    // Mean and RMS deviation from the mean over the floor vertices.
    auto stats = [&](const std::vector<float>& ao) {
      double mean = 0, var = 0;
      for (size_t i = 0; i < floor_vertices; ++i) mean += ao[i];
      mean /= floor_vertices;
      for (size_t i = 0; i < floor_vertices; ++i) var += (ao[i] - mean) * (ao[i] - mean);
      return std::pair(mean, std::sqrt(var / floor_vertices));
    };
    options.smoothing_iterations = 0;
    const auto [raw_mean, raw_spread] = stats(BakeAmbientOcclusion(scene, options));
    options.smoothing_iterations = 2;
    const std::vector<float> smoothed = BakeAmbientOcclusion(scene, options);
    const auto [mean, spread] = stats(smoothed);
    // The mean of 1681 estimates, each with sigma <= 0.5 / 4: its own sigma
    // is below 0.004 (less for correlated neighbours), the smoothing weights
    // move it by far less.
    EXPECT_NEAR(mean, raw_mean, 0.01);
    if (tilt_deg == 0.0f) {
      for (size_t i = 0; i < floor_vertices; ++i) EXPECT_NEAR(smoothed[i], 0.25, Bound(0.25, kRays)) << i;
      EXPECT_NEAR(mean, 0.25, 0.01);
    } else {
      // Averaging ~7 independent estimates divides the spread by ~2.6 (two
      // iterations: more); at least 2 is asserted.
      EXPECT_GT(raw_spread, 0.02);
      EXPECT_LT(spread, 0.5 * raw_spread);
    }
  }
}

TEST(BakeAmbientOcclusion, DeterministicForASeedWhateverTheThreadCount) {
  mesh::Mesh m = test_scenes::MakeSphere({0, 0, 0}, 1.0f, 30, 60);
  test_scenes::Append(MakeGrid(-3, 3, -3, 3, -1.2f, 10), &m);
  m.normals.clear();
  Scene scene(m);
  AoOptions options;
  options.num_rays = 64;
  options.random_seed = 7;
  options.num_threads = 1;
  const std::vector<float> one = BakeAmbientOcclusion(scene, options);
  options.num_threads = 2;
  const std::vector<float> two = BakeAmbientOcclusion(scene, options);
  options.packet_size = 1;
  const std::vector<float> single_rays = BakeAmbientOcclusion(scene, options);
  EXPECT_EQ(one, two);
  EXPECT_EQ(one, single_rays);
  options.random_seed = 8;
  EXPECT_NE(one, BakeAmbientOcclusion(scene, options));
  // Some vertices near the floor are occluded, the top of the sphere is not.
  EXPECT_LT(*std::min_element(one.begin(), one.end()), 0.9f);
}

TEST(BakeAmbientOcclusion, IsolatedVertexGetsOneAndBadOptionsThrow) {
  mesh::Mesh m = MakeGrid(-1, 1, -1, 1, 0.0f);
  m.positions.push_back({5, 5, 5});  // on no face
  Scene scene(m);
  AoReport report;
  const std::vector<float> ao = BakeAmbientOcclusion(scene, {}, &report);
  EXPECT_EQ(ao.back(), 1.0f);
  EXPECT_EQ(report.vertices_without_normal, 1u);
  AoOptions bad;
  bad.num_rays = 0;
  EXPECT_THAT([&] { BakeAmbientOcclusion(scene, bad); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("num_rays")));
  bad = {};
  bad.max_distance = -1;
  EXPECT_THAT([&] { BakeAmbientOcclusion(scene, bad); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("max_distance")));
  bad = {};
  bad.smoothing_iterations = -1;
  EXPECT_THAT([&] { BakeAmbientOcclusion(scene, bad); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("smoothing_iterations")));
}

}  // namespace
}  // namespace meshloc::render
