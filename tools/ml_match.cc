// ml-match: mutual nearest-neighbour matching with Lowe's ratio test and a
// distance threshold (libloc/matching.h) for every pair of a pairs file,
// written as hloc's matches.h5 with the options sidecar
// <output>.options.json.
#include <string>

#include "libloc/feature_io.h"
#include "libloc/matching.h"
#include "libmesh/cli.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/logging.h"
#include "libmesh/progress.h"

int main(int argc, char** argv) {
  meshloc::ToolCli cli("ml-match",
                       "Matches the local features of every pair 'name0 name1' of a pairs file: mutual nearest "
                       "neighbours with Lowe's ratio test and a distance threshold, as hloc's nearest_neighbor "
                       "matcher; name0's features from --features0, name1's from --features1 (default: the same "
                       "file). Writes hloc's matches.h5.");
  namespace loc = meshloc::loc;
  loc::MatchOptions options;
  std::string pairs_path, features0_path, features1_path, output_path;
  int num_threads = 1;
  bool no_mutual_check = false;
  auto& app = cli.app();
  app.add_option("--pairs", pairs_path, "pairs file: 'name0 name1' per line")->required();
  app.add_option("--features0", features0_path, "features.h5 holding the first image of each pair")->required();
  app.add_option("--features1", features1_path, "features.h5 holding the second image (default: --features0)");
  app.add_option("--output", output_path, "matches.h5 to write")->required();
  app.add_option("--ratio", options.ratio_test, "Lowe's ratio on distances, (0, 1]; 1 = off")->capture_default_str();
  app.add_option(
         "--max_distance", options.max_distance, "largest descriptor distance (0 = off; unit descriptors: <= 2)")
      ->capture_default_str();
  app.add_flag("--no_mutual_check", no_mutual_check, "keep one-directional nearest neighbours");
  app.add_option("--threads", num_threads, "pairs matched in parallel")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  if (auto exit_code = cli.Parse(argc, argv)) return *exit_code;
  cli.MarkInputs({"pairs", "features0", "features1"});
  return meshloc::RunTool(cli, [&] {
    options.mutual_check = !no_mutual_check;
    options.Check();
    const auto pairs = meshloc::mesh::ReadPairs(pairs_path);
    const loc::FeatureFile features0(features0_path);
    const bool same_file = features1_path.empty() || features1_path == features0_path;
    const loc::FeatureFile features1(same_file ? features0_path : features1_path);
    meshloc::ProgressReporter progress(pairs.size(), "match", cli.quiet());
    const loc::MatchPairsReport report = loc::MatchPairsToFile(
        pairs, pairs_path, features0, features1, options, num_threads, output_path, progress.Callback());
    progress.Done();
    // After the output, so that a failed run leaves nothing behind.
    meshloc::WriteOptionsSidecar(cli, output_path);
    spdlog::info("ml-match: {} pairs, {} matches in {:.2f} s -> {}",
                 report.num_pairs,
                 report.num_matches,
                 report.seconds,
                 output_path);
  });
}
