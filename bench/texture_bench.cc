// texture_bench: ml-texture's held-out evaluation on a dataset in the
// canonical layout (tests/librender/texture_eval.h): textures a mesh from the
// database photos less every stride-th, renders it from the held-out poses
// and prints PSNR against the photos beside the mesh's vertex colors and the
// ground-truth textured scene, with the bake's time, atlas fill and
// untextured fractions, as one JSON object.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <ctime>
#include <iostream>
#include <string>

#include "libmesh/json_io.h"
#include "libmesh/mesh_io.h"
#include "tests/librender/texture_eval.h"

int main(int argc, char** argv) {
  CLI::App app("texture_bench: held-out PSNR of ml-texture's bake against vertex colors and the ground truth");
  std::string dataset, mesh_path;
  int stride = 10;
  meshloc::render::TextureOptions options;
  app.add_option("--dataset", dataset, "dataset folder (sparse/, images/, gt/scene.ply)")->required();
  app.add_option("--mesh", mesh_path, "mesh with vertex colors to texture")->required();
  app.add_option("--stride", stride, "every stride-th database photo is held out")->check(CLI::Range(2, 1000));
  app.add_option("--max_view_angle_deg", options.view_selection.max_view_angle_deg, "degrees");
  app.add_option("--max_split_levels", options.view_selection.max_split_levels, "0 = no splitting");
  app.add_option("--min_split_px", options.view_selection.min_split_px, "pixels");
  bool no_clip = false;
  app.add_flag("--no_border_clipping", no_clip, "split faces across photo borders at midpoints only");
  app.add_option("--min_clip_px", options.view_selection.min_clip_px, "pixels");
  app.add_option("--smoothness", options.view_selection.smoothness_weight, "Potts weight");
  app.add_option("--consistency_weight", options.view_selection.consistency_weight, "0 = off");
  app.add_option("--leveling_smoothness", options.leveling.smoothness, "within-chart weight");
  app.add_option("--leveling_regularization", options.leveling.regularization, "weight of the offsets' squares");
  app.add_option("--parallax_weight", options.view_selection.parallax_weight, "0 = off");
  app.add_option("--consistency_sigma", options.view_selection.consistency_sigma, "gray levels");
  app.add_option("--consistency_cap", options.view_selection.consistency_cap, "cap of the squared ratio");
  app.add_flag("--normalize_gain", options.view_selection.normalize_gain, "scale each photo onto the vertex colors");
  app.add_option("--threads", options.num_threads, "0 = all cores");
  std::string dump_dir;
  app.add_option("--dump_dir", dump_dir, "write renderings, error images and region maps of the held-out photos here");
  app.add_flag("--outlier_rejection", options.view_selection.outlier_rejection, "photo-consistency check");
  bool no_leveling = false;
  app.add_flag("--no_seam_leveling", no_leveling, "skip seam leveling");
  CLI11_PARSE(app, argc, argv);
  options.seam_leveling = !no_leveling;
  if (no_clip) options.view_selection.clip_at_photo_borders = false;
  try {
    const meshloc::mesh::Mesh mesh = meshloc::mesh::ReadMesh(mesh_path);
    const std::clock_t cpu_start = std::clock();
    const auto r = meshloc::render::texture_eval::EvaluateHeldOut(dataset, mesh, stride, options, dump_dir);
    const double cpu = double(std::clock() - cpu_start) / CLOCKS_PER_SEC;
    namespace te = meshloc::render::texture_eval;
    meshloc::Json regions = meshloc::Json::object();
    for (int i = 0; i < static_cast<int>(te::Region::kCount); ++i) {
      const auto& g = r.regions[i];
      regions[te::RegionName(static_cast<te::Region>(i))] = {
          {"pixel_fraction", double(g.pixels) / std::max<double>(double(r.pixels), 1.0)},
          {"psnr_gain",
           {te::Psnr(g.sse_gain[0], g.pixels), te::Psnr(g.sse_gain[1], g.pixels), te::Psnr(g.sse_gain[2], g.pixels)}},
          {"share_of_sse", {g.sse_gain[0], g.sse_gain[1], g.sse_gain[2]}}};
    }
    meshloc::Json out{{"dataset", dataset},
                      {"mesh", mesh_path},
                      {"options", options.ToJson()},
                      {"held_out", r.held_out},
                      {"textured_from", r.textured_from},
                      {"pixels", r.pixels},
                      {"psnr_textured", r.psnr_textured},
                      {"psnr_colored", r.psnr_colored},
                      {"psnr_gt", r.psnr_gt},
                      {"psnr_textured_gain", r.psnr_textured_gain},
                      {"psnr_colored_gain", r.psnr_colored_gain},
                      {"psnr_gt_gain", r.psnr_gt_gain},
                      {"bake_wall_seconds", r.bake_wall_seconds},
                      {"eval_cpu_seconds", cpu},
                      {"regions", regions},
                      {"mean_gain", {r.mean_gain[0], r.mean_gain[1], r.mean_gain[2]}},
                      {"report", r.report.ToJson()}};
    std::cout << out.dump(2) << "\n";
  } catch (const std::exception& e) {
    std::cerr << "texture_bench: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
