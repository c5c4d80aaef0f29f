// ml-synth: the synthetic town-square dataset (photos, queries, point cloud,
// ground-truth pairs and mesh) in the canonical layout (libsynth/synth_dataset.h).
#include <memory>
#include <optional>
#include <string>

#include "libmesh/cli.h"
#include "libmesh/logging.h"
#include "libmesh/progress.h"
#include "libsynth/synth_dataset.h"

int main(int argc, char** argv) {
  meshloc::ToolCli cli("ml-synth",
                       "Generates a synthetic town-square dataset with ground truth: database and query photos "
                       "(day and night), a COLMAP model, an MVS-like point cloud, retrieval pairs and the mesh.");
  std::string preset = "default";
  std::string out;
  uint64_t seed = 1;
  int threads = 0;
  std::optional<int> num_db, num_queries, jpeg_quality, cloud_stride;
  std::optional<double> night_fraction;
  auto& app = cli.app();
  app.add_option("--preset", preset, "tiny (tests, seconds) or default (make demo)")
      ->check(CLI::IsMember({"tiny", "default"}));
  app.add_option("--seed", seed, "random seed: the same seed and options give byte-identical files");
  app.add_option("--out", out, "output folder (replaced only if empty or a previous dataset)")->required();
  app.add_option("--num_db", num_db, "database photos (preset: 200 default, 12 tiny)");
  app.add_option("--num_queries", num_queries, "query photos, day and night (preset: 60 default, 6 tiny)");
  app.add_option("--night_fraction", night_fraction, "fraction of the queries taken at night (preset: 0.4)");
  app.add_option("--jpeg_quality", jpeg_quality, "JPEG quality of the photos, 1..100 (default 92)");
  app.add_option("--cloud_stride", cloud_stride, "point-cloud candidate grid on the database photos, pixels");
  app.add_option("--threads", threads, "threads (0 = all cores); the output does not depend on it")
      ->check(CLI::NonNegativeNumber);
  if (auto exit_code = cli.Parse(argc, argv)) return *exit_code;
  return meshloc::RunTool(cli, [&] {
    meshloc::synth::SynthDatasetOptions options = meshloc::synth::SynthDatasetOptions::Preset(preset);
    options.random_seed = seed;
    options.num_threads = threads;
    if (num_db) options.cameras.num_db = *num_db;
    if (num_queries) options.cameras.num_queries = *num_queries;
    if (night_fraction) options.cameras.night_fraction = *night_fraction;
    if (jpeg_quality) options.jpeg_quality = *jpeg_quality;
    if (cloud_stride) options.cloud.pixel_stride = *cloud_stride;

    std::unique_ptr<meshloc::ProgressReporter> bar;
    std::string current_phase;
    const auto report =
        meshloc::synth::WriteSynthDataset(options, out, [&](const std::string& phase, uint64_t done, uint64_t total) {
          if (phase != current_phase) {
            bar = std::make_unique<meshloc::ProgressReporter>(total, "ml-synth " + phase, cli.quiet());
            current_phase = phase;
          }
          bar->Set(done);
        });
    bar.reset();
    meshloc::WriteOptionsSidecar(cli, out + "/ml-synth");
    spdlog::info("{}", report.Summary());
  });
}
