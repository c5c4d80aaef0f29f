// Held-out evaluation of ml-texture on a dataset in the canonical layout
// (DESIGN.md; what ml-synth writes): the database photos are split into a
// texturing set and held-out poses; the mesh is textured from the first and
// rendered from the second, and compared with the held-out photos, beside
// the same mesh with its vertex colors and the ground-truth textured scene
// (gt/scene.ply). Shared by the acceptance test and bench/texture_bench.
#pragma once

#include <chrono>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "libmesh/colmap_model.h"
#include "libmesh/image_io.h"
#include "libmesh/mesh_io.h"
#include "librender/render.h"
#include "librender/texture.h"
#include "librender/texture_baker.h"

namespace meshloc::render::texture_eval {

struct HeldOutResult {
  // PSNR (dB, 8-bit RGB) against the held-out photos, pooled over every
  // pixel that all three renderings cover (so each is judged on the same
  // pixels).
  double psnr_textured = 0.0;
  double psnr_colored = 0.0;  // the input mesh with its vertex colors
  double psnr_gt = 0.0;       // the ground-truth textured scene
  // The same after the best gain per photo and channel (least squares): the
  // synthetic photos are auto-exposed, each with its own exposure jitter
  // (libsynth/photo_model.h), which no texture can predict for a held-out
  // photo; the gain removes it, as a per-image exposure estimate would.
  double psnr_textured_gain = 0.0;
  double psnr_colored_gain = 0.0;
  double psnr_gt_gain = 0.0;
  uint64_t pixels = 0;
  int held_out = 0;
  int textured_from = 0;
  double bake_wall_seconds = 0.0;
  TextureReport report;
  std::vector<TextureView> train;  // the photos textured from
  TexturedMesh textured;
};

// Photo k (ascending image id) is held out when k % stride == stride - 1.
// `mesh` must have vertex colors.
inline HeldOutResult EvaluateHeldOut(const std::string& dataset_dir,
                                     const mesh::Mesh& mesh,
                                     int stride,
                                     const TextureOptions& options) {
  const mesh::ColmapModel model = mesh::ReadColmapModel(dataset_dir + "/sparse");
  const std::vector<TextureView> all = ViewsFromColmap(model, dataset_dir + "/images");
  HeldOutResult result;
  std::vector<TextureView>& train = result.train;
  std::vector<TextureView> held;
  for (size_t k = 0; k < all.size(); ++k) {
    (k % stride == static_cast<size_t>(stride - 1) ? held : train).push_back(all[k]);
  }
  result.held_out = static_cast<int>(held.size());
  result.textured_from = static_cast<int>(train.size());
  const auto start = std::chrono::steady_clock::now();
  result.textured = BakeTexture(mesh, train, options, &result.report, nullptr, "mesh");
  const TexturedMesh& textured = result.textured;
  result.bake_wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  const mesh::Mesh gt = mesh::ReadMesh(dataset_dir + "/gt/scene.ply");
  SceneOptions scene_options;
  scene_options.num_threads = options.num_threads;
  const Scene textured_scene(textured.mesh, scene_options);
  const Scene colored_scene(mesh, scene_options);
  const Scene gt_scene(gt, scene_options);
  std::vector<MipTexture> atlases;
  for (const mesh::ImageU8& atlas : textured.atlases) atlases.push_back(MipTexture::FromImage(atlas));
  const Renderer textured_renderer(textured_scene, std::move(atlases));
  const Renderer colored_renderer(colored_scene);
  const Renderer gt_renderer(gt_scene, LoadTextures(gt, dataset_dir + "/gt"));
  RenderOptions render_options;
  render_options.spp = 4;
  render_options.num_threads = options.num_threads;
  double sse[3] = {0, 0, 0};
  double sse_gain[3] = {0, 0, 0};
  for (const TextureView& view : held) {
    const mesh::ImageU8 photo = mesh::ReadImageU8(view.path);
    RenderOutput out[3] = {
        textured_renderer.Render(
            view.camera, view.cam_from_world, {RenderStyle::kTextured, RenderStyle::kMask}, render_options),
        colored_renderer.Render(
            view.camera, view.cam_from_world, {RenderStyle::kColored, RenderStyle::kMask}, render_options),
        gt_renderer.Render(
            view.camera, view.cam_from_world, {RenderStyle::kTextured, RenderStyle::kMask}, render_options)};
    const RenderStyle style[3] = {RenderStyle::kTextured, RenderStyle::kColored, RenderStyle::kTextured};
    // Per rendering and channel: sums of photo x rendering, rendering^2,
    // photo^2 over the covered pixels.
    double pr[3][3] = {}, rr[3][3] = {}, pp[3][3] = {};
    for (int y = 0; y < photo.height; ++y) {
      for (int x = 0; x < photo.width; ++x) {
        bool covered = true;
        for (const RenderOutput& o : out) covered = covered && o.images.at(RenderStyle::kMask).at(x, y, 0) != 0;
        if (!covered) continue;
        ++result.pixels;
        for (int i = 0; i < 3; ++i) {
          const mesh::ImageU8& image = out[i].images.at(style[i]);
          for (int c = 0; c < 3; ++c) {
            const double q = photo.at(x, y, photo.channels >= 3 ? c : 0);
            const double v = image.at(x, y, c);
            sse[i] += (v - q) * (v - q);
            pr[i][c] += q * v;
            rr[i][c] += v * v;
            pp[i][c] += q * q;
          }
        }
      }
    }
    for (int i = 0; i < 3; ++i) {
      for (int c = 0; c < 3; ++c) sse_gain[i] += rr[i][c] > 0 ? pp[i][c] - pr[i][c] * pr[i][c] / rr[i][c] : pp[i][c];
    }
  }
  double* psnr[3] = {&result.psnr_textured, &result.psnr_colored, &result.psnr_gt};
  for (int i = 0; i < 3; ++i) {
    const double mse = sse[i] / std::max<double>(3.0 * result.pixels, 1.0);
    *psnr[i] = 10.0 * std::log10(255.0 * 255.0 / std::max(mse, 1e-12));
  }
  double* psnr_gain[3] = {&result.psnr_textured_gain, &result.psnr_colored_gain, &result.psnr_gt_gain};
  for (int i = 0; i < 3; ++i) {
    const double mse = std::max(sse_gain[i], 0.0) / std::max<double>(3.0 * result.pixels, 1.0);
    *psnr_gain[i] = 10.0 * std::log10(255.0 * 255.0 / std::max(mse, 1e-12));
  }
  return result;
}

}  // namespace meshloc::render::texture_eval
