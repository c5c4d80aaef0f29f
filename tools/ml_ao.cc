// ml-ao: bakes per-vertex ambient occlusion into a mesh (PLY scalar `ao`).
#include <algorithm>
#include <cmath>
#include <string>

#include "libmesh/cli.h"
#include "libmesh/json_io.h"
#include "libmesh/logging.h"
#include "libmesh/mesh_io.h"
#include "libmesh/progress.h"
#include "librender/ao_baker.h"
#include "librender/scene.h"

int main(int argc, char** argv) {
  meshloc::ToolCli cli("ml-ao",
                       "Per-vertex ambient occlusion: the unoccluded fraction of the cosine-weighted hemisphere "
                       "around each vertex normal, written as the vertex scalar 'ao'.");
  std::string input, output;
  bool bake_colors = false;
  std::string build_quality = "medium";
  meshloc::render::SceneOptions scene_options;
  meshloc::render::AoOptions options;
  auto& app = cli.app();
  app.add_option("--input", input, "mesh file")->required();
  app.add_option("--output", output, "output mesh (.ply keeps the 'ao' scalar)")->required();
  app.add_option("--rays", options.num_rays, "rays per vertex")->check(CLI::Range(1, 1 << 20));
  app.add_option(
         "--max_distance", options.max_distance, "occluders farther than this (world units) are ignored; 0 = unbounded")
      ->check(CLI::NonNegativeNumber);
  app.add_option(
         "--offset", options.offset, "ray origin offset along the normal, world units; 0 = 1e-5 x bbox diagonal")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--smooth",
                 options.smoothing_iterations,
                 "iterations of 1-ring averaging of the per-vertex estimate (0 = off; see docs/RENDER.md)")
      ->check(CLI::Range(0, 100));
  app.add_option("--seed", options.random_seed, "random seed (the result does not depend on --threads)");
  app.add_option("--threads", options.num_threads, "threads (0 = all cores)")->check(CLI::NonNegativeNumber);
  app.add_option("--build_quality", build_quality, "BVH build quality: low, medium or high");
  app.add_flag("--compact", scene_options.compact, "compact BVH (about half the memory, slightly slower)");
  app.add_flag("--bake_colors", bake_colors, "also write the AO as gray vertex colors (replacing any colors)");
  cli.MarkInputs({"input"});
  if (auto exit_code = cli.Parse(argc, argv)) return *exit_code;
  return meshloc::RunTool(cli, [&] {
    meshloc::mesh::Mesh mesh = meshloc::mesh::ReadMesh(input);
    meshloc::render::PadPositionsForSharing(&mesh);
    scene_options.build_quality = meshloc::render::BuildQualityFromString(build_quality);
    scene_options.num_threads = options.num_threads;
    meshloc::render::AoReport report;
    std::vector<float> ao;
    meshloc::Json scene_report;
    {
      meshloc::render::Scene scene(mesh, scene_options, input);
      scene_report = scene.ReportJson();
      meshloc::ProgressReporter bar(mesh.NumVertices(), "ml-ao vertices", cli.quiet());
      ao = meshloc::render::BakeAmbientOcclusion(scene, options, &report, bar.Callback());
    }
    mesh.AddVertexScalar("ao") = ao;
    if (bake_colors) {
      mesh.colors.resize(mesh.NumVertices());
      for (size_t i = 0; i < ao.size(); ++i) {
        const auto g = static_cast<uint8_t>(std::lround(std::clamp(ao[i], 0.0f, 1.0f) * 255.0f));
        mesh.colors[i] = {g, g, g};
      }
    }
    meshloc::mesh::WriteMesh(mesh, output);
    meshloc::Json sidecar = cli.EffectiveOptions();
    sidecar["report"] = report.ToJson();
    sidecar["scene"] = scene_report;
    meshloc::WriteJsonFile(sidecar, output + ".options.json");
    spdlog::info("{} vertices, {} rays in {:.2f} s ({:.3g} rays/s)",
                 report.num_vertices,
                 report.num_rays,
                 report.seconds,
                 report.seconds > 0 ? static_cast<double>(report.num_rays) / report.seconds : 0.0);
  });
}
