// The render stage (ml-render) and its on-disk cache.
//
// For each database image of a COLMAP model (or those named in a list), in a
// deterministic shard, renders `<output>/<name>.depth.exr` (DESIGN.md's depth
// maps) and `<output>/<name>.<style>.png` for every other style, all styles of
// one image from one pass of rays (render.h).
//
// Cache. Every product has a key, the content hash (HashJson) of
//   {mesh file hash, texture file hashes (textured only), camera (model,
//    size, params), cam_from_world, style, the options that change its
//    pixels (RenderStyleOptionsJson)},
// and the manifest in the output folder maps each product's relative path to
// {key, file_hash}: the key it was rendered for and the XXH3 hash of the file
// written. A product is up to date when some manifest in the folder holds an
// entry for it with the wanted key and the file on disk still hashes to the
// recorded file_hash; everything else is rendered again. Products are written
// atomically and entered in the manifest only after they are complete, so an
// interrupted run leaves nothing that passes as complete (at worst a complete
// product without an entry, which the next run renders again).
//
// Shards. Images sorted by name; shard i of n takes positions i, i+n, ...
// Each shard writes its own manifest (`manifest.json` for 1 shard,
// `manifest-<i>-of-<n>.json` otherwise) and report, so shards can run at the
// same time into one folder; lookups read every manifest*.json there (an
// entry is trusted only if the file hash matches, so stale manifests cannot
// validate a changed file). Every `manifest_flush_images` images the entries
// so far are written atomically to `manifest*.partial.json` (a checkpoint
// that lookups read); the manifest itself is written last, after the
// report, and the checkpoint then removed, so the manifest exists only for a
// finished run (it is the pipeline's "done" file).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "libmesh/json_io.h"
#include "libmesh/progress.h"
#include "librender/render.h"
#include "librender/scene.h"

namespace meshloc::render {

struct RenderJobOptions {
  std::string mesh_path;         // any format ReadMesh reads
  std::string model_path;        // COLMAP sparse folder (text or binary)
  std::string output_dir;        // created if missing
  std::string styles = "depth";  // comma-separated RenderStyle names
  // Optional list of image names to render (first token of each line; blank
  // and '#' lines skipped); empty = every image of the model.
  std::string image_list;
  int shard_index = 0;  // in [0, shard_count)
  int shard_count = 1;
  int manifest_flush_images = 64;
  RenderOptions render;
  SceneOptions scene;

  // Throws meshloc::Error naming the bad field.
  void Check() const;
};

struct RenderJobReport {
  uint64_t images_in_shard = 0;
  uint64_t images_rendered = 0;  // images with at least one stale product
  uint64_t products_rendered = 0;
  uint64_t products_skipped = 0;  // up to date
  uint64_t rays = 0;
  uint64_t hits = 0;
  double mesh_load_seconds = 0.0;
  double bvh_build_seconds = 0.0;
  double render_seconds = 0.0;  // wall time inside Renderer::Render
  double write_seconds = 0.0;
  double seconds = 0.0;
  std::map<std::string, double> shade_cpu_seconds_per_image;  // per style
  Json scene;                                                 // Scene::ReportJson, when a scene was built

  Json ToJson() const;
};

// The options of `options` that change the pixels of `style` (so changing
// e.g. the tricolor lights does not invalidate depth maps).
Json RenderStyleOptionsJson(RenderStyle style, const RenderOptions& options);

// The relative product path of an image for a style: "<name>.depth.exr" or
// "<name>.<style>.png".
std::string ProductPath(const std::string& image_name, RenderStyle style);

// Runs the job; `progress` (optional) gets (images done, images in shard).
// Throws meshloc::Error naming the file and element for an unreadable mesh
// or model, an image list naming an image the model lacks, an image whose
// camera id is not in the model, a style the mesh cannot render, or a write
// that fails.
// "" for one shard, "-<i>-of-<n>" otherwise: the suffix of the shard's
// manifest, report and options sidecar names.
std::string ShardSuffix(const RenderJobOptions& options);

RenderJobReport RunRenderJob(const RenderJobOptions& options, const ProgressCallback& progress = nullptr);

}  // namespace meshloc::render
