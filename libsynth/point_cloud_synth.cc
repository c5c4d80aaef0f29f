#include "libsynth/point_cloud_synth.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>

#include "libmesh/error.h"
#include "libsynth/photo_model.h"
#include "libsynth/synth_random.h"

namespace meshloc::synth {
namespace {

using Vec3 = Eigen::Vector3f;

constexpr float kDegToRad = std::numbers::pi_v<float> / 180.0f;

// The points of one view before concatenation.
struct ViewPoints {
  std::vector<Vec3> positions, normals, true_positions;
  std::vector<mesh::Rgb8> colors;
  std::vector<uint32_t> visibility_counts, visible_images;
  std::vector<CloudPointKind> kind;
  std::vector<float> sigma;
};

Vec3 PerturbedNormal(const Vec3& n, float sigma_rad, CounterRng* rng) {
  const Vec3 g(static_cast<float>(rng->Normal()), static_cast<float>(rng->Normal()), static_cast<float>(rng->Normal()));
  const Vec3 p = n + sigma_rad * g;
  const float len = p.norm();
  return len > 0.0f ? Vec3(p / len) : n;
}

void ViewCandidates(uint32_t a,
                    const std::vector<ViewDepth>& views,
                    const CloudSamples& samples,
                    const std::vector<uint32_t>& covisible,
                    const PointCloudSynthOptions& options,
                    ViewPoints* out) {
  const ViewDepth& view = views[a];
  const Camera& camera = view.camera();
  const Eigen::Matrix3f world_from_cam = view.cam_from_world().rotation.toRotationMatrix().transpose().cast<float>();
  const Vec3& center = view.center();
  const bool pinhole = !camera.HasDistortion();
  const float fx = static_cast<float>(camera.FocalLengthX()), fy = static_cast<float>(camera.FocalLengthY());
  const float cx = static_cast<float>(camera.PrincipalPointX()), cy = static_cast<float>(camera.PrincipalPointY());
  const uint32_t width = static_cast<uint32_t>(camera.width);
  const float normal_sigma = options.normal_noise_deg * kDegToRad;
  std::vector<uint32_t> seen;
  for (size_t s = 0; s < samples.size(); ++s) {
    const uint32_t pixel = samples.pixel[s];
    const float px = static_cast<float>(pixel % width) + 0.5f, py = static_cast<float>(pixel / width) + 0.5f;
    Vec3 dir_cam;
    if (pinhole) {
      dir_cam = Vec3((px - cx) / fx, (py - cy) / fy, 1.0f);
    } else {
      const auto n = camera.CamFromImg(Eigen::Vector2d(px, py));
      if (!n) continue;
      dir_cam = Vec3(static_cast<float>(n->x()), static_cast<float>(n->y()), 1.0f);
    }
    const float z = samples.depth[s];
    const Vec3 ray = world_from_cam * dir_cam;
    const Vec3 surface = center + z * ray;

    // Fusion: keep with probability 1 / |visibility|, i.e. while the number
    // of views seen so far stays below 1 / u; stop testing views as soon as
    // the candidate is rejected (most are, and they need no full list).
    CounterRng thinning(options.random_seed, RandomPurpose::kCloudThinning, a, pixel);
    const double u = thinning.Uniform();
    seen.assign(1, a);
    bool rejected = false;
    for (uint32_t b : covisible) {
      if (b == a || !views[b].Sees(surface)) continue;
      seen.push_back(b);
      if (u * static_cast<double>(seen.size()) >= 1.0) {
        rejected = true;
        break;
      }
    }
    if (rejected || static_cast<int>(seen.size()) < options.min_views) continue;
    std::sort(seen.begin(), seen.end());

    CounterRng noise(options.random_seed, RandomPurpose::kCloudNoise, a, pixel);
    const Vec3 unit_ray = ray.normalized();
    const float sigma = options.noise_sigma_m + options.noise_sigma_per_m2 * z * z;
    const bool outlier = noise.Uniform() < options.outlier_fraction;
    const float offset = outlier ? static_cast<float>(noise.Uniform(-1.0, 1.0)) * options.outlier_max_offset * z
                                 : sigma * static_cast<float>(noise.Normal());
    Vec3 normal = PerturbedNormal(world_from_cam * DecodeNormal(samples.normal_cam[s].data()), normal_sigma, &noise);
    if (normal.dot(unit_ray) > 0.0f) normal = -normal;

    out->positions.push_back(surface + offset * unit_ray);
    out->normals.push_back(normal);
    out->colors.push_back(samples.color[s]);
    out->true_positions.push_back(surface);
    out->kind.push_back(outlier ? CloudPointKind::kOutlier : CloudPointKind::kSurface);
    out->sigma.push_back(outlier ? 0.0f : sigma);
    out->visibility_counts.push_back(static_cast<uint32_t>(seen.size()));
    out->visible_images.insert(out->visible_images.end(), seen.begin(), seen.end());
  }
}

void AddBlobs(const std::vector<ViewDepth>& views,
              const std::vector<CloudSamples>& samples,
              const PointCloudSynthOptions& options,
              ViewPoints* out,
              std::vector<uint32_t>* reference) {
  for (int b = 0; b < options.num_blobs; ++b) {
    CounterRng rng(options.random_seed, RandomPurpose::kCloudBlob, static_cast<uint64_t>(b));
    const uint32_t a = static_cast<uint32_t>(rng.Index(views.size()));
    const CloudSamples& s = samples[a];
    if (s.size() == 0) continue;
    // A surface point at least 4 m away, so the blob floats well in front.
    size_t pick = s.size();
    for (int tries = 0; tries < 64 && pick == s.size(); ++tries) {
      const size_t k = rng.Index(s.size());
      if (s.depth[k] >= 4.0f) pick = k;
    }
    if (pick == s.size()) continue;
    const ViewDepth& view = views[a];
    const Camera& camera = view.camera();
    const auto normalized =
        camera.CamFromImg(Eigen::Vector2d(s.pixel[pick] % camera.width + 0.5, s.pixel[pick] / camera.width + 0.5));
    if (!normalized) continue;
    const Eigen::Matrix3f world_from_cam = view.cam_from_world().rotation.toRotationMatrix().transpose().cast<float>();
    const Vec3 surface =
        view.center() +
        s.depth[pick] *
            (world_from_cam * Vec3(static_cast<float>(normalized->x()), static_cast<float>(normalized->y()), 1.0f));
    const Vec3 centre = view.center() + static_cast<float>(rng.Uniform(0.35, 0.7)) * (surface - view.center());
    const float radius = options.blob_radius_m * static_cast<float>(rng.Uniform(0.6, 1.4));
    std::vector<uint32_t> seen;
    for (uint32_t v = 0; v < views.size(); ++v) {
      if (v == a || views[v].SeesInFront(centre)) seen.push_back(v);
    }
    const Vec3 towards_camera = (view.center() - centre).normalized();
    const mesh::Rgb8 base = s.color[pick];
    for (int k = 0; k < options.blob_points; ++k) {
      CounterRng prng(options.random_seed, RandomPurpose::kCloudBlob, static_cast<uint64_t>(b), k + 1ull);
      const Vec3 g(
          static_cast<float>(prng.Normal()), static_cast<float>(prng.Normal()), static_cast<float>(prng.Normal()));
      // Flattened vertically, like a smear of bad depths across a facade.
      out->positions.push_back(centre + radius * Vec3(g.x(), g.y(), 0.6f * g.z()));
      out->normals.push_back(PerturbedNormal(towards_camera, 0.5f, &prng));
      const float shade = static_cast<float>(prng.Uniform(0.7, 1.1));
      out->colors.push_back({static_cast<uint8_t>(std::min(255.0f, base[0] * shade)),
                             static_cast<uint8_t>(std::min(255.0f, base[1] * shade)),
                             static_cast<uint8_t>(std::min(255.0f, base[2] * shade))});
      out->true_positions.push_back(centre);
      out->kind.push_back(CloudPointKind::kBlob);
      out->sigma.push_back(0.0f);
      out->visibility_counts.push_back(static_cast<uint32_t>(seen.size()));
      out->visible_images.insert(out->visible_images.end(), seen.begin(), seen.end());
      reference->push_back(a);
    }
  }
}

}  // namespace

void PointCloudSynthOptions::Check() const {
  auto check = [](bool ok, const char* field, const char* what) { ThrowUnless(ok, {"", -1, field}, what); };
  check(pixel_stride >= 1 && pixel_stride <= 64, "pixel_stride", "must be in [1, 64]");
  check(min_views >= 1 && min_views <= 100, "min_views", "must be in [1, 100]");
  check(std::isfinite(max_depth_m) && max_depth_m > 0.0f, "max_depth_m", "must be > 0");
  check(std::isfinite(noise_sigma_m) && noise_sigma_m >= 0.0f, "noise_sigma_m", "must be >= 0");
  check(std::isfinite(noise_sigma_per_m2) && noise_sigma_per_m2 >= 0.0f, "noise_sigma_per_m2", "must be >= 0");
  check(std::isfinite(normal_noise_deg) && normal_noise_deg >= 0.0f && normal_noise_deg <= 90.0f,
        "normal_noise_deg",
        "must be in [0, 90]");
  check(outlier_fraction >= 0.0f && outlier_fraction <= 1.0f, "outlier_fraction", "must be in [0, 1]");
  check(outlier_max_offset >= 0.0f && outlier_max_offset <= 1.0f, "outlier_max_offset", "must be in [0, 1]");
  check(num_blobs >= 0 && num_blobs <= 10000, "num_blobs", "must be in [0, 10000]");
  check(blob_points >= 0 && blob_points <= 1000000, "blob_points", "must be in [0, 1000000]");
  check(std::isfinite(blob_radius_m) && blob_radius_m >= 0.0f, "blob_radius_m", "must be >= 0");
  check(num_threads >= 0, "num_threads", "must be >= 0 (0 = all cores)");
}

Json PointCloudSynthOptions::ToJson() const {
  return Json{{"random_seed", random_seed},
              {"pixel_stride", pixel_stride},
              {"min_views", min_views},
              {"max_depth_m", max_depth_m},
              {"noise_sigma_m", noise_sigma_m},
              {"noise_sigma_per_m2", noise_sigma_per_m2},
              {"normal_noise_deg", normal_noise_deg},
              {"outlier_fraction", outlier_fraction},
              {"outlier_max_offset", outlier_max_offset},
              {"num_blobs", num_blobs},
              {"blob_points", blob_points},
              {"blob_radius_m", blob_radius_m}};
}

CloudSamples SampleCloudCandidates(const std::vector<float>& depth,
                                   const mesh::ImageU8& normal_cam,
                                   const mesh::ImageU8& photo,
                                   const PointCloudSynthOptions& options) {
  const int width = photo.width, height = photo.height;
  ThrowUnless(depth.size() == size_t(width) * height && normal_cam.width == width && normal_cam.height == height &&
                  normal_cam.channels == 3 && photo.channels == 3,
              {"", -1, "samples"},
              "depth, normal and photo buffers differ in size");
  CloudSamples samples;
  const int stride = options.pixel_stride;
  for (int y = stride / 2; y < height; y += stride) {
    for (int x = stride / 2; x < width; x += stride) {
      const size_t i = size_t(y) * width + x;
      const float z = depth[i];
      if (!(z > 0.0f) || z > options.max_depth_m) continue;
      samples.pixel.push_back(static_cast<uint32_t>(i));
      samples.depth.push_back(z);
      samples.normal_cam.push_back(
          {normal_cam.pixels[3 * i], normal_cam.pixels[3 * i + 1], normal_cam.pixels[3 * i + 2]});
      samples.color.push_back({photo.pixels[3 * i], photo.pixels[3 * i + 1], photo.pixels[3 * i + 2]});
    }
  }
  return samples;
}

Json SynthPointCloud::StatsJson() const {
  uint64_t outliers = 0, blobs = 0;
  for (CloudPointKind k : kind) {
    outliers += k == CloudPointKind::kOutlier;
    blobs += k == CloudPointKind::kBlob;
  }
  return Json{{"points", cloud.NumPoints()},
              {"candidates", candidates},
              {"outliers", outliers},
              {"blob_points", blobs},
              {"visibility_entries", cloud.visible_images.size()},
              {"seconds", seconds}};
}

SynthPointCloud SynthesizePointCloud(const std::vector<ViewDepth>& views,
                                     const std::vector<CloudSamples>& samples,
                                     const std::vector<std::vector<uint32_t>>& covisible,
                                     const PointCloudSynthOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  options.Check();
  ThrowUnless(samples.size() == views.size() && covisible.size() == views.size(),
              {"", -1, "views"},
              "views, samples and covisibility lists differ in number");
  for (const auto& list : covisible) {
    for (uint32_t b : list) ThrowUnless(b < views.size(), {"", -1, "covisible"}, "names a view that does not exist");
  }
  std::vector<ViewPoints> per_view(views.size());
  tbb::task_arena arena(options.num_threads > 0 ? options.num_threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, views.size(), 1), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t a = r.begin(); a != r.end(); ++a) {
        ViewCandidates(static_cast<uint32_t>(a), views, samples[a], covisible[a], options, &per_view[a]);
      }
    });
  });
  ViewPoints blobs;
  std::vector<uint32_t> blob_reference;
  if (!views.empty()) AddBlobs(views, samples, options, &blobs, &blob_reference);

  SynthPointCloud result;
  mesh::PointCloud& cloud = result.cloud;
  size_t total = blobs.positions.size();
  for (const auto& v : per_view) total += v.positions.size();
  cloud.positions.reserve(total);
  cloud.normals.reserve(total);
  cloud.colors.reserve(total);
  cloud.visibility_offsets.reserve(total + 1);
  cloud.visibility_offsets.push_back(0);
  auto append = [&](const ViewPoints& v) {
    cloud.positions.insert(cloud.positions.end(), v.positions.begin(), v.positions.end());
    cloud.normals.insert(cloud.normals.end(), v.normals.begin(), v.normals.end());
    cloud.colors.insert(cloud.colors.end(), v.colors.begin(), v.colors.end());
    for (uint32_t count : v.visibility_counts)
      cloud.visibility_offsets.push_back(cloud.visibility_offsets.back() + count);
    cloud.visible_images.insert(cloud.visible_images.end(), v.visible_images.begin(), v.visible_images.end());
    result.kind.insert(result.kind.end(), v.kind.begin(), v.kind.end());
    result.true_position.insert(result.true_position.end(), v.true_positions.begin(), v.true_positions.end());
    result.sigma_m.insert(result.sigma_m.end(), v.sigma.begin(), v.sigma.end());
  };
  for (size_t a = 0; a < per_view.size(); ++a) {
    append(per_view[a]);
    result.reference_view.insert(result.reference_view.end(), per_view[a].positions.size(), static_cast<uint32_t>(a));
    result.candidates += samples[a].size();
    per_view[a] = ViewPoints();  // free as we go: the cloud holds a copy now
  }
  append(blobs);
  result.reference_view.insert(result.reference_view.end(), blob_reference.begin(), blob_reference.end());
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace meshloc::synth
