#include "libsynth/point_cloud_synth.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "librender/render.h"
#include "librender/scene.h"
#include "librender/texture.h"
#include "libsynth/camera_placement.h"
#include "libsynth/view_overlap.h"
#include "tests/libsynth/synth_test_world.h"
#include "tests/support/test_support.h"

namespace meshloc::synth {
namespace {

using ::testing::HasSubstr;

// Database views of the courtyard rendered with librender, ready for
// SynthesizePointCloud (every view covisible with every other).
struct CloudRig {
  test_world::Courtyard courtyard;
  render::Scene scene{courtyard.mesh};
  render::Renderer renderer{scene, {render::MipTexture::FromImage(courtyard.textures[0])}};
  std::vector<ViewDepth> views;
  std::vector<CloudSamples> samples;
  std::vector<std::vector<uint32_t>> covisible;

  void Add(const Rigid3& pose, const PointCloudSynthOptions& options) {
    // 53 deg horizontal field of view: from x >= 2 only the +x wall (inner
    // face at x = 12) and the ground are in view.
    const Camera camera = Camera::Create(CameraModelId::kPinhole, 160, 120, {160, 160, 80, 60});
    const auto out =
        renderer.Render(camera,
                        pose,
                        {render::RenderStyle::kDepth, render::RenderStyle::kNormal, render::RenderStyle::kTextured},
                        render::RenderOptions());
    views.emplace_back(camera, pose, out.depth, VisibilityOptions());
    samples.push_back(SampleCloudCandidates(out.depth,
                                            out.images.at(render::RenderStyle::kNormal),
                                            out.images.at(render::RenderStyle::kTextured),
                                            options));
    covisible.assign(views.size(), {});
    for (uint32_t i = 0; i < views.size(); ++i) {
      for (uint32_t j = 0; j < views.size(); ++j) {
        if (i != j) covisible[i].push_back(j);
      }
    }
  }
};

PointCloudSynthOptions NoArtefacts() {
  PointCloudSynthOptions o;
  o.pixel_stride = 2;
  o.outlier_fraction = 0;
  o.num_blobs = 0;
  o.min_views = 1;
  o.noise_sigma_m = 0.01f;
  o.noise_sigma_per_m2 = 0.001f;  // 0.11 m at 10 m: far above float rounding
  return o;
}

// Three views of the +x wall and one facing the -x wall (seen by no other).
void AddFourViews(const PointCloudSynthOptions& o, CloudRig* rig) {
  rig->Add(LookAtYawPitchRoll({2, 0, 1.6}, 0, 0, 0), o);
  rig->Add(LookAtYawPitchRoll({2, 1.5, 1.6}, -5, 2, 0), o);
  rig->Add(LookAtYawPitchRoll({6, -1, 1.7}, 10, 0, 1), o);
  rig->Add(LookAtYawPitchRoll({-2, 0, 1.6}, 180, 0, 0), o);
}

TEST(PointCloudSynth, DepthNoiseMatchesTheOptions) {
  CloudRig rig;
  const PointCloudSynthOptions o = NoArtefacts();
  AddFourViews(o, &rig);
  const SynthPointCloud result = SynthesizePointCloud(rig.views, rig.samples, rig.covisible, o);
  ASSERT_GT(result.cloud.NumPoints(), 3000u);
  // (1) Along the reference ray: (p - true) . r / sigma ~ N(0, 1).
  double sum = 0, sum2 = 0;
  // (2) Against the true surface itself, the wall x = 12: the residual
  // p.x - 12 = e r_x has variance sigma^2 r_x^2.
  double plane_var = 0, expected_plane_var = 0;
  size_t n = 0, wall = 0;
  for (size_t i = 0; i < result.cloud.NumPoints(); ++i) {
    ASSERT_EQ(result.kind[i], CloudPointKind::kSurface);
    const Eigen::Vector3f centre = rig.views[result.reference_view[i]].center();
    const Eigen::Vector3f ray = (result.true_position[i] - centre).normalized();
    const double e = (result.cloud.positions[i] - result.true_position[i]).dot(ray) / result.sigma_m[i];
    sum += e;
    sum2 += e * e;
    ++n;
    if (result.true_position[i].z() > 0.05f && result.reference_view[i] != 3) {
      // Lifted from the rendered depth: exactly on the wall (float rounding
      // of a 10 m ray, ~1e-6 m; 1e-3 allows for it).
      ASSERT_NEAR(result.true_position[i].x(), 12.0f, 1e-3f);
      const double d = result.cloud.positions[i].x() - 12.0;
      plane_var += d * d;
      expected_plane_var += std::pow(result.sigma_m[i] * ray.x(), 2);
      ++wall;
    }
  }
  const double mean = sum / n, std_dev = std::sqrt(sum2 / n - mean * mean);
  // n > 3000: the mean's standard error is < 0.02 and the std's < 1.3 %.
  EXPECT_NEAR(mean, 0.0, 0.08);
  EXPECT_NEAR(std_dev, 1.0, 0.05);
  ASSERT_GT(wall, 1000u);
  EXPECT_NEAR(plane_var / expected_plane_var, 1.0, 0.1);
}

TEST(PointCloudSynth, VisibilityListsTheViewsThatSeeThePoint) {
  CloudRig rig;
  PointCloudSynthOptions o = NoArtefacts();
  AddFourViews(o, &rig);
  const SynthPointCloud result = SynthesizePointCloud(rig.views, rig.samples, rig.covisible, o);
  const auto& cloud = result.cloud;
  ASSERT_EQ(cloud.visibility_offsets.size(), cloud.NumPoints() + 1);
  for (size_t i = 0; i < cloud.NumPoints(); ++i) {
    const std::vector<uint32_t> vis(cloud.visible_images.begin() + cloud.visibility_offsets[i],
                                    cloud.visible_images.begin() + cloud.visibility_offsets[i + 1]);
    ASSERT_TRUE(std::is_sorted(vis.begin(), vis.end()));
    ASSERT_TRUE(std::find(vis.begin(), vis.end(), result.reference_view[i]) != vis.end());
    // The -x wall is seen by view 3 alone, the +x wall never by view 3.
    const bool from_away_view = result.reference_view[i] == 3;
    ASSERT_EQ(std::find(vis.begin(), vis.end(), 3u) != vis.end(), from_away_view) << "point " << i;
    for (uint32_t v : vis) ASSERT_TRUE(rig.views[v].Sees(result.true_position[i]));
  }
}

TEST(PointCloudSynth, HolesWhereFewerThanMinViewsLook) {
  CloudRig rig;
  PointCloudSynthOptions o = NoArtefacts();
  o.min_views = 2;
  AddFourViews(o, &rig);
  const SynthPointCloud result = SynthesizePointCloud(rig.views, rig.samples, rig.covisible, o);
  ASSERT_GT(result.cloud.NumPoints(), 1000u);
  for (size_t i = 0; i < result.cloud.NumPoints(); ++i) {
    EXPECT_NE(result.reference_view[i], 3u);
    EXPECT_GT(result.true_position[i].x(), 0.0f);  // nothing of the -x half of the courtyard
  }
}

TEST(PointCloudSynth, FusionKeepsOnePointPerViewsThatSeeIt) {
  CloudRig rig;
  PointCloudSynthOptions o = NoArtefacts();
  // Two identical views: every candidate is seen by both and kept with
  // probability 1/2, so the cloud has about as many points as one view has
  // candidates.
  rig.Add(LookAtYawPitchRoll({2, 0, 1.6}, 0, 0, 0), o);
  rig.Add(LookAtYawPitchRoll({2, 0, 1.6}, 0, 0, 0), o);
  const SynthPointCloud result = SynthesizePointCloud(rig.views, rig.samples, rig.covisible, o);
  const double n = static_cast<double>(rig.samples[0].size() + rig.samples[1].size());
  // Binomial(n, 1/2): 4 standard deviations.
  EXPECT_NEAR(static_cast<double>(result.cloud.NumPoints()), n / 2, 4 * std::sqrt(n / 4));
}

TEST(PointCloudSynth, OutliersAndBlobsAsConfigured) {
  CloudRig rig;
  PointCloudSynthOptions o = NoArtefacts();
  o.outlier_fraction = 0.1f;
  o.num_blobs = 2;
  o.blob_points = 150;
  AddFourViews(o, &rig);
  const SynthPointCloud result = SynthesizePointCloud(rig.views, rig.samples, rig.covisible, o);
  size_t outliers = 0, surface = 0, blob = 0;
  for (size_t i = 0; i < result.kind.size(); ++i) {
    switch (result.kind[i]) {
      case CloudPointKind::kOutlier:
        ++outliers;
        break;
      case CloudPointKind::kSurface:
        ++surface;
        break;
      case CloudPointKind::kBlob: {
        ++blob;
        // Blobs float in front of the surface their view looks at.
        const ViewDepth& view = rig.views[result.reference_view[i]];
        EXPECT_TRUE(view.SeesInFront(result.true_position[i]));
        break;
      }
    }
  }
  EXPECT_EQ(blob, 300u);
  const double n = static_cast<double>(outliers + surface);
  EXPECT_NEAR(outliers / n, 0.1, 4 * std::sqrt(0.09 / n));
}

TEST(PointCloudSynth, SameCloudForAnyThreadCount) {
  CloudRig rig;
  PointCloudSynthOptions o;
  AddFourViews(o, &rig);
  o.num_threads = 1;
  const SynthPointCloud a = SynthesizePointCloud(rig.views, rig.samples, rig.covisible, o);
  o.num_threads = 2;
  const SynthPointCloud b = SynthesizePointCloud(rig.views, rig.samples, rig.covisible, o);
  ASSERT_EQ(a.cloud.NumPoints(), b.cloud.NumPoints());
  EXPECT_TRUE(a.cloud.positions == b.cloud.positions);
  EXPECT_TRUE(a.cloud.normals == b.cloud.normals);
  EXPECT_EQ(a.cloud.visible_images, b.cloud.visible_images);
  o.random_seed = 2;
  const SynthPointCloud c = SynthesizePointCloud(rig.views, rig.samples, rig.covisible, o);
  EXPECT_FALSE(a.cloud.positions == c.cloud.positions);
}

TEST(PointCloudSynth, BadInputIsNamed) {
  PointCloudSynthOptions o;
  o.pixel_stride = 0;
  EXPECT_THAT(testing::ErrorOf([&] { o.Check(); }), HasSubstr("pixel_stride"));
  o = PointCloudSynthOptions();
  o.outlier_fraction = 2;
  EXPECT_THAT(testing::ErrorOf([&] { o.Check(); }), HasSubstr("outlier_fraction"));
  EXPECT_THAT(testing::ErrorOf([&] { SynthesizePointCloud({}, {CloudSamples()}, {}, PointCloudSynthOptions()); }),
              HasSubstr("differ in number"));
}

}  // namespace
}  // namespace meshloc::synth
