// ml-convert: converts meshes (.ply, .obj, .off, .drc) or point clouds
// (.ply, .xyz, .pwn, .drc) between formats, chosen by the file extensions.
#include <string>

#include "libmesh/cli.h"
#include "libmesh/logging.h"
#include "libmesh/mesh_io.h"

namespace mesh = meshloc::mesh;

int main(int argc, char** argv) {
  meshloc::ToolCli cli("ml-convert",
                       "Converts a mesh (.ply, .obj, .off, .drc) or a point cloud (.ply, .xyz, .pwn, .drc) to another "
                       "format, chosen by the output's extension. Writes <output>.options.json beside the output.");
  std::string input, output, ply_format = "binary_little_endian";
  bool points = false;
  mesh::MeshWriteOptions options;
  auto& app = cli.app();
  app.add_option("--input", input, "input mesh or point cloud")->required();
  app.add_option("--output", output, "output file; its extension picks the format")->required();
  app.add_option("--ply_format", ply_format, "PLY encoding of a .ply output")
      ->check(CLI::IsMember({"ascii", "binary_little_endian", "binary_big_endian"}));
  app.add_flag(
      "--points", points, "convert as a point cloud (vertices only); implied when the input or output is .xyz or .pwn");
  app.add_option("--draco_position_bits",
                 options.draco.position_quantization_bits,
                 "Draco position quantization bits (0 = lossless)")
      ->check(CLI::Range(0, 30));
  app.add_option("--draco_normal_bits", options.draco.normal_quantization_bits, "Draco normal quantization bits")
      ->check(CLI::Range(0, 30));
  app.add_option("--draco_texcoord_bits",
                 options.draco.texcoord_quantization_bits,
                 "Draco texture coordinate quantization bits")
      ->check(CLI::Range(0, 30));
  app.add_option("--draco_scalar_bits", options.draco.scalar_quantization_bits, "Draco vertex scalar quantization bits")
      ->check(CLI::Range(0, 30));
  app.add_option("--draco_compression_level",
                 options.draco.compression_level,
                 "Draco compression level, 0 (fastest) .. 10 (smallest)")
      ->check(CLI::Range(0, 10));
  cli.MarkInputs({"input"});
  if (auto exit_code = cli.Parse(argc, argv)) return *exit_code;
  return meshloc::RunTool(cli, [&] {
    options.ply.format = mesh::PlyFormatFromString(ply_format);
    options.ply.comments.push_back("written by ml-convert (meshloc " + meshloc::MeshlocVersion() + ")");
    if (points || mesh::IsPointCloudOnlyExtension(input) || mesh::IsPointCloudOnlyExtension(output)) {
      const mesh::PointCloud cloud = mesh::ReadPointCloud(input);
      mesh::WritePointCloud(cloud, output, options);
      spdlog::info("{} -> {}: {} points", input, output, cloud.NumPoints());
    } else {
      const mesh::Mesh m = mesh::ReadMesh(input);
      mesh::WriteMesh(m, output, options);
      spdlog::info("{} -> {}: {}", input, output, m.ToString());
    }
    meshloc::WriteOptionsSidecar(cli, output);
  });
}
