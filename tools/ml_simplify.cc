// ml-simplify: a compact mesh by edge collapse (Lindstrom-Turk or quadric
// costs; or a uniform one by isotropic remeshing), with a report of the
// distance to the input.
#include <string>

#include "libmesh/cli.h"
#include "libmesh/error.h"
#include "libmesh/json_io.h"
#include "libmesh/logging.h"
#include "libmesh/mesh_distance.h"
#include "libmesh/mesh_io.h"
#include "libmesh/progress.h"
#include "libmesh/remesh.h"
#include "libmesh/simplify.h"

int main(int argc, char** argv) {
  meshloc::ToolCli cli("ml-simplify",
                       "Simplifies a mesh by edge collapse (Lindstrom-Turk memoryless cost, or quadric error) to an "
                       "exact face count (keeping vertex "
                       "colors and scalars), or remeshes it isotropically; reports the distance to the input.");
  std::string input, output, report_path, remesh, cost = "lindstrom_turk";
  meshloc::mesh::SimplifyOptions options;
  meshloc::mesh::RemeshOptions remesh_options;
  meshloc::mesh::MeshDistanceOptions distance_options;
  auto& app = cli.app();
  app.add_option("--input", input, "mesh file")->required();
  app.add_option("--output", output, "output mesh")->required();
  app.add_option("--target_faces", options.target_faces, "faces to keep")->check(CLI::PositiveNumber);
  app.add_option("--ratio", options.ratio, "fraction of the faces to keep, (0, 1]")->check(CLI::Range(0.0, 1.0));
  app.add_option("--max_error",
                 options.max_error,
                 "also stop collapses whose error (RMS distance to the merged input planes, world units) exceeds "
                 "this; 0 = none")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--cost",
                 cost,
                 "collapse cost: lindstrom_turk (memoryless volume/boundary, lowest error) or garland_heckbert "
                 "(quadrics, faster)")
      ->check(CLI::IsMember({"lindstrom_turk", "garland_heckbert"}));
  app.add_option(
         "--fit_passes", options.fit_passes, "sweeps of a final fit of the vertices to the input vertices (0 = none)")
      ->check(CLI::Range(0, 100));
  app.add_flag("--preserve_boundary", options.preserve_boundary, "keep boundaries in place (strong boundary quadrics)");
  app.add_option("--max_normal_change_deg", options.max_normal_change_deg, "largest turn of a face normal, degrees")
      ->check(CLI::Range(1.0, 180.0));
  app.add_option("--remesh", remesh, "remesh instead of simplifying")->check(CLI::IsMember({"isotropic"}));
  app.add_option("--edge_length", remesh_options.edge_length, "target edge length of --remesh, world units")
      ->check(CLI::PositiveNumber);
  app.add_option("--iterations", remesh_options.iterations, "rounds of --remesh")->check(CLI::Range(1, 100));
  app.add_option("--threads", options.num_threads, "threads (0 = all cores; the result does not depend on it)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--distance_samples",
                 distance_options.num_samples,
                 "surface samples on each mesh for the reported distance; 0 = do not measure")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--report", report_path, "also write the report (counts, time, distance) to this JSON file");
  if (auto exit_code = cli.Parse(argc, argv)) return *exit_code;
  return meshloc::RunTool(cli, [&] {
    // Flag combinations first, so a bad command line reads nothing.
    options.cost = meshloc::mesh::ParseSimplifyCost(cost);
    if (remesh.empty()) {
      meshloc::ThrowUnless(options.target_faces > 0 || options.ratio > 0,
                           {},
                           "give --target_faces or --ratio (or --remesh isotropic --edge_length L)");
      meshloc::ThrowUnless(
          options.target_faces == 0 || options.ratio == 0, {}, "give --target_faces or --ratio, not both");
      options.Check();
    } else {
      meshloc::ThrowUnless(remesh_options.edge_length > 0, {}, "--remesh isotropic needs --edge_length");
      meshloc::ThrowUnless(options.target_faces == 0 && options.ratio == 0,
                           {},
                           "--remesh takes --edge_length, not --target_faces / --ratio");
    }
    const meshloc::mesh::Mesh mesh = meshloc::mesh::ReadMesh(input);
    meshloc::Json report;
    meshloc::mesh::Mesh out;
    if (remesh.empty()) {
      meshloc::mesh::SimplifyReport simplify_report;
      {
        meshloc::ProgressReporter bar(mesh.NumFaces(), "ml-simplify faces removed", cli.quiet());
        out = meshloc::mesh::SimplifyMesh(mesh, options, &simplify_report, input, bar.Callback());
      }
      report = simplify_report.ToJson();
      spdlog::info("{} -> {} faces in {:.2f} s",
                   simplify_report.input_faces,
                   simplify_report.output_faces,
                   simplify_report.seconds);
    } else {
      meshloc::mesh::RemeshReport remesh_report;
      out = meshloc::mesh::IsotropicRemesh(mesh, remesh_options, &remesh_report, input);
      report = remesh_report.ToJson();
      spdlog::info("remeshed {} -> {} faces (mean edge {:.4g}) in {:.2f} s",
                   remesh_report.input_faces,
                   remesh_report.output_faces,
                   remesh_report.mean_edge_length,
                   remesh_report.seconds);
    }
    if (distance_options.num_samples > 0) {
      distance_options.num_threads = options.num_threads;
      const meshloc::mesh::MeshDistance distance = meshloc::mesh::MeasureMeshDistance(mesh, out, distance_options);
      report["distance"] = distance.ToJson();
      spdlog::info("distance to the input: RMS {:.3g} ({:.3g} of the bbox diagonal), max {:.3g} ({:.3g})",
                   distance.rms,
                   distance.rms_relative,
                   distance.max,
                   distance.max_relative);
      // A good simplification stays within a few thousandths of the diagonal
      // (dragon at 1 %: 0.004); a tenth means vertices left the surface.
      if (distance.max_relative > 0.1) {
        spdlog::warn("{}: the output is far from the input somewhere (max distance {:.1f} % of the bbox diagonal)",
                     output,
                     100.0 * distance.max_relative);
      }
    }
    meshloc::mesh::WriteMesh(out, output);
    meshloc::Json sidecar = cli.EffectiveOptions();
    sidecar["report"] = report;
    meshloc::WriteJsonFile(sidecar, output + ".options.json");
    if (!report_path.empty()) meshloc::WriteJsonFile(report, report_path);
  });
}
