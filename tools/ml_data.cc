// ml-data: dataset manifests and adapters (libmesh/dataset_verify.h,
// libmesh/dataset_import.h).
//
//   ml-data verify --manifest data_manifests/aachen_v1.1.json --root data/aachen [--fix-hints] [--quick]
//   ml-data import aachen   --source datasets/aachen_v1.1 --out data/aachen
//   ml-data import 12scenes --source 12scenes_source --scene apt1/kitchen --out data/12scenes/apt1_kitchen
//   ml-data import colmap   --source workspace --out data/mine
//
// verify prints an itemized list of what is missing or wrong and exits 1
// when anything is (0 when the dataset matches its manifest); import writes
// the canonical layout atomically and prints what it imported.
#include <cstdio>
#include <string>

#include "libmesh/cli.h"
#include "libmesh/colmap_model.h"
#include "libmesh/dataset_import.h"
#include "libmesh/dataset_manifest.h"
#include "libmesh/dataset_verify.h"
#include "libmesh/json_io.h"

int main(int argc, char** argv) {
  namespace mesh = meshloc::mesh;
  meshloc::ToolCli cli("ml-data",
                       "Dataset manifests and adapters: 'verify' checks a dataset folder against its manifest "
                       "(data_manifests/<name>.json) and lists what is missing or wrong; 'import' turns Aachen "
                       "Day-Night v1.1 (hloc layout), a 12 Scenes scene or a COLMAP workspace into the canonical "
                       "layout (images symlinked, written atomically).");
  CLI::App& app = cli.app();
  app.require_subcommand(1, 1);

  CLI::App* verify = app.add_subcommand("verify", "check a dataset folder against a manifest; exit 1 on any problem");
  std::string manifest_path, root, json_path;
  bool fix_hints = false;
  mesh::DatasetVerifyOptions verify_options;
  verify->add_option("--manifest", manifest_path, "manifest JSON, e.g. data_manifests/aachen_v1.1.json")
      ->required()
      ->check(CLI::ExistingFile);
  verify->add_option("--root", root, "the dataset folder (canonical layout)")->required();
  verify->add_option("--scene", verify_options.scene, "scene of a multi-scene manifest (default: dataset.json's)");
  verify->add_flag("--fix-hints", fix_hints, "say how to get or fix each missing or broken part");
  verify->add_flag("--quick", verify_options.quick, "read the headers of a sample of images only, skip the .vis walk");
  verify->add_option("--quick_sample", verify_options.quick_sample_images, "images per folder read with --quick")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  verify->add_option("--max_problems_per_item", verify_options.max_problems_per_item, "problems listed per item")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  verify->add_option("--json", json_path, "also write the report as JSON to this file");

  CLI::App* import = app.add_subcommand("import", "write the canonical layout from a published dataset layout");
  std::string dataset, model_format = "binary";
  mesh::DatasetImportOptions import_options;
  import->add_option("dataset", dataset, "aachen | 12scenes | colmap")
      ->required()
      ->check(CLI::IsMember({"aachen", "12scenes", "colmap"}));
  import->add_option("--source", import_options.source, "the dataset as downloaded (see docs/DATASETS.md)")->required();
  import->add_option("--out", import_options.out, "the canonical layout to write (must be empty or absent)")
      ->required();
  import->add_option("--scene", import_options.scene, "12scenes: apt1/kitchen ... office2/5b");
  import->add_option("--pairs", import_options.pairs, "pairs file(s) to validate and copy into pairs/");
  import->add_option("--fused", import_options.fused, "aachen/colmap: MVS point cloud to link as dense/fused.ply");
  import->add_option("--mesh", import_options.mesh, "12scenes: the scene's mesh (default: the .ply in the scene)");
  import->add_option("--queries", import_options.queries, "colmap: hloc query list of images under images/");
  import->add_option("--model_format", model_format, "format of the written sparse/ model")
      ->check(CLI::IsMember({"binary", "text"}))
      ->capture_default_str();
  import->add_flag("--force", import_options.force, "replace a non-empty --out");

  if (auto exit_code = cli.Parse(argc, argv)) return *exit_code;
  int status = 0;
  const int rc = meshloc::RunTool(cli, [&] {
    if (*verify) {
      const mesh::DatasetManifest manifest = mesh::ReadDatasetManifest(manifest_path);
      const mesh::DatasetVerifyReport report = mesh::VerifyDataset(manifest, root, verify_options);
      if (!json_path.empty()) meshloc::WriteJsonFile(report.ToJson(), json_path);
      std::fputs(report.ToString(fix_hints).c_str(), stdout);
      if (!report.ok()) status = 1;
      return;
    }
    import_options.model_format = mesh::ColmapModelFormatFromString(model_format);
    mesh::DatasetImportReport report;
    if (dataset == "aachen") {
      report = mesh::ImportAachen(import_options);
    } else if (dataset == "12scenes") {
      report = mesh::Import12Scenes(import_options);
    } else {
      report = mesh::ImportColmapWorkspace(import_options);
    }
    std::printf("%s\n", report.ToString().c_str());
  });
  return rc != 0 ? rc : status;
}
