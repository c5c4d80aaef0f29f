// ml-features: SIFT / RootSIFT features of photos or renderings
// (libloc/sift.h), written as hloc's features.h5 (libloc/feature_io.h) with
// the options sidecar <output>.options.json.
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "libloc/sift.h"
#include "libmesh/cli.h"
#include "libmesh/colmap_model.h"
#include "libmesh/error.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/logging.h"
#include "libmesh/progress.h"

namespace {

// An image list: the first field of every line that is neither blank nor a
// '#' comment (so hloc's "name" lists and its query lists both work).
std::vector<std::string> ReadNameList(const std::string& path) {
  std::ifstream in(path);
  meshloc::ThrowUnless(static_cast<bool>(in), {path}, "cannot open the image list");
  std::vector<std::string> names;
  std::string line;
  while (std::getline(in, line)) {
    const size_t start = line.find_first_not_of(" \t\r");
    if (start == std::string::npos || line[start] == '#') continue;
    const size_t end = line.find_first_of(" \t\r", start);
    names.push_back(line.substr(start, end == std::string::npos ? std::string::npos : end - start));
  }
  return names;
}

}  // namespace

int main(int argc, char** argv) {
  meshloc::ToolCli cli("ml-features",
                       "Detects SIFT keypoints (OpenCV) with 128-D unit descriptors (optionally RootSIFT) on images "
                       "named by a list, a query list or a COLMAP model, relative to --images, and writes hloc's "
                       "features.h5 (keypoints with (0,0) at the centre of the top-left pixel, descriptors D x N).");
  namespace loc = meshloc::loc;
  loc::SiftOptions options;
  std::string images_dir, image_suffix, list_path, queries_path, model_path, output_path;
  int num_threads = 1;
  bool float16 = false;
  auto& app = cli.app();
  app.add_option("--images", images_dir, "folder the image names are relative to")->required();
  app.add_option("--image_suffix",
                 image_suffix,
                 "appended to each name to find its file, e.g. .tricolor.png for ml-render's renderings; features "
                 "are still keyed by the name");
  auto* list = app.add_option("--list", list_path, "image list: one name per line (first field)");
  auto* queries = app.add_option("--queries", queries_path, "hloc query list: name MODEL W H params...");
  auto* model = app.add_option("--model", model_path, "COLMAP model folder (text or binary): its images");
  list->excludes(queries)->excludes(model);
  queries->excludes(model);
  app.add_option("--output", output_path, "features.h5 to write")->required();
  app.add_option("--max_keypoints", options.max_keypoints, "keep the strongest N keypoints (0 = all)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--max_side", options.max_side, "resize so the longer side is <= this, pixels (0 = no resize)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_flag("--root_sift", options.root_sift, "RootSIFT descriptors (L1-normalize, square root)");
  app.add_flag("--upright", options.upright, "orientation fixed to 0 (no rotation invariance)");
  app.add_option("--contrast_threshold", options.contrast_threshold, "OpenCV contrastThreshold (> 0)")
      ->capture_default_str();
  app.add_option("--edge_threshold", options.edge_threshold, "edge rejection ratio (> 1)")->capture_default_str();
  app.add_flag("--float16", float16, "store keypoints, scores and descriptors as float16 (hloc's as_half)");
  app.add_option("--threads", num_threads, "images processed in parallel")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  if (auto exit_code = cli.Parse(argc, argv)) return *exit_code;
  cli.MarkInputs({"images", "list", "queries", "model"});
  return meshloc::RunTool(cli, [&] {
    std::vector<std::string> names;
    std::string source;
    if (!list_path.empty()) {
      names = ReadNameList(list_path);
      source = list_path;
    } else if (!queries_path.empty()) {
      for (const auto& query : meshloc::mesh::ReadQueryList(queries_path)) names.push_back(query.name);
      source = queries_path;
    } else if (!model_path.empty()) {
      for (const auto& [id, image] : meshloc::mesh::ReadColmapModel(model_path).images) names.push_back(image.name);
      source = model_path;
    } else {
      throw meshloc::Error({}, "one of --list, --queries or --model is required");
    }
    options.Check();
    meshloc::ProgressReporter progress(names.size(), "features", cli.quiet());
    const loc::ExtractSiftReport report = loc::ExtractSiftToFile(
        images_dir, image_suffix, names, source, options, num_threads, output_path, float16, progress.Callback());
    progress.Done();
    // After the output, so that a failed run leaves nothing behind.
    meshloc::WriteOptionsSidecar(cli, output_path);
    spdlog::info("ml-features: {} images, {} keypoints in {:.2f} s -> {}",
                 report.num_images,
                 report.num_keypoints,
                 report.seconds,
                 output_path);
  });
}
