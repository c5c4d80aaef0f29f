// ml-poisson: screened Poisson surface reconstruction of an oriented point
// cloud (COLMAP's fused.ply, .xyz/.pwn with normals) into a watertight mesh
// with per-vertex density and colours, optionally trimmed by density.
#include <filesystem>
#include <string>

#include "libmesh/cli.h"
#include "libmesh/json_io.h"
#include "libmesh/logging.h"
#include "libmesh/mesh_io.h"
#include "libmesh/normal_estimation.h"
#include "libmesh/ply_io.h"
#include "libmesh/poisson.h"

namespace mesh = meshloc::mesh;

int main(int argc, char** argv) {
  meshloc::ToolCli cli("ml-poisson",
                       "Screened Poisson surface reconstruction (Kazhdan & Hoppe 2013) of an oriented point cloud. "
                       "Writes the mesh (vertex scalar 'density', colours when the points have them), a JSON report "
                       "(--report, default <output stem>.json) and <output>.options.json.");
  std::string input, output, report_path, engine = "native", normal_method = "jet";
  mesh::PoissonOptions options;
  int estimate_normals = 0;
  auto& app = cli.app();
  app.add_option("--input", input, "oriented points (.ply, .xyz, .pwn, .drc) with normals")->required();
  app.add_option("--output", output, "output mesh; its extension picks the format")->required();
  app.add_option("--report", report_path, "JSON report path (default: the output with extension .json)");
  app.add_option("--engine", engine, "native, or colmap (runs `colmap poisson_mesher`, PoissonRecon 8)")
      ->check(CLI::IsMember({"native", "colmap"}));
  app.add_option("--depth", options.depth, "maximum octree depth")->check(CLI::Range(1, 16));
  app.add_option("--full_depth", options.full_depth, "depths up to this one are complete grids")
      ->check(CLI::Range(0, 16));
  app.add_option("--trim", options.trim, "keep the surface where density >= trim (0 = no trimming)")
      ->check(CLI::Range(0.0, 16.999));
  app.add_option("--island_area_fraction",
                 options.island_area_fraction,
                 "after trimming, remove pieces below this fraction of the area");
  app.add_option("--point_weight", options.point_weight, "screening weight (0 = unscreened Poisson)")
      ->check(CLI::NonNegativeNumber);
  app.add_option(
         "--samples_per_node",
         options.samples_per_node,
         "density for refining: a sample goes to the depth where a cell of the surface around it holds this many")
      ->check(CLI::Range(1.0, 1e9));
  app.add_option("--scale", options.scale, "bounding cube side / bounding box side")->check(CLI::Range(1.0, 100.0));
  app.add_option("--color", options.color, "colour pull factor (0 = no colours)")->check(CLI::NonNegativeNumber);
  app.add_option("--solver_iterations",
                 options.max_solver_iterations,
                 "conjugate-gradient iterations per depth (0 = the degree's default: 40 for degree 1, 8 for degree 2)")
      ->check(CLI::Range(0, 100000));
  app.add_option("--degree", options.degree, "B-spline degree of the native engine: 1 (trilinear) or 2 (quadratic)")
      ->check(CLI::Range(1, 2));
  app.add_option("--threads", options.num_threads, "threads (0 = all cores)")->check(CLI::NonNegativeNumber);
  app.add_option("--colmap", options.colmap_path, "colmap executable for --engine colmap");
  app.add_option("--estimate_normals",
                 estimate_normals,
                 "estimate (replace) the normals over this many neighbours first (CGAL, >= 3; 0 = use the file's)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--normal_method", normal_method, "normal estimation: jet (jet fitting) or pca")
      ->check(CLI::IsMember({"jet", "pca"}));
  if (auto exit_code = cli.Parse(argc, argv)) return *exit_code;
  return meshloc::RunTool(cli, [&] {
    options.engine = mesh::PoissonEngineFromString(engine);
    if (report_path.empty()) report_path = std::filesystem::path(output).replace_extension(".json").string();
    mesh::PoissonReport report;
    meshloc::Json normals_json;
    mesh::PointCloud cloud;
    if (options.engine == mesh::PoissonEngine::kNative || estimate_normals > 0) cloud = mesh::ReadPointCloud(input);
    if (estimate_normals > 0) {
      mesh::NormalEstimationOptions normal_options;
      normal_options.num_neighbors = estimate_normals;
      normal_options.method = mesh::NormalEstimationMethodFromString(normal_method);
      normal_options.num_threads = options.num_threads;
      mesh::NormalEstimationReport normal_report;
      cloud = mesh::EstimateNormals(cloud, normal_options, &normal_report, input);
      spdlog::info("{}: normals estimated ({}, k = {}); {} of {} points dropped (orientation failed)",
                   input,
                   normal_method,
                   estimate_normals,
                   normal_report.dropped_unoriented,
                   normal_report.input_points);
      normals_json = normal_report.ToJson();
    }
    if (options.engine == mesh::PoissonEngine::kColmap) {
      if (estimate_normals > 0) {
        // colmap reads a file: the oriented points go through a temporary
        // PLY beside the output, removed afterwards.
        const std::filesystem::path out(output);
        const std::filesystem::path oriented = out.parent_path() / ("." + out.stem().string() + ".oriented.ply");
        mesh::WritePlyPointCloud(cloud, oriented.string());
        struct Remove {
          std::filesystem::path path;
          ~Remove() {
            std::error_code ec;
            std::filesystem::remove(path, ec);
          }
        } remove{oriented};
        mesh::RunColmapPoisson(oriented.string(), output, options, &report);
      } else {
        mesh::RunColmapPoisson(input, output, options, &report);
      }
    } else {
      const mesh::Mesh m = mesh::ReconstructPoisson(cloud, options, &report, input);
      mesh::MeshWriteOptions write_options;
      write_options.ply.comments.push_back("written by ml-poisson (meshloc " + meshloc::MeshlocVersion() + ")");
      mesh::WriteMesh(m, output, write_options);
    }
    meshloc::Json json = report.ToJson();
    json["input"] = input;
    json["output"] = output;
    if (!normals_json.is_null()) json["normal_estimation"] = normals_json;
    meshloc::WriteJsonFile(json, report_path);
    meshloc::WriteOptionsSidecar(cli, output);
    spdlog::info("{} -> {}: {} vertices, {} faces ({} engine, {:.2f} s)",
                 input,
                 output,
                 report.vertices,
                 report.faces,
                 engine,
                 report.seconds.empty() ? 0.0 : report.seconds.back().second);
  });
}
