// ml-sfm: the SfM baseline representation (libloc/sfm_baseline.h): the
// database images' features triangulated by COLMAP with the known poses,
// into OUTPUT/model/ (+ database.db, pairs.txt, report.json and the options
// sidecar). The folder appears only when complete.
#include <spdlog/spdlog.h>

#include <memory>
#include <string>

#include "libloc/feature_io.h"
#include "libloc/sfm_baseline.h"
#include "libmesh/cli.h"
#include "libmesh/colmap_model.h"
#include "libmesh/json_io.h"
#include "libmesh/progress.h"

int main(int argc, char** argv) {
  meshloc::ToolCli cli("ml-sfm",
                       "Builds the SfM baseline: pairs of database images from their poses, matching of their "
                       "features, COLMAP geometric verification and point triangulation with the poses fixed. "
                       "Writes OUTPUT/model (COLMAP binary, with points3D), OUTPUT/database.db, OUTPUT/pairs.txt "
                       "and OUTPUT/report.json.");
  meshloc::loc::SfmBaselineOptions options;
  std::string model_path, features_path, output_dir;
  auto& app = cli.app();
  app.add_option("--model", model_path, "COLMAP model of the database images (poses are kept)")->required();
  app.add_option("--features", features_path, "features.h5 of the database images (with descriptors)")->required();
  app.add_option("--output", output_dir, "output folder (replaced when complete)")->required();
  app.add_option("--images", options.image_dir, "database photos, for point colors (optional)");
  app.add_option("--pairs_per_image", options.pairs_per_image, "pairs per image, nearest camera centres first")
      ->check(CLI::PositiveNumber);
  app.add_option(
         "--max_rotation_deg", options.max_rotation_deg, "largest angle between the viewing directions of a pair")
      ->check(CLI::Range(0.0, 180.0));
  app.add_option("--ratio", options.match.ratio_test, "Lowe's ratio test (1 = off)")->check(CLI::Range(0.0, 1.0));
  app.add_option("--colmap", options.colmap_binary, "the COLMAP executable");
  app.add_option("--threads", options.num_threads, "threads (0 = all cores)")->check(CLI::NonNegativeNumber);
  cli.MarkInputs({"model", "features"});
  if (auto exit_code = cli.Parse(argc, argv)) return *exit_code;
  return meshloc::RunTool(cli, [&] {
    const meshloc::mesh::ColmapModel model = meshloc::mesh::ReadColmapModel(model_path);
    const meshloc::loc::FeatureFile features(features_path);
    std::unique_ptr<meshloc::ProgressReporter> bar;
    const meshloc::loc::SfmBaselineReport report =
        meshloc::loc::BuildSfmBaseline(model, features, output_dir, options, [&](uint64_t done, uint64_t total) {
          if (!bar) bar = std::make_unique<meshloc::ProgressReporter>(total, "ml-sfm pairs", cli.quiet());
          bar->Set(done);
        });
    bar.reset();
    meshloc::WriteJsonFile(report.ToJson(), output_dir + "/report.json");
    meshloc::WriteOptionsSidecar(cli, output_dir + "/report.json");
    spdlog::info("{} images, {} pairs, {} raw matches -> {} points3D (mean track {:.2f}), {} bytes, {:.1f} s",
                 report.num_images,
                 report.num_pairs,
                 report.num_raw_matches,
                 report.num_points3D,
                 report.mean_track_length,
                 report.model_bytes,
                 report.seconds_total);
  });
}
