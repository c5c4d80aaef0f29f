// ml-render: depth maps and synthetic images of a mesh from every database
// pose of a COLMAP model, cached in the output folder (librender/render_cache.h).
#include <memory>
#include <string>

#include "libmesh/cli.h"
#include "libmesh/error.h"
#include "libmesh/logging.h"
#include "libmesh/progress.h"
#include "librender/render_cache.h"

namespace {

// "i/n" -> (i, n).
void ParseShard(const std::string& text, meshloc::render::RenderJobOptions* options) {
  const size_t slash = text.find('/');
  try {
    size_t used = 0;
    if (slash == std::string::npos) throw std::invalid_argument("no slash");
    options->shard_index = std::stoi(text.substr(0, slash), &used);
    if (used != slash) throw std::invalid_argument("trailing characters");
    options->shard_count = std::stoi(text.substr(slash + 1), &used);
    if (used != text.size() - slash - 1) throw std::invalid_argument("trailing characters");
  } catch (const std::exception&) {
    throw meshloc::Error({"", -1, "--shard"}, "expected i/n with integers 0 <= i < n, got '" + text + "'");
  }
}

}  // namespace

int main(int argc, char** argv) {
  meshloc::ToolCli cli("ml-render",
                       "Renders depth maps (<name>.depth.exr) and images (<name>.<style>.png) of a mesh from the "
                       "poses of a COLMAP model, skipping products that are up to date.");
  meshloc::render::RenderJobOptions options;
  std::string shard = "0/1";
  std::string build_quality = "medium";
  auto& app = cli.app();
  app.add_option("--mesh", options.mesh_path, "mesh file (.ply, .obj, .off, .drc)")->required();
  app.add_option("--model", options.model_path, "COLMAP sparse model folder (text or binary)")->required();
  app.add_option("--output", options.output_dir, "output folder (created; holds the manifest)")->required();
  app.add_option("--styles", options.styles, "comma-separated: depth, normal, colored, textured, ao, tricolor, mask");
  app.add_option("--max_side", options.render.max_side, "max side length in px (0 = camera size)");
  app.add_option("--images", options.image_list, "file listing the image names to render (default: all)");
  app.add_option("--shard", shard, "render slice i of n (i/n) of the images sorted by name");
  app.add_option("--threads", options.render.num_threads, "threads (0 = all cores)")->check(CLI::NonNegativeNumber);
  app.add_option("--spp", options.render.spp, "samples per pixel of the color styles (1, 4, 9, 16, ...)");
  app.add_option("--packet_size", options.render.packet_size, "rays per Embree call: 1 or 16");
  app.add_option("--build_quality", build_quality, "BVH build quality: low, medium or high");
  app.add_flag("--compact", options.scene.compact, "compact BVH (about half the memory, slightly slower)");
  app.add_flag("--robust", options.scene.robust, "watertight traversal (no rays slipping through edges)");
  cli.MarkInputs({"mesh", "model", "images"});
  if (auto exit_code = cli.Parse(argc, argv)) return *exit_code;
  return meshloc::RunTool(cli, [&] {
    ParseShard(shard, &options);
    options.scene.build_quality = meshloc::render::BuildQualityFromString(build_quality);
    options.scene.num_threads = options.render.num_threads;
    std::unique_ptr<meshloc::ProgressReporter> bar;
    const auto report = meshloc::render::RunRenderJob(options, [&](uint64_t done, uint64_t total) {
      if (!bar) bar = std::make_unique<meshloc::ProgressReporter>(total, "ml-render images", cli.quiet());
      bar->Set(done);
    });
    bar.reset();
    // The sidecar sits beside the shard's report: the options and input hashes
    // the folder's products were made with.
    const std::string suffix = options.shard_count > 1 ? "-" + std::to_string(options.shard_index) + "-of-" +
                                                             std::to_string(options.shard_count)
                                                       : std::string();
    meshloc::WriteOptionsSidecar(cli, options.output_dir + "/report" + suffix + ".json");
    spdlog::info("{} images in shard, {} rendered ({} products, {} up to date), BVH {:.2f} s, {:.3g} rays/s",
                 report.images_in_shard,
                 report.images_rendered,
                 report.products_rendered,
                 report.products_skipped,
                 report.bvh_build_seconds,
                 report.render_seconds > 0 ? static_cast<double>(report.rays) / report.render_seconds : 0.0);
  });
}
